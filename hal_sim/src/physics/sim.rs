//! [`PhysicsSim`]: the dynamic LRU core behind [`RobotSimulator`].

use super::arm_coupling::{ArmCoupling, HeldArm, MountMotion};
use super::drives::{SteeringDrive, WheelDrive, WheelSetpoint};
use super::params::PhysicsParams;
use super::platform_body::{BodyGeometry, PlatformBody};
use super::soil::Soil;
use super::terrain::Terrain;
use super::wrench_schedule::WrenchSchedule;
use crate::config::SimConfig;
use crate::kinematic::CommandLimits;
use crate::simulator::{ActuatorCommand, RobotSimulator, RobotState, WheelMode};
use etna_config::ConfigError;
use etna_model::{PlatformModel, N_WHEELS};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Number of velocity states: (ẋ, ẏ, θ̇) and the four wheel speeds.
const NV: usize = 3 + N_WHEELS;

/// Contact state of one wheel after a step (diagnostics, ground truth).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelContact {
    /// Normal load N_i, N.
    pub normal_load: f64,
    /// Longitudinal slip s = (ω r − v_l) / max(|ω r|, |v_l|, v_ε).
    pub longitudinal_slip: f64,
    /// Lateral slip tan α = v_lat / max(|ω r|, |v_l|, v_ε).
    pub lateral_slip: f64,
    /// Longitudinal (traction) force of the soil on the wheel, N.
    pub traction: f64,
    /// Lateral force, N.
    pub lateral_force: f64,
    /// Rolling resistance force (negative: against the motion), N.
    pub rolling_resistance: f64,
    /// Wheel-surface heading φ_m + Δφ in the body frame, rad.
    pub heading: f64,
    /// Ground torque about the steering axis (aligning + bore), N m.
    pub steering_torque: f64,
}

/// What stays fixed while the contact forces are linearised within one step.
#[derive(Debug, Clone, Copy)]
struct StepContext {
    jacobian: [[[f64; 3]; 2]; N_WHEELS],
    heading: [(f64, f64); N_WHEELS],
    loads: [f64; N_WHEELS],
    soils: [Soil; N_WHEELS],
}

/// Dynamic wheeled-mobile-manipulator core on a terrain.
///
/// Per step (1 kHz): commands clipped to Table 2.2 (counted); steering drives
/// with spokes; normal loads from the static balance with the previous
/// step's acceleration (load transfer); propulsion drives; then the seven
/// velocity states (ẋ, ẏ, θ̇, ω_1..4) advance by a **linearly implicit
/// (semi-implicit) Euler step** and the positions by the new velocities:
///
/// (M(q_k) − h ∂F/∂v) (v_{k+1} − v_k) = h F(q_k, v_k),  q_{k+1} = q_k + h v_{k+1}.
///
/// Why: the conservative part is then the symplectic Euler scheme, whose
/// energy error stays bounded (no drift) for the mechanical system of
/// `platform_body`; the contact forces are stiff at low slip speed (slip
/// normalised by v_ε = 5 mm/s gives damping rates of 10⁴ 1/s) and are taken
/// implicitly through their Jacobian ∂F/∂v (finite differences, 7 extra force
/// evaluations, no allocation), which keeps the step stable and free of
/// chatter at standstill without substeps. The step is deterministic: the
/// only randomness is the seeded current ripple of the drives.
pub struct PhysicsSim {
    params: PhysicsParams,
    terrain: Terrain,
    body: PlatformBody,
    schedule: WrenchSchedule,
    arm: Box<dyn ArmCoupling>,
    limits: CommandLimits,
    rolling_radius: [f64; N_WHEELS],
    steering_rate_limit: f64,
    torque_limit: f64,
    rng: ChaCha8Rng,
    q: [f64; 3],
    qd: [f64; 3],
    wheel_speed: [f64; N_WHEELS],
    wheel_angle: [f64; N_WHEELS],
    steering: [SteeringDrive; N_WHEELS],
    drives: [WheelDrive; N_WHEELS],
    contacts: [WheelContact; N_WHEELS],
    geo: BodyGeometry,
    body_acceleration: [f64; 3],
    state: RobotState,
}

