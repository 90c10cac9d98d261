//! Online adaption of the body-slip parameters p of Eq. (4.2) in the style
//! of [See+13] (§4.1.2, §4.1.3): an EKF over p, one update per driven
//! segment of about 2 m.
//!
//! Over a segment the slip-aware wheel odometry v_plf(p) = v̄ − C p
//! (Eq. 4.28, C of Eq. 4.29 rotated into the body frame) is integrated with
//! Eq. (4.23) from the reference pose at the segment start, giving the
//! predicted end pose ξ̂_e(p). The measurement is the reference pose at the
//! segment end (ground truth, or a DGPS-like sensor) — never the pose
//! estimator's own output, which is fused with this very wheel odometry
//! (§4.1.3: cross-correlation). Its Jacobian is the segment's parameter
//! Jacobian H of Eq. (4.30), H = −∫ Φ(t_e, τ) R_z(θ(τ)) C(τ) dτ with Φ of
//! Eq. (4.27), accumulated while driving without storing the samples: with
//! M(τ) = R_z(θ) C and m₂ its yaw row,
//!
//! ```text
//! H₀ = −(∫M₀ − y_e ∫m₂ + ∫y m₂),   H₁ = −(∫M₁ + x_e ∫m₂ − ∫x m₂),   H₂ = −∫m₂.
//! ```
//!
//! The filter: P ← P + Q per segment (a random walk lets p follow changing
//! soil), S = H P Hᵀ + R, a χ² gate on yᵀ S⁻¹ y, K = P Hᵀ S⁻¹,
//! p ← p + K y and the Joseph form for P. R holds the reference noise at
//! both ends (the start pose's error propagated by Φ(t_e, t₀)) and a wheel
//! odometry noise growing with the segment length.
//!
//! Also here: the enhanced slip estimate v̂_slip of Fig. 4.7 (measured WO
//! against the EKF's velocity) and the total slip |s| of Eq. (4.32).

use crate::ekf::chi_square_quantile;
use crate::odometry_pose::se2_body_displacement;
use etna_model::angle::wrap_angle;
use etna_model::slip::DrivingState;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::Deserialize;

/// Number of slip parameters.
pub const N_PARAMS: usize = 6;

/// Parameter vector p.
pub type SlipParams = SVector<f64, N_PARAMS>;
/// Segment Jacobian H (Eq. 4.30).
pub type SegmentJacobian = SMatrix<f64, 3, N_PARAMS>;

/// The body-frame influence matrix C_b with v_slip,body = C_b p: C of
/// Eq. (4.29) in the driving frame of the measured twist `twist` = v̄
/// (β = atan2(v̄_y, v̄_x), ν = ‖(v̄_x, v̄_y)‖), with the gravity force from
/// roll and pitch rotated into it by R_z(β)ᵀ R_x(ρ̄) (Eq. 4.3–4.4), and the
/// slip rotated back by R_z(β).
pub fn body_influence_matrix(
    twist: &[f64; 3],
    roll: f64,
    pitch: f64,
    rho_bar: f64,
) -> SegmentJacobian {
    let nu = twist[0].hypot(twist[1]);
    let beta = if nu > 1e-9 {
        twist[1].atan2(twist[0])
    } else {
        0.0
    };
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    // Gravity direction in the body frame (Z-Y-X angles, z up).
    let g = Vector3::new(sp, -sr * cp, -cr * cp);
    let (s_rho, c_rho) = rho_bar.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, c_rho, -s_rho, 0.0, s_rho, c_rho);
    let (sb, cb) = beta.sin_cos();
    let rz = Matrix3::new(cb, -sb, 0.0, sb, cb, 0.0, 0.0, 0.0, 1.0);
    let force = rz.transpose() * rx * g;
    let state = DrivingState {
        nu,
        omega: twist[2],
        force: [force.x, force.y, force.z],
    };
    // Driving-frame slip (x⃗, y⃗, ω) back into the body frame (rotation by β;
    // the twist lives in the plane of motion).
    rz * state.influence_matrix()
}

