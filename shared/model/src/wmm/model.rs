//! Combined dynamics of the wheeled mobile manipulator, §2.2.3.
//!
//! The platform is a planar rigid body (mass and yaw inertia of
//! [`PlatformModel`]) carrying the arm at a mount pose. Its coordinates
//! ξ = (x, y, θ) are modelled as a prismatic-x, prismatic-y and revolute-z
//! joint in front of the arm chain ([`ArmModel::on_planar_base`]), so M̄, C̄
//! and ḡ of Eq. (2.26) for q = (ξ, η) come from the same CRBA / Coriolis /
//! RNEA code as the arm, including the Christoffel-consistent C̄ (Ṁ̄ − 2C̄
//! skew). The nonholonomic constraints are then eliminated with
//! q̇ = S(q, φ) v, Eq. (2.30)–(2.33), for the (β, κ) steering
//! parameterisation (2.14): v = (ν, η̇) ∈ R^{1+n_m}.

use crate::arm::{self, ArmData, ArmModel, Inertia, Pose};
use crate::platform::constraints::{velocity_basis, velocity_basis_rate};
use crate::platform::wrench::wheel_force_matrix;
use crate::platform::{PlatformModel, N_WHEELS};
use crate::task::small_gemm;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Number of platform coordinates ξ = (x, y, θ).
pub const N_PLATFORM: usize = 3;
/// Degree of steerability r of the platform (§2.2.1).
pub const STEERABILITY: usize = 2;

/// Steering configuration φ = (β, κ) of Eq. (2.14) and its rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SteeringConfiguration {
    /// Lateral driving angle β, rad.
    pub beta: f64,
    /// Curvature κ, 1/m.
    pub kappa: f64,
    /// β̇, rad/s.
    pub beta_dot: f64,
    /// κ̇, 1/(m s).
    pub kappa_dot: f64,
}

/// Immutable combined model.
#[derive(Debug, Clone, PartialEq)]
pub struct WmmModel {
    pub platform: PlatformModel,
    /// The fixed-base arm.
    pub arm: ArmModel,
    /// The arm on the planar base: q = (x, y, θ, η).
    pub tree: ArmModel,
    /// Pose of the arm base in the platform body frame.
    pub mount: Pose,
}

impl WmmModel {
    /// Default arm mount in the platform body frame (robot-parameters.md:
    /// placeholder (0.3, 0, 0.25) m, no rotation).
    pub fn default_mount() -> Pose {
        Pose::from_xyz_rpy([0.3, 0.0, 0.25], [0.0, 0.0, 0.0])
    }

    pub fn new(platform: PlatformModel, arm: ArmModel, mount: Pose) -> Self {
        // Only the yaw inertia acts in the plane; roll/pitch moments of a
        // thin plate (I_z/2) keep the body physically consistent.
        let iz = platform.yaw_inertia;
        let body = Inertia::from_com(
            platform.mass,
            Vector3::zeros(),
            Matrix3::from_diagonal(&Vector3::new(iz / 2.0, iz / 2.0, iz)),
        );
        let tree = arm.on_planar_base(body, mount);
        Self {
            platform,
            arm,
            tree,
            mount,
        }
    }

    /// n = 3 + n_m.
    pub fn nq(&self) -> usize {
        self.tree.nq()
    }

    /// n_m.
    pub fn n_arm(&self) -> usize {
        self.arm.nq()
    }

    /// n − r = 1 + n_m, the dimension of v.
    pub fn nv(&self) -> usize {
        self.nq() - STEERABILITY
    }

    /// Number of actuators n_w + n_m.
    pub fn nu(&self) -> usize {
        N_WHEELS + self.n_arm()
    }
}

