//! Passivity-based tracking control of the platform subsystem, §3.3.1 and
//! §3.3.4 (Exp. 3.6).
//!
//! For the platform alone q = ξ = (x, y, θ), n = 3, r = 2 and the
//! constraint-consistent velocity is the scalar ν of Eq. (2.14), so
//! S(q, φ) = R_z(θ) Σ(φ) with Σ = (cos β, sin β, κ)ᵀ (2.31).
//!
//! * [`kinematic_stability`]: the analytic solution (3.83)–(3.85) of the
//!   kinematic stability condition (3.36), with the rates of ν_ref, β_ref,
//!   κ_ref that the torque law and the steering loop need;
//! * [`reduced_platform_dynamics`]: M(φ) and C(φ, φ̇) of (2.33) for the
//!   platform;
//! * [`torque_law`]: the control law (3.35) and the storage function (3.40);
//! * [`reference_motion`]: ξ_des with its first two derivatives;
//! * [`config`]: gains (Exp. 3.6 defaults).
//!
//! The velocity-interface variant (Assumption 7, Eq. 3.54) uses only the
//! kinematic part: v_plf,ref = Σ(φ_ref) ν_ref goes to the wheel velocity
//! interface ([`KinematicReference::body_velocity`]).

pub mod config;
pub mod kinematic_stability;
pub mod reduced_platform_dynamics;
pub mod reference_motion;
pub mod torque_law;

pub use config::PassivityTrackingConfig;
pub use kinematic_stability::{KinematicReference, KinematicStability};
pub use reduced_platform_dynamics::ReducedPlatformDynamics;
pub use reference_motion::ReferenceMotion;
pub use torque_law::{PassivityTorqueOutput, PlatformPassivityController, TrackingFeedback};
