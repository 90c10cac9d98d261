//! The pose EKF of Fig. 4.1: IMU prediction with bias states, updates from
//! the (slip-aware) wheel-odometry velocity, visual-odometry pose deltas,
//! the IMU's attitude and, optionally, absolute pose fixes.
//!
//! Error-state formulation ([Sch+12]; Solà 2017, §5, global attitude error
//! R = Exp(δϑ) R̂). Nominal kinematics over dt with the held IMU sample
//! (ω_m, f_m), ω̂ = ω_m − b̂_g, f̂ = f_m − b̂_a, g = (0, 0, −g₀):
//!
//! ```text
//! a = R̂ f̂ + g,   p ← p + v dt + ½ a dt²,   v ← v + a dt,   R̂ ← R̂ Exp(ω̂ dt)
//! ```
//!
//! Error dynamics δẋ = A δx + noise with the non-zero blocks
//! A_pv = I, A_vϑ = −[R̂ f̂]×, A_vba = −R̂, A_ϑbg = −R̂; F = I + A dt and
//! P ← F P Fᵀ + Q dt (Q: accelerometer and gyro white noise, scaled by
//! 1 + s ‖v‖ when velocity scaling is on, and the bias random walks).
//!
//! Every update linearises h(x̂) with an m × 15 Jacobian H (m ≤ 6, rows the
//! input's mask leaves out are zero), gates the squared Mahalanobis distance
//! d² = yᵀ S⁻¹ y, S = H P Hᵀ + R, against χ²_m(p), and applies
//! K = P Hᵀ S⁻¹, δx = K y and the Joseph form
//! P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ, which keeps P symmetric positive
//! semi-definite for any gain. δx is then injected into the nominal state
//! (R̂ ← Exp(δϑ) R̂; the reset Jacobian is taken as I).
//!
//! No allocation: every matrix is a fixed-size nalgebra matrix on the stack.

use super::covariance::{joseph_update, propagate, ImuBlocks, TransitionBlocks};
use super::model::{EkfModel, Input, N_INPUTS};
use super::state::{
    euler_rates_from_world_rotation, skew, ErrorCovariance, NominalState, ATT, BA, BG, N_ERROR,
    POS, VEL,
};
use etna_model::angle::wrap_angle;
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// Standard gravity, m/s² (the value hal_sim's IMU uses).
const GRAVITY: f64 = etna_model::STANDARD_GRAVITY;

/// Measurement Jacobian (six rows at most).
type Jacobian = SMatrix<f64, 6, N_ERROR>;
type Vector6 = SVector<f64, 6>;

/// Error-state indices the two-D mode holds at zero: z, v_z, roll and pitch
/// errors, the gyro x/y biases and the accelerometer z bias.
const OUT_OF_PLANE_STATES: [usize; 7] = [POS + 2, VEL + 2, ATT, ATT + 1, BG, BG + 1, BA + 2];

/// What became of one measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Fused; squared Mahalanobis distance of the innovation.
    Accepted(f64),
    /// Gated out; its squared Mahalanobis distance.
    Rejected(f64),
    /// Refused: a non-finite value, or a non-positive interval.
    Refused,
    /// Not used (input disabled, filter not started, tracking lost).
    Skipped,
}

/// Counts and the last innovation of one input.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InputStats {
    /// Measurements fused (IMU: predictions with it).
    pub accepted: u64,
    /// Measurements gated out.
    pub rejected: u64,
    /// Times the input fell silent for longer than its timeout.
    pub timeouts: u64,
    /// Samples refused for non-finite values.
    pub refused: u64,
    /// Whether it is silent now.
    pub silent: bool,
    /// Time of its last usable sample, s.
    pub last_seen: Option<f64>,
    /// Squared Mahalanobis distance of the last measurement.
    pub last_mahalanobis: f64,
    /// Its innovation y (rows in pose or twist order; zero where masked).
    pub last_innovation: [f64; 6],
}

/// An IMU sample held for the prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HeldImu {
    time: f64,
    gyro: Vector3<f64>,
    accel: Vector3<f64>,
}

