//! etna-deploy: starts, watches and stops the etna process graph, measures
//! the machine floor with cyclictest beside it, and runs scenarios in one
//! process (`sim`). Evaluation of the runs is `etna_evaluation`.
//!
//! - [`graph`]: the graph file (schema, validation with file:line, start order);
//! - [`supervisor`]: the run itself ([`supervisor::run`] → [`supervisor::RunOutcome`]);
//! - [`cyclictest`]: the machine floor ([`cyclictest::MachineFloor`]);
//! - [`iceoryx`]: dead-node cleanup and service probes;
//! - [`running_graph`]: one graph per iceoryx2 prefix;
//! - [`replay`]: re-running nodes on a recording, compared with it;
//! - [`sweep`]: scenarios that differ in a gain, run and compared;
//! - [`cli`]: the command line.

pub mod cli;
pub mod cyclictest;
pub mod diag_watch;
pub mod graph;
pub mod iceoryx;
pub mod progress;
pub mod replay;
pub mod run_report;
pub mod running_graph;
pub mod set_command;
pub mod sim;
pub mod supervisor;
pub mod sweep;
