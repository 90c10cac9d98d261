//! [`PhysicsSim`]: the dynamic LRU core behind [`RobotSimulator`].

use super::arm_coupling::{ArmCoupling, ArmJoints, HeldArm};
use super::arm_dynamics::{MovingBaseArm, N_BASE};
use super::drives::{SteeringDrive, WheelDrive, WheelSetpoint};
use super::params::{ArmCouplingKind, PhysicsParams};
use super::platform_body::{BodyGeometry, PlatformBody};
use super::soil::Soil;
use super::terrain::Terrain;
use super::wrench_schedule::{WrenchSchedule, WrenchTarget};
use crate::config::SimConfig;
use crate::simulator::{ActuatorCommand, RobotSimulator, RobotState, WheelMode, MAX_ARM_JOINTS};
use etna_config::ConfigError;
use etna_model::{PlatformModel, N_WHEELS, STANDARD_GRAVITY};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Number of contact-coupled velocity states: (ẋ, ẏ, θ̇) and the four wheel speeds.
const NV: usize = 3 + N_WHEELS;
/// Size of the step's linear system: NV plus up to [`MAX_ARM_JOINTS`] arm
/// joint rates η̇ at rows NV.. (unused rows are identity).
const NT: usize = NV + MAX_ARM_JOINTS;

/// Row of tree coordinate `r` (ξ then η) in the step's linear system.
fn system_row(r: usize) -> usize {
    if r < N_BASE {
        r
    } else {
        r - N_BASE + NV
    }
}

/// Energy of the simulated WMM split by where it sits, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyParts {
    /// Chassis kinetic energy ½ q̇ᵀ M(q) q̇ (`platform_body`).
    pub platform_kinetic: f64,
    /// Chassis potential m g z_c.
    pub platform_potential: f64,
    /// Wheel spin energy Σ ½ J_w ω².
    pub wheel_kinetic: f64,
    /// Arm kinetic energy ½ q̇ᵀ M̄_arm(q) q̇ (including the base-motion terms).
    pub arm_kinetic: f64,
    /// Arm potential energy (zero at the contact plane).
    pub arm_potential: f64,
}

