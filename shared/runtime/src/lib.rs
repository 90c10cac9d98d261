//! etna-runtime: the bus and node abstraction, the two clocks, the cyclic
//! shells (one per process) with lockstep synchronisation, real-time setup,
//! graceful shutdown and per-loop timing statistics.

pub mod bus;
pub mod cli;
pub mod clock;
pub mod ipc;
pub mod loop_stats;
pub mod node;
pub mod percentile;
pub mod realtime_setup;
pub mod shell;
pub mod shutdown;

pub use bus::{Bus, Outbox, Producer, SampleVisitor, Sequences, Stamp, Topic, TopicSet};
pub use cli::CommonArgs;
pub use clock::{monotonic_ns, ClockMode};
pub use node::{is_due, Node, Side, StepContext};
pub use shell::{exit_code, run_hal, run_node, run_nodes, Exit, HalOptions};
