//! Samples of the HAL contract (`etna/hal/*`): what hal_sim and a hardware
//! adapter publish and accept. Wheel order everywhere: front-left,
//! front-right, rear-left, rear-right (index 0..3), as in the platform TOML.

use crate::sample::{RangeCheck, SampleError};
use crate::{sample, MAX_ARM_JOINTS, N_WHEELS};
use iceoryx2::prelude::ZeroCopySend;

/// Wheel drive mode of [`WheelCmd::mode`] and [`PlatformState::drive_mode`].
pub mod drive_mode {
    /// Drives track [`super::WheelCmd::speed`] (drive-internal PI loop).
    pub const VELOCITY: u32 = 0;
    /// Drives realise [`super::WheelCmd::torque`] from scaled motor current.
    pub const TORQUE: u32 = 1;
}

/// Arm command mode of [`ArmCmd::mode`].
pub mod arm_mode {
    /// Joints realise [`super::ArmCmd::tau`].
    pub const TORQUE: u32 = 0;
    /// The arm brakes hold the current position (safe state).
    pub const HOLD: u32 = 1;
}

sample! {
    /// Platform actuator state at 1 kHz.
    pub struct PlatformState = "etna.PlatformState", size 256 {
        /// Measured steering angle φ_i per wheel.
        steering_angle: [f64; N_WHEELS] => "rad",
        /// Measured steering rate per wheel.
        steering_rate: [f64; N_WHEELS] => "rad/s",
        /// Wheel encoder angle per wheel (unwrapped).
        wheel_angle: [f64; N_WHEELS] => "rad",
        /// Wheel angular velocity ω_w,i per wheel, Eq. (2.5).
        wheel_speed: [f64; N_WHEELS] => "rad/s",
        /// Propulsion motor current per wheel.
        wheel_current: [f64; N_WHEELS] => "A",
        /// Propulsion torque estimated from the scaled motor current.
        wheel_torque: [f64; N_WHEELS] => "N m",
        /// Front and rear bogie axle angle ρ_1, ρ_2.
        bogie_angle: [f64; 2] => "rad",
        /// Active drive mode (0 velocity, 1 torque).
        drive_mode: u32 => "",
        /// Cumulative count of commands clipped to the Table 2.2 limits.
        limit_violations: u32 => "",
    }
}

sample! {
    /// Arm joint state at 1 kHz.
    pub struct ArmState = "etna.ArmState", size 296 {
        /// Number of valid joints (≤ 8).
        n_joints: u32 => "",
        /// Cumulative count of commands clipped to the Table 2.2 limits.
        limit_violations: u32 => "",
        /// Joint positions η.
        q: [f64; MAX_ARM_JOINTS] => "rad",
        /// Joint velocities η̇.
        qd: [f64; MAX_ARM_JOINTS] => "rad/s",
        /// Measured joint torques (the Jaco2's joint torque sensors; the
        /// simulator reports the actuator torque it applied).
        tau: [f64; MAX_ARM_JOINTS] => "N m",
        /// External wrench at the end effector (f_x, f_y, f_z, m_x, m_y, m_z),
        /// world-aligned axes at the end-effector origin, as a wrist
        /// force/torque sensor measures it; zero unless `ee_wrench_valid`.
        ee_wrench: [f64; 6] => "N, N m",
        /// 1 if the robot has a wrist force/torque sensor (`ee_wrench` is measured).
        ee_wrench_valid: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
    }
}

sample! {
    /// Steering position setpoints for the drives' position loops.
    pub struct SteeringCmd = "etna.SteeringCmd", size 72 {
        /// Steering angle setpoint per wheel, within ±150°.
        angle: [f64; N_WHEELS] => "rad",
    }
}

sample! {
    /// Wheel propulsion command.
    pub struct WheelCmd = "etna.WheelCmd", size 112 {
        /// 0 velocity mode, 1 torque mode.
        mode: u32 => "",
        /// Faults counted by the producer so far.
        faults: u32 => "",
        /// Wheel speed setpoint per wheel (velocity mode).
        speed: [f64; N_WHEELS] => "rad/s",
        /// Wheel torque setpoint per wheel (torque mode).
        torque: [f64; N_WHEELS] => "N m",
    }
}

sample! {
    /// Arm joint torque command.
    pub struct ArmCmd = "etna.ArmCmd", size 112 {
        /// 0 torque, 1 hold (brakes).
        mode: u32 => "",
        /// Number of valid joints (≤ 8).
        n_joints: u32 => "",
        /// Joint torques τ_m.
        tau: [f64; MAX_ARM_JOINTS] => "N m",
    }
}

sample! {
    /// IMU in the body frame (100 Hz).
    pub struct Imu = "etna.Imu", size 112 {
        /// Gyroscope (x, y, z).
        angular_velocity: [f64; 3] => "rad/s",
        /// Accelerometer specific force (x, y, z).
        linear_acceleration: [f64; 3] => "m/s^2",
        /// Orientation of the IMU's own filter (roll, pitch, yaw).
        orientation_rpy: [f64; 3] => "rad",
    }
}

sample! {
    /// Visual odometry pose delta in the body frame of the interval start (14 Hz).
    pub struct VisualOdometry = "etna.VisualOdometry", size 152 {
        /// Length of the interval the delta covers.
        interval_ns: u64 => "ns",
        /// Translation over the interval.
        delta_position: [f64; 3] => "m",
        /// Rotation over the interval (roll, pitch, yaw).
        delta_rpy: [f64; 3] => "rad",
        /// Variances of (dx, dy, dz, droll, dpitch, dyaw).
        variance: [f64; 6] => "m^2, rad^2",
        /// 1 if tracking succeeded, 0 on a dropout.
        valid: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
    }
}

