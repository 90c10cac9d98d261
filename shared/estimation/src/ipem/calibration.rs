//! The IPEM calibration of §4.1.2: the stacked weighted least squares
//! (4.17) over all drives' parameter Jacobians, iterated with the update
//! rate α (4.16), plus parameter covariances.
//!
//! W of (4.17) is block diagonal: drive i contributes
//! w_i · diag(1/σ_x², 1/σ_y², 1/σ_θ²) with its weight w_i and endpoint
//! noise σ. With Δp = (Hᵀ W H)⁻¹ Hᵀ W r the parameter covariance is
//! s² (Hᵀ W H)⁻¹ at the final parameters, with the variance factor
//! s² = rᵀ W r / (3 n_t − n_p) from the final residuals (1 when there are
//! exactly as many constraints as parameters).

use super::drive::{validate_samples, CalibrationDrive};
use super::error::IpemError;
use super::integration::{ParameterJacobian, Pose2, ResampledDrive};
use super::options::{IpemOptions, JacobianMethod};
use etna_model::slip::{BodySlipParams, N_SLIP_PARAMS};
use nalgebra::{SMatrix, SVector};
use serde::Serialize;

type Normal = SMatrix<f64, N_SLIP_PARAMS, N_SLIP_PARAMS>;
type ParamVector = SVector<f64, N_SLIP_PARAMS>;

/// Eigenvalues of the column-scaled normal matrix below this fraction of the
/// largest count as zero (a condition number of 1e5 of the scaled Jacobian).
pub const RANK_TOLERANCE: f64 = 1e-10;

/// A parameter takes part in an unobservable direction when its component
/// in the (unit) null-space eigenvector exceeds this.
const NULL_SPACE_COMPONENT: f64 = 0.25;

/// Endpoint errors of one drive before and after the calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriveFit {
    /// Name of the drive.
    pub name: String,
    /// Its source, for messages.
    pub source: String,
    /// Weight used in W.
    pub weight: f64,
    /// Odometry path length, m.
    pub path_length_m: f64,
    /// ξ_msr − ξ_est (Eq. 4.13) with the initial parameters p₀, (x, y, θ), θ wrapped to ]−π, π].
    pub error_before: [f64; 3],
    /// ξ_msr − ξ_est with the calibrated parameters.
    pub error_after: [f64; 3],
}

/// One iteration of (4.16).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationStep {
    /// p_k before the update.
    pub p: [f64; N_SLIP_PARAMS],
    /// rᵀ W r at p_k.
    pub weighted_squared_residual: f64,
    /// The least-squares step Δp_k of (4.17) (p_{k+1} = p_k + α Δp_k).
    pub delta: [f64; N_SLIP_PARAMS],
}

/// The result of [`calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Calibrated p1 … p6.
    pub p: [f64; N_SLIP_PARAMS],
    /// Their standard deviations (square roots of the covariance diagonal).
    pub std: [f64; N_SLIP_PARAMS],
    /// Parameter covariance s² (Hᵀ W H)⁻¹, row-major.
    pub covariance: [[f64; N_SLIP_PARAMS]; N_SLIP_PARAMS],
    /// Variance factor s² of the final residuals.
    pub variance_factor: f64,
    /// rᵀ W r at the calibrated parameters.
    pub weighted_squared_residual: f64,
    /// Initial parameters p₀.
    pub p0: [f64; N_SLIP_PARAMS],
    /// Endpoint constraints (3 per drive).
    pub constraints: usize,
    /// Jacobian used.
    pub jacobian: JacobianMethod,
    /// Per drive, in campaign order.
    pub drives: Vec<DriveFit>,
    /// The iterations of (4.16).
    pub iterations: Vec<IterationStep>,
}

impl Calibration {
    /// The calibrated parameters.
    pub fn params(&self) -> BodySlipParams {
        BodySlipParams::new(self.p)
    }
}

/// Wraps an angle to ]−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w == -std::f64::consts::PI {
        std::f64::consts::PI
    } else {
        w
    }
}

