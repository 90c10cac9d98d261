//! An EtherCAT SubDevice emulator: a line of N emulated ESCs, each with
//! a CiA402 drive behind it, that answers real EtherCAT frames as the ring
//! does (ETG.1000.4 data link layer, ETG.1000.6 application layer).
//!
//! [`Emulator::process`] takes an Ethernet II frame of EtherType 0x88A4
//! and writes the frame that comes back: every datagram passed through
//! SubDevice 0, 1, … in turn, with auto-increment addresses counted up,
//! data read or written, working counters incremented, and the source MAC
//! marked by the first SubDevice (bit 1 of its first byte, as an ESC's
//! port 0 does).
//!
//! - [`frame`]: the frame and datagram codec;
//! - [`esc`]: the ESC memory and register map;
//! - [`al`]: the AL state machine (INIT / PRE-OP / SAFE-OP / OP);
//! - [`sii`]: the SII EEPROM image and its interface;
//! - [`sync_manager`]: SyncManagers, FMMUs and logical addressing;
//! - [`dc`]: the distributed-clock registers;
//! - [`coe`]: the mailbox and its CoE SDO server;
//! - [`drive`]: the CiA402 drive and the axis [`Plant`] behind it;
//! - [`slave`]: one SubDevice, all of the above together.
//!
//! The `ethercat_emulator` process (`hal_ethercat/emulator`) puts hal_sim's
//! simulator behind the drives as their [`Plant`].
//!
//! A process-data cycle runs after every frame that wrote a SubDevice's
//! outputs (SyncManager-2-event synchronisation): each drive in SAFE-OP or
//! OP steps its state machine on the outputs, the plant moves the axes by
//! one bus cycle (the SYNC0 cycle when DC is active, else the configured
//! cycle), and the inputs are refreshed for the next frame — the inputs a
//! frame reads are those of the previous cycle, as on a real bus.
//!
//! Time: by default the emulator's own, stepped by what it answers — a
//! frame takes its round trip (two hops per SubDevice), a process-data
//! cycle ends a bus cycle after the previous one (or with its frame, if
//! that came later) — so that a MainDevice in lockstep with it exchanges
//! once per bus cycle of emulator time. [`Emulator::follow_clock`] puts it
//! on an outside clock instead (the `ethercat_emulator` process: the
//! machine's CLOCK_MONOTONIC, against which the MainDevice's frames come).
//! Each SubDevice's distributed clock runs on that time at its own drift
//! ([`Emulator::set_clock_drift`], none by default; see [`dc`]).

pub mod al;
pub mod coe;
pub mod dc;
pub mod drive;
pub mod esc;
pub mod frame;
pub mod sii;
pub mod slave;
pub mod sync_manager;

pub use al::AlState;
pub use drive::{AxisCommand, AxisFeedback, IntegratingAxes, Plant};
pub use frame::FrameError;
pub use sii::Identity;
pub use slave::Slave;

use crate::bus_config::BusConfig;
use frame::{Cmd, DatagramAt};
use slave::Ctx;

/// Revision number the emulated drives report.
pub const REVISION: u32 = 0x0001_0000;

/// The identities of a bus file's SubDevices in ring order (revision
/// [`REVISION`], serial 1000 + position).
pub fn identities(config: &BusConfig) -> Vec<Identity> {
    let mut s: Vec<_> = config.slave.iter().collect();
    s.sort_by_key(|e| e.position);
    s.iter()
        .map(|e| Identity {
            vendor_id: e.vendor_id,
            product_code: e.product_code,
            revision: REVISION,
            serial: 1000 + u32::from(e.position),
        })
        .collect()
}

/// Counters of what the emulator has seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Frames answered.
    pub frames: u64,
    /// Datagrams answered.
    pub datagrams: u64,
    /// Process-data cycles run.
    pub cycles: u64,
}

/// A line of emulated SubDevices.
pub struct Emulator<P: Plant = IntegratingAxes> {
    slaves: Vec<Slave>,
    plant: P,
    now_ns: u64,
    cycle_ns: u64,
    datagrams: Vec<DatagramAt>,
    scratch: Vec<u8>,
    commands: Vec<AxisCommand>,
    feedback: Vec<AxisFeedback>,
    active: Vec<bool>,
    stats: Stats,
    /// SubDevices the frames reach (a cable pulled after the last).
    reachable: usize,
    /// Time follows an outside clock ([`Emulator::follow_clock`]) instead
    /// of the frames and cycles.
    external_clock: bool,
    /// When the last process-data cycle ended.
    last_cycle_ns: Option<u64>,
}

impl Emulator<IntegratingAxes> {
    /// The bus of `config`, with ideal integrating axes.
    pub fn new(config: &BusConfig) -> Self {
        let ids = identities(config);
        let n = ids.len();
        Self::with_plant(
            &ids,
            u64::from(config.bus.cycle_us) * 1000,
            IntegratingAxes::new(n),
        )
    }
}

