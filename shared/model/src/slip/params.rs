//! The slip parameters p = (p1 … p6) of Eq. (4.2) and their calibrated values
//! from Table 4.1.

use serde::{Deserialize, Serialize};

/// Number of slip parameters n_p of the six-parameter model (4.2).
pub const N_SLIP_PARAMS: usize = 6;

/// Table 4.1: p1, p2, p3 (–), p4, p5 (rad/m), p6 (–).
pub const TABLE_4_1: [f64; N_SLIP_PARAMS] = [0.6367, 0.1089, 0.2465, -0.0076, 0.0061, 0.0733];

/// Names of the parameters, for messages and tables.
pub const PARAMETER_NAMES: [&str; N_SLIP_PARAMS] = ["p1", "p2", "p3", "p4", "p5", "p6"];

/// What each parameter models (§4.1.1), for messages about observability.
pub const PARAMETER_MEANINGS: [&str; N_SLIP_PARAMS] = [
    "slope-dependent longitudinal slip",
    "rolling resistance",
    "slope-dependent lateral slip",
    "over-/understeering",
    "wheel asymmetry",
    "skidding",
];

/// The parameters of the body-slip model (4.2): p1, p2, p3 (–), p4, p5
/// (rad/m), p6 (–).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodySlipParams {
    /// (p1 … p6).
    pub p: [f64; N_SLIP_PARAMS],
}

impl BodySlipParams {
    /// Table 4.1, calibrated on Mt. Etna.
    pub const TABLE_4_1: Self = Self { p: TABLE_4_1 };
    /// No slip: the corrected odometry equals the measured one.
    pub const ZERO: Self = Self {
        p: [0.0; N_SLIP_PARAMS],
    };

    /// From the six values.
    pub const fn new(p: [f64; N_SLIP_PARAMS]) -> Self {
        Self { p }
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.p.iter().all(|x| x.is_finite())
    }
}

impl Default for BodySlipParams {
    /// Table 4.1.
    fn default() -> Self {
        Self::TABLE_4_1
    }
}

impl From<[f64; N_SLIP_PARAMS]> for BodySlipParams {
    fn from(p: [f64; N_SLIP_PARAMS]) -> Self {
        Self { p }
    }
}
