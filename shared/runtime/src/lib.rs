//! etna-runtime: the bus and node abstraction, the two clocks, the lockstep
//! tick rules, the process hosts (node hosts and the HAL clock master) and
//! the in-process runner that both apply them, real-time setup, graceful
//! shutdown, per-loop timing statistics and named diagnostics counters.

pub mod bus;
pub mod cli;
pub mod clock;
pub mod counters;
pub mod diagnostics;
pub mod hal_host;
pub mod in_process;
pub mod ipc;
pub mod ipc_files;
pub mod lockstep;
pub mod loop_stats;
pub mod node;
pub mod node_host;
pub mod operator_reset;
pub mod percentile;
pub mod process;
pub mod realtime_setup;
pub mod sample_drop;
pub mod service;
pub mod shutdown;
pub mod watchdog;

pub use bus::{Bus, Outbox, Producer, SampleVisitor, Sequences, Stamp, Topic, TopicSet};
pub use cli::CommonArgs;
pub use clock::{monotonic_ns, ClockMode};
pub use counters::{NamedCounters, MAX_COUNTERS};
pub use hal_host::{run_hal, HalOptions};
pub use in_process::InProcessGraph;
pub use lockstep::is_due;
pub use node::{Node, Side, StepContext};
pub use node_host::{run_node, run_nodes};
pub use process::{exit_code, Exit};
pub use watchdog::Watchdog;