/// Slip-aware wheel odometry, Eq. (4.1)/(4.28): v_plf = v̄ − C_b p.
pub fn slip_aware_twist(
    twist: &[f64; 3],
    roll: f64,
    pitch: f64,
    rho_bar: f64,
    p: &[f64; N_PARAMS],
) -> [f64; 3] {
    let slip = body_influence_matrix(twist, roll, pitch, rho_bar) * SlipParams::from(*p);
    [twist[0] - slip[0], twist[1] - slip[1], twist[2] - slip[2]]
}

/// Total slip |s| of Eq. (4.32): ‖v_slip‖ / ‖v̄‖ above the threshold speed
/// `c`, else 0.
pub fn total_slip(v_slip: &[f64; 3], v_bar: &[f64; 3], c: f64) -> f64 {
    let n = (v_bar[0] * v_bar[0] + v_bar[1] * v_bar[1] + v_bar[2] * v_bar[2]).sqrt();
    if n > c {
        (v_slip[0] * v_slip[0] + v_slip[1] * v_slip[1] + v_slip[2] * v_slip[2]).sqrt() / n
    } else {
        0.0
    }
}

/// `[estimator.slip_adaption]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlipAdaptionConfig {
    /// Adapt p online (needs a reference pose on `etna/hal/ground_truth`).
    pub enabled: bool,
    /// Segment length, m (§4.1.3: about 2 m).
    pub segment_length_m: f64,
    /// A segment longer than this (standing still, reference lost) is discarded, s.
    pub max_segment_s: f64,
    /// Standard deviations of the initial p.
    pub initial_std: [f64; N_PARAMS],
    /// Random walk of p per segment (standard deviation).
    pub process_std: [f64; N_PARAMS],
    /// Reference position noise per axis, m.
    pub reference_position_std: f64,
    /// Reference heading noise, rad.
    pub reference_yaw_std: f64,
    /// Wheel-odometry noise of the integrated segment, m per m driven
    /// (and rad per m for the heading).
    pub odometry_std_per_metre: f64,
    /// Gate (chi-square probability, 3 degrees of freedom).
    pub gate_probability: f64,
    /// Time constant of the low-pass on the enhanced slip estimate, s.
    pub enhanced_slip_time_constant_s: f64,
    /// Threshold speed c of Eq. (4.32), m/s.
    pub standstill_speed: f64,
}

impl Default for SlipAdaptionConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            segment_length_m: 2.0,
            max_segment_s: 60.0,
            initial_std: [0.3, 0.05, 0.15, 0.01, 0.01, 0.05],
            process_std: [0.01, 0.005, 0.005, 0.0005, 0.0005, 0.002],
            reference_position_std: 0.01,
            reference_yaw_std: 0.005,
            odometry_std_per_metre: 0.005,
            gate_probability: 0.9999,
            enhanced_slip_time_constant_s: 0.5,
            standstill_speed: 0.02,
        }
    }
}

impl SlipAdaptionConfig {
    /// Refuses values the adaption cannot run with: (key, reason).
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let positive = [
            ("segment_length_m", self.segment_length_m),
            ("max_segment_s", self.max_segment_s),
            ("reference_position_std", self.reference_position_std),
            ("reference_yaw_std", self.reference_yaw_std),
            (
                "enhanced_slip_time_constant_s",
                self.enhanced_slip_time_constant_s,
            ),
            ("standstill_speed", self.standstill_speed),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, format!("must be finite and > 0, got {v}")));
            }
        }
        if !(self.odometry_std_per_metre.is_finite() && self.odometry_std_per_metre >= 0.0) {
            return Err((
                "odometry_std_per_metre",
                format!(
                    "must be finite and ≥ 0, got {}",
                    self.odometry_std_per_metre
                ),
            ));
        }
        for (key, values) in [
            ("initial_std", &self.initial_std),
            ("process_std", &self.process_std),
        ] {
            if let Some(v) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err((key, format!("entries must be finite and ≥ 0, got {v}")));
            }
        }
        if !(self.gate_probability > 0.0 && self.gate_probability <= 1.0) {
            return Err((
                "gate_probability",
                format!("must be in (0, 1], got {}", self.gate_probability),
            ));
        }
        Ok(())
    }
}