/// Preallocated results and workspace of [`WmmModel`].
#[derive(Debug, Clone)]
pub struct WmmData {
    /// Workspace of the tree algorithms: after [`full_dynamics`],
    /// `tree.mass_matrix` = M̄(q), `tree.coriolis_matrix` = C̄(q, q̇),
    /// `tree.gravity` = ḡ(q).
    pub tree: ArmData,
    /// S(q, φ), Eq. (2.31), n × (n − r).
    pub s: DMatrix<f64>,
    /// Ṡ(q, q̇, φ, φ̇).
    pub s_dot: DMatrix<f64>,
    /// B̄(q, φ), Eq. (2.28), n × (n_w + n_m).
    pub b_bar: DMatrix<f64>,
    /// Reduced M(q, φ), Eq. (2.33).
    pub mass_matrix: DMatrix<f64>,
    /// Reduced C(q, v, φ, φ̇) = Sᵀ M̄ Ṡ + Sᵀ C̄ S.
    pub coriolis_matrix: DMatrix<f64>,
    /// Reduced g = Sᵀ ḡ.
    pub gravity: DVector<f64>,
    /// Reduced B = Sᵀ B̄.
    pub input_matrix: DMatrix<f64>,
    /// q̇ = S v of the last [`reduced_dynamics`].
    pub qd: DVector<f64>,
    tmp: DMatrix<f64>,
}

impl WmmData {
    pub fn new(model: &WmmModel) -> Self {
        let (n, nv, nu) = (model.nq(), model.nv(), model.nu());
        Self {
            tree: ArmData::new(&model.tree),
            s: DMatrix::zeros(n, nv),
            s_dot: DMatrix::zeros(n, nv),
            b_bar: DMatrix::zeros(n, nu),
            mass_matrix: DMatrix::zeros(nv, nv),
            coriolis_matrix: DMatrix::zeros(nv, nv),
            gravity: DVector::zeros(nv),
            input_matrix: DMatrix::zeros(nv, nu),
            qd: DVector::zeros(n),
            tmp: DMatrix::zeros(n, nv),
        }
    }
}

/// M̄(q), C̄(q, q̇), ḡ(q) of Eq. (2.26) into `data.tree`.
pub fn full_dynamics(model: &WmmModel, data: &mut WmmData, q: &[f64], qd: &[f64]) {
    arm::crba(&model.tree, &mut data.tree, q);
    arm::coriolis_matrix(&model.tree, &mut data.tree, q, qd);
    arm::gravity(&model.tree, &mut data.tree, q);
}

/// S(q, φ) = blkdiag(R_z(θ) Σ(φ), I), Eq. (2.31), and its rate Ṡ for
/// θ̇ = `theta_dot` and φ̇ = (β̇, κ̇).
pub fn selection_matrix(
    model: &WmmModel,
    data: &mut WmmData,
    theta: f64,
    theta_dot: f64,
    phi: &SteeringConfiguration,
) {
    let (st, ct) = theta.sin_cos();
    let sigma = velocity_basis(phi.beta, phi.kappa);
    let sigma_dot = velocity_basis_rate(phi.beta, phi.beta_dot, phi.kappa_dot);
    data.s.fill(0.0);
    data.s_dot.fill(0.0);
    // R_z Σ and d/dt(R_z Σ) = Ṙ_z Σ + R_z Σ̇.
    data.s[(0, 0)] = ct * sigma.x - st * sigma.y;
    data.s[(1, 0)] = st * sigma.x + ct * sigma.y;
    data.s[(2, 0)] = sigma.z;
    data.s_dot[(0, 0)] =
        theta_dot * (-st * sigma.x - ct * sigma.y) + ct * sigma_dot.x - st * sigma_dot.y;
    data.s_dot[(1, 0)] =
        theta_dot * (ct * sigma.x - st * sigma.y) + st * sigma_dot.x + ct * sigma_dot.y;
    data.s_dot[(2, 0)] = sigma_dot.z;
    for k in 0..model.n_arm() {
        data.s[(N_PLATFORM + k, 1 + k)] = 1.0;
    }
}

