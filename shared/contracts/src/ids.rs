//! Source ids written into [`crate::Header::source_id`].

/// Which process produced a sample.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SourceId {
    /// hal_sim or a hardware adapter.
    Hal = 1,
    /// steering_position_loop (RTC).
    SteeringPositionLoop = 2,
    /// wheel_torque_interface (RTC).
    WheelTorqueInterface = 3,
    /// arm_torque_loop (RTC).
    ArmTorqueLoop = 4,
    /// planner (OBC).
    Planner = 5,
    /// lbmpc (OBC).
    Lbmpc = 6,
    /// ekf (OBC).
    Ekf = 7,
    /// recorder.
    Recorder = 8,
    /// etna-deploy.
    Deploy = 9,
    /// dnn_inference (OBC).
    DnnInference = 10,
    /// Whole-body controller (RTC).
    WholeBodyController = 11,
}

impl SourceId {
    /// Every id, in numeric order.
    pub const ALL: [SourceId; 11] = [
        SourceId::Hal,
        SourceId::SteeringPositionLoop,
        SourceId::WheelTorqueInterface,
        SourceId::ArmTorqueLoop,
        SourceId::Planner,
        SourceId::Lbmpc,
        SourceId::Ekf,
        SourceId::Recorder,
        SourceId::Deploy,
        SourceId::DnnInference,
        SourceId::WholeBodyController,
    ];

    /// Process name as used in graphs and `etna/diag/<name>`.
    pub fn process_name(self) -> &'static str {
        match self {
            SourceId::Hal => "hal",
            SourceId::SteeringPositionLoop => "steering_position_loop",
            SourceId::WheelTorqueInterface => "wheel_torque_interface",
            SourceId::ArmTorqueLoop => "arm_torque_loop",
            SourceId::Planner => "planner",
            SourceId::Lbmpc => "lbmpc",
            SourceId::Ekf => "ekf",
            SourceId::Recorder => "recorder",
            SourceId::Deploy => "deploy",
            SourceId::DnnInference => "dnn_inference",
            SourceId::WholeBodyController => "whole_body_controller",
        }
    }

    /// The id whose [`SourceId::process_name`] is `name`.
    pub fn from_process_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|s| s.process_name() == name)
    }

    /// The id with numeric value `v`.
    pub fn from_u32(v: u32) -> Option<Self> {
        Self::ALL.iter().copied().find(|s| *s as u32 == v)
    }
}