impl std::fmt::Debug for PhysicsSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PhysicsSim")
            .field("terrain", &self.terrain.name)
            .field("state", &self.state)
            .finish_non_exhaustive()
    }
}

impl PhysicsSim {
    /// From a simulator configuration: the `[physics]` table (defaults if
    /// absent), `seed`, `initial_pose`, `arm.initial_q` (held) and the arm
    /// torque limits. `file` names the configuration in errors.
    pub fn new(
        platform: &PlatformModel,
        config: &SimConfig,
        file: &Path,
    ) -> Result<Self, ConfigError> {
        let params = match &config.physics {
            Some(table) => PhysicsParams::from_table(file, table)?,
            None => PhysicsParams::default(),
        };
        let terrain = params.build_terrain()?;
        let pose = [
            config.initial_pose.x,
            config.initial_pose.y,
            config.initial_pose.theta,
        ];
        Ok(Self::with_terrain(
            platform,
            &params,
            terrain,
            config.seed,
            pose,
            &config.arm.initial_q,
            &config.arm.torque_limits,
        ))
    }

    /// From explicit parts (tests, tools). The arm is held at `arm_q`.
    pub fn with_terrain(
        platform: &PlatformModel,
        params: &PhysicsParams,
        terrain: Terrain,
        seed: u64,
        pose: [f64; 3],
        arm_q: &[f64],
        arm_torque_limits: &[f64],
    ) -> Self {
        let limits = CommandLimits::new(platform, arm_torque_limits);
        let arm = HeldArm::new(&arm_q[..limits.arm_joints.min(arm_q.len())]);
        let body = PlatformBody::new(platform);
        let geo = body.geometry(&terrain, pose);
        let mut rolling_radius = [platform.wheel_radius; N_WHEELS];
        for (r, e) in rolling_radius
            .iter_mut()
            .zip(params.wheel.rolling_radius_error)
        {
            *r *= 1.0 + e;
        }
        let mut sim = Self {
            params: params.clone(),
            schedule: params.wrench_schedule(),
            terrain,
            body,
            arm: Box::new(arm),
            limits,
            rolling_radius,
            steering_rate_limit: platform.limits.steering_rate,
            torque_limit: platform.limits.wheel_torque,
            rng: ChaCha8Rng::seed_from_u64(seed),
            q: pose,
            qd: [0.0; 3],
            wheel_speed: [0.0; N_WHEELS],
            wheel_angle: [0.0; N_WHEELS],
            steering: [SteeringDrive::default(); N_WHEELS],
            drives: [WheelDrive::default(); N_WHEELS],
            contacts: [WheelContact::default(); N_WHEELS],
            geo,
            body_acceleration: [0.0; 3],
            state: RobotState::default(),
        };
        sim.publish(&geo, [0.0; 3], 1.0);
        sim.state.body_angular_velocity = [0.0; 3];
        sim.state.body_linear_acceleration = [0.0; 3];
        sim
    }

    /// Replaces the arm model (e.g. a moving-base RNEA arm once available).
    pub fn set_arm(&mut self, arm: Box<dyn ArmCoupling>) {
        self.arm = arm;
    }

    /// Sets the platform velocity q̇ = (ẋ, ẏ, θ̇) (world horizontal, yaw rate)
    /// and the wheel speeds, e.g. for an initial condition.
    pub fn set_velocity(&mut self, qd: [f64; 3], wheel_speed: [f64; N_WHEELS]) {
        self.qd = qd;
        self.wheel_speed = wheel_speed;
        let geo = self.geo;
        self.publish(&geo, [0.0; 3], 1.0);
    }

    /// Sets the steering actuators (and wheel headings) to `angles` at rest, rad.
    pub fn set_steering(&mut self, angles: [f64; N_WHEELS]) {
        for (s, a) in self.steering.iter_mut().zip(angles) {
            *s = SteeringDrive {
                angle: a,
                ..SteeringDrive::default()
            };
        }
        let geo = self.geo;
        self.publish(&geo, [0.0; 3], 1.0);
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Parameters in use.
    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }

