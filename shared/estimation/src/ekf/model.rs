//! The immutable model of the pose EKF, built once from [`EkfConfig`]:
//! noise densities, initial covariance, and per input the measurement rows
//! its mask selects, its gate χ²_m(p) and its timeout.

use super::chi_square::chi_square_quantile;
use super::config::{
    mask_rows, AbsolutePoseMode, Component, EkfConfig, EkfConfigError, POSE_COMPONENTS,
    TWIST_COMPONENTS, WO_COMPONENTS,
};
use super::state::{ErrorCovariance, N_ERROR};

/// The inputs of the filter (index into the per-input statistics).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum Input {
    /// IMU samples: the prediction (and the timeout of the prediction input).
    Imu = 0,
    /// The IMU's AHRS attitude as an absolute attitude measurement.
    ImuAttitude = 1,
    /// Wheel-odometry body velocity.
    WheelOdometry = 2,
    /// Visual-odometry pose deltas.
    Vo = 3,
    /// Absolute pose fixes (absolute or differential).
    AbsolutePose = 4,
}

/// Number of [`Input`]s.
pub const N_INPUTS: usize = 5;

impl Input {
    /// Every input, in index order.
    pub const ALL: [Input; N_INPUTS] = [
        Input::Imu,
        Input::ImuAttitude,
        Input::WheelOdometry,
        Input::Vo,
        Input::AbsolutePose,
    ];

    /// Name in diagnostics.
    pub fn name(self) -> &'static str {
        match self {
            Input::Imu => "imu",
            Input::ImuAttitude => "imu_attitude",
            Input::WheelOdometry => "wheel_odometry",
            Input::Vo => "vo",
            Input::AbsolutePose => "absolute_pose",
        }
    }
}

/// Rows, gate and timeout of one measurement input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputModel {
    /// Whether the input is fused at all.
    pub enabled: bool,
    /// Measurement rows the mask selects (pose or twist order).
    pub rows: [bool; 6],
    /// Gate on the squared Mahalanobis distance, χ²_m(p) with m = active rows.
    pub gate: f64,
    /// Silence longer than this times the input out, s.
    pub timeout_s: f64,
}

impl InputModel {
    fn new(enabled: bool, rows: [bool; 6], gate_probability: f64, timeout_s: f64) -> Self {
        let dof = rows.iter().filter(|r| **r).count();
        Self {
            enabled: enabled && dof > 0,
            rows,
            gate: chi_square_quantile(dof, gate_probability),
            timeout_s,
        }
    }

    /// Active rows.
    pub fn dof(&self) -> usize {
        self.rows.iter().filter(|r| **r).count()
    }
}

/// Rows (z, roll, pitch) of a pose and (v_z, v_roll, v_pitch) of a twist
/// measurement, which the two-D mode drops.
const OUT_OF_PLANE_ROWS: [usize; 3] = [2, 3, 4];

/// The immutable filter model.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfModel {
    /// The configuration it was built from.
    pub config: EkfConfig,
    /// Initial error covariance at the first fix.
    pub initial_covariance: ErrorCovariance,
    /// Per input, by [`Input`] index.
    pub inputs: [InputModel; N_INPUTS],
}

impl EkfModel {
    /// Validates `config` and builds the model.
    pub fn new(config: &EkfConfig) -> Result<Self, EkfConfigError> {
        config.validate()?;
        let two_d = config.two_d_mode;
        let planar = |mut rows: [bool; 6]| {
            if two_d {
                for r in OUT_OF_PLANE_ROWS {
                    rows[r] = false;
                }
            }
            rows
        };
        let imu = &config.imu;
        let attitude_rows = {
            let mut rows = [false; 6];
            for c in &imu.attitude_mask {
                match c {
                    Component::Roll => rows[3] = true,
                    Component::Pitch => rows[4] = true,
                    _ => rows[5] = true,
                }
            }
            planar(rows)
        };
        let wo = &config.wheel_odometry;
        let vo = &config.vo;
        let abs = &config.absolute_pose;
        let inputs = [
            InputModel {
                enabled: true,
                rows: [false; 6],
                gate: f64::INFINITY,
                timeout_s: imu.timeout_s,
            },
            InputModel::new(true, attitude_rows, imu.gate_probability, imu.timeout_s),
            InputModel::new(
                wo.enabled,
                planar(mask_rows("wheel_odometry", &wo.mask, &WO_COMPONENTS)?),
                wo.gate_probability,
                wo.timeout_s,
            ),
            InputModel::new(
                vo.enabled,
                planar(mask_rows("vo", &vo.mask, &TWIST_COMPONENTS)?),
                vo.gate_probability,
                vo.timeout_s,
            ),
            InputModel::new(
                abs.mode != AbsolutePoseMode::Off,
                planar(mask_rows("absolute_pose", &abs.mask, &POSE_COMPONENTS)?),
                abs.gate_probability,
                abs.timeout_s,
            ),
        ];
        let s = &config.initial_std;
        let mut initial_covariance = ErrorCovariance::zeros();
        let diag = [
            s.position,
            s.position,
            s.position,
            s.velocity,
            s.velocity,
            s.velocity,
            s.roll_pitch,
            s.roll_pitch,
            s.yaw,
            s.gyro_bias,
            s.gyro_bias,
            s.gyro_bias,
            s.accel_bias,
            s.accel_bias,
            s.accel_bias,
        ];
        for (i, sd) in diag.iter().enumerate().take(N_ERROR) {
            initial_covariance[(i, i)] = sd * sd;
        }
        Ok(Self {
            config: config.clone(),
            initial_covariance,
            inputs,
        })
    }

    /// The model of `input`.
    pub fn input(&self, input: Input) -> &InputModel {
        &self.inputs[input as usize]
    }
}