/// Endpoint error ξ_msr − ξ_est (Eq. 4.13), heading wrapped.
pub fn endpoint_error(measured: &Pose2, predicted: &Pose2) -> [f64; 3] {
    [
        measured[0] - predicted[0],
        measured[1] - predicted[1],
        wrap_angle(measured[2] - predicted[2]),
    ]
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Refuses a drive the calibration cannot use.
pub fn validate_drive(drive: &CalibrationDrive, options: &IpemOptions) -> Result<(), IpemError> {
    let invalid = |reason: String| IpemError::InvalidDrive {
        drive: drive.label(),
        reason,
    };
    validate_samples(&drive.samples).map_err(invalid)?;
    if !finite3(&drive.start) {
        return Err(invalid(format!(
            "measured start pose is not finite: {:?}",
            drive.start
        )));
    }
    if !finite3(&drive.end) {
        return Err(invalid(format!(
            "measured end pose is not finite: {:?}",
            drive.end
        )));
    }
    if !drive.endpoint_std.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(invalid(format!(
            "endpoint noise std must be finite and > 0, got {:?}",
            drive.endpoint_std
        )));
    }
    if !(drive.weight.is_finite() && drive.weight > 0.0) {
        return Err(invalid(format!(
            "weight must be finite and > 0, got {}",
            drive.weight
        )));
    }
    let path = drive.odometry_path_length();
    let displacement = drive.measured_displacement();
    if displacement < options.min_displacement_ratio * path || path == 0.0 {
        return Err(IpemError::LoopClosure {
            drive: drive.label(),
            displacement_m: displacement,
            path_length_m: path,
            min_ratio: options.min_displacement_ratio,
        });
    }
    Ok(())
}

/// The column scaling D = sqrt(diag N) (1 for zero columns) and the scaled
/// normal matrix D⁻¹ N D⁻¹; refuses a rank-deficient N, naming the
/// parameters of its null space.
fn scaled_normal(normal: &Normal) -> Result<(ParamVector, Normal), IpemError> {
    let largest = (0..N_SLIP_PARAMS)
        .map(|j| normal[(j, j)])
        .fold(0.0f64, f64::max);
    let d = ParamVector::from_fn(|j, _| {
        let x = normal[(j, j)];
        if x > 0.0 && x > 1e-300 * largest {
            x.sqrt()
        } else {
            1.0
        }
    });
    let scaled = Normal::from_fn(|i, j| normal[(i, j)] / (d[i] * d[j]));
    let eig = scaled.symmetric_eigen();
    let lambda_max = eig.eigenvalues.max();
    let mut rank = 0;
    let mut unobservable = Vec::new();
    for k in 0..N_SLIP_PARAMS {
        if eig.eigenvalues[k] > RANK_TOLERANCE * lambda_max && lambda_max > 0.0 {
            rank += 1;
            continue;
        }
        let v = eig.eigenvectors.column(k);
        for j in 0..N_SLIP_PARAMS {
            if v[j].abs() > NULL_SPACE_COMPONENT && !unobservable.contains(&j) {
                unobservable.push(j);
            }
        }
    }
    if rank < N_SLIP_PARAMS {
        unobservable.sort_unstable();
        return Err(IpemError::RankDeficient { rank, unobservable });
    }
    Ok((d, scaled))
}

/// (Hᵀ W H)⁻¹ via the scaled normal matrix.
fn inverse_normal(normal: &Normal) -> Result<Normal, IpemError> {
    let (d, scaled) = scaled_normal(normal)?;
    let inv = scaled
        .cholesky()
        .ok_or(IpemError::RankDeficient {
            rank: N_SLIP_PARAMS - 1,
            unobservable: (0..N_SLIP_PARAMS).collect(),
        })?
        .inverse();
    Ok(Normal::from_fn(|i, j| inv[(i, j)] / (d[i] * d[j])))
}

struct Stacked {
    normal: Normal,
    rhs: ParamVector,
    weighted_squared_residual: f64,
    errors: Vec<[f64; 3]>,
}

fn jacobian_of(
    drive: &CalibrationDrive,
    resampled: &ResampledDrive,
    p: &BodySlipParams,
    method: JacobianMethod,
) -> (Pose2, ParameterJacobian) {
    match method {
        JacobianMethod::Analytic => resampled.analytic_jacobian(&drive.start, p),
        JacobianMethod::Numeric { epsilon } => resampled.numeric_jacobian(&drive.start, p, epsilon),
    }
}