    /// Pose-dependent body quantities at the current configuration.
    pub fn geometry(&self) -> &BodyGeometry {
        &self.geo
    }

    /// Contact state of the wheels during the last step.
    pub fn contacts(&self) -> &[WheelContact; N_WHEELS] {
        &self.contacts
    }

    /// Planar configuration q = (x, y, θ) and velocity q̇.
    pub fn planar_state(&self) -> ([f64; 3], [f64; 3]) {
        (self.q, self.qd)
    }

    /// Total mechanical energy: body kinetic + potential (`platform_body`)
    /// plus wheel spin energy, J.
    pub fn energy(&self) -> f64 {
        let spin: f64 = self
            .wheel_speed
            .iter()
            .map(|w| 0.5 * self.params.wheel.inertia * w * w)
            .sum();
        self.body.energy(&self.geo, self.qd) + spin
    }

    fn context(&self, geo: &BodyGeometry, external: &[f64; 6]) -> StepContext {
        let m = self.body.mass;
        let gb = geo.gravity_body();
        let bp = &self.params.body;
        let normal_gravity = -m * gb[2];
        let ft = [
            m * (gb[0] - self.body_acceleration[0]),
            m * (gb[1] - self.body_acceleration[1]),
        ];
        let normal = normal_gravity - external[2];
        let moment_x = bp.com_offset[1] * normal_gravity
            + bp.com_height * ft[1]
            + bp.ride_height * external[1]
            - external[3];
        let moment_y = bp.com_offset[0] * normal_gravity
            + bp.com_height * ft[0]
            + bp.ride_height * external[0]
            + external[4];
        let loads = self.body.normal_loads(normal, [moment_x, moment_y]);
        let mut ctx = StepContext {
            jacobian: [[[0.0; 3]; 2]; N_WHEELS],
            heading: [(1.0, 0.0); N_WHEELS],
            loads,
            soils: [Soil::frictionless(); N_WHEELS],
        };
        for i in 0..N_WHEELS {
            ctx.jacobian[i] = geo.point_jacobian(self.body.wheels[i]);
            ctx.heading[i] = self.steering[i].wheel_heading().sin_cos();
            ctx.heading[i] = (ctx.heading[i].1, ctx.heading[i].0);
            if !self.params.contact.frictionless {
                ctx.soils[i] = *self.terrain.soil(geo.wheel_world[i]);
            }
        }
        ctx
    }

