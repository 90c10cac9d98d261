//! `[controller]` of a scenario: which platform tracking controller runs,
//! where (the OBC's `lbmpc` or the whole-body controller in
//! `arm_torque_loop`), on which pose feedback, with which gains. Both
//! services read it.

use crate::nlc::NlcConfig;
use crate::parameter::InvalidParameter;
use crate::platform_impedance::PlatformImpedanceConfig;
use crate::platform_tracking::PassivityTrackingConfig;
use crate::slip_compensation::{SlipCompensationConfig, SlipCompensationMode};
use crate::velocity_profile::VelocityProfileConfig;
use serde::Deserialize;

/// Where the tracking controller takes its pose feedback from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The tracking system (as in the thesis' PEL experiments, §4.2.2).
    #[default]
    GroundTruth,
    /// The on-board estimator (`etna/obc/pose`).
    Estimator,
}

/// Which platform tracking controller runs, and where.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Kanayama nonlinear controller alone, Eq. (4.44), in `lbmpc` (OBC),
    /// wheels in velocity mode.
    #[default]
    Nlc,
    /// Passivity-based tracking with the platform torque interface, Eq.
    /// (3.35) with (3.83)–(3.85), at 1 kHz in the whole-body controller
    /// (`arm_torque_loop`): steering reference to the steering loop, reduced
    /// wrench to the wheel interface (torque mode).
    PassivityTorque,
    /// The velocity-interface variant (Assumption 7, Eq. 3.54) in `lbmpc`:
    /// v_plf,ref = Σ(φ_ref) ν_ref to the wheels in velocity mode.
    PassivityVelocity,
    /// Platform impedance (3.15) without feed-forward on the torque
    /// interface, in the whole-body controller: body wrench to the wheel
    /// interface, fixed steering (Exp. 3.1, 3.2).
    PlatformImpedance,
    /// Open-loop body velocity commands from `[controller.velocity_profile]`
    /// (calibration drives, §4.1.3), in `lbmpc`, wheels in velocity mode.
    VelocityProfile,
    /// NLC plus the linear MPC, u_cmd = u_nlc + u_mpc (4.45), in `lbmpc`
    /// ([`MpcSection`]); the mode can be switched at run time on
    /// `etna/obc/lbmpc_mode`.
    Mpc,
    /// As [`Self::Mpc`], the DNN's predictions NN(Γ_k) logged but not used
    /// (Drive 2 of Exp. 4.2, [`LbmpcSection`]).
    LbmpcOpen,
    /// As [`Self::Mpc`] with NN(Γ_k) in the prediction model (4.54) (Drive 3).
    LbmpcClosed,
}

impl ControllerKind {
    /// Whether the whole-body controller (`arm_torque_loop`) drives the
    /// platform (and `lbmpc` stays silent).
    pub fn in_whole_body_controller(self) -> bool {
        matches!(self, Self::PassivityTorque | Self::PlatformImpedance)
    }

    /// Whether `lbmpc` runs the MPC loop (NLC + MPC at the MPC rate, the
    /// status on `etna/obc/lbmpc`, run-time mode switching).
    pub fn runs_mpc(self) -> bool {
        matches!(self, Self::Mpc | Self::LbmpcOpen | Self::LbmpcClosed)
    }
}

/// `[controller.lbmpc]`: how `lbmpc` runs the MPC ([`crate::mpc`], whose
/// weights and constraints are `[controller.mpc]`) and the DNN term
/// NN(Γ_k) of (4.54).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LbmpcSection {
    /// MPC rate, Hz; its period is the sampling time Δt of (4.51)–(4.52)
    /// and the step of the prediction horizon. Divides the controller's
    /// `rate_hz`; u_mpc is held between MPC cycles. Default 10.
    pub mpc_rate_hz: u32,
    /// Weights (safetensors) the in-process runner loads; relative to the
    /// scenario file. In a process graph `dnn_inference` serves them.
    pub weights: Option<std::path::PathBuf>,
    /// Deadline of the DNN answer, ms (real-time clock; lockstep runs wait
    /// for it). Late or absent: plain MPC for that cycle. Default 5.
    pub nn_deadline_ms: f64,
}

