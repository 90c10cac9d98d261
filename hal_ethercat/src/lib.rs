//! etna-hal-ethercat: the functional core of the EtherCAT hardware adapter
//! for the LRU's Elmo drives (§2.1.3: EtherCAT at 1 kHz, steering in
//! position mode, wheels in velocity or torque mode).
//!
//! So far it holds:
//! - [`pdo`]: the cyclic process data of one drive in CSP / CSV / CST,
//!   packed as the process image carries it;
//! - [`axis`]: SI at the joint ↔ encoder counts and per mille of the rated
//!   torque at the motor;
//! - [`bus_config`]: the bus file (`config/ethercat/*.toml`), refused at
//!   load with file:line, and checked against the bus scan;
//! - the CiA402 (IEC 61800-7-201) power state machine in both roles
//!   ([`cia402`]):
//! - [`cia402::DriveSequencer`], the MainDevice side: from a drive's
//!   statusword and the wanted target, the controlword of this cycle
//!   (enable, quick stop, disable, fault reset on request);
//! - [`cia402::DriveModel`], the SubDevice side: the state machine a drive
//!   runs on the controlwords it receives, for the emulator.
//!
//! Both are plain values with no IO and no allocation; the bus process
//! (ethercrab, PDO exchange, distributed clocks) is not built yet.

pub mod axis;
pub mod bus_config;
pub mod cia402;
pub mod emulator;
pub mod hardware;
pub mod pdo;