impl<P: Plant> Emulator<P> {
    /// SubDevices of `identities` in ring order, a bus cycle of
    /// `cycle_ns` (until SYNC0 sets one), axes moved by `plant`.
    pub fn with_plant(identities: &[Identity], cycle_ns: u64, plant: P) -> Self {
        let n = identities.len();
        let slaves = identities
            .iter()
            .enumerate()
            // Power-up times a few ms apart, as real drives have.
            .map(|(i, id)| Slave::new(*id, i, n, 1_000_000 * (n - i) as u64 + 12_345 * i as u64))
            .collect();
        Self {
            slaves,
            plant,
            now_ns: 100_000_000,
            cycle_ns,
            datagrams: Vec::with_capacity(64),
            scratch: vec![0; 2048],
            commands: vec![AxisCommand::default(); n],
            feedback: vec![AxisFeedback::default(); n],
            active: vec![false; n],
            stats: Stats::default(),
            reachable: n,
            external_clock: false,
            last_cycle_ns: None,
        }
    }

    /// The SubDevices in ring order.
    pub fn slaves(&self) -> &[Slave] {
        &self.slaves
    }

    /// SubDevice `i`.
    pub fn slave(&self, i: usize) -> &Slave {
        &self.slaves[i]
    }

    /// The plant.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The plant, mutable.
    pub fn plant_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// Counters.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Emulator time, ns since its epoch (the MainDevice's clock in
    /// lockstep tests).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Lets `ns` pass (between frames).
    pub fn advance(&mut self, ns: u64) {
        self.now_ns += ns;
    }

    /// Puts the emulator on an outside clock, now at `now_ns` (never
    /// backwards): from then on only this call moves its time, frames and
    /// cycles take none of their own.
    pub fn follow_clock(&mut self, now_ns: u64) {
        self.external_clock = true;
        self.now_ns = self.now_ns.max(now_ns);
    }

    /// From now on SubDevice `slave`'s distributed clock runs `drift_ppb`
    /// fast (negative: slow) against the emulator's time.
    pub fn set_clock_drift(&mut self, slave: usize, drift_ppb: i64) {
        let now = self.now_ns;
        self.slaves[slave].set_clock_drift(now, drift_ppb);
    }

    /// SubDevice `slave`'s DC system time now.
    pub fn system_time(&self, slave: usize) -> u64 {
        self.slaves[slave].system_time(self.now_ns)
    }

    /// Puts drive `slave` into Fault with `error_code` (0x603F) through
    /// the fault reaction (CiA402 transition 13); a fault reset clears it.
    pub fn inject_fault(&mut self, slave: usize, error_code: u16) {
        self.slaves[slave]
            .drive_mut()
            .inject_fault(error_code, false);
    }

    /// As [`Emulator::inject_fault`], but the cause persists until
    /// [`Emulator::clear_fault`].
    pub fn inject_persistent_fault(&mut self, slave: usize, error_code: u16) {
        self.slaves[slave]
            .drive_mut()
            .inject_fault(error_code, true);
    }

    /// Removes a persistent fault's cause.
    pub fn clear_fault(&mut self, slave: usize) {
        self.slaves[slave].drive_mut().clear_fault();
    }

    /// Pulls the cable after the first `n` SubDevices: frames turn back
    /// at SubDevice n − 1 (its port 1 closes, as an ESC's loop-back does),
    /// the rest see nothing and their process-data watchdog drops them to
    /// SAFE-OP with an error (their drives disable). `n` ≥ the ring
    /// restores the cable; the MainDevice must acknowledge and request OP
    /// again.
    pub fn cut_after(&mut self, n: usize) {
        self.reachable = n.min(self.slaves.len());
    }

    /// Answers `frame` into `out` (at least as long); returns the answer's
    /// length. Allocation-free once warm.
    pub fn process(&mut self, frame: &[u8], out: &mut [u8]) -> Result<usize, FrameError> {
        let range = frame::payload_range(frame)?;
        if out.len() < frame.len() {
            return Err(FrameError::OutputTooSmall);
        }
        let out = &mut out[..frame.len()];
        out.copy_from_slice(frame);
        // Port 0 of the first ESC sets the locally-administered bit of
        // the source address (the MainDevice tells its frames apart).
        out[6] |= 0x02;
        self.datagrams.clear();
        let dgs = &mut self.datagrams;
        frame::for_each_datagram(&frame[range.clone()], |d| {
            dgs.push(d);
            Ok(())
        })?;
        let payload = &mut out[range];
        let n = self.slaves.len();
        for i in 0..self.reachable {
            // The frame reaches SubDevice i after i hops.
            let ctx = Ctx {
                now_ns: self.now_ns + dc::HOP_NS * i as u64,
                index: i,
                count: n,
            };
            self.slaves[i].on_frame(&ctx);
            for k in 0..self.datagrams.len() {
                let d = self.datagrams[k];
                Self::datagram(&mut self.slaves[i], &mut self.scratch, payload, &d, &ctx);
            }
        }
        self.stats.frames += 1;
        self.stats.datagrams += self.datagrams.len() as u64;
        if !self.external_clock {
            self.now_ns += 2 * dc::HOP_NS * n as u64;
        }
        if self.slaves.iter().any(Slave::outputs_written) {
            self.cycle();
        }
        Ok(frame.len())
    }