/// One open segment.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    start: [f64; 3],
    predicted: [f64; 3],
    elapsed_s: f64,
    distance_m: f64,
    integral_m: SegmentJacobian,
    integral_m2: SVector<f64, N_PARAMS>,
    integral_x_m2: SVector<f64, N_PARAMS>,
    integral_y_m2: SVector<f64, N_PARAMS>,
}

impl Segment {
    fn at(start: [f64; 3]) -> Self {
        Self {
            start,
            predicted: start,
            elapsed_s: 0.0,
            distance_m: 0.0,
            integral_m: SegmentJacobian::zeros(),
            integral_m2: SVector::zeros(),
            integral_x_m2: SVector::zeros(),
            integral_y_m2: SVector::zeros(),
        }
    }

    /// H of Eq. (4.30) from the accumulated integrals.
    fn jacobian(&self) -> SegmentJacobian {
        let [xe, ye, _] = self.predicted;
        let mut h = SegmentJacobian::zeros();
        for j in 0..N_PARAMS {
            h[(0, j)] =
                -(self.integral_m[(0, j)] - ye * self.integral_m2[j] + self.integral_y_m2[j]);
            h[(1, j)] =
                -(self.integral_m[(1, j)] + xe * self.integral_m2[j] - self.integral_x_m2[j]);
            h[(2, j)] = -self.integral_m2[j];
        }
        h
    }
}

/// What a reference pose did to the adaption.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SegmentOutcome {
    /// A segment was closed and fused; its innovation (x, y, θ).
    Fused([f64; 3]),
    /// A segment was closed and gated out (squared Mahalanobis distance).
    Rejected(f64),
    /// A segment was discarded (too long, or a non-finite value).
    Discarded,
    /// The segment continues (or one was opened).
    Open,
}

/// The online slip-parameter EKF: configuration plus its state.
#[derive(Debug, Clone, PartialEq)]
pub struct SlipAdaption {
    config: SlipAdaptionConfig,
    gate: f64,
    p: SlipParams,
    covariance: SMatrix<f64, N_PARAMS, N_PARAMS>,
    segment: Option<Segment>,
    segments: u64,
    rejected: u64,
    last_innovation: [f64; 3],
    last_rejected: bool,
}