sample! {
    /// Ground-truth pose of the platform centre in the world frame (60 Hz).
    pub struct GroundTruth = "etna.GroundTruth", size 144 {
        /// Position (x, y, z) in the world frame.
        position: [f64; 3] => "m",
        /// Orientation (roll, pitch, yaw θ).
        orientation_rpy: [f64; 3] => "rad",
        /// Orientation as quaternion (x, y, z, w).
        orientation_xyzw: [f64; 4] => "",
        /// Body velocity v_plf = (v_x, v_y, ω), Eq. (2.3).
        body_velocity: [f64; 3] => "m/s, m/s, rad/s",
    }
}

sample! {
    /// Front and rear bogie axle angles ρ_1, ρ_2 as the bogie actuators'
    /// encoders measure them (a sensor off the drive bus on the LRU; its
    /// driver, or the EtherCAT emulator, publishes it for the EtherCAT
    /// HAL, which carries it in [`PlatformState::bogie_angle`]). The EKF's
    /// slip-aware odometry rotates the body velocity into the driving
    /// frame by their mean ρ̄, Eq. (4.3), and the LB-MPC's network reads
    /// both in its telemetry features π_s, Eq. (4.59).
    pub struct BogieAngle = "etna.BogieAngle", size 56 {
        /// Front and rear bogie axle angle ρ_1, ρ_2.
        angle: [f64; 2] => "rad",
    }
}

/// Largest bogie axle angle [`BogieAngle`] accepts, rad: at ±90° a bogie
/// axle would stand perpendicular to the body, a pose no drivable terrain
/// puts the chassis in; a larger value is a broken encoder or a unit
/// mix-up (degrees for radians), not a measurement.
pub const MAX_BOGIE_ANGLE: f64 = std::f64::consts::FRAC_PI_2;

fn within(
    type_name: &'static str,
    field: &'static str,
    values: &[f64],
    limit: f64,
) -> Result<(), SampleError> {
    match values.iter().position(|v| v.abs() > limit) {
        None => Ok(()),
        Some(i) => Err(SampleError {
            type_name,
            field,
            reason: format!("element {i} = {} exceeds ±{limit}", values[i]),
        }),
    }
}

sample! {
    /// The operator's command to the HAL: acknowledge the hardware's faults
    /// and bring it back from its latched safe state (drive fault reset,
    /// drives enabled again). Accepted only from etna-deploy
    /// (`SourceId::Deploy`); each new sequence number is applied once.
    pub struct HalResetCmd = "etna.HalResetCmd", size 48 {
        /// Reserved, zero.
        reserved: u64 => "",
    }
}

impl RangeCheck for HalResetCmd {}
impl RangeCheck for PlatformState {}
impl RangeCheck for Imu {}
impl RangeCheck for VisualOdometry {}
impl RangeCheck for GroundTruth {}

impl RangeCheck for BogieAngle {
    fn check_ranges(&self) -> Result<(), SampleError> {
        within("etna.BogieAngle", "angle", &self.angle, MAX_BOGIE_ANGLE)
    }
}

impl RangeCheck for ArmState {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.n_joints as usize > MAX_ARM_JOINTS {
            return Err(SampleError {
                type_name: "etna.ArmState",
                field: "n_joints",
                reason: format!("{} > {MAX_ARM_JOINTS}", self.n_joints),
            });
        }
        if self.ee_wrench_valid > 1 {
            return Err(SampleError {
                type_name: "etna.ArmState",
                field: "ee_wrench_valid",
                reason: format!("{} is neither 0 nor 1", self.ee_wrench_valid),
            });
        }
        Ok(())
    }
}

impl RangeCheck for SteeringCmd {
    fn check_ranges(&self) -> Result<(), SampleError> {
        // Mechanical range ±150° (Table 2.2) plus a small tolerance for rounding.
        within(
            "etna.SteeringCmd",
            "angle",
            &self.angle,
            150f64.to_radians() + 1e-6,
        )
    }
}

impl RangeCheck for WheelCmd {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.mode > drive_mode::TORQUE {
            return Err(SampleError {
                type_name: "etna.WheelCmd",
                field: "mode",
                reason: format!("unknown drive mode {}", self.mode),
            });
        }
        Ok(())
    }
}

impl RangeCheck for ArmCmd {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.mode > arm_mode::HOLD || self.n_joints as usize > MAX_ARM_JOINTS {
            return Err(SampleError {
                type_name: "etna.ArmCmd",
                field: "mode",
                reason: format!(
                    "mode {} / n_joints {} out of range",
                    self.mode, self.n_joints
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Sample;

    #[test]
    fn a_bogie_angle_is_accepted_up_to_a_right_angle_and_refused_beyond_or_non_finite() {
        let mut s = BogieAngle::zeroed();
        s.angle = [MAX_BOGIE_ANGLE, -MAX_BOGIE_ANGLE];
        assert_eq!(s.validate(), Ok(()));
        s.angle = [0.1, -(MAX_BOGIE_ANGLE + 1e-9)];
        let e = s.validate().unwrap_err();
        assert_eq!((e.type_name, e.field), ("etna.BogieAngle", "angle"));
        assert!(e.reason.contains("element 1"), "{e}");
        s.angle = [f64::NAN, 0.0];
        assert_eq!(s.validate().unwrap_err().field, "angle");
    }
}