/// Start of a relative-motion interval: the gyro rotation integrated since.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RelativeMotion {
    gyro_rotation: UnitQuaternion<f64>,
    gyro_variance: f64,
}

impl Default for RelativeMotion {
    fn default() -> Self {
        Self {
            gyro_rotation: UnitQuaternion::identity(),
            gyro_variance: 0.0,
        }
    }
}

/// The previous absolute fix of the differential mode.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PreviousFix {
    time: f64,
    position: Vector3<f64>,
    attitude: UnitQuaternion<f64>,
}

/// A relative motion over an interval, in the body frame of its start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeMotionMeasurement {
    /// Length of the interval, s.
    pub interval_s: f64,
    /// Translation, m.
    pub delta_position: [f64; 3],
    /// Rotation (roll, pitch, yaw of R_startᵀ R_end), rad.
    pub delta_rpy: [f64; 3],
    /// Variances of the translation (m²) and rotation (rad²) per axis.
    pub variance: [f64; 6],
}

/// The pose EKF: immutable model plus its preallocated state.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseEkf {
    model: EkfModel,
    x: NominalState,
    p: ErrorCovariance,
    time: f64,
    started: bool,
    imu: Option<HeldImu>,
    vo_interval: RelativeMotion,
    fix_interval: RelativeMotion,
    previous_fix: Option<PreviousFix>,
    stats: [InputStats; N_INPUTS],
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn rotation_from_rpy(rpy: &[f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

impl PoseEkf {
    /// A filter on `model`, waiting for its first fix.
    pub fn new(model: EkfModel) -> Self {
        Self {
            model,
            x: NominalState::default(),
            p: ErrorCovariance::zeros(),
            time: 0.0,
            started: false,
            imu: None,
            vo_interval: RelativeMotion::default(),
            fix_interval: RelativeMotion::default(),
            previous_fix: None,
            stats: [InputStats::default(); N_INPUTS],
        }
    }

    /// The model.
    pub fn model(&self) -> &EkfModel {
        &self.model
    }

    /// `true` once started from a fix.
    pub fn started(&self) -> bool {
        self.started
    }

    /// The nominal state.
    pub fn state(&self) -> &NominalState {
        &self.x
    }

    /// The error covariance.
    pub fn covariance(&self) -> &ErrorCovariance {
        &self.p
    }

    /// Time of the state, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Statistics of `input`.
    pub fn stats(&self, input: Input) -> &InputStats {
        &self.stats[input as usize]
    }

    /// Starts (or restarts) at an absolute fix: position, attitude (roll,
    /// pitch, yaw) and body velocity at time `t`, with the model's initial
    /// covariance. A non-finite fix is refused.
    pub fn start(
        &mut self,
        t: f64,
        position: &[f64; 3],
        rpy: &[f64; 3],
        body_velocity: &[f64; 3],
    ) -> Outcome {
        if !(finite(position) && finite(rpy) && finite(body_velocity) && t.is_finite()) {
            self.stats[Input::AbsolutePose as usize].refused += 1;
            return Outcome::Refused;
        }
        let attitude = rotation_from_rpy(rpy);
        self.x = NominalState {
            position: Vector3::from(*position),
            velocity: attitude * Vector3::from(*body_velocity),
            attitude,
            ..NominalState::default()
        };
        self.p = self.model.initial_covariance;
        self.time = t;
        self.started = true;
        self.vo_interval = RelativeMotion::default();
        self.fix_interval = RelativeMotion::default();
        self.previous_fix = None;
        for s in &mut self.stats {
            s.last_seen = Some(t);
            s.silent = false;
        }
        self.hold_planar();
        Outcome::Accepted(0.0)
    }

    /// Marks inputs silent for longer than their timeout at `t` (counting
    /// each silence once).
    pub fn check_timeouts(&mut self, t: f64) {
        if !self.started {
            return;
        }
        for input in Input::ALL {
            let m = self.model.input(input);
            let s = &mut self.stats[input as usize];
            if !m.enabled && input != Input::Imu {
                continue;
            }
            if let Some(seen) = s.last_seen {
                if !s.silent && t - seen > m.timeout_s {
                    s.silent = true;
                    s.timeouts += 1;
                }
            }
        }
    }

    fn seen(&mut self, input: Input, t: f64) {
        let s = &mut self.stats[input as usize];
        s.last_seen = Some(t);
        s.silent = false;
    }

    fn record(&mut self, input: Input, outcome: Outcome, y: &Vector6) -> Outcome {
        let s = &mut self.stats[input as usize];
        match outcome {
            Outcome::Accepted(d2) => {
                s.accepted += 1;
                s.last_mahalanobis = d2;
            }
            Outcome::Rejected(d2) => {
                s.rejected += 1;
                s.last_mahalanobis = d2;
            }
            Outcome::Refused => s.refused += 1,
            Outcome::Skipped => return outcome,
        }
        s.last_innovation = [y[0], y[1], y[2], y[3], y[4], y[5]];
        outcome
    }

    /// Predicts the state to time `t` with the held IMU sample (or, when
    /// the IMU is silent, a constant-velocity model). Earlier `t` is ignored.
    pub fn predict_to(&mut self, t: f64) {
        // Also refuses a NaN `t`.
        if !self.started || t.partial_cmp(&self.time) != Some(std::cmp::Ordering::Greater) {
            return;
        }
        let dt = t - self.time;
        let noise = &self.model.config.process_noise;
        let imu_timeout = self.model.input(Input::Imu).timeout_s;
        let imu = self.imu.filter(|i| t - i.time <= imu_timeout);
        let r = *self.x.attitude.to_rotation_matrix().matrix();
        let scale = 1.0 + noise.velocity_scaling * self.x.velocity.norm();
        let (q_vel, q_att, imu_blocks) = match imu {
            Some(imu) => {
                let omega = imu.gyro - self.x.gyro_bias;
                let specific_force = imu.accel - self.x.accel_bias;
                let rf = r * specific_force;
                let a = rf + Vector3::new(0.0, 0.0, -GRAVITY);
                self.x.position += self.x.velocity * dt + 0.5 * a * dt * dt;
                self.x.velocity += a * dt;
                let step = UnitQuaternion::from_scaled_axis(omega * dt);
                self.x.attitude *= step;
                let gyro_var = noise.gyro_noise_density.powi(2) * dt;
                for interval in [&mut self.vo_interval, &mut self.fix_interval] {
                    interval.gyro_rotation *= step;
                    interval.gyro_variance += gyro_var;
                }
                (
                    noise.accel_noise_density.powi(2) * scale,
                    noise.gyro_noise_density.powi(2) * scale,
                    Some(ImuBlocks {
                        vel_att: -skew(&rf) * dt,
                        vel_accel_bias: -r * dt,
                        att_gyro_bias: -r * dt,
                    }),
                )
            }
            None => {
                self.x.position += self.x.velocity * dt;
                (
                    noise.silent_imu_accel_density.powi(2) * scale,
                    noise.silent_imu_rate_density.powi(2) * scale,
                    None,
                )
            }
        };
        let p = &mut self.p;
        propagate(
            p,
            &TransitionBlocks {
                dt,
                imu: imu_blocks,
            },
        );
        for k in 0..3 {
            p[(VEL + k, VEL + k)] += q_vel * dt;
            p[(ATT + k, ATT + k)] += q_att * dt;
            p[(BG + k, BG + k)] += noise.gyro_bias_random_walk.powi(2) * dt;
            p[(BA + k, BA + k)] += noise.accel_bias_random_walk.powi(2) * dt;
        }
        self.time = t;
        self.hold_planar();
    }

    /// An IMU sample at `t`: predicts to `t` with the previous sample, then
    /// holds this one; with an attitude mask, also fuses the AHRS attitude.
    pub fn imu(&mut self, t: f64, gyro: &[f64; 3], accel: &[f64; 3], rpy: &[f64; 3]) -> Outcome {
        if !(finite(gyro) && finite(accel) && t.is_finite()) {
            return self.record(Input::Imu, Outcome::Refused, &Vector6::zeros());
        }
        if !self.started {
            self.imu = Some(HeldImu {
                time: t,
                gyro: Vector3::from(*gyro),
                accel: Vector3::from(*accel),
            });
            return Outcome::Skipped;
        }
        self.predict_to(t);
        self.imu = Some(HeldImu {
            time: t,
            gyro: Vector3::from(*gyro),
            accel: Vector3::from(*accel),
        });
        self.seen(Input::Imu, t);
        self.stats[Input::Imu as usize].accepted += 1;
        let m = *self.model.input(Input::ImuAttitude);
        if !m.enabled {
            return Outcome::Accepted(0.0);
        }
        if !finite(rpy) {
            return self.record(Input::ImuAttitude, Outcome::Refused, &Vector6::zeros());
        }
        self.seen(Input::ImuAttitude, t);
        let c = &self.model.config.imu;
        let (rp, yaw) = (c.roll_pitch_std.powi(2), c.yaw_std.powi(2));
        let variance = Vector6::new(1.0, 1.0, 1.0, rp, rp, yaw);
        let (mut y, h) = match self.attitude_rows(rpy) {
            Some(v) => v,
            None => return self.record(Input::ImuAttitude, Outcome::Refused, &Vector6::zeros()),
        };
        let outcome = self.update(&mut y, h, variance, m.rows, m.gate);
        self.record(Input::ImuAttitude, outcome, &y)
    }

    /// Innovation and Jacobian of an absolute attitude (rows 3–5) at `rpy`:
    /// y = wrap(rpy − rpy(R̂)), H_ϑ = E⁻¹.
    fn attitude_rows(&self, rpy: &[f64; 3]) -> Option<(Vector6, Jacobian)> {
        let est = self.x.rpy();
        let e_inv = euler_rates_from_world_rotation(&est)?;
        let mut y = Vector6::zeros();
        let mut h = Jacobian::zeros();
        for k in 0..3 {
            y[3 + k] = wrap_angle(rpy[k] - est[k]);
        }
        h.fixed_view_mut::<3, 3>(3, ATT).copy_from(&e_inv);
        Some((y, h))
    }

    /// Body-velocity rows 0–2 at the measured `v_body`: h = R̂ᵀ v̂,
    /// H_v = R̂ᵀ, H_ϑ = R̂ᵀ [v̂]×.
    fn body_velocity_rows(&self, v_body: &Vector3<f64>, y: &mut Vector6, h: &mut Jacobian) {
        let rt = self.x.attitude.to_rotation_matrix().matrix().transpose();
        let predicted = rt * self.x.velocity;
        for k in 0..3 {
            y[k] = v_body[k] - predicted[k];
        }
        h.fixed_view_mut::<3, 3>(0, VEL).copy_from(&rt);
        h.fixed_view_mut::<3, 3>(0, ATT)
            .copy_from(&(rt * skew(&self.x.velocity)));
    }

    /// The wheel-odometry body velocity (v_x, v_y) of Eq. (4.1) at `t`, with
    /// v_z = 0 in the plane of motion (Fig. 4.1: only the translational WO
    /// velocity is fused). Noise σ = σ₀ + σ_v ‖v̂‖ per axis, with the
    /// filter's predicted planar speed ‖v̂‖ rather than the measured one, so
    /// that an implausible measurement cannot widen its own gate.
    pub fn wheel_odometry(&mut self, t: f64, v_body: &[f64; 2]) -> Outcome {
        let m = *self.model.input(Input::WheelOdometry);
        if !m.enabled || !self.started {
            return Outcome::Skipped;
        }
        if !(finite(v_body) && t.is_finite()) {
            return self.record(Input::WheelOdometry, Outcome::Refused, &Vector6::zeros());
        }
        self.predict_to(t);
        self.seen(Input::WheelOdometry, t);
        let c = &self.model.config.wheel_odometry;
        let predicted = self.x.body_velocity();
        let sd = c.velocity_std + c.velocity_std_per_speed * predicted.x.hypot(predicted.y);
        let variance = Vector6::new(sd * sd, sd * sd, c.vz_std.powi(2), 1.0, 1.0, 1.0);
        let mut y = Vector6::zeros();
        let mut h = Jacobian::zeros();
        self.body_velocity_rows(&Vector3::new(v_body[0], v_body[1], 0.0), &mut y, &mut h);
        let outcome = self.update(&mut y, h, variance, m.rows, m.gate);
        self.record(Input::WheelOdometry, outcome, &y)
    }

    /// A VO pose delta ending at `t` (`valid = false`: tracking lost; the
    /// next delta spans the gap). The delta enters as the body twist over
    /// its interval: v = Exp(−φ/2) Δp / Δt (φ = Log ΔR_VO: the mean body
    /// velocity in the body frame for a constant twist), and the rotation
    /// as y = Log(ΔR_gyroᵀ ΔR_VO) against the gyro integrated over the same
    /// interval, H_bg = −Δt I (the rotation rates feed the gyro bias).
    pub fn vo(&mut self, t: f64, delta: &RelativeMotionMeasurement, valid: bool) -> Outcome {
        let m = *self.model.input(Input::Vo);
        if !m.enabled || !self.started {
            return Outcome::Skipped;
        }
        let ok = finite(&delta.delta_position)
            && finite(&delta.delta_rpy)
            && finite(&delta.variance)
            && delta.interval_s.is_finite()
            && delta.interval_s > 0.0
            && t.is_finite();
        if !ok {
            // The VO has moved its reference frame on: the next delta starts here.
            self.vo_interval = RelativeMotion::default();
            return self.record(Input::Vo, Outcome::Refused, &Vector6::zeros());
        }
        if !valid {
            return Outcome::Skipped;
        }
        self.predict_to(t);
        self.seen(Input::Vo, t);
        let c = &self.model.config.vo;
        let variance: [f64; 6] = std::array::from_fn(|k| {
            let floor = if k < 3 {
                c.min_translation_std
            } else {
                c.min_rotation_std
            };
            let sd = (delta.variance[k].max(0.0).sqrt() * c.std_scale).max(floor);
            sd * sd
        });
        let interval = std::mem::take(&mut self.vo_interval);
        let outcome = self.relative_motion(delta, &variance, &interval, m.rows, m.gate);
        self.record(Input::Vo, outcome.0, &outcome.1)
    }

    fn relative_motion(
        &mut self,
        delta: &RelativeMotionMeasurement,
        variance: &[f64; 6],
        interval: &RelativeMotion,
        rows: [bool; 6],
        gate: f64,
    ) -> (Outcome, Vector6) {
        let dt = delta.interval_s;
        let rotation = rotation_from_rpy(&delta.delta_rpy);
        let phi = rotation.scaled_axis();
        let v =
            UnitQuaternion::from_scaled_axis(-0.5 * phi) * Vector3::from(delta.delta_position) / dt;
        let mut y = Vector6::zeros();
        let mut h = Jacobian::zeros();
        self.body_velocity_rows(&v, &mut y, &mut h);
        let rotation_error = (interval.gyro_rotation.inverse() * rotation).scaled_axis();
        for k in 0..3 {
            y[3 + k] = rotation_error[k];
            h[(3 + k, BG + k)] = -dt;
        }
        let mut r = Vector6::zeros();
        for k in 0..3 {
            r[k] = variance[k] / (dt * dt);
            r[3 + k] = variance[3 + k] + interval.gyro_variance;
        }
        (self.update(&mut y, h, r, rows, gate), y)
    }

    /// An absolute pose fix (position, roll/pitch/yaw) at `t`. Absolute
    /// mode: y = (p − p̂, wrap(rpy − rpy(R̂))), H_p = I, H_ϑ = E⁻¹.
    /// Differential mode: the motion since the previous fix, as a VO delta.
    pub fn absolute_pose(&mut self, t: f64, position: &[f64; 3], rpy: &[f64; 3]) -> Outcome {
        use super::config::AbsolutePoseMode;
        let m = *self.model.input(Input::AbsolutePose);
        if !m.enabled || !self.started {
            return Outcome::Skipped;
        }
        if !(finite(position) && finite(rpy) && t.is_finite()) {
            return self.record(Input::AbsolutePose, Outcome::Refused, &Vector6::zeros());
        }
        self.predict_to(t);
        self.seen(Input::AbsolutePose, t);
        let c = &self.model.config.absolute_pose;
        let (pv, ov) = (c.position_std.powi(2), c.orientation_std.powi(2));
        match c.mode {
            AbsolutePoseMode::Off => Outcome::Skipped,
            AbsolutePoseMode::Absolute => {
                let Some((mut y, mut h)) = self.attitude_rows(rpy) else {
                    return self.record(Input::AbsolutePose, Outcome::Refused, &Vector6::zeros());
                };
                for k in 0..3 {
                    y[k] = position[k] - self.x.position[k];
                }
                h.fixed_view_mut::<3, 3>(0, POS)
                    .copy_from(&Matrix3::identity());
                let r = Vector6::new(pv, pv, pv, ov, ov, ov);
                let outcome = self.update(&mut y, h, r, m.rows, m.gate);
                self.record(Input::AbsolutePose, outcome, &y)
            }
            AbsolutePoseMode::Differential => {
                let now = PreviousFix {
                    time: t,
                    position: Vector3::from(*position),
                    attitude: rotation_from_rpy(rpy),
                };
                let interval = std::mem::take(&mut self.fix_interval);
                let Some(prev) = self.previous_fix.replace(now) else {
                    return Outcome::Skipped;
                };
                let dt = t - prev.time;
                if dt <= 0.0 {
                    return Outcome::Skipped;
                }
                let dp = prev
                    .attitude
                    .inverse_transform_vector(&(now.position - prev.position));
                let (dr, dpi, dy) = (prev.attitude.inverse() * now.attitude).euler_angles();
                let delta = RelativeMotionMeasurement {
                    interval_s: dt,
                    delta_position: [dp.x, dp.y, dp.z],
                    delta_rpy: [dr, dpi, dy],
                    variance: [0.0; 6],
                };
                // Two fixes, each with its noise, make one delta.
                let variance = [2.0 * pv, 2.0 * pv, 2.0 * pv, 2.0 * ov, 2.0 * ov, 2.0 * ov];
                let (outcome, y) =
                    self.relative_motion(&delta, &variance, &interval, m.rows, m.gate);
                self.record(Input::AbsolutePose, outcome, &y)
            }
        }
    }

    /// Gated update with the Joseph form (see the module doc). Rows not in
    /// `rows` are dropped (zero innovation), and the update runs on the
    /// remaining m rows only (S is m × m, K is 15 × m).
    fn update(
        &mut self,
        y: &mut Vector6,
        h: Jacobian,
        variance: Vector6,
        rows: [bool; 6],
        gate: f64,
    ) -> Outcome {
        let mut active = [0usize; 6];
        let mut m = 0;
        for k in 0..6 {
            if rows[k] {
                active[m] = k;
                m += 1;
            } else {
                y[k] = 0.0;
            }
        }
        let (y, h, v, a) = (&*y, &h, &variance, &active);
        match m {
            1 => self.update_rows::<1>(y, h, v, a, gate),
            2 => self.update_rows::<2>(y, h, v, a, gate),
            3 => self.update_rows::<3>(y, h, v, a, gate),
            4 => self.update_rows::<4>(y, h, v, a, gate),
            5 => self.update_rows::<5>(y, h, v, a, gate),
            6 => self.update_rows::<6>(y, h, v, a, gate),
            // Nothing to fuse: an empty mask leaves the state as it is.
            _ => Outcome::Accepted(0.0),
        }
    }

    /// [`Self::update`] on the `M` rows `active[..M]` of `y`, `h` and `variance`.
    fn update_rows<const M: usize>(
        &mut self,
        y: &Vector6,
        h: &Jacobian,
        variance: &Vector6,
        active: &[usize; 6],
        gate: f64,
    ) -> Outcome {
        let mut hm = SMatrix::<f64, M, N_ERROR>::zeros();
        let mut ym = SVector::<f64, M>::zeros();
        let mut r = SMatrix::<f64, M, M>::zeros();
        for (i, &k) in active[..M].iter().enumerate() {
            hm.row_mut(i).copy_from(&h.row(k));
            ym[i] = y[k];
            r[(i, i)] = variance[k];
        }
        let hp = hm * self.p;
        let s = hp * hm.transpose() + r;
        let Some(chol) = s.cholesky() else {
            return Outcome::Refused;
        };
        let d2 = ym.dot(&chol.solve(&ym));
        if !d2.is_finite() {
            return Outcome::Refused;
        }
        if d2 > gate {
            return Outcome::Rejected(d2);
        }
        // K = P Hᵀ S⁻¹ = (S⁻¹ H P)ᵀ, S and P symmetric.
        let k: SMatrix<f64, N_ERROR, M> = chol.solve(&hp).transpose();
        let p = joseph_update(&self.p, &k, &hp, &s);
        let dx = k * ym;
        if !(dx.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            return Outcome::Refused;
        }
        self.p = p;
        self.inject(&dx);
        self.hold_planar();
        Outcome::Accepted(d2)
    }

    fn inject(&mut self, dx: &SVector<f64, N_ERROR>) {
        self.x.position += dx.fixed_rows::<3>(POS);
        self.x.velocity += dx.fixed_rows::<3>(VEL);
        let dtheta: Vector3<f64> = dx.fixed_rows::<3>(ATT).into();
        self.x.attitude = UnitQuaternion::from_scaled_axis(dtheta) * self.x.attitude;
        self.x.gyro_bias += dx.fixed_rows::<3>(BG);
        self.x.accel_bias += dx.fixed_rows::<3>(BA);
    }

    /// Two-D mode: z, v_z, roll, pitch and the out-of-plane biases held at
    /// zero, with zero variance (robot_localization's `two_d_mode`).
    fn hold_planar(&mut self) {
        if !self.model.config.two_d_mode {
            return;
        }
        self.x.position.z = 0.0;
        self.x.velocity.z = 0.0;
        let yaw = self.x.rpy()[2];
        self.x.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        self.x.gyro_bias.x = 0.0;
        self.x.gyro_bias.y = 0.0;
        self.x.accel_bias.z = 0.0;
        for i in OUT_OF_PLANE_STATES {
            self.p.row_mut(i).fill(0.0);
            self.p.column_mut(i).fill(0.0);
        }
    }

    /// Planar pose (x, y, θ), θ wrapped to (−π, π].
    pub fn planar_pose(&self) -> [f64; 3] {
        [
            self.x.position.x,
            self.x.position.y,
            wrap_angle(self.x.rpy()[2]),
        ]
    }

    /// Body twist (v_x, v_y, ω): R̂ᵀ v̂ and the bias-corrected gyro z rate.
    pub fn body_twist(&self) -> [f64; 3] {
        let v = self.x.body_velocity();
        let w = self.imu.map_or(0.0, |i| i.gyro.z - self.x.gyro_bias.z);
        [v.x, v.y, w]
    }

    /// Covariance of (x, y, θ), row-major 3×3: J P Jᵀ with the yaw row of E⁻¹.
    pub fn planar_covariance(&self) -> [f64; 9] {
        let mut j = SMatrix::<f64, 3, N_ERROR>::zeros();
        j[(0, POS)] = 1.0;
        j[(1, POS + 1)] = 1.0;
        let e_inv =
            euler_rates_from_world_rotation(&self.x.rpy()).unwrap_or_else(Matrix3::identity);
        for k in 0..3 {
            j[(2, ATT + k)] = e_inv[(2, k)];
        }
        let c = j * self.p * j.transpose();
        let mut out = [0.0; 9];
        for r in 0..3 {
            for k in 0..3 {
                out[3 * r + k] = c[(r, k)];
            }
        }
        out
    }

    /// Variances of the body twist (v_x, v_y, ω): R̂ᵀ P_vv R̂ diagonal and
    /// the gyro-z bias variance.
    pub fn body_twist_variance(&self) -> [f64; 3] {
        let r = *self.x.attitude.to_rotation_matrix().matrix();
        let pv = self.p.fixed_view::<3, 3>(VEL, VEL).into_owned();
        let b = r.transpose() * pv * r;
        [b[(0, 0)], b[(1, 1)], self.p[(BG + 2, BG + 2)]]
    }
}
