//! Service names and quality of service: the one place processes agree on them.

use crate::SourceId;

/// Every pub-sub topic that is part of the data-flow "bus", invoking
/// `$m! { field: Type = "service/name", Producer; ... }`.
///
/// `Producer` is `Hal` for samples the HAL publishes at tick k (a consumer at
/// tick k may use them) and `Node` for everything else (a consumer at tick k
/// uses the newest one stamped before k, which makes lockstep runs
/// deterministic: every hop between processes costs exactly one tick).
#[macro_export]
macro_rules! for_each_topic {
    ($m:ident) => {
        $m! {
            platform_state: $crate::PlatformState = "etna/hal/platform_state", Hal;
            arm_state: $crate::ArmState = "etna/hal/arm_state", Hal;
            imu: $crate::Imu = "etna/hal/imu", Hal;
            vo: $crate::VisualOdometry = "etna/hal/vo", Hal;
            ground_truth: $crate::GroundTruth = "etna/hal/ground_truth", Hal;
            steering_cmd: $crate::SteeringCmd = "etna/hal/steering_cmd", Node;
            wheel_cmd: $crate::WheelCmd = "etna/hal/wheel_cmd", Node;
            arm_cmd: $crate::ArmCmd = "etna/hal/arm_cmd", Node;
            platform_wrench: $crate::PlatformWrench = "etna/rtc/platform_wrench", Node;
            steering_ref: $crate::SteeringRef = "etna/rtc/steering_ref", Node;
            steering_status: $crate::SteeringStatus = "etna/rtc/steering_status", Node;
            arm_status: $crate::ArmStatus = "etna/rtc/arm_status", Node;
            whole_body_status: $crate::WholeBodyStatus = "etna/rtc/whole_body_status", Node;
            whole_body_tracking_status: $crate::WholeBodyTrackingStatus = "etna/rtc/whole_body_tracking_status", Node;
            velocity_cmd: $crate::VelocityCmd = "etna/obc/velocity_cmd", Node;
            pose: $crate::Pose = "etna/obc/pose", Node;
            trajectory: $crate::Trajectory = "etna/obc/trajectory", Node;
            tracking: $crate::TrackingStatus = "etna/obc/tracking", Node;
            ekf_status: $crate::EkfStatus = "etna/obc/ekf_status", Node;
            slip: $crate::SlipEstimate = "etna/obc/slip", Node;
            lbmpc: $crate::LbmpcStatus = "etna/obc/lbmpc", Node;
            lbmpc_mode: $crate::LbmpcModeCmd = "etna/obc/lbmpc_mode", Node;
            arm_reference: $crate::ArmReference = "etna/obc/arm_reference", Node;
            arm_mode: $crate::ArmModeCmd = "etna/obc/arm_mode", Node;
        }
    };
}

/// The producers whose samples the consumers of command service `service`
/// accept (empty: `service` is not a command service, every publisher is
/// accepted). A command service has one producer in a graph: the HAL's
/// actuator inputs and the RTC loops' command inputs are each published by
/// one node; the operator's run-time commands (`etna-deploy set`,
/// [`SourceId::Deploy`]) are the one second source, on the mode services.
/// Consumers drop a sample whose header names another source, and one from
/// a second iceoryx2 publisher of an accepted source while the first one
/// is connected (docs/architecture.md, "One producer per command service").
pub fn command_producers(service: &str) -> &'static [SourceId] {
    match service {
        "etna/hal/steering_cmd" => &[SourceId::SteeringPositionLoop],
        "etna/hal/wheel_cmd" => &[SourceId::WheelTorqueInterface],
        "etna/hal/arm_cmd" | "etna/rtc/platform_wrench" | "etna/rtc/steering_ref" => {
            &[SourceId::ArmTorqueLoop]
        }
        "etna/obc/velocity_cmd" => &[SourceId::Lbmpc],
        "etna/obc/arm_reference" => &[SourceId::Planner],
        "etna/obc/arm_mode" => &[SourceId::Planner, SourceId::Deploy],
        "etna/obc/lbmpc_mode" => &[SourceId::Deploy],
        _ => &[],
    }
}

/// The command services ([`command_producers`] is not empty), HAL inputs first.
pub const COMMAND_SERVICES: [&str; 9] = [
    "etna/hal/steering_cmd",
    "etna/hal/wheel_cmd",
    "etna/hal/arm_cmd",
    "etna/obc/velocity_cmd",
    "etna/rtc/platform_wrench",
    "etna/rtc/steering_ref",
    "etna/obc/arm_reference",
    "etna/obc/arm_mode",
    "etna/obc/lbmpc_mode",
];