impl LbmpcSection {
    /// Checks the deadline and that the MPC rate divides the controller rate.
    pub fn validate(&self, controller_rate_hz: u32) -> Result<(), InvalidParameter> {
        if self.mpc_rate_hz == 0 || !controller_rate_hz.is_multiple_of(self.mpc_rate_hz) {
            return Err(InvalidParameter::new(
                "mpc_rate_hz",
                format!(
                    "{} Hz must divide the controller's rate_hz = {controller_rate_hz}",
                    self.mpc_rate_hz
                ),
            ));
        }
        if !(self.nn_deadline_ms.is_finite() && self.nn_deadline_ms > 0.0) {
            return Err(InvalidParameter::new(
                "nn_deadline_ms",
                format!("must be > 0 ms, got {}", self.nn_deadline_ms),
            ));
        }
        Ok(())
    }
}

impl Default for LbmpcSection {
    fn default() -> Self {
        Self {
            mpc_rate_hz: 10,
            weights: None,
            nn_deadline_ms: 5.0,
        }
    }
}

/// `[controller]`: the OBC tracking controller.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Controller kind.
    pub kind: ControllerKind,
    /// Pose feedback.
    pub pose_source: PoseSource,
    /// Controller rate, Hz (divides 1000).
    pub rate_hz: u32,
    /// Gains of the NLC (§4.2.2 defaults).
    pub nlc: NlcConfig,
    /// Gains of the passivity-based tracking controller (Exp. 3.6 defaults).
    pub passivity: PassivityTrackingConfig,
    /// Gains of the platform impedance (Exp. 3.1, 3.2).
    pub impedance: PlatformImpedanceConfig,
    /// The profile `kind = "velocity_profile"` plays.
    pub velocity_profile: Option<VelocityProfileConfig>,
    /// Feedback older than this is stale (zero command, fault counted), s.
    pub pose_timeout_s: f64,
    /// Start the reference clock τ only once the steering is consistent
    /// with the first reference (departure from the thesis, see
    /// [`crate::trajectory::ReferenceClock`]). Default on.
    pub pre_steering: bool,
    /// Hold τ while Remark 1 holds the wheels (departure from the thesis).
    /// Default on.
    pub reference_time_scaling: bool,
    /// Slip compensation of the velocity command from `etna/obc/slip`
    /// (Fig. 4.7, Eq. 4.32): off (default), compensate or traction.
    pub slip_compensation: SlipCompensationMode,
    /// Its limits (`[controller.slip]`).
    pub slip: SlipCompensationConfig,
    /// Weights, constraints and terminal cost of the MPC (kinds `mpc`,
    /// `lbmpc_open`, `lbmpc_closed`).
    pub mpc: crate::mpc::MpcConfig,
    /// MPC rate and the DNN term (the same kinds).
    pub lbmpc: LbmpcSection,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Nlc,
            pose_source: PoseSource::GroundTruth,
            rate_hz: 50,
            nlc: NlcConfig::default(),
            passivity: PassivityTrackingConfig::default(),
            impedance: PlatformImpedanceConfig::default(),
            velocity_profile: None,
            pose_timeout_s: 0.2,
            pre_steering: true,
            reference_time_scaling: true,
            slip_compensation: SlipCompensationMode::Off,
            slip: SlipCompensationConfig::default(),
            mpc: crate::mpc::MpcConfig::default(),
            lbmpc: LbmpcSection::default(),
        }
    }
}

impl ControllerSection {
    /// Whether the tracking controller (`lbmpc`) runs the reference clock τ
    /// that the planner then follows: pre-steering or time scaling on, and
    /// a controller that `lbmpc` runs.
    pub fn follows_reference_clock(&self) -> bool {
        (self.pre_steering || self.reference_time_scaling) && !self.kind.in_whole_body_controller()
    }

    /// Checks the gains and the timeout (the rate is checked against the
    /// HAL tick rate by the service).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        self.nlc.validate()?;
        self.passivity.validate()?;
        self.impedance.validate()?;
        if self.kind == ControllerKind::VelocityProfile && self.velocity_profile.is_none() {
            return Err(InvalidParameter::new(
                "kind",
                "`velocity_profile` needs `[controller.velocity_profile] path = \"….csv\"`",
            ));
        }
        self.slip.validate()?;
        self.mpc.validate()?;
        self.lbmpc.validate(self.rate_hz)?;
        if !(self.pose_timeout_s.is_finite() && self.pose_timeout_s > 0.0) {
            return Err(InvalidParameter::new(
                "pose_timeout_s",
                format!("must be > 0 s, got {}", self.pose_timeout_s),
            ));
        }
        Ok(())
    }
}
