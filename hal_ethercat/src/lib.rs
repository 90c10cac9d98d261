//! etna-hal-ethercat: the EtherCAT hardware adapter for the LRU's Elmo
//! drives (§2.1.3: EtherCAT at 1 kHz, steering in position mode, wheels in
//! velocity or torque mode), and an EtherCAT SubDevice emulator to run it
//! against.
//!
//! It holds:
//! - [`pdo`]: the cyclic process data of one drive in CSP / CSV / CST,
//!   packed as the process image carries it;
//! - [`axis`]: SI at the joint ↔ encoder counts and per mille of the rated
//!   torque at the motor;
//! - [`bus_config`]: the bus file (`config/ethercat/*.toml`), refused at
//!   load with file:line, and checked against the bus scan (count,
//!   identity, process-data sizes; errors name the slave);
//! - the CiA402 (IEC 61800-7-201) power state machine in both roles
//!   ([`cia402`]): [`cia402::DriveSequencer`], the MainDevice side (the
//!   controlword of each cycle: enable, quick stop, disable, fault reset
//!   on request), and [`cia402::DriveModel`], the drive side;
//! - [`emulator`]: a frame-level EtherCAT SubDevice emulator — Ethernet
//!   frames of EtherType 0x88A4 in, the ring's answer out: every datagram
//!   command (APxx, FPxx, Bxx, Lxx, ARMW, FRMW) with auto-increment
//!   addressing and the working-counter rules (ETG.1000.4), per SubDevice
//!   the ESC registers and process RAM, the AL state machine with its
//!   status codes (ETG.1000.6), the SII EEPROM built from the bus file's
//!   identities (ETG.2010), SyncManagers and FMMUs with logical
//!   addressing, distributed clocks that drift, with their time control
//!   loop and the registers ethercrab's setup and SYNC0 use, a CoE
//!   SDO server (expedited and normal upload / download) and, behind each
//!   SubDevice, a CiA402 drive whose axis a caller-provided
//!   [`emulator::Plant`] moves (ideal integrating axes by default), with
//!   fault injection;
//! - [`hardware`]: [`hardware::EtherCatHardware`], etna's HAL `Hardware`
//!   over the `ethercrab` MainDevice (configure = scan + bus check before
//!   OP, activate = every drive to Operation enabled, one PDO exchange
//!   with the reference clock's time handed round per tick, quick stop on
//!   error, fault reset on command), [`dc_phase`]: SYNC0 locked to the
//!   HAL's tick through the reference clock, and the in-process
//!   [`hardware::EmulatedBus`] transport that carries its frames through
//!   the emulator by ethercrab's PDU hooks.
//!
//! - [`raw_socket`]: a Linux packet socket on one interface and
//!   [`raw_socket::RawSocketBus`], the adapter's transport over it (the
//!   robot's NIC, or a veth end with `ethercat_emulator`, the emulator as a
//!   process with fault injection on stdin, on the other).
//!
//! - [`sensor_link`]: the sensors off the bus (IMU, VO, ground truth) on
//!   `etna/sensors/*`, published by their drivers (or the emulator
//!   process) and taken into the HAL's measurements of each tick.
//!
//! The `ethercat_emulator` process (`hal_ethercat/emulator`) moves the
//! emulated axes by hal_sim's simulator; `deploy/graphs/hw_emulated.toml`
//! runs the default mission through it, `deploy/graphs/hw.toml` on the
//! robot.

pub mod axis;
pub mod bus_config;
pub mod cia402;
pub mod dc_phase;
pub mod emulator;
pub mod hardware;
pub mod pdo;
pub mod raw_socket;
pub mod sensor_link;
pub mod veth_ring;