/// IMU samples of a sensor off the EtherCAT bus (its driver, or the EtherCAT
/// emulator), which the EtherCAT HAL republishes on `etna/hal/imu` at its
/// tick. Outside the bus: no consumer but a HAL reads it.
pub const SENSOR_IMU: &str = "etna/sensors/imu";
/// Visual-odometry increments for the EtherCAT HAL (see [`SENSOR_IMU`]).
pub const SENSOR_VO: &str = "etna/sensors/vo";
/// Ground truth (motion capture, or the emulator's simulator) for the
/// EtherCAT HAL (see [`SENSOR_IMU`]).
pub const SENSOR_GROUND_TRUTH: &str = "etna/sensors/ground_truth";
/// Bogie axle angles ρ_1, ρ_2 ([`crate::BogieAngle`]) for the EtherCAT HAL
/// (see [`SENSOR_IMU`]): on the LRU the bogie encoders are not read over
/// the drive bus, so the HAL's `PlatformState::bogie_angle` (ρ̄ of
/// Eq. (4.3), π_s of Eq. (4.59)) comes from here.
pub const SENSOR_BOGIE: &str = "etna/sensors/bogie";

/// Event service the HAL notifies after publishing the state of each tick.
pub const HAL_TICK_EVENT: &str = "etna/hal/tick";
/// Lockstep acknowledgements (pub-sub, [`crate::LockstepAck`]).
pub const LOCKSTEP_ACK: &str = "etna/sync/ack";
/// Event notified after each lockstep acknowledgement.
pub const LOCKSTEP_ACK_EVENT: &str = "etna/sync/ack_event";
/// Request-response between lbmpc and dnn_inference.
pub const NN: &str = "etna/obc/nn";
/// Event a client of [`NN`] notifies after sending a request (wakes dnn_inference).
pub const NN_REQUEST_EVENT: &str = "etna/obc/nn/request_event";
/// Event dnn_inference notifies after answering (wakes the waiting client).
pub const NN_RESPONSE_EVENT: &str = "etna/obc/nn/response_event";
/// Reload command of dnn_inference (pub-sub, [`crate::NnReloadCmd`]).
pub const NN_RELOAD: &str = "etna/obc/nn_reload";
/// The operator's fault reset of the HAL (pub-sub, [`crate::HalResetCmd`],
/// `etna-deploy set hal-reset`).
pub const HAL_RESET: &str = "etna/hal/reset";
/// Prefix of the per-process diagnostics services.
pub const DIAG_PREFIX: &str = "etna/diag/";

/// Diagnostics service of `process`.
pub fn diag_service(process: &str) -> String {
    format!("{DIAG_PREFIX}{process}")
}

/// Quality of service for every pub-sub service.
pub mod qos {
    /// Subscriber queue depth: the recorder must absorb bursts of ≥ 0.5 s at 1 kHz.
    pub const SUBSCRIBER_BUFFER: usize = 512;
    /// Subscriber queue depth of a realtime consumer that only uses the newest
    /// sample (a newer sample replaces an unread one); lockstep consumers and
    /// the recorder keep [`SUBSCRIBER_BUFFER`].
    pub const NEWEST_ONLY_BUFFER: usize = 1;
    /// Subscribers per service (recorder, consumers, tests).
    pub const MAX_SUBSCRIBERS: usize = 16;
    /// Publishers per service (one producer; a second only while a replacement starts).
    pub const MAX_PUBLISHERS: usize = 2;
    /// Nodes per service.
    pub const MAX_NODES: usize = 16;
    /// Samples a subscriber may hold at once.
    pub const MAX_BORROWED: usize = 2;
    /// Event listeners / notifiers per event service.
    pub const MAX_EVENT_PORTS: usize = 16;
}

#[cfg(test)]
mod tests {
    use super::*;

    macro_rules! services {
        ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
            [$( $service ),*]
        };
    }

    #[test]
    fn the_command_services_are_bus_topics_and_exactly_those_with_producers() {
        let topics = for_each_topic!(services);
        for s in COMMAND_SERVICES {
            assert!(topics.contains(&s), "{s} is not a bus topic");
        }
        for s in topics {
            assert_eq!(
                !command_producers(s).is_empty(),
                COMMAND_SERVICES.contains(&s),
                "{s}"
            );
        }
    }
}
