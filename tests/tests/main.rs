//! The cross-process tests of etna, one module per experiment or concern,
//! built as one test binary (see `autotests` in Cargo.toml): the process
//! graph, the scenarios of the thesis, faults and bad input.

mod arm_experiments;
mod bad_input;
mod crate_graph;
mod curved_start;
mod ethercat_adapter_veth;
mod exp4_1_mpc_vs_nlc;
mod exp4_2_lbmpc;
mod graph_lockstep;
mod hal_ethercat_veth;
mod hw_emulated_mission;
mod lbmpc_graph_lockstep;
mod long_range;
mod nlc_tracking;
mod obc_faults;
mod one_graph_per_prefix;
mod physics_slope_drive;
mod platform_experiments;
mod recorder_full_disk;
mod replay;
mod rogue_publishers;
mod sample_drop;
mod sigint;
mod two_hosts;
mod whole_body_experiments;
