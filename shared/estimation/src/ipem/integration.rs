//! Integration of the planar pose, Eq. (4.23) ξ̇ = R_z(θ) v_plf(p), with the
//! slip-aware odometry v_plf(p) = v̄ − C_b p (Eq. 4.28) at a fixed step, and
//! the parameter Jacobian H of the end pose: analytic (4.30) and numeric
//! (4.31).
//!
//! The odometry samples are resampled to the fixed step: each step of
//! length h (the last one shorter) takes its input by linear interpolation
//! of the samples at the step's midpoint. A step advances the heading by
//! ω h and the position by h R_z(θ_mid) (v_x, v_y) with the midpoint heading
//! θ_mid = θ + ω h / 2 (second order in h).
//!
//! The analytic Jacobian evaluates (4.30), H = −∫ Φ(t_end, τ) R_z(θ(τ)) C(τ) dτ
//! with Φ of (4.27), on the same steps (τ at each step's midpoint position
//! and heading). Because v_plf is linear in p and C does not depend on p,
//! this sum is the exact derivative of the discrete end pose, so the
//! analytic and numeric Jacobians differ only by the forward-difference
//! error of (4.31). Φ(t_end, τ) needs the end position; it is applied at
//! the end from four running sums, so one pass without storage suffices:
//! with M(τ) = R_z(θ) C h,
//! H_x = −(ΣM_x − y_end ΣM_θ + Σ y(τ) M_θ), H_y = −(ΣM_y + x_end ΣM_θ − Σ x(τ) M_θ),
//! H_θ = −ΣM_θ.

use super::drive::{CalibrationDrive, OdometrySample};
use super::options::IpemOptions;
use etna_model::slip::{
    body_influence_matrix, Attitude, BodySlipParams, InfluenceMatrix, N_SLIP_PARAMS,
};
use nalgebra::{SMatrix, SVector};

/// A planar pose (x, y, θ) in the fixed 2D frame, m, m, rad.
pub type Pose2 = [f64; 3];

/// The parameter Jacobian H = ∂ξ_end/∂p of Eq. (4.15), rows (x, y, θ),
/// columns p1 … p6.
pub type ParameterJacobian = SMatrix<f64, 3, N_SLIP_PARAMS>;

/// The input of one fixed integration step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInput {
    /// Step length h, s.
    pub dt: f64,
    /// Measured twist v̄ at the step's midpoint (body frame).
    pub twist: [f64; 3],
    /// Body-frame influence matrix C_b at the step's midpoint (Eq. 4.29
    /// rotated back from the driving frame), so that v_plf(p) = v̄ − C_b p.
    pub influence: InfluenceMatrix,
}

/// Shorter remainders than this fraction of the step are merged into the
/// previous step (avoids a last step of round-off length).
const MIN_LAST_STEP_FRACTION: f64 = 1e-6;

/// The odometry samples resampled to a fixed step, without allocation.
/// Expects samples that pass [`super::drive::validate_samples`].
#[derive(Debug, Clone)]
pub struct ResampledSteps<'a> {
    samples: &'a [OdometrySample],
    step_s: f64,
    k: u64,
    cursor: usize,
}

impl<'a> ResampledSteps<'a> {
    /// Steps of `step_s` over the time span of `samples`.
    pub fn new(samples: &'a [OdometrySample], step_s: f64) -> Self {
        Self {
            samples,
            step_s,
            k: 0,
            cursor: 0,
        }
    }

    fn interpolate(&mut self, t: f64) -> OdometrySample {
        let s = self.samples;
        while self.cursor + 2 < s.len() && s[self.cursor + 1].t <= t {
            self.cursor += 1;
        }
        let (a, b) = (&s[self.cursor], &s[self.cursor + 1]);
        let w = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
        let lerp = |x: f64, y: f64| x + w * (y - x);
        OdometrySample {
            t,
            twist: std::array::from_fn(|i| lerp(a.twist[i], b.twist[i])),
            attitude: Attitude::new(
                lerp(a.attitude.roll, b.attitude.roll),
                lerp(a.attitude.pitch, b.attitude.pitch),
            ),
            rho_bar: lerp(a.rho_bar, b.rho_bar),
        }
    }
}