impl EnergyParts {
    /// Total mechanical energy.
    pub fn total(&self) -> f64 {
        self.platform_kinetic
            + self.platform_potential
            + self.wheel_kinetic
            + self.arm_kinetic
            + self.arm_potential
    }
}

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
/// Per step (1 kHz, commands already clipped to Table 2.2 by the HAL): steering drives
/// with spokes; normal loads from the static balance with the previous
/// step's acceleration (load transfer); propulsion drives; then all velocity
/// states v = (ẋ, ẏ, θ̇, ω_1..4, η̇_1..n) advance *together* by a **linearly
/// implicit (semi-implicit) Euler step** and the positions by the new
/// velocities:
///
/// (M(q_k) − h ∂F/∂v − h² ∂F/∂q) (v_{k+1} − v_k) = h (F(q_k, v_k) + h ∂F/∂q v_k),
/// q_{k+1} = q_k + h v_{k+1},
///
/// with M = M_chassis(q) (terrain-following, `platform_body`) + M̄_arm(q)
/// (the arm on the moving base, Eq. (2.26), `arm_dynamics`) + the wheel
/// inertias, and F holding gravity, C̄(q, q̇) q̇, the motors, the contact
/// forces, joint friction, end stops and the scripted wrenches (the
/// end-effector ones as J(q)ᵀ w).
///
/// Why this integrator: the platform and the arm exchange momentum within a
/// step (the reaction of a swinging arm is a platform acceleration of the
/// same step), so they are solved in one linear system with the combined
/// mass matrix rather than through a wrench passed across a seam. The
/// contact forces are stiff at low slip speed (slip normalised by
/// v_ε = 5 mm/s gives damping rates of 10⁴ 1/s), and so are the Coulomb
/// joint friction and the end stops: they are taken implicitly through their
/// Jacobians (finite differences for the contact, 7 extra force
/// evaluations; analytic diagonals for the joints), which keeps the step
/// L-stable and free of chatter at standstill without substeps. The
/// chassis-only model (LRU1, held arm) uses the velocity-first update above,
/// symplectic Euler for its conservative part (bounded energy error). With a
/// dynamic, unbraked arm the conservative coupling is made second order by
/// one corrector pass: M̄_arm and C̄ q̇ + ḡ re-evaluated at the step midpoint
/// (q_k + h v̄/2, v̄ = (v_k + v*)/2 from the first solve) and the positions
/// advanced with the trapezoidal rule, q_{k+1} = q_k + h (v_k + v_{k+1})/2
/// (an implicit-midpoint step solved by one fixed-point iteration; one extra
/// CRBA + RNEA and LU). Without it the first-order step drifts by ~1 % of the
/// exchanged energy within one swing of the Jaco2 at 1 kHz (measured); with the
/// corrector the drift over 10 s is ~1e-5 of the total (`tests/physics_arm.rs`).
/// The system is a fixed 15 × 15 LU, no allocation. The step is
/// deterministic: the only randomness is the seeded current ripple of the drives.
pub struct PhysicsSim {
    params: PhysicsParams,
    terrain: Terrain,
    body: PlatformBody,
    schedule: WrenchSchedule,
    arm: ArmCoupling,
    total_mass: f64,
    /// Centre of mass of a dynamic arm in the platform frame (previous step), m.
    arm_com: [f64; 3],
    steering_angle_limit: f64,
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
    /// absent), `seed`, `initial_pose`, `arm.initial_q` (the arm's initial
    /// joint angles; coupled or held per `physics.arm.coupling`). `file`
    /// names the configuration in errors.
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
        Self::assemble(
            platform,
            &params,
            terrain,
            config.seed,
            pose,
            &config.arm.initial_q,
        )
        .map_err(|reason| ConfigError::new(file, reason))
    }

    /// From explicit parts (tests, tools). The arm starts at `arm_q` (empty:
    /// no arm) and is coupled or held per `params.arm.coupling`.
    ///
    /// Panics if `params.arm.wmm` cannot be loaded or does not have
    /// `arm_q.len()` joints; [`PhysicsSim::new`] reports that as an error.
    pub fn with_terrain(
        platform: &PlatformModel,
        params: &PhysicsParams,
        terrain: Terrain,
        seed: u64,
        pose: [f64; 3],
        arm_q: &[f64],
    ) -> Self {
        Self::assemble(platform, params, terrain, seed, pose, arm_q)
            .unwrap_or_else(|e| panic!("physics core: {e}"))
    }

    /// The arm of the configuration, and the chassis left after taking the
    /// dynamic arm's share out of the platform's mass and yaw inertia (the
    /// 42 kg of Exp. 3.6 are the whole LRU2; the chassis yaw inertia keeps
    /// the total at the initial arm pose).
    fn build_arm(
        platform: &PlatformModel,
        params: &PhysicsParams,
        pose: [f64; 3],
        arm_q: &[f64],
    ) -> Result<(ArmCoupling, PlatformBody), String> {
        let mut body = PlatformBody::new(platform);
        if arm_q.is_empty() || params.arm.coupling == ArmCouplingKind::Held {
            // A rigid arm cannot take a wrench on its joints or tip: refuse
            // the scenario rather than silently ignore its operator.
            if let Some(w) = params
                .external_wrench
                .iter()
                .find(|w| w.at != WrenchTarget::Platform)
            {
                return Err(format!(
                    "`physics.external_wrench` at {:?} (start {} s) needs a dynamic arm, but the arm is {}",
                    w.at,
                    w.start,
                    if arm_q.is_empty() {
                        "absent (`arm.initial_q` is empty)"
                    } else {
                        "held (`physics.arm.coupling = \"held\"`)"
                    }
                ));
            }
            return Ok((ArmCoupling::Held(HeldArm::new(arm_q)), body));
        }
        let (model, mount) = params.build_arm().map_err(|e| e.to_string())?;
        if model.nq() != arm_q.len() {
            return Err(format!(
                "`arm.initial_q` has {} joints but the arm of `physics.arm.wmm` = {:?} has {}",
                arm_q.len(),
                params.arm.wmm,
                model.nq()
            ));
        }
        let mut arm = MovingBaseArm::new(&model, mount, &params.arm)?;
        let n = arm_q.len();
        arm.set_state(pose, [0.0; 3], arm_q, &[0.0; MAX_ARM_JOINTS], [0.0; 3]);
        let arm_yaw_inertia = arm.dynamics().0[(2, 2)];
        body.mass = platform.mass - arm.mass();
        body.yaw_inertia = platform.yaw_inertia - arm_yaw_inertia;
        if body.mass <= 0.0 || body.yaw_inertia <= 0.0 {
            return Err(format!(
                "the arm ({:.3} kg, yaw inertia {arm_yaw_inertia:.3} kg m²) outweighs the platform ({} kg, {} kg m²)",
                arm.mass(),
                platform.mass,
                platform.yaw_inertia
            ));
        }
        let mut joints = ArmJoints {
            count: n,
            ..ArmJoints::default()
        };
        joints.q[..n].copy_from_slice(arm_q);
        Ok((
            ArmCoupling::Dynamic {
                model: Box::new(arm),
                joints,
            },
            body,
        ))
    }

    fn assemble(
        platform: &PlatformModel,
        params: &PhysicsParams,
        terrain: Terrain,
        seed: u64,
        pose: [f64; 3],
        arm_q: &[f64],
    ) -> Result<Self, String> {
        let (arm, body) = Self::build_arm(
            platform,
            params,
            pose,
            &arm_q[..arm_q.len().min(MAX_ARM_JOINTS)],
        )?;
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
            arm,
            total_mass: platform.mass,
            arm_com: [0.0; 3],
            steering_angle_limit: platform.limits.steering_angle,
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
        let gravity = tree_gravity(&sim.geo, sim.q[2]);
        if let ArmCoupling::Dynamic { model, joints } = &mut sim.arm {
            model.set_state(sim.q, sim.qd, &joints.q, &joints.qd, gravity);
            model.dynamics();
            sim.arm_com = model.centre_of_mass();
        }
        Ok(sim)
    }

    /// Sets the arm joint state (η, η̇) of a dynamic arm (initial
    /// conditions); a held arm only takes the positions.
    pub fn set_arm_state(&mut self, q: &[f64], qd: &[f64]) {
        match &mut self.arm {
            ArmCoupling::Held(h) => {
                let n = h.joints.count.min(q.len());
                h.joints.q[..n].copy_from_slice(&q[..n]);
            }
            ArmCoupling::Dynamic { joints, .. } => {
                let n = joints.count.min(q.len()).min(qd.len());
                joints.q[..n].copy_from_slice(&q[..n]);
                joints.qd[..n].copy_from_slice(&qd[..n]);
            }
        }
        let geo = self.geo;
        self.publish(&geo, geo.centre_velocity(self.qd), 1.0);
    }

    /// Horizontal linear momentum of the whole robot (chassis, wheels'
    /// share in the chassis mass, dynamic arm), kg m/s; conserved on
    /// frictionless flat ground.
    pub fn horizontal_momentum(&mut self) -> [f64; 2] {
        let m = self.body.mass;
        let mut p = [m * self.qd[0], m * self.qd[1]];
        let gravity = tree_gravity(&self.geo, self.q[2]);
        if let ArmCoupling::Dynamic { model, joints } = &mut self.arm {
            model.set_state(self.q, self.qd, &joints.q, &joints.qd, gravity);
            let a = model.horizontal_momentum();
            p[0] += a[0];
            p[1] += a[1];
        }
        p
    }

    /// Whether the arm joints are integrated with the platform.
    pub fn arm_is_dynamic(&self) -> bool {
        matches!(self.arm, ArmCoupling::Dynamic { .. })
    }

    /// Mass of the chassis as the integrator sees it (the platform mass
    /// minus a dynamic arm), kg.
    pub fn chassis_mass(&self) -> f64 {
        self.body.mass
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

    /// Total mechanical energy, J: see [`PhysicsSim::energy_parts`].
    pub fn energy(&mut self) -> f64 {
        self.energy_parts().total()
    }

    /// Mechanical energy by part: chassis kinetic + potential
    /// (`platform_body`), wheel spin, and a dynamic arm's kinetic and
    /// potential energy (exact on flat ground; on slopes the arm's potential
    /// is taken in the chassis-tilted gravity, see `arm_dynamics`), J.
    pub fn energy_parts(&mut self) -> EnergyParts {
        let wheel_kinetic: f64 = self
            .wheel_speed
            .iter()
            .map(|w| 0.5 * self.params.wheel.inertia * w * w)
            .sum();
        let platform_potential = self.body.mass * STANDARD_GRAVITY * self.geo.centre_height;
        let platform_kinetic = self.body.energy(&self.geo, self.qd) - platform_potential;
        let (mut arm_kinetic, mut arm_potential) = (0.0, 0.0);
        let gravity = tree_gravity(&self.geo, self.q[2]);
        if let ArmCoupling::Dynamic { model, joints } = &mut self.arm {
            model.set_state(self.q, self.qd, &joints.q, &joints.qd, gravity);
            (arm_kinetic, arm_potential) = model.energy();
        }
        EnergyParts {
            platform_kinetic,
            platform_potential,
            wheel_kinetic,
            arm_kinetic,
            arm_potential,
        }
    }

    fn context(&self, geo: &BodyGeometry, external: &[f64; 6]) -> StepContext {
        // The normal loads carry the whole robot (chassis and arm); a dynamic
        // arm shifts the centre of mass the static balance uses.
        let m = self.total_mass;
        let gb = geo.gravity_body();
        let mut bp = self.params.body;
        if matches!(self.arm, ArmCoupling::Dynamic { .. }) {
            let (mc, ma) = (self.body.mass / m, 1.0 - self.body.mass / m);
            bp.com_offset = [
                mc * bp.com_offset[0] + ma * self.arm_com[0],
                mc * bp.com_offset[1] + ma * self.arm_com[1],
            ];
            bp.com_height = mc * bp.com_height + ma * self.arm_com[2];
        }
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
        // ω from M = R_oldᵀ R_new ≈ I + [ω]× dt (body frame), M_ij = old_i · new_j:
        // ω_x = (M_21 − M_12) / 2dt, ω_y = (M_02 − M_20) / 2dt, ω_z = (M_10 − M_01) / 2dt.
        let omega = [
            (dot(old_axes[2], ey) - dot(old_axes[1], ez)) / (2.0 * dt),
            (dot(old_axes[0], ez) - dot(old_axes[2], ex)) / (2.0 * dt),
            (dot(old_axes[1], ex) - dot(old_axes[0], ey)) / (2.0 * dt),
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
        // The simulated wrist sensor sees the scripted end-effector wrench.
        st.arm_ee_wrench = matches!(self.arm, ArmCoupling::Dynamic { .. })
            .then(|| self.schedule.wrench_at(st.time, WrenchTarget::EndEffector));
    }
}

/// State at which the arm's M̄ and C̄ q̇ + ḡ are evaluated in a step.
#[derive(Debug, Clone, Copy)]
struct ArmEvaluation {
    base_q: [f64; 3],
    base_qd: [f64; 3],
    eta: [f64; MAX_ARM_JOINTS],
    eta_dot: [f64; MAX_ARM_JOINTS],
}

/// Scripted external loads on the arm in a step.
#[derive(Debug, Clone, Copy)]
struct ArmExternal {
    /// End-effector wrench, world-aligned axes.
    ee_wrench: [f64; 6],
    /// External torques on joints 1–6.
    joint_torque: [f64; 6],
}

/// Adds a dynamic arm to the step's linear system: M̄_arm(q) into the
/// inertia, −h (C̄ q̇ + ḡ), h J(q)ᵀ w (end-effector wrench) and h τ_m,ext
/// (external joint torques) into the right side at `eval`; the commanded
/// torques, joint friction and end stops
/// (linearly implicit, at the joint state of step k); the brakes as rows
/// that zero the joint rates.
#[allow(clippy::too_many_arguments)]
fn add_arm_rows(
    model: &mut MovingBaseArm,
    joints: &mut ArmJoints,
    eval: &ArmEvaluation,
    gravity: [f64; 3],
    external: &ArmExternal,
    cmd: &ActuatorCommand,
    dt: f64,
    mass: &mut SMatrix<f64, NT, NT>,
    system: &mut SMatrix<f64, NT, NT>,
    rhs: &mut SVector<f64, NT>,
) {
    let n = joints.count;
    model.set_state(eval.base_q, eval.base_qd, &eval.eta, &eval.eta_dot, gravity);
    let (m_arm, bias) = model.dynamics();
    for r in 0..N_BASE + n {
        let sr = system_row(r);
        for c in 0..N_BASE + n {
            let sc = system_row(c);
            mass[(sr, sc)] += m_arm[(r, c)];
            system[(sr, sc)] += m_arm[(r, c)];
        }
        rhs[sr] -= dt * bias[r];
    }
    let ee_wrench = &external.ee_wrench;
    if ee_wrench.iter().any(|w| *w != 0.0) {
        let j = model.tip_jacobian();
        for r in 0..N_BASE + n {
            let generalised: f64 = (0..6).map(|k| j[(k, r)] * ee_wrench[k]).sum();
            rhs[system_row(r)] += dt * generalised;
        }
    }
    for (k, tau_ext) in external.joint_torque.iter().enumerate().take(n) {
        rhs[NV + k] += dt * tau_ext;
    }
    let friction = model.joint_forces(&joints.q, &joints.qd);
    for k in 0..n {
        let r = NV + k;
        let tau = if cmd.arm_hold { 0.0 } else { cmd.arm_torque[k] };
        joints.tau[k] = tau;
        rhs[r] += dt * (tau + friction.force[k] + dt * friction.d_position[k] * joints.qd[k]);
        system[(r, r)] -= dt * (friction.d_velocity[k] + dt * friction.d_position[k]);
        if cmd.arm_hold {
            // Brakes: the joint rate goes to zero within the step.
            for c in 0..NT {
                system[(r, c)] = 0.0;
                mass[(r, c)] = 0.0;
            }
            system[(r, r)] = 1.0;
            mass[(r, r)] = 1.0;
            rhs[r] = -joints.qd[k];
        }
    }
}

/// Gravity in the arm tree's frame: the true gravity in the (tilted)
/// chassis frame, rotated by the yaw θ of the planar base (see `arm_dynamics`).
fn tree_gravity(geo: &BodyGeometry, theta: f64) -> [f64; 3] {
    let gb = geo.gravity_body();
    let (s, c) = theta.sin_cos();
    [c * gb[0] - s * gb[1], s * gb[0] + c * gb[1], gb[2]]
}

impl RobotSimulator for PhysicsSim {
    fn step(&mut self, command: &ActuatorCommand, dt: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let cmd = *command;

        let sp = self.params.steering;
        for i in 0..N_WHEELS {
            let torque = self.contacts[i].steering_torque;
            self.steering[i].step(
                &sp,
                cmd.steering[i],
                self.steering_rate_limit,
                self.steering_angle_limit,
                torque,
                dt,
            );
        }

        let external = self
            .schedule
            .wrench_at(self.state.time, WrenchTarget::Platform);
        let geo = self.geo;
        let ctx = self.context(&geo, &external);

        // Constant generalised forces over the step: gravity, external wrench, motors.
        let m = self.body.mass;
        let g = geo.height_gradient;
        let jc = geo.point_jacobian([0.0, 0.0]);
        let mut constant = [0.0; NV];
        for k in 0..3 {
            constant[k] =
                -m * STANDARD_GRAVITY * g[k] + jc[0][k] * external[0] + jc[1][k] * external[1];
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
        let mut mass = SMatrix::<f64, NT, NT>::zeros();
        mass.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.body.mass_matrix(&geo));
        for i in 0..N_WHEELS {
            mass[(3 + i, 3 + i)] = wp.inertia;
        }
        let mut rhs = SVector::<f64, NT>::zeros();
        for r in 0..NV {
            rhs[r] = dt * (f0[r] + constant[r]);
        }
        let mut system = mass;
        for r in 0..NV {
            for c in 0..NV {
                system[(r, c)] -= dt * jac[(r, c)];
            }
        }
        let gravity = tree_gravity(&geo, self.q[2]);
        let external = ArmExternal {
            ee_wrench: self
                .schedule
                .wrench_at(self.state.time, WrenchTarget::EndEffector),
            joint_torque: self
                .schedule
                .wrench_at(self.state.time, WrenchTarget::Joints),
        };
        let (base_mass, base_system, base_rhs) = (mass, system, rhs);
        let mut arm_joints = 0;
        match &mut self.arm {
            ArmCoupling::Held(h) => {
                let n = h.joints.count;
                h.joints.tau[..n].copy_from_slice(&cmd.arm_torque[..n]);
            }
            ArmCoupling::Dynamic { model, joints } => {
                arm_joints = joints.count;
                let at_k = ArmEvaluation {
                    base_q: self.q,
                    base_qd: self.qd,
                    eta: joints.q,
                    eta_dot: joints.qd,
                };
                add_arm_rows(
                    model,
                    joints,
                    &at_k,
                    gravity,
                    &external,
                    &cmd,
                    dt,
                    &mut mass,
                    &mut system,
                    &mut rhs,
                );
                self.arm_com = model.centre_of_mass();
            }
        }
        for r in NV + arm_joints..NT {
            system[(r, r)] = 1.0;
            mass[(r, r)] = 1.0;
        }
        let solve = |system: &SMatrix<f64, NT, NT>, mass: &SMatrix<f64, NT, NT>, rhs| {
            system
                .lu()
                .solve(rhs)
                .or_else(|| mass.lu().solve(rhs))
                .unwrap_or_else(SVector::zeros)
        };
        let mut dv = solve(&system, &mass, &rhs);
        let mut midpoint_positions = false;
        if let ArmCoupling::Dynamic { model, joints } = &mut self.arm {
            if !cmd.arm_hold {
                // Corrector: M̄ and C̄ q̇ + ḡ of the arm at the step's
                // midpoint (q_k + h v̄/2, v̄ = (v_k + v*)/2), the dissipative
                // and contact terms kept linearly implicit at k. This makes
                // the conservative coupling second order (energy and
                // momentum errors O(h²) instead of O(h)); one extra CRBA + RNEA.
                let mid = |x: f64, v: f64, d: f64| (x + 0.25 * dt * (2.0 * v + d), v + 0.5 * d);
                let mut at_mid = ArmEvaluation {
                    base_q: self.q,
                    base_qd: self.qd,
                    eta: joints.q,
                    eta_dot: joints.qd,
                };
                for k in 0..3 {
                    (at_mid.base_q[k], at_mid.base_qd[k]) = mid(self.q[k], self.qd[k], dv[k]);
                }
                for k in 0..joints.count {
                    (at_mid.eta[k], at_mid.eta_dot[k]) = mid(joints.q[k], joints.qd[k], dv[NV + k]);
                }
                let (mut m2, mut s2, mut r2) = (base_mass, base_system, base_rhs);
                add_arm_rows(
                    model, joints, &at_mid, gravity, &external, &cmd, dt, &mut m2, &mut s2, &mut r2,
                );
                for r in NV + arm_joints..NT {
                    s2[(r, r)] = 1.0;
                    m2[(r, r)] = 1.0;
                }
                dv = solve(&s2, &m2, &r2);
                midpoint_positions = true;
            }
        }
        // Positions: symplectic Euler (q += h v_{k+1}) for the chassis-only
        // model; trapezoidal with the midpoint corrector (second order).
        let position_step = |v: f64, d: f64| {
            if midpoint_positions {
                dt * (v + 0.5 * d)
            } else {
                dt * (v + d)
            }
        };
        if let ArmCoupling::Dynamic { joints, .. } = &mut self.arm {
            for k in 0..joints.count {
                joints.q[k] += position_step(joints.qd[k], dv[NV + k]);
                joints.qd[k] += dv[NV + k];
            }
        }

        let previous_velocity = geo.centre_velocity(self.qd);
        for k in 0..3 {
            self.q[k] += position_step(self.qd[k], dv[k]);
            self.qd[k] += dv[k];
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