impl SlipAdaption {
    /// Starts at `p0` with the configured initial standard deviations.
    pub fn new(config: &SlipAdaptionConfig, p0: &[f64; N_PARAMS]) -> Self {
        let mut covariance = SMatrix::zeros();
        for i in 0..N_PARAMS {
            covariance[(i, i)] = config.initial_std[i].powi(2);
        }
        Self {
            config: config.clone(),
            gate: chi_square_quantile(3, config.gate_probability),
            p: SlipParams::from(*p0),
            covariance,
            segment: None,
            segments: 0,
            rejected: 0,
            last_innovation: [0.0; 3],
            last_rejected: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SlipAdaptionConfig {
        &self.config
    }

    /// The current p.
    pub fn params(&self) -> [f64; N_PARAMS] {
        self.p.into()
    }

    /// Standard deviations of p.
    pub fn std(&self) -> [f64; N_PARAMS] {
        std::array::from_fn(|i| self.covariance[(i, i)].max(0.0).sqrt())
    }

    /// Covariance of p.
    pub fn covariance(&self) -> &SMatrix<f64, N_PARAMS, N_PARAMS> {
        &self.covariance
    }

    /// Segments fused, segments rejected or discarded.
    pub fn counts(&self) -> (u64, u64) {
        (self.segments, self.rejected)
    }

    /// Innovation of the last fused or rejected segment.
    pub fn last_innovation(&self) -> [f64; 3] {
        self.last_innovation
    }

    /// Whether the last closed segment was gated out.
    pub fn last_rejected(&self) -> bool {
        self.last_rejected
    }

    /// Distance driven in the open segment, m.
    pub fn segment_distance(&self) -> f64 {
        self.segment.map_or(0.0, |s| s.distance_m)
    }

    /// Drops the open segment (reference lost).
    pub fn abandon_segment(&mut self) {
        if self.segment.take().is_some() {
            self.rejected += 1;
        }
    }

    /// Integrates one odometry step of `dt` s: measured twist v̄, roll, pitch
    /// and ρ̄. Without an open segment nothing happens.
    pub fn odometry(&mut self, dt: f64, twist: &[f64; 3], roll: f64, pitch: f64, rho_bar: f64) {
        let Some(seg) = self.segment.as_mut() else {
            return;
        };
        let c = body_influence_matrix(twist, roll, pitch, rho_bar);
        let slip = c * self.p;
        let v = [twist[0] - slip[0], twist[1] - slip[1], twist[2] - slip[2]];
        let [x, y, th] = seg.predicted;
        let (s, co) = th.sin_cos();
        // M = R_z(θ) C at the start of the step (rectangle rule).
        let mut m = c;
        for j in 0..N_PARAMS {
            let (c0, c1) = (c[(0, j)], c[(1, j)]);
            m[(0, j)] = co * c0 - s * c1;
            m[(1, j)] = s * c0 + co * c1;
        }
        seg.integral_m += m * dt;
        for j in 0..N_PARAMS {
            let m2 = m[(2, j)] * dt;
            seg.integral_m2[j] += m2;
            seg.integral_x_m2[j] += x * m2;
            seg.integral_y_m2[j] += y * m2;
        }
        let d = se2_body_displacement(&v, dt);
        seg.predicted = [
            x + co * d[0] - s * d[1],
            y + s * d[0] + co * d[1],
            th + d[2],
        ];
        seg.elapsed_s += dt;
        seg.distance_m += d[0].hypot(d[1]);
    }

    /// A reference pose (x, y, θ): opens the first segment, closes the open
    /// one once it is `segment_length_m` long (fusing it, Eq. 4.30) and
    /// opens the next at this pose.
    pub fn reference(&mut self, pose: &[f64; 3]) -> SegmentOutcome {
        if !pose.iter().all(|v| v.is_finite()) {
            self.abandon_segment();
            return SegmentOutcome::Discarded;
        }
        let Some(seg) = self.segment else {
            self.segment = Some(Segment::at(*pose));
            return SegmentOutcome::Open;
        };
        if seg.elapsed_s > self.config.max_segment_s {
            self.rejected += 1;
            self.segment = Some(Segment::at(*pose));
            return SegmentOutcome::Discarded;
        }
        if seg.distance_m < self.config.segment_length_m {
            return SegmentOutcome::Open;
        }
        self.segment = Some(Segment::at(*pose));
        self.fuse(&seg, pose)
    }

    fn fuse(&mut self, seg: &Segment, pose: &[f64; 3]) -> SegmentOutcome {
        let h = seg.jacobian();
        let y = SVector::<f64, 3>::new(
            pose[0] - seg.predicted[0],
            pose[1] - seg.predicted[1],
            wrap_angle(pose[2] - seg.predicted[2]),
        );
        let c = &self.config;
        // Reference noise at both ends; the start's propagated by Φ(t_e, t₀) (4.27).
        let (dx, dy) = (
            seg.predicted[0] - seg.start[0],
            seg.predicted[1] - seg.start[1],
        );
        let phi = Matrix3::new(1.0, 0.0, -dy, 0.0, 1.0, dx, 0.0, 0.0, 1.0);
        let reference = Matrix3::from_diagonal(&Vector3::new(
            c.reference_position_std.powi(2),
            c.reference_position_std.powi(2),
            c.reference_yaw_std.powi(2),
        ));
        let odometry = (c.odometry_std_per_metre * seg.distance_m).powi(2);
        let r = phi * reference * phi.transpose()
            + reference
            + Matrix3::from_diagonal_element(odometry);
        let mut p = self.covariance;
        for i in 0..N_PARAMS {
            p[(i, i)] += c.process_std[i].powi(2);
        }
        let hp = h * p;
        let s = hp * h.transpose() + r;
        let Some(chol) = s.cholesky() else {
            self.rejected += 1;
            return SegmentOutcome::Discarded;
        };
        let d2 = y.dot(&chol.solve(&y));
        self.last_innovation = [y[0], y[1], y[2]];
        if !d2.is_finite() || d2 > self.gate {
            self.rejected += 1;
            self.last_rejected = true;
            self.covariance = p;
            return SegmentOutcome::Rejected(d2);
        }
        let k: SMatrix<f64, N_PARAMS, 3> = chol.solve(&hp).transpose();
        let a = SMatrix::<f64, N_PARAMS, N_PARAMS>::identity() - k * h;
        let p_new = a * p * a.transpose() + k * r * k.transpose();
        let p_next = self.p + k * y;
        if !(p_next.iter().all(|v| v.is_finite()) && p_new.iter().all(|v| v.is_finite())) {
            self.rejected += 1;
            return SegmentOutcome::Discarded;
        }
        self.p = p_next;
        self.covariance = 0.5 * (p_new + p_new.transpose());
        self.segments += 1;
        self.last_rejected = false;
        SegmentOutcome::Fused(self.last_innovation)
    }
}

/// The enhanced slip estimate of Fig. 4.7: the measured wheel-odometry
/// twist v̄ against the pose estimator's body velocity, v̂_slip = v̄ − v_EKF
/// (the model slip plus what the model misses), through a first-order low
/// pass; the control side may use it (Eq. 4.32) because the EKF's input is
/// not derived from it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnhancedSlip {
    estimate: [f64; 3],
    started: bool,
}

impl EnhancedSlip {
    /// Updates with v̄ and v_EKF over `dt`, time constant `tau`; returns v̂_slip.
    pub fn update(&mut self, dt: f64, v_bar: &[f64; 3], v_ekf: &[f64; 3], tau: f64) -> [f64; 3] {
        let raw = [
            v_bar[0] - v_ekf[0],
            v_bar[1] - v_ekf[1],
            v_bar[2] - v_ekf[2],
        ];
        if !raw.iter().all(|v| v.is_finite())
            || dt.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return self.estimate;
        }
        if !self.started {
            self.estimate = raw;
            self.started = true;
        } else {
            let a = dt / (tau + dt);
            for (e, r) in self.estimate.iter_mut().zip(raw) {
                *e += a * (r - *e);
            }
        }
        self.estimate
    }