/// B̄(q, φ) of Eq. (2.28) for the wheel steering angles `steering`:
/// generalized forces on ξ are the body wrench B(φ) f_w rotated into the
/// inertial frame. Note: the power balance ξ̇ᵀ τ_ξ = v_plfᵀ ᵇτ_plf with
/// v_plf = R_zᵀ ξ̇ (2.3) requires τ_ξ = R_z(θ) ᵇτ_plf; the thesis prints
/// R_z(θ)ᵀ, which is the same map with the rotation read the other way.
pub fn input_matrix_full(
    model: &WmmModel,
    data: &mut WmmData,
    theta: f64,
    steering: &[f64; N_WHEELS],
) {
    let b = wheel_force_matrix(&model.platform, steering);
    let (st, ct) = theta.sin_cos();
    data.b_bar.fill(0.0);
    for i in 0..N_WHEELS {
        data.b_bar[(0, i)] = ct * b[(0, i)] - st * b[(1, i)];
        data.b_bar[(1, i)] = st * b[(0, i)] + ct * b[(1, i)];
        data.b_bar[(2, i)] = b[(2, i)];
    }
    for k in 0..model.n_arm() {
        data.b_bar[(N_PLATFORM + k, N_WHEELS + k)] = 1.0;
    }
}

/// The reduced model (2.32)–(2.33) at (q, v, φ, φ̇): fills S, Ṡ, q̇ = S v,
/// M̄, C̄, ḡ, B̄ and M = SᵀM̄S, C = SᵀM̄Ṡ + SᵀC̄S, g = Sᵀḡ, B = SᵀB̄.
/// `steering` are the wheel angles used for B(φ) (consistent with (β, κ),
/// e.g. from [`crate::platform::constraints::steering_from_icr`]).
pub fn reduced_dynamics(
    model: &WmmModel,
    data: &mut WmmData,
    q: &[f64],
    v: &[f64],
    phi: &SteeringConfiguration,
    steering: &[f64; N_WHEELS],
) {
    assert_eq!(
        q.len(),
        model.nq(),
        "q has length {} but the WMM has n = {}",
        q.len(),
        model.nq()
    );
    assert_eq!(
        v.len(),
        model.nv(),
        "v has length {} but the WMM has n − r = {}",
        v.len(),
        model.nv()
    );
    let theta = q[2];
    // θ̇ = ω = κ ν, Eq. (2.14).
    let theta_dot = phi.kappa * v[0];
    selection_matrix(model, data, theta, theta_dot, phi);
    for i in 0..model.nq() {
        data.qd[i] = v
            .iter()
            .enumerate()
            .map(|(k, vk)| data.s[(i, k)] * vk)
            .sum();
    }
    arm::crba(&model.tree, &mut data.tree, q);
    arm::coriolis_matrix(&model.tree, &mut data.tree, q, data.qd.as_slice());
    arm::gravity(&model.tree, &mut data.tree, q);
    input_matrix_full(model, data, theta, steering);
    // M = Sᵀ M̄ S.
    small_gemm(&mut data.tmp, 1.0, &data.tree.mass_matrix, &data.s, 0.0);
    data.mass_matrix.gemm_tr(1.0, &data.s, &data.tmp, 0.0);
    // C = Sᵀ M̄ Ṡ + Sᵀ C̄ S.
    small_gemm(&mut data.tmp, 1.0, &data.tree.mass_matrix, &data.s_dot, 0.0);
    small_gemm(&mut data.tmp, 1.0, &data.tree.coriolis_matrix, &data.s, 1.0);
    data.coriolis_matrix.gemm_tr(1.0, &data.s, &data.tmp, 0.0);
    data.gravity.gemv_tr(1.0, &data.s, &data.tree.gravity, 0.0);
    data.input_matrix.gemm_tr(1.0, &data.s, &data.b_bar, 0.0);
}