    /// Velocity-dependent generalised forces: soil traction, lateral force and
    /// rolling resistance through the contact Jacobians (power-consistent:
    /// Qᵀ q̇ = Σ f_i · v_i), gear friction, and the curvature term −m G (q̇ᵀ∇²z q̇).
    fn forces(
        &self,
        geo: &BodyGeometry,
        ctx: &StepContext,
        v: &[f64; NV],
        mut diag: Option<&mut [WheelContact; N_WHEELS]>,
    ) -> [f64; NV] {
        let cp = &self.params.contact;
        let wp = &self.params.wheel;
        let mut out = [0.0; NV];
        let qd = [v[0], v[1], v[2]];
        for i in 0..N_WHEELS {
            let j = &ctx.jacobian[i];
            let vc = [
                j[0][0] * qd[0] + j[0][1] * qd[1] + j[0][2] * qd[2],
                j[1][0] * qd[0] + j[1][1] * qd[1] + j[1][2] * qd[2],
            ];
            let (c, s) = ctx.heading[i];
            let v_long = c * vc[0] + s * vc[1];
            let v_lat = -s * vc[0] + c * vc[1];
            let r = self.rolling_radius[i];
            let w = v[3 + i] * r;
            let norm = w.abs().max(v_long.abs()).max(cp.slip_regularization_speed);
            let slip = (w - v_long) / norm;
            let lateral = v_lat / norm;
            let n = ctx.loads[i];
            let soil = &ctx.soils[i];
            let (mu_x, mu_y) = soil.traction(slip, -lateral);
            let traction = n * mu_x;
            let lateral_force = n * mu_y;
            let rolling = -soil.rolling_coefficient(n, v_long.abs(), slip)
                * n
                * (v_long / cp.rolling_regularization_speed).tanh();
            let f_long = traction + rolling;
            let f = [
                c * f_long - s * lateral_force,
                s * f_long + c * lateral_force,
            ];
            for (k, o) in out.iter_mut().take(3).enumerate() {
                *o += j[0][k] * f[0] + j[1][k] * f[1];
            }
            let omega = v[3 + i];
            out[3 + i] += -traction * r
                - wp.gear_coulomb * (omega / wp.gear_regularization_speed).tanh()
                - wp.gear_viscous * omega;
            if let Some(d) = diag.as_deref_mut() {
                d[i] = WheelContact {
                    normal_load: n,
                    longitudinal_slip: slip,
                    lateral_slip: lateral,
                    traction,
                    lateral_force,
                    rolling_resistance: rolling,
                    heading: self.steering[i].wheel_heading(),
                    steering_torque: 0.0,
                };
            }
        }
        let curvature = self.body.height_curvature(geo, qd);
        let m = self.body.mass;
        for (o, g) in out.iter_mut().zip(geo.height_gradient) {
            *o -= m * g * curvature;
        }
        out
    }

    /// Writes the state for the configuration `geo` (at `self.q`, `self.qd`),
    /// with `previous_velocity` the world centre velocity before the step.
    fn publish(&mut self, geo: &BodyGeometry, previous_velocity: [f64; 3], dt: f64) {
        let old_axes = self.geo.axes;
        self.geo = *geo;
        let v3 = geo.centre_velocity(self.qd);
        let [ex, ey, ez] = geo.axes;
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let acc = [
            (v3[0] - previous_velocity[0]) / dt,
            (v3[1] - previous_velocity[1]) / dt,
            (v3[2] - previous_velocity[2]) / dt,
        ];
        self.body_acceleration = [dot(ex, acc), dot(ey, acc), dot(ez, acc)];
        // ω from R_oldᵀ R_new ≈ I + [ω]× dt, in the new body frame.
        let omega = [
            (dot(old_axes[1], ez) - dot(old_axes[2], ey)) / (2.0 * dt),
            (dot(old_axes[2], ex) - dot(old_axes[0], ez)) / (2.0 * dt),
            (dot(old_axes[0], ey) - dot(old_axes[1], ex)) / (2.0 * dt),
        ];
        let bp = self.params.body;
        let st = &mut self.state;
        st.position = [self.q[0], self.q[1], geo.centre_height + bp.ride_height];
        st.orientation_rpy = geo.rpy;
        st.body_velocity = [dot(ex, v3), dot(ey, v3), self.qd[2]];
        st.body_angular_velocity = omega;
        st.body_linear_acceleration = self.body_acceleration;
        st.bogie_angle = geo.bogie;
        for i in 0..N_WHEELS {
            st.steering_angle[i] = self.steering[i].angle;
            st.steering_rate[i] = self.steering[i].rate;
            st.wheel_angle[i] = self.wheel_angle[i];
            st.wheel_speed[i] = self.wheel_speed[i];
            st.wheel_current[i] = self.drives[i].measured_current;
            st.wheel_torque[i] =
                self.params.wheel.torque_constant * self.drives[i].measured_current;
        }
        let joints = *self.arm.joints();
        st.arm_joints = joints.count;
        st.arm_q = joints.q;
        st.arm_qd = joints.qd;
        st.arm_tau = joints.tau;
    }
}

