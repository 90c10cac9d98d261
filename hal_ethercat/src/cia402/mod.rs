//! The CiA402 power state machine (IEC 61800-7-201 / CiA 402 part 2, the
//! "drive state machine" of object 0x6040 controlword / 0x6041
//! statusword), as the Elmo drives of the LRU implement it.
//!
//! - [`state`]: the eight states and their statusword patterns;
//! - [`controlword`]: the device-control commands and their bit patterns;
//! - [`sequencer`]: the MainDevice's choice of controlword per cycle;
//! - [`drive_model`]: the drive's transitions, for the SubDevice emulator.

pub mod controlword;
pub mod drive_model;
pub mod sequencer;
pub mod state;

pub use controlword::Command;
pub use drive_model::DriveModel;
pub use sequencer::{DriveSequencer, SequencerOutput, Target};
pub use state::State;
