//! Sample types, grouped by the side that publishes them.

pub mod diag;
pub mod estimation;
pub mod hal;
pub mod lbmpc;
pub mod nn;
pub mod obc;
pub mod rtc;