impl Iterator for ResampledSteps<'_> {
    type Item = StepInput;

    fn next(&mut self) -> Option<StepInput> {
        let (first, last) = (self.samples.first()?.t, self.samples.last()?.t);
        if self.samples.len() < 2 {
            return None;
        }
        let t0 = first + self.k as f64 * self.step_s;
        if t0 >= last - MIN_LAST_STEP_FRACTION * self.step_s {
            return None;
        }
        let mut t1 = first + (self.k + 1) as f64 * self.step_s;
        if t1 > last - MIN_LAST_STEP_FRACTION * self.step_s {
            t1 = last;
        }
        self.k += 1;
        let s = self.interpolate(0.5 * (t0 + t1));
        Some(StepInput {
            dt: t1 - t0,
            twist: s.twist,
            influence: body_influence_matrix(&s.twist, &s.attitude, s.rho_bar),
        })
    }
}

fn params_vector(p: &BodySlipParams) -> SVector<f64, N_SLIP_PARAMS> {
    SVector::from_row_slice(&p.p)
}

/// One midpoint step of Eq. (4.23); returns the midpoint position, heading
/// and the twist v_plf(p) used.
#[inline]
fn advance(pose: &mut Pose2, step: &StepInput, p: &SVector<f64, N_SLIP_PARAMS>) -> ([f64; 2], f64) {
    let slip = step.influence * p;
    let v = [
        step.twist[0] - slip[0],
        step.twist[1] - slip[1],
        step.twist[2] - slip[2],
    ];
    let h = step.dt;
    let theta_mid = pose[2] + 0.5 * h * v[2];
    let (s, c) = theta_mid.sin_cos();
    let dx = h * (c * v[0] - s * v[1]);
    let dy = h * (s * v[0] + c * v[1]);
    let mid = [pose[0] + 0.5 * dx, pose[1] + 0.5 * dy];
    pose[0] += dx;
    pose[1] += dy;
    pose[2] += h * v[2];
    (mid, theta_mid)
}

/// The end pose g(ξ(t₀), v_plf(p, ·)) of Eq. (4.10) over `steps`. The
/// heading is not wrapped.
pub fn propagate(
    start: &Pose2,
    steps: impl Iterator<Item = StepInput>,
    p: &BodySlipParams,
) -> Pose2 {
    let pv = params_vector(p);
    let mut pose = *start;
    for step in steps {
        advance(&mut pose, &step, &pv);
    }
    pose
}

/// The end pose and the analytic parameter Jacobian of Eq. (4.30) over `steps`.
pub fn propagate_with_jacobian(
    start: &Pose2,
    steps: impl Iterator<Item = StepInput>,
    p: &BodySlipParams,
) -> (Pose2, ParameterJacobian) {
    type Row = SMatrix<f64, 1, N_SLIP_PARAMS>;
    let pv = params_vector(p);
    let mut pose = *start;
    let (mut sx, mut sy, mut st) = (Row::zeros(), Row::zeros(), Row::zeros());
    let (mut sxt, mut syt) = (Row::zeros(), Row::zeros());
    for step in steps {
        let (mid, theta_mid) = advance(&mut pose, &step, &pv);
        let (s, c) = theta_mid.sin_cos();
        let h = step.dt;
        let (cx, cy, ct) = (
            step.influence.row(0),
            step.influence.row(1),
            step.influence.row(2),
        );
        // M = h G C with G = R_z(θ) (4.25).
        let mx = (cx * c - cy * s) * h;
        let my = (cx * s + cy * c) * h;
        let mt = ct * h;
        sx += mx;
        sy += my;
        st += mt;
        sxt += mt * mid[0];
        syt += mt * mid[1];
    }
    // Φ(t_end, τ) of (4.27) applied to the sums.
    let mut jac = ParameterJacobian::zeros();
    jac.set_row(0, &(-(sx - st * pose[1] + syt)));
    jac.set_row(1, &(-(sy + st * pose[0] - sxt)));
    jac.set_row(2, &(-st));
    (pose, jac)
}

