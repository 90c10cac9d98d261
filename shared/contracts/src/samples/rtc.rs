//! Samples between the whole-body / steering layer and the platform loops (`etna/rtc/*`).

use crate::sample::{RangeCheck, SampleError};
use crate::{sample, N_WHEELS};
use iceoryx2::prelude::ZeroCopySend;

/// Meaning of [`PlatformWrench::kind`].
pub mod wrench_kind {
    /// Body wrench (F_x, F_y, M_z) in the body frame, Eq. (2.18).
    pub const BODY: u32 = 0;
    /// Reduced wrench in the constraint-consistent coordinate ν, Eq. (2.33).
    pub const REDUCED: u32 = 1;
}

sample! {
    /// Commanded platform wrench for the torque interface (§3.1).
    pub struct PlatformWrench = "etna.PlatformWrench", size 72 {
        /// 0 body wrench, 1 reduced wrench.
        kind: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
        /// (F_x, F_y, M_z), or (τ_ν, 0, 0) for the reduced form.
        wrench: [f64; 3] => "N, N, N m",
    }
}

sample! {
    /// Steering reference in the (β, κ) parameterisation, Eq. (2.14).
    pub struct SteeringRef = "etna.SteeringRef", size 80 {
        /// Lateral driving angle β.
        beta: f64 => "rad",
        /// Path curvature κ.
        kappa: f64 => "1/m",
        /// β̇.
        beta_rate: f64 => "rad/s",
        /// κ̇.
        kappa_rate: f64 => "1/(m s)",
        /// Tangential velocity ν (sign gives the travel direction).
        nu: f64 => "m/s",
    }
}

sample! {
    /// Steering loop status: setpoints chosen and whether the measured steering follows them (Remark 1).
    pub struct SteeringStatus = "etna.SteeringStatus", size 120 {
        /// Steering setpoint per wheel after flip selection.
        setpoint: [f64; N_WHEELS] => "rad",
        /// +1, or −1 where the wheel is flipped by π and must roll backwards.
        direction: [f64; N_WHEELS] => "",
        /// Largest |φ_measured − φ_setpoint|.
        max_error: f64 => "rad",
        /// 1 if every wheel is within the consistency tolerance.
        consistent: u32 => "",
        /// 1 while the setpoint is held (body velocity below the singularity threshold).
        holding: u32 => "",
    }
}

impl RangeCheck for PlatformWrench {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.kind > wrench_kind::REDUCED {
            return Err(SampleError {
                type_name: "etna.PlatformWrench",
                field: "kind",
                reason: format!("unknown wrench kind {}", self.kind),
            });
        }
        Ok(())
    }
}
impl RangeCheck for SteeringRef {}
impl RangeCheck for SteeringStatus {}