impl RobotSimulator for PhysicsSim {
    fn step(&mut self, command: &ActuatorCommand, dt: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let mut cmd = *command;
        let steering_now = self.state.steering_angle;
        self.state.limit_violations += self.limits.apply(&mut cmd, &steering_now);

        let sp = self.params.steering;
        for i in 0..N_WHEELS {
            let torque = self.contacts[i].steering_torque;
            self.steering[i].step(
                &sp,
                cmd.steering[i],
                self.steering_rate_limit,
                self.limits.steering_angle,
                torque,
                dt,
            );
        }

        let mount = MountMotion {
            linear_acceleration: self.body_acceleration,
            angular_velocity: self.state.body_angular_velocity,
            gravity: self.geo.gravity_body(),
        };
        let arm_wrench = self.arm.step(&mount, &cmd, dt);
        let mut external = self.schedule.wrench_at(self.state.time);
        for (e, a) in external.iter_mut().zip(arm_wrench) {
            *e += a;
        }

        let geo = self.geo;
        let ctx = self.context(&geo, &external);

        // Constant generalised forces over the step: gravity, external wrench, motors.
        let m = self.body.mass;
        let g = geo.height_gradient;
        let jc = geo.point_jacobian([0.0, 0.0]);
        let mut constant = [0.0; NV];
        for k in 0..3 {
            constant[k] = -m * super::platform_body::GRAVITY * g[k]
                + jc[0][k] * external[0]
                + jc[1][k] * external[1];
        }
        constant[2] += external[5];
        let wp = self.params.wheel;
        for i in 0..N_WHEELS {
            let setpoint = match cmd.wheel_mode {
                WheelMode::Velocity => WheelSetpoint::Speed(cmd.wheel_speed[i]),
                WheelMode::Torque => WheelSetpoint::Torque(cmd.wheel_torque[i]),
            };
            let out = self.drives[i].step(
                &wp,
                setpoint,
                self.wheel_speed[i],
                self.torque_limit,
                &mut self.rng,
                dt,
            );
            constant[3 + i] = out.motor_torque;
        }

        let mut v = [0.0; NV];
        v[..3].copy_from_slice(&self.qd);
        v[3..].copy_from_slice(&self.wheel_speed);
        let mut contacts = [WheelContact::default(); N_WHEELS];
        let f0 = self.forces(&geo, &ctx, &v, Some(&mut contacts));
        let mut jac = SMatrix::<f64, NV, NV>::zeros();
        for k in 0..NV {
            let h = 1e-7 * (1.0 + v[k].abs());
            let mut vp = v;
            vp[k] += h;
            let fp = self.forces(&geo, &ctx, &vp, None);
            for r in 0..NV {
                jac[(r, k)] = (fp[r] - f0[r]) / h;
            }
        }
        let mut mass = SMatrix::<f64, NV, NV>::zeros();
        mass.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.body.mass_matrix(&geo));
        for i in 0..N_WHEELS {
            mass[(3 + i, 3 + i)] = wp.inertia;
        }
        let rhs = SVector::<f64, NV>::from_fn(|r, _| dt * (f0[r] + constant[r]));
        let system = mass - dt * jac;
        let dv = system
            .lu()
            .solve(&rhs)
            .or_else(|| mass.lu().solve(&rhs))
            .unwrap_or_else(SVector::zeros);

        let previous_velocity = geo.centre_velocity(self.qd);
        for k in 0..3 {
            self.qd[k] += dv[k];
            self.q[k] += dt * self.qd[k];
        }
        for i in 0..N_WHEELS {
            self.wheel_speed[i] += dv[3 + i];
            self.wheel_angle[i] += dt * self.wheel_speed[i];
        }
        for (i, c) in contacts.iter_mut().enumerate() {
            let mu = ctx.soils[i].peak_friction;
            let rate = self.steering[i].wheel_heading_rate();
            c.steering_torque = -sp.aligning_trail * c.lateral_force
                - mu * c.normal_load * sp.bore_radius * (rate / sp.bore_regularization_rate).tanh();
        }
        self.contacts = contacts;
        self.state.time += dt;
        let new_geo = self.body.geometry(&self.terrain, self.q);
        self.publish(&new_geo, previous_velocity, dt);
    }

    fn state(&self) -> &RobotState {
        &self.state
    }
}