/// The numeric parameter Jacobian of Eq. (4.31) (forward differences of
/// size `epsilon`) and the end pose, over steps that `steps` yields afresh
/// for each of the n_p + 1 integrations.
pub fn propagate_with_numeric_jacobian<I: Iterator<Item = StepInput>>(
    start: &Pose2,
    steps: impl Fn() -> I,
    p: &BodySlipParams,
    epsilon: f64,
) -> (Pose2, ParameterJacobian) {
    let end = propagate(start, steps(), p);
    let mut jac = ParameterJacobian::zeros();
    for i in 0..N_SLIP_PARAMS {
        let mut shifted = *p;
        shifted.p[i] += epsilon;
        let e = propagate(start, steps(), &shifted);
        for r in 0..3 {
            jac[(r, i)] = (e[r] - end[r]) / epsilon;
        }
    }
    (end, jac)
}

/// The end pose of integrating `samples` from `start` with v_plf(p)
/// (Eq. 4.23 with 4.28) at the step `step_s`.
pub fn integrate_end_pose(
    samples: &[OdometrySample],
    start: &Pose2,
    p: &BodySlipParams,
    step_s: f64,
) -> Pose2 {
    propagate(start, ResampledSteps::new(samples, step_s), p)
}

/// The predicted end pose ξ_est of a drive (Eq. 4.12) at the default step
/// of §4.1.3 (0.01 s).
pub fn predict_end_pose(drive: &CalibrationDrive, p: &BodySlipParams) -> Pose2 {
    integrate_end_pose(
        &drive.samples,
        &drive.start,
        p,
        IpemOptions::default().step_s,
    )
}

/// End pose and analytic parameter Jacobian H (Eq. 4.30) of the samples
/// from `start`, at the default step of §4.1.3 (0.01 s). Works for a whole
/// drive or a short segment (online adaption); allocation-free. Expects
/// samples that pass [`super::drive::validate_samples`].
pub fn parameter_jacobian(
    samples: &[OdometrySample],
    start: &Pose2,
    p: &BodySlipParams,
) -> (Pose2, ParameterJacobian) {
    parameter_jacobian_with_step(samples, start, p, IpemOptions::default().step_s)
}

/// [`parameter_jacobian`] at the step `step_s`.
pub fn parameter_jacobian_with_step(
    samples: &[OdometrySample],
    start: &Pose2,
    p: &BodySlipParams,
    step_s: f64,
) -> (Pose2, ParameterJacobian) {
    propagate_with_jacobian(start, ResampledSteps::new(samples, step_s), p)
}

/// End pose and numeric parameter Jacobian (Eq. 4.31) of the samples.
pub fn numeric_parameter_jacobian(
    samples: &[OdometrySample],
    start: &Pose2,
    p: &BodySlipParams,
    step_s: f64,
    epsilon: f64,
) -> (Pose2, ParameterJacobian) {
    propagate_with_numeric_jacobian(start, || ResampledSteps::new(samples, step_s), p, epsilon)
}

/// A drive's samples resampled once to the fixed step (the calibration
/// integrates each drive several times).
#[derive(Debug, Clone, PartialEq)]
pub struct ResampledDrive {
    /// The step inputs.
    pub steps: Vec<StepInput>,
}

impl ResampledDrive {
    /// Resamples `samples` to `step_s`.
    pub fn new(samples: &[OdometrySample], step_s: f64) -> Self {
        Self {
            steps: ResampledSteps::new(samples, step_s).collect(),
        }
    }

    /// End pose from `start` with v_plf(p).
    pub fn end_pose(&self, start: &Pose2, p: &BodySlipParams) -> Pose2 {
        propagate(start, self.steps.iter().copied(), p)
    }

    /// End pose and analytic Jacobian (4.30).
    pub fn analytic_jacobian(
        &self,
        start: &Pose2,
        p: &BodySlipParams,
    ) -> (Pose2, ParameterJacobian) {
        propagate_with_jacobian(start, self.steps.iter().copied(), p)
    }

    /// End pose and numeric Jacobian (4.31).
    pub fn numeric_jacobian(
        &self,
        start: &Pose2,
        p: &BodySlipParams,
        epsilon: f64,
    ) -> (Pose2, ParameterJacobian) {
        propagate_with_numeric_jacobian(start, || self.steps.iter().copied(), p, epsilon)
    }
}
