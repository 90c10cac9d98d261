//! Scenario metrics computed from recorded or simulated runs.

pub mod tracking;