/// The normal equations of (4.17) at `p`.
fn stack(
    drives: &[CalibrationDrive],
    resampled: &[ResampledDrive],
    p: &BodySlipParams,
    method: JacobianMethod,
) -> Stacked {
    let mut out = Stacked {
        normal: Normal::zeros(),
        rhs: ParamVector::zeros(),
        weighted_squared_residual: 0.0,
        errors: Vec::with_capacity(drives.len()),
    };
    for (drive, r) in drives.iter().zip(resampled) {
        let (end, h) = jacobian_of(drive, r, p, method);
        let e = endpoint_error(&drive.end, &end);
        let w = SVector::<f64, 3>::from_fn(|i, _| drive.weight / drive.endpoint_std[i].powi(2));
        let ev = SVector::<f64, 3>::from_row_slice(&e);
        let wh = SMatrix::<f64, 3, N_SLIP_PARAMS>::from_fn(|i, j| w[i] * h[(i, j)]);
        out.normal += h.transpose() * wh;
        out.rhs += wh.transpose() * ev;
        out.weighted_squared_residual += (0..3).map(|i| w[i] * e[i] * e[i]).sum::<f64>();
        out.errors.push(e);
    }
    out
}

/// Calibrates the slip parameters of Eq. (4.2) from a campaign of drives
/// with measured endpoints (IPEM, Eq. 4.16–4.17 with the Jacobian 4.30 or
/// 4.31), starting from `p0`.
///
/// Refuses (with a message naming the drive): invalid options, fewer than
/// 6 endpoint constraints, a drive with non-finite or non-increasing
/// samples, non-finite endpoints, non-positive noise or weight, a drive that
/// closes a loop ([`IpemOptions::min_displacement_ratio`]), and a campaign
/// whose stacked Jacobian is rank deficient (naming the unobservable
/// parameters).
pub fn calibrate(
    drives: &[CalibrationDrive],
    options: &IpemOptions,
    p0: &BodySlipParams,
) -> Result<Calibration, IpemError> {
    options.validate().map_err(IpemError::Options)?;
    if !p0.is_finite() {
        return Err(IpemError::Options(format!(
            "initial parameters are not finite: {:?}",
            p0.p
        )));
    }
    if 3 * drives.len() < N_SLIP_PARAMS {
        return Err(IpemError::TooFewConstraints {
            drives: drives.len(),
        });
    }
    for d in drives {
        validate_drive(d, options)?;
    }
    let resampled: Vec<ResampledDrive> = drives
        .iter()
        .map(|d| ResampledDrive::new(&d.samples, options.step_s))
        .collect();

    let mut p = *p0;
    let mut iterations = Vec::with_capacity(options.iterations);
    let mut errors_before = None;
    for k in 1..=options.iterations {
        let s = stack(drives, &resampled, &p, options.jacobian);
        let inv = inverse_normal(&s.normal)?;
        let delta = inv * s.rhs;
        if errors_before.is_none() {
            errors_before = Some(s.errors);
        }
        iterations.push(IterationStep {
            p: p.p,
            weighted_squared_residual: s.weighted_squared_residual,
            delta: std::array::from_fn(|j| delta[j]),
        });
        for j in 0..N_SLIP_PARAMS {
            p.p[j] += options.alpha * delta[j];
        }
        if !p.is_finite() {
            return Err(IpemError::Diverged { iteration: k });
        }
    }

    let last = stack(drives, &resampled, &p, options.jacobian);
    if !last.weighted_squared_residual.is_finite() {
        return Err(IpemError::Diverged {
            iteration: options.iterations,
        });
    }
    let inv = inverse_normal(&last.normal)?;
    let constraints = 3 * drives.len();
    let variance_factor = if constraints > N_SLIP_PARAMS {
        last.weighted_squared_residual / (constraints - N_SLIP_PARAMS) as f64
    } else {
        1.0
    };
    let covariance = inv * variance_factor;
    let before = errors_before.unwrap_or_default();
    Ok(Calibration {
        p: p.p,
        std: std::array::from_fn(|j| covariance[(j, j)].max(0.0).sqrt()),
        covariance: std::array::from_fn(|i| std::array::from_fn(|j| covariance[(i, j)])),
        variance_factor,
        weighted_squared_residual: last.weighted_squared_residual,
        p0: p0.p,
        constraints,
        jacobian: options.jacobian,
        drives: drives
            .iter()
            .zip(before.iter().zip(&last.errors))
            .map(|(d, (b, a))| DriveFit {
                name: d.name.clone(),
                source: d.source.clone(),
                weight: d.weight,
                path_length_m: d.odometry_path_length(),
                error_before: *b,
                error_after: *a,
            })
            .collect(),
        iterations,
    })
}