    /// One datagram through one SubDevice (ETG.1000.4 §5.4: addressing,
    /// commands and working-counter rules).
    fn datagram(s: &mut Slave, scratch: &mut [u8], p: &mut [u8], d: &DatagramAt, ctx: &Ctx) {
        let data = d.data()..d.data() + d.len;
        let ado = frame::ado(p, d);
        let adp = frame::adp(p, d);
        let station = s.station_address();
        let (addressed, auto) = match d.cmd {
            Cmd::Aprd | Cmd::Apwr | Cmd::Aprw | Cmd::Armw => (adp == 0, true),
            Cmd::Fprd | Cmd::Fpwr | Cmd::Fprw | Cmd::Frmw => (adp == station, false),
            Cmd::Brd | Cmd::Bwr | Cmd::Brw => (true, true),
            Cmd::Lrd | Cmd::Lwr | Cmd::Lrw => {
                let address = frame::logical(p, d);
                let (r, w) = match d.cmd {
                    Cmd::Lrd => (true, false),
                    Cmd::Lwr => (false, true),
                    _ => (true, true),
                };
                let inc = s.logical(address, &mut p[data], r, w, ctx);
                let inc = match d.cmd {
                    Cmd::Lrw => inc,
                    _ => inc.min(1),
                };
                frame::add_wkc(p, d, inc);
                return;
            }
            Cmd::Nop => return,
        };
        if auto {
            // Every SubDevice counts the position up on the way.
            frame::set_adp(p, d, adp.wrapping_add(1));
        }
        let room = d.len.min(scratch.len());
        let tmp = &mut scratch[..room];
        let wkc = match d.cmd {
            Cmd::Aprd | Cmd::Fprd if addressed => {
                s.read(ado, &mut p[data]);
                1
            }
            Cmd::Brd => {
                s.read(ado, tmp);
                for (b, m) in p[data].iter_mut().zip(tmp.iter()) {
                    *b |= *m;
                }
                1
            }
            Cmd::Apwr | Cmd::Fpwr | Cmd::Bwr if addressed => {
                s.write(ado, &p[data], ctx);
                1
            }
            Cmd::Aprw | Cmd::Fprw | Cmd::Brw if addressed => {
                s.read(ado, tmp);
                s.write(ado, &p[data.clone()], ctx);
                if d.cmd == Cmd::Brw {
                    for (b, m) in p[data].iter_mut().zip(tmp.iter()) {
                        *b |= *m;
                    }
                } else {
                    p[data].copy_from_slice(tmp);
                }
                3
            }
            Cmd::Armw | Cmd::Frmw => {
                if addressed {
                    s.read(ado, &mut p[data]);
                } else {
                    s.write(ado, &p[data], ctx);
                }
                1
            }
            _ => 0,
        };
        frame::add_wkc(p, d, wkc);
    }

    /// One process-data cycle (see the module documentation).
    fn cycle(&mut self) {
        let dt_ns = self
            .slaves
            .iter()
            .find_map(|s| dc::sync0_cycle_ns(s.memory()))
            .unwrap_or(self.cycle_ns);
        for (i, s) in self.slaves.iter_mut().enumerate() {
            if i >= self.reachable {
                // Cut off: its SyncManager watchdog expires.
                s.watchdog_expired();
            }
            match s.cycle_command() {
                Some(c) => {
                    self.commands[i] = c;
                    self.active[i] = true;
                }
                None => {
                    self.commands[i] = AxisCommand::default();
                    self.active[i] = false;
                }
            }
        }
        self.plant
            .step(dt_ns as f64 * 1e-9, &self.commands, &mut self.feedback);
        if !self.external_clock {
            // A bus cycle after the previous one, or with this frame.
            let end = self
                .last_cycle_ns
                .map_or(self.now_ns + dt_ns, |t| t + dt_ns);
            self.now_ns = self.now_ns.max(end);
        }
        self.last_cycle_ns = Some(self.now_ns);
        for (i, s) in self.slaves.iter_mut().enumerate() {
            if self.active[i] {
                s.cycle_answer(&self.feedback[i]);
            }
        }
        self.stats.cycles += 1;
    }
}
