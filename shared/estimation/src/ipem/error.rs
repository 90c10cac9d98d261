//! Why a calibration campaign is refused.

use std::fmt;

/// A refused campaign, drive or option.
#[derive(Debug, Clone, PartialEq)]
pub enum IpemError {
    /// An option is out of range.
    Options(String),
    /// The campaign has fewer endpoint constraints (3 per drive) than parameters.
    TooFewConstraints {
        /// Drives in the campaign.
        drives: usize,
    },
    /// A drive's samples, endpoints, noise or weight are unusable.
    InvalidDrive {
        /// "drive `name` (source)".
        drive: String,
        /// What is wrong.
        reason: String,
    },
    /// A drive ends where it started (footnote 3).
    LoopClosure {
        /// "drive `name` (source)".
        drive: String,
        /// Measured start–end distance, m.
        displacement_m: f64,
        /// Odometry path length, m.
        path_length_m: f64,
        /// The threshold ratio of [`crate::ipem::IpemOptions::min_displacement_ratio`].
        min_ratio: f64,
    },
    /// The stacked Jacobian of (4.17) does not have full column rank: some
    /// parameters (or combinations) are not observable from these drives.
    RankDeficient {
        /// Numerical rank of the stacked, column-scaled Jacobian.
        rank: usize,
        /// Indices (0 = p1) of the parameters involved in the unobservable directions.
        unobservable: Vec<usize>,
    },
    /// The iteration produced a non-finite value (diverged).
    Diverged {
        /// Iteration (1-based) at which it happened.
        iteration: usize,
    },
}

/// What kind of drive excites each parameter, for the rank message.
const EXCITATION_HINTS: [&str; 6] = [
    "drives uphill and downhill (longitudinal slope)",
    "drives on level ground and on slopes (rolling resistance, separable from p1 only with varied slopes)",
    "drives with lateral inclination, e.g. crab-like drives across the slope",
    "car-like drives across the slope (lateral inclination)",
    "drives with different lateral inclinations (separates p5 from p4)",
    "drives with turns (yaw rate ω ≠ 0)",
];

impl fmt::Display for IpemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use etna_model::slip::{N_SLIP_PARAMS, PARAMETER_MEANINGS, PARAMETER_NAMES};
        match self {
            Self::Options(m) => write!(f, "IPEM options: {m}"),
            Self::TooFewConstraints { drives } => write!(
                f,
                "the campaign has {drives} drive(s) = {} endpoint constraints (x, y, θ per drive), \
                 fewer than the {N_SLIP_PARAMS} slip parameters; at least {} drives are needed \
                 (the thesis uses 19, §4.1.3)",
                3 * drives,
                N_SLIP_PARAMS.div_ceil(3)
            ),
            Self::InvalidDrive { drive, reason } => write!(f, "{drive}: {reason}"),
            Self::LoopClosure {
                drive,
                displacement_m,
                path_length_m,
                min_ratio,
            } => write!(
                f,
                "{drive} closes a loop: the measured start and end are {displacement_m:.3} m apart \
                 after {path_length_m:.3} m of odometry path, less than {:.0} % of it; the scaling \
                 of such a trajectory is undefined (thesis §4.1.3, footnote 3) — drop it or \
                 measure an intermediate point",
                100.0 * min_ratio
            ),
            Self::RankDeficient { rank, unobservable } => {
                write!(
                    f,
                    "the stacked parameter Jacobian of the campaign has rank {rank} < {N_SLIP_PARAMS}: "
                )?;
                let names: Vec<String> = unobservable
                    .iter()
                    .map(|&j| format!("{} ({})", PARAMETER_NAMES[j], PARAMETER_MEANINGS[j]))
                    .collect();
                write!(
                    f,
                    "not observable from these drives: {}; add ",
                    names.join(", ")
                )?;
                let hints: Vec<&str> = unobservable.iter().map(|&j| EXCITATION_HINTS[j]).collect();
                write!(f, "{}", hints.join("; "))
            }
            Self::Diverged { iteration } => write!(
                f,
                "the IPEM iteration diverged at iteration {iteration} (non-finite parameters or poses)"
            ),
        }
    }
}

impl std::error::Error for IpemError {}