    /// The current v̂_slip.
    pub fn estimate(&self) -> [f64; 3] {
        self.estimate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_model::slip::TABLE_4_1;

    #[test]
    fn the_body_influence_matrix_is_eq_4_29_in_the_driving_frame() {
        // Straight ahead on a slope pitched 0.1 rad, level roll: β = 0,
        // F_x/F_z = sin θ / (−cos θ) = −tan(0.1); v_slip,x = (p1 F_x/F_z + p2) ν.
        let c = body_influence_matrix(&[0.3, 0.0, 0.05], 0.0, 0.1, 0.0);
        let fx = -(0.1f64).tan();
        assert!((c[(0, 0)] - fx * 0.3).abs() < 1e-15);
        assert!((c[(0, 1)] - 0.3).abs() < 1e-15);
        assert!(c[(1, 2)].abs() < 1e-15, "no lateral force");
        assert!((c[(2, 4)] - 0.3).abs() < 1e-15 && (c[(2, 5)] - 0.05).abs() < 1e-15);
        // Crab drive at 90°: longitudinal slip points along body y.
        let c = body_influence_matrix(&[0.0, 0.3, 0.0], 0.0, 0.0, 0.0);
        assert!(c[(0, 1)].abs() < 1e-15 && (c[(1, 1)] - 0.3).abs() < 1e-15);
        let v = slip_aware_twist(&[0.3, 0.0, 0.0], 0.0, 0.0, 0.0, &TABLE_4_1);
        assert!((v[0] - 0.3 * (1.0 - TABLE_4_1[1])).abs() < 1e-15);
    }

    #[test]
    fn total_slip_is_eq_4_32() {
        assert_eq!(total_slip(&[0.03, 0.04, 0.0], &[0.5, 0.0, 0.0], 0.02), 0.1);
        assert_eq!(total_slip(&[0.03, 0.04, 0.0], &[0.01, 0.0, 0.0], 0.02), 0.0);
    }

    /// A drive whose slope, crab angle and turn rate vary, so that every
    /// parameter is excited: (v̄, roll, pitch) at time t.
    fn drive(t: f64) -> ([f64; 3], f64, f64) {
        let speed = 0.3;
        let beta = 0.8 * (0.05 * t).sin();
        let omega = 0.15 * (0.031 * t).sin();
        let v = [speed * beta.cos(), speed * beta.sin(), omega];
        (v, 0.12 * (0.021 * t).sin(), 0.15 * (0.017 * t + 1.0).sin())
    }

    #[test]
    fn adaption_converges_to_known_parameters_on_synthetic_segments() {
        let truth = [0.5, 0.08, 0.3, -0.02, 0.01, 0.06];
        let config = SlipAdaptionConfig {
            enabled: true,
            initial_std: [1.0, 0.2, 1.0, 0.1, 0.1, 0.3],
            process_std: [0.0; 6],
            reference_position_std: 0.002,
            reference_yaw_std: 0.001,
            odometry_std_per_metre: 0.0,
            ..SlipAdaptionConfig::default()
        };
        let mut a = SlipAdaption::new(&config, &[0.0; 6]);
        // The truth integrates the body velocity v = v̄ − C p_true (Eq. 4.1).
        let mut pose = [0.0, 0.0, 0.0];
        let dt = 0.01;
        a.reference(&pose);
        for k in 0..120_000 {
            let t = k as f64 * dt;
            let (v_bar, roll, pitch) = drive(t);
            a.odometry(dt, &v_bar, roll, pitch, 0.0);
            let v = slip_aware_twist(&v_bar, roll, pitch, 0.0, &truth);
            let d = se2_body_displacement(&v, dt);
            let (s, c) = pose[2].sin_cos();
            pose = [
                pose[0] + c * d[0] - s * d[1],
                pose[1] + s * d[0] + c * d[1],
                pose[2] + d[2],
            ];
            if k % 17 == 16 {
                a.reference(&pose);
            }
        }
        let (fused, rejected) = a.counts();
        assert!(fused > 150, "{fused} segments");
        assert_eq!(rejected, 0);
        let p = a.params();
        for i in 0..6 {
            let tol = (0.05 * truth[i].abs()).max(0.002);
            assert!(
                (p[i] - truth[i]).abs() <= tol,
                "p{} = {} vs {} (std {:?})",
                i + 1,
                p[i],
                truth[i],
                a.std()
            );
        }
    }

    #[test]
    fn enhanced_slip_is_the_low_passed_difference() {
        let mut e = EnhancedSlip::default();
        // The first sample starts the filter.
        let first = e.update(0.01, &[0.3, 0.0, 0.1], &[0.27, 0.0, 0.1], 0.5);
        assert!((first[0] - 0.03).abs() < 1e-15 && first[1] == 0.0 && first[2] == 0.0);
        for _ in 0..1000 {
            e.update(0.01, &[0.3, 0.0, 0.1], &[0.29, 0.0, 0.1], 0.5);
        }
        assert!((e.estimate()[0] - 0.01).abs() < 1e-9);
    }
}
