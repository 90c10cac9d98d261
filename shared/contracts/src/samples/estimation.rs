//! Samples of the pose estimator (`etna/obc/ekf_status`) and the slip
//! estimation (`etna/obc/slip`), §4.1.

use crate::sample;
use crate::sample::RangeCheck;
use iceoryx2::prelude::ZeroCopySend;

/// Inputs of the pose EKF in the per-input arrays of [`EkfStatus`]:
/// imu (prediction), imu_attitude (AHRS roll/pitch), wheel_odometry, vo,
/// absolute_pose.
pub const EKF_INPUTS: usize = 5;

/// Bits of [`SlipEstimate::flags`].
pub mod slip_flags {
    /// The online adaption runs (`[estimator.slip_adaption] enabled`).
    pub const ADAPTING: u32 = 1 << 0;
    /// No fresh reference pose: the current segment is being discarded.
    pub const NO_REFERENCE: u32 = 1 << 1;
    /// The last segment's update was gated out.
    pub const SEGMENT_REJECTED: u32 = 1 << 2;
    /// The wheel odometry is slip-aware (Eq. 4.1 with p), not plain.
    pub const SLIP_AWARE: u32 = 1 << 3;
}

sample! {
    /// Diagnostics of the pose EKF (Fig. 4.1): per input (order imu,
    /// imu_attitude, wheel_odometry, vo, absolute_pose) the counts, the
    /// squared Mahalanobis distance of the last measurement against its gate,
    /// and the last innovations.
    pub struct EkfStatus = "etna.EkfStatus", size 400 {
        /// Measurements fused (imu: predictions).
        accepted: [u32; EKF_INPUTS] => "",
        /// Measurements gated out (Mahalanobis distance beyond the gate).
        rejected: [u32; EKF_INPUTS] => "",
        /// Times the input fell silent for longer than its timeout.
        timeouts: [u32; EKF_INPUTS] => "",
        /// Samples refused (non-finite values).
        refused: [u32; EKF_INPUTS] => "",
        /// Bit i set: input i is silent now (timed out).
        silent: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
        /// Squared Mahalanobis distance d² = yᵀ S⁻¹ y of the last measurement.
        mahalanobis: [f64; EKF_INPUTS] => "",
        /// Gate χ²_m(p) on d² (inf: no gate, 0: input off).
        gate: [f64; EKF_INPUTS] => "",
        /// Last wheel-odometry innovation (v_x, v_y, v_z), body frame.
        innovation_wo: [f64; 3] => "m/s",
        /// Last VO innovation: body velocity (3), rotation over the interval (3).
        innovation_vo: [f64; 6] => "m/s, rad",
        /// Last AHRS attitude innovation (roll, pitch, yaw).
        innovation_attitude: [f64; 3] => "rad",
        /// Last absolute-pose innovation (x, y, z, roll, pitch, yaw; differential
        /// mode: as the VO's).
        innovation_absolute: [f64; 6] => "m, rad",
        /// Estimated gyro bias (x, y, z), body frame.
        gyro_bias: [f64; 3] => "rad/s",
        /// Estimated accelerometer bias (x, y, z), body frame.
        accel_bias: [f64; 3] => "m/s^2",
    }
}

sample! {
    /// Slip estimation (§4.1): the body-slip parameters p of Eq. (4.2) (fixed,
    /// or adapted online from ~2 m segments against a reference pose), the
    /// model slip, the enhanced slip estimate v̂_slip of Fig. 4.7 and the
    /// total slip |s| of Eq. (4.32).
    pub struct SlipEstimate = "etna.SlipEstimate", size 240 {
        /// p1 … p6 of Eq. (4.2) (p4, p5 in rad/m).
        p: [f64; 6] => "-, -, -, rad/m, rad/m, -",
        /// Standard deviations of p (0 when not adapted).
        std: [f64; 6] => "-, -, -, rad/m, rad/m, -",
        /// Model slip v_slip(v̄, p, F) of Eq. (4.2), body frame (v_x, v_y, ω).
        v_slip: [f64; 3] => "m/s, m/s, rad/s",
        /// Enhanced slip estimate v̂_slip (Fig. 4.7): measured wheel odometry
        /// v̄ minus the EKF's body velocity, low-pass filtered.
        v_slip_enhanced: [f64; 3] => "m/s, m/s, rad/s",
        /// Total slip |s| = ‖v̂_slip‖ / ‖v̄‖ for ‖v̄‖ > c, else 0, Eq. (4.32).
        slip_ratio: f64 => "",
        /// Distance driven in the current adaption segment.
        segment_distance: f64 => "m",
        /// Innovation (x, y, θ) of the last segment update.
        segment_innovation: [f64; 3] => "m, m, rad",
        /// Segments fused into p.
        segments: u32 => "",
        /// Segments gated out or discarded.
        rejected_segments: u32 => "",
        /// Bit set of [`slip_flags`].
        flags: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
    }
}

impl RangeCheck for EkfStatus {}
impl RangeCheck for SlipEstimate {}
