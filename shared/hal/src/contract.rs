//! The measured [`HardwareState`] as `etna/hal/*` samples.

use crate::command::WheelMode;
use crate::hardware::HardwareState;
use etna_contracts::{
    drive_mode, ArmState, GroundTruth, Imu, PlatformState, Sample, VisualOdometry, TICK_NS,
};
use etna_runtime::Outbox;

/// Writes the samples of one tick into `out`: platform and arm state every
/// tick, IMU, VO and ground truth when they arrived. `header_flags` go into
/// every header; `wheel_mode` is the mode the drives were commanded in;
/// `limit_violations` is the cumulative clip count.
pub fn publish(
    state: &HardwareState,
    header_flags: u32,
    wheel_mode: WheelMode,
    limit_violations: u64,
    out: &mut Outbox,
) {
    let limit_violations = limit_violations.min(u64::from(u32::MAX)) as u32;
    let p = &state.platform;
    let mut ps = PlatformState::zeroed();
    ps.header.flags = header_flags;
    ps.steering_angle = p.steering_angle;
    ps.steering_rate = p.steering_rate;
    ps.wheel_angle = p.wheel_angle;
    ps.wheel_speed = p.wheel_speed;
    ps.wheel_current = p.wheel_current;
    ps.wheel_torque = p.wheel_torque;
    ps.bogie_angle = p.bogie_angle;
    ps.drive_mode = match wheel_mode {
        WheelMode::Velocity => drive_mode::VELOCITY,
        WheelMode::Torque => drive_mode::TORQUE,
    };
    ps.limit_violations = limit_violations;
    out.platform_state = Some(ps);

    let a = &state.arm;
    let mut arm = ArmState::zeroed();
    arm.header.flags = header_flags;
    arm.n_joints = a.joints as u32;
    arm.q = a.q;
    arm.qd = a.qd;
    arm.tau = a.tau;
    if let Some(w) = a.ee_wrench {
        arm.ee_wrench = w;
        arm.ee_wrench_valid = 1;
    }
    arm.limit_violations = limit_violations;
    out.arm_state = Some(arm);

    if let Some(r) = &state.imu {
        let mut imu = Imu::zeroed();
        imu.header.flags = header_flags;
        imu.angular_velocity = r.angular_velocity;
        imu.linear_acceleration = r.linear_acceleration;
        imu.orientation_rpy = r.orientation_rpy;
        out.imu = Some(imu);
    }
    if let Some(g) = &state.ground_truth {
        let mut gt = GroundTruth::zeroed();
        gt.header.flags = header_flags;
        gt.position = g.position;
        gt.orientation_rpy = g.orientation_rpy;
        gt.orientation_xyzw = g.orientation_xyzw;
        gt.body_velocity = g.body_velocity;
        out.ground_truth = Some(gt);
    }
    if let Some(r) = &state.vo {
        let mut vo = VisualOdometry::zeroed();
        vo.header.flags = header_flags;
        vo.interval_ns = r.interval_ticks * TICK_NS;
        vo.delta_position = r.delta_position;
        vo.delta_rpy = r.delta_rpy;
        vo.variance = r.variance;
        vo.valid = u32::from(r.valid);
        out.vo = Some(vo);
    }
}
