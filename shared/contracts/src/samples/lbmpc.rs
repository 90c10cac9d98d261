//! Samples of the learning-based MPC (`etna/obc/lbmpc`, `etna/obc/lbmpc_mode`), §4.2.1.
//! The field names are what the recorder writes to the MCAP; etna-train reads them by name.

use crate::sample;
use crate::sample::{RangeCheck, SampleError};
use iceoryx2::prelude::ZeroCopySend;

/// Prediction horizon N of the MPC, §4.2.2.
pub const LBMPC_HORIZON: usize = 10;

/// Meaning of [`LbmpcStatus::mode`] and [`LbmpcModeCmd::mode`].
pub mod lbmpc_mode {
    /// The Kanayama NLC alone, Eq. (4.44).
    pub const NLC: u32 = 0;
    /// NLC plus the linear MPC, Eq. (4.45) with (4.53)–(4.57), NN(Γ_k) = 0.
    pub const MPC: u32 = 1;
    /// MPC with the DNN's predictions logged but not used (Drive 2, Exp. 4.2).
    pub const LBMPC_OPEN: u32 = 2;
    /// MPC with NN(Γ_k) in the prediction model (4.54) (Drive 3, Exp. 4.2).
    pub const LBMPC_CLOSED: u32 = 3;
    /// Largest valid mode.
    pub const MAX: u32 = LBMPC_CLOSED;
}

/// Bits of [`LbmpcStatus::flags`].
pub mod lbmpc_flags {
    /// The QP was infeasible (or did not converge): u_cmd = u_nlc this cycle.
    pub const QP_INFEASIBLE: u32 = 1 << 0;
    /// The DNN answer was late or absent: plain MPC this cycle.
    pub const NN_LATE: u32 = 1 << 1;
    /// Pose feedback or reference stale: zero command this cycle.
    pub const STALE_FEEDBACK: u32 = 1 << 2;
    /// An LB-MPC mode, but fewer than l MPC cycles held for Γ_k (Eq. 4.58):
    /// the DNN was not asked, plain MPC this cycle (the first l − 1 cycles).
    pub const NN_WARMUP: u32 = 1 << 3;
}

sample! {
    /// One MPC cycle of the tracking controller: the error, both inputs of
    /// (4.45), the reference velocities, telemetry, the nominal prediction
    /// and the DNN offset, i.e. every feature of γ_k (4.59) and the data of
    /// the training target E_i = ξ̃_{k+i} − ξ̂_{k+i|k}.
    pub struct LbmpcStatus = "etna.LbmpcStatus", size 792 {
        /// 0 nlc, 1 mpc, 2 lbmpc_open, 3 lbmpc_closed ([`lbmpc_mode`]).
        mode: u32 => "",
        /// [`lbmpc_flags`] bits of this cycle.
        flags: u32 => "",
        /// ᵇξ̃_k = (ᵇx̃, ᵇỹ, θ̃), Eq. (4.34).
        error: [f64; 3] => "m, m, rad",
        /// u_nlc = (v_x, ω), Eq. (4.44).
        u_nlc: [f64; 2] => "m/s, rad/s",
        /// u_mpc = (v_x, ω), Eq. (4.45); zero when the MPC did not act.
        u_mpc: [f64; 2] => "m/s, rad/s",
        /// (v_x,des, ω_des) at j = k … k+N−1, step-major pairs.
        v_des: [f64; 2 * LBMPC_HORIZON] => "m/s, rad/s",
        /// Telemetry π_k = (pitch θ, roll φ, ρ₁, ρ₂), Eq. (4.59).
        telemetry: [f64; 4] => "rad",
        /// Nominal predicted errors ξ̂_{k+1..k+N} (without the NN offset), step-major.
        predicted: [f64; 3 * LBMPC_HORIZON] => "m, m, rad",
        /// NN(Γ_k) as used or logged this cycle, step-major; zeros when none.
        nn_offset: [f64; 3 * LBMPC_HORIZON] => "m, m, rad",
        /// Iterations of the QP solver.
        qp_iterations: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
        /// Wall-clock time of the MPC solve (diagnostic only, zero in lockstep runs).
        solve_time_us: f64 => "us",
    }
}

sample! {
    /// Run-time switch of the tracking controller's mode ([`lbmpc_mode`]).
    pub struct LbmpcModeCmd = "etna.LbmpcModeCmd", size 48 {
        /// Requested mode, 0…3.
        mode: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
    }
}

fn mode_in_range(type_name: &'static str, mode: u32) -> Result<(), SampleError> {
    if mode > lbmpc_mode::MAX {
        return Err(SampleError {
            type_name,
            field: "mode",
            reason: format!("mode {mode} is not 0 (nlc) … 3 (lbmpc_closed)"),
        });
    }
    Ok(())
}

impl RangeCheck for LbmpcStatus {
    fn check_ranges(&self) -> Result<(), SampleError> {
        mode_in_range("etna.LbmpcStatus", self.mode)
    }
}

impl RangeCheck for LbmpcModeCmd {
    fn check_ranges(&self) -> Result<(), SampleError> {
        mode_in_range("etna.LbmpcModeCmd", self.mode)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Sample;

    #[test]
    fn a_mode_outside_0_to_3_is_refused() {
        let mut c = LbmpcModeCmd::zeroed();
        c.header.flags = crate::flags::VALID;
        c.mode = lbmpc_mode::LBMPC_CLOSED;
        assert!(c.check_ranges().is_ok());
        c.mode = 4;
        let e = c.check_ranges().unwrap_err();
        assert_eq!(e.field, "mode");
    }

    #[test]
    fn json_carries_the_names_etna_train_reads() {
        let s = LbmpcStatus::zeroed().to_json();
        for key in [
            "\"mode\"",
            "\"flags\"",
            "\"error\"",
            "\"u_nlc\"",
            "\"u_mpc\"",
            "\"v_des\"",
            "\"telemetry\"",
            "\"predicted\"",
            "\"nn_offset\"",
            "\"qp_iterations\"",
            "\"solve_time_us\"",
        ] {
            assert!(s.contains(key), "{key} missing in {s}");
        }
    }
}
