//! The CiA402 drive behind an emulated SubDevice: the power state machine
//! ([`DriveModel`]) run on the controlword of each process-data cycle,
//! the cyclic synchronous modes (CiA402: CSP 8, CSV 9, CST 10) handed to
//! an axis [`Plant`] the caller provides, the TxPDO answered from its
//! feedback, and the object dictionary (CiA 301 communication objects,
//! CiA402 drive objects) its SDO server reads and writes.

use super::coe::{abort, ObjectDictionary};
use super::sii::{Identity, RX_ENTRIES, TX_ENTRIES};
use crate::cia402::{DriveModel, State};
use crate::pdo::{mode, RxPdo, TxPdo};

/// One axis' command of a cycle, in drive units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AxisCommand {
    /// The effective mode of operation (0x6061).
    pub mode: i8,
    /// The drive follows its targets (Operation enabled).
    pub enabled: bool,
    /// The drive brakes to standstill (Quick stop active, fault reaction).
    pub braking: bool,
    /// 0x607A, counts.
    pub target_position: i32,
    /// 0x60FF, counts/s.
    pub target_velocity: i32,
    /// 0x6071, per mille of the rated torque.
    pub target_torque: i16,
}

/// One axis' state after a cycle, in drive units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AxisFeedback {
    /// 0x6064, counts.
    pub position: i32,
    /// 0x606C, counts/s.
    pub velocity: i32,
    /// 0x6077, per mille of the rated torque.
    pub torque: i16,
    /// 0x6078, per mille of the rated current.
    pub current: i16,
}

/// What moves the axes of the emulated drives (later: hal_sim's
/// simulator). Called once per process-data cycle with every drive's
/// command, in ring order.
pub trait Plant {
    /// Advances the axes by `dt_s` under `commands`; writes `feedback`.
    fn step(&mut self, dt_s: f64, commands: &[AxisCommand], feedback: &mut [AxisFeedback]);
}

/// The default plant: ideal axes. CSP follows the target position, CSV
/// integrates the target velocity, CST integrates the torque through a
/// constant gain (counts/s² per per mille); a disabled axis holds (brake),
/// a braking one stops.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegratingAxes {
    position: Vec<f64>,
    velocity: Vec<f64>,
    /// Acceleration per per mille of torque, counts/s².
    pub accel_per_permille: f64,
}

impl IntegratingAxes {
    /// `n` axes at rest at 0.
    pub fn new(n: usize) -> Self {
        Self {
            position: vec![0.0; n],
            velocity: vec![0.0; n],
            accel_per_permille: 100.0,
        }
    }

    /// Position of axis `i`, counts.
    pub fn position(&self, i: usize) -> f64 {
        self.position[i]
    }

    /// Velocity of axis `i`, counts/s.
    pub fn velocity(&self, i: usize) -> f64 {
        self.velocity[i]
    }
}

impl Plant for IntegratingAxes {
    fn step(&mut self, dt_s: f64, commands: &[AxisCommand], feedback: &mut [AxisFeedback]) {
        for (i, (c, f)) in commands.iter().zip(feedback.iter_mut()).enumerate() {
            let (p, v) = (&mut self.position[i], &mut self.velocity[i]);
            let mut torque = 0i16;
            if c.enabled {
                match c.mode {
                    mode::CSP => {
                        let target = f64::from(c.target_position);
                        *v = (target - *p) / dt_s;
                        *p = target;
                    }
                    mode::CSV => {
                        *v = f64::from(c.target_velocity);
                        *p += *v * dt_s;
                    }
                    mode::CST => {
                        torque = c.target_torque;
                        *v += self.accel_per_permille * f64::from(torque) * dt_s;
                        *p += *v * dt_s;
                    }
                    _ => *v = 0.0,
                }
            } else {
                *v = 0.0;
            }
            f.position = p.round() as i32;
            f.velocity = v.round() as i32;
            f.torque = torque;
            f.current = torque;
        }
    }
}

/// One emulated drive.
#[derive(Debug, Clone)]
pub struct Drive {
    identity: Identity,
    model: DriveModel,
    /// 0x6060 as the SDO server last set it (the RxPDO's value wins when
    /// non-zero).
    sdo_mode: i8,
    rx: RxPdo,
    tx: TxPdo,
    /// 0x1C12:0 / 0x1C13:0, PDOs assigned (0 or 1).
    rx_assigned: u8,
    tx_assigned: u8,
}

/// Device type 0x1000: CiA402 (0x0192), servo drive (additional info 2).
pub const DEVICE_TYPE: u32 = 0x0002_0192;
/// 0x6502 supported drive modes: CSP (bit 7), CSV (8), CST (9).
pub const SUPPORTED_MODES: u32 = (1 << 7) | (1 << 8) | (1 << 9);
/// 0x1008 manufacturer device name.
pub const DEVICE_NAME: &str = "etna emulated Elmo drive";

impl Drive {
    /// A drive at power-up; the CiA402 machine initialises for
    /// `init_cycles` and takes `fault_reaction_cycles` to react.
    pub fn new(identity: Identity, init_cycles: u32, fault_reaction_cycles: u32) -> Self {
        Self {
            identity,
            model: DriveModel::new(init_cycles, fault_reaction_cycles),
            sdo_mode: 0,
            rx: RxPdo::default(),
            tx: TxPdo::default(),
            rx_assigned: 1,
            tx_assigned: 1,
        }
    }

    /// The CiA402 state.
    pub fn state(&self) -> State {
        self.model.state()
    }

    /// The pending or last error code (0x603F).
    pub fn error_code(&self) -> u16 {
        self.model.error_code()
    }

    /// The last TxPDO.
    pub fn tx(&self) -> TxPdo {
        self.tx
    }

    /// Bytes the assigned RxPDOs take (0 when unassigned).
    pub fn rx_len(&self) -> usize {
        usize::from(self.rx_assigned) * crate::pdo::RX_SIZE
    }

    /// Bytes the assigned TxPDOs take.
    pub fn tx_len(&self) -> usize {
        usize::from(self.tx_assigned) * crate::pdo::TX_SIZE
    }

    /// Raises a fault with `code` (transition 13); see
    /// [`DriveModel::inject_fault`].
    pub fn inject_fault(&mut self, code: u16, persistent: bool) {
        self.model.inject_fault(code, persistent);
    }

    /// Removes a persistent fault's cause.
    pub fn clear_fault(&mut self) {
        self.model.clear_fault();
    }

    /// The first half of a cycle: reads the outputs (`None`: outputs not
    /// valid, SAFE-OP — the drive sees controlword 0), steps the state
    /// machine, returns the axis command.
    pub fn command(&mut self, outputs: Option<&[u8]>) -> AxisCommand {
        self.rx = match outputs.map(RxPdo::unpack) {
            Some(Ok(rx)) => rx,
            _ => RxPdo {
                mode: self.rx.mode,
                ..RxPdo::default()
            },
        };
        let statusword = self.model.step(self.rx.controlword);
        let mode = if self.rx.mode != 0 {
            self.rx.mode
        } else {
            self.sdo_mode
        };
        let state = self.model.state();
        self.tx.statusword = statusword;
        self.tx.mode = mode;
        self.tx.error_code = self.model.error_code();
        AxisCommand {
            mode,
            enabled: state == State::OperationEnabled,
            braking: matches!(state, State::QuickStopActive | State::FaultReactionActive),
            target_position: self.rx.target_position,
            target_velocity: self.rx.target_velocity,
            target_torque: self.rx.target_torque,
        }
    }

    /// The second half: the plant's feedback into the TxPDO, packed into
    /// `inputs`.
    pub fn answer(&mut self, feedback: &AxisFeedback, inputs: &mut [u8]) {
        self.tx.position = feedback.position;
        self.tx.velocity = feedback.velocity;
        self.tx.torque = feedback.torque;
        self.tx.current = feedback.current;
        // The layout's size is checked at SAFE-OP; a slice of another
        // length (PDOs unassigned) is left alone.
        let _ = self.tx.pack(inputs);
    }
}

fn put(out: &mut [u8], v: &[u8]) -> Result<usize, u32> {
    out.get_mut(..v.len())
        .ok_or(abort::LENGTH)?
        .copy_from_slice(v);
    Ok(v.len())
}

fn mapping(e: (u16, u8, u8)) -> u32 {
    (u32::from(e.0) << 16) | (u32::from(e.1) << 8) | u32::from(e.2)
}

impl ObjectDictionary for Drive {
    fn upload(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, u32> {
        let id = &self.identity;
        let single = |sub: u8| {
            if sub == 0 {
                Ok(())
            } else {
                Err(abort::NO_SUBINDEX)
            }
        };
        match index {
            0x1000 => single(sub).and_then(|_| put(out, &DEVICE_TYPE.to_le_bytes())),
            0x1008 => single(sub).and_then(|_| put(out, DEVICE_NAME.as_bytes())),
            0x1018 => match sub {
                0 => put(out, &[4]),
                1 => put(out, &id.vendor_id.to_le_bytes()),
                2 => put(out, &id.product_code.to_le_bytes()),
                3 => put(out, &id.revision.to_le_bytes()),
                4 => put(out, &id.serial.to_le_bytes()),
                _ => Err(abort::NO_SUBINDEX),
            },
            0x1C12 | 0x1C13 => {
                let (n, pdo) = if index == 0x1C12 {
                    (self.rx_assigned, 0x1600u16)
                } else {
                    (self.tx_assigned, 0x1A00u16)
                };
                match sub {
                    0 => put(out, &[n]),
                    1 => put(out, &pdo.to_le_bytes()),
                    _ => Err(abort::NO_SUBINDEX),
                }
            }
            0x1600 | 0x1A00 => {
                let entries: &[(u16, u8, u8)] = if index == 0x1600 {
                    &RX_ENTRIES
                } else {
                    &TX_ENTRIES
                };
                match sub {
                    0 => put(out, &[entries.len() as u8]),
                    s => match entries.get(usize::from(s) - 1) {
                        Some(&e) => put(out, &mapping(e).to_le_bytes()),
                        None => Err(abort::NO_SUBINDEX),
                    },
                }
            }
            0x603F => single(sub).and_then(|_| put(out, &self.model.error_code().to_le_bytes())),
            0x6040 => single(sub).and_then(|_| put(out, &self.rx.controlword.to_le_bytes())),
            0x6041 => single(sub).and_then(|_| put(out, &self.tx.statusword.to_le_bytes())),
            0x6060 => single(sub).and_then(|_| put(out, &self.sdo_mode.to_le_bytes())),
            0x6061 => single(sub).and_then(|_| put(out, &self.tx.mode.to_le_bytes())),
            0x6064 => single(sub).and_then(|_| put(out, &self.tx.position.to_le_bytes())),
            0x606C => single(sub).and_then(|_| put(out, &self.tx.velocity.to_le_bytes())),
            0x6071 => single(sub).and_then(|_| put(out, &self.rx.target_torque.to_le_bytes())),
            0x6077 => single(sub).and_then(|_| put(out, &self.tx.torque.to_le_bytes())),
            0x6078 => single(sub).and_then(|_| put(out, &self.tx.current.to_le_bytes())),
            0x607A => single(sub).and_then(|_| put(out, &self.rx.target_position.to_le_bytes())),
            0x60FF => single(sub).and_then(|_| put(out, &self.rx.target_velocity.to_le_bytes())),
            0x6502 => single(sub).and_then(|_| put(out, &SUPPORTED_MODES.to_le_bytes())),
            _ => Err(abort::NO_OBJECT),
        }
    }

    fn download(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32> {
        let exact = |n: usize| {
            if data.len() == n {
                Ok(())
            } else {
                Err(abort::LENGTH)
            }
        };
        match (index, sub) {
            (0x6060, 0) => {
                exact(1)?;
                let m = data[0] as i8;
                if ![mode::CSP, mode::CSV, mode::CST].contains(&m) {
                    return Err(abort::RANGE);
                }
                self.sdo_mode = m;
                Ok(())
            }
            (0x1C12 | 0x1C13, 0) => {
                exact(1)?;
                if data[0] > 1 {
                    return Err(abort::RANGE);
                }
                if index == 0x1C12 {
                    self.rx_assigned = data[0];
                } else {
                    self.tx_assigned = data[0];
                }
                Ok(())
            }
            (0x1C12 | 0x1C13, 1) => {
                exact(2)?;
                let want = if index == 0x1C12 { 0x1600 } else { 0x1A00 };
                if u16::from_le_bytes([data[0], data[1]]) == want {
                    Ok(())
                } else {
                    // The mapping is fixed: one PDO per direction.
                    Err(abort::RANGE)
                }
            }
            (
                0x1000 | 0x1008 | 0x1018 | 0x1600 | 0x1A00 | 0x603F | 0x6041 | 0x6061 | 0x6064
                | 0x606C | 0x6077 | 0x6078 | 0x6502,
                _,
            ) => Err(abort::READ_ONLY),
            (0x6040 | 0x607A | 0x60FF | 0x6071, 0) => Err(abort::STATE), // mapped: written by the RxPDO
            _ => {
                let mut probe = [0u8; 64];
                match self.upload(index, sub, &mut probe) {
                    Err(code) => Err(code),
                    Ok(_) => Err(abort::READ_ONLY),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia402::Command;
    use crate::pdo::{RX_SIZE, TX_SIZE};

    fn drive() -> Drive {
        Drive::new(
            Identity {
                vendor_id: 0x9a,
                product_code: 0x30924,
                revision: 1,
                serial: 5,
            },
            0,
            0,
        )
    }

    fn outputs(cw: u16, m: i8, pos: i32, vel: i32, tq: i16) -> [u8; RX_SIZE] {
        let mut b = [0u8; RX_SIZE];
        RxPdo {
            controlword: cw,
            mode: m,
            target_position: pos,
            target_velocity: vel,
            target_torque: tq,
        }
        .pack(&mut b)
        .unwrap();
        b
    }

    #[test]
    fn the_mappings_in_the_dictionary_add_up_to_the_pdo_sizes() {
        let d = drive();
        let mut buf = [0u8; 8];
        for (pdo, size) in [(0x1600u16, RX_SIZE), (0x1A00, TX_SIZE)] {
            d.upload(pdo, 0, &mut buf).unwrap();
            let n = buf[0];
            let bits: u32 = (1..=n)
                .map(|s| {
                    d.upload(pdo, s, &mut buf).unwrap();
                    u32::from(buf[0])
                })
                .sum();
            assert_eq!(bits as usize, 8 * size, "{pdo:#06x}");
        }
        d.upload(0x1018, 2, &mut buf).unwrap();
        assert_eq!(u32::from_le_bytes(buf[..4].try_into().unwrap()), 0x30924);
    }

    #[test]
    fn an_enabled_drive_follows_csv_and_reports_through_its_txpdo() {
        let mut d = drive();
        let mut plant = IntegratingAxes::new(1);
        let mut fb = [AxisFeedback::default()];
        let mut inputs = [0u8; TX_SIZE];
        for c in [
            Command::DisableVoltage,
            Command::Shutdown,
            Command::SwitchOn,
        ] {
            d.command(Some(&outputs(c.controlword(), mode::CSV, 0, 0, 0)));
        }
        for _ in 0..100 {
            let cmd = d.command(Some(&outputs(
                Command::EnableOperation.controlword(),
                mode::CSV,
                0,
                4096,
                0,
            )));
            plant.step(1e-3, &[cmd], &mut fb);
            d.answer(&fb[0], &mut inputs);
        }
        let tx = TxPdo::unpack(&inputs).unwrap();
        assert_eq!(
            State::from_statusword(tx.statusword),
            Some(State::OperationEnabled)
        );
        assert_eq!(tx.mode, mode::CSV);
        assert_eq!(tx.velocity, 4096);
        // 100 cycles at 4096 counts/s for 1 ms each: 409.6 counts.
        assert!(
            (plant.position(0) - 409.6).abs() < 1e-6,
            "{}",
            plant.position(0)
        );
        // Outputs invalid (SAFE-OP): controlword 0, the drive disables.
        let cmd = d.command(None);
        assert!(!cmd.enabled);
        assert_eq!(d.state(), State::SwitchOnDisabled);
    }

    #[test]
    fn sdo_writes_are_checked_against_the_object() {
        let mut d = drive();
        assert_eq!(d.download(0x6060, 0, &[10]), Ok(()));
        assert_eq!(d.download(0x6060, 0, &[3]), Err(abort::RANGE));
        assert_eq!(d.download(0x1018, 1, &[0; 4]), Err(abort::READ_ONLY));
        assert_eq!(
            d.download(0x1C12, 1, &0x1601u16.to_le_bytes()),
            Err(abort::RANGE)
        );
        assert_eq!(d.download(0x1C12, 0, &[0]), Ok(()));
        assert_eq!(d.rx_len(), 0);
        assert_eq!(d.download(0x4000, 0, &[0]), Err(abort::NO_OBJECT));
        let mut buf = [0u8; 64];
        assert_eq!(d.upload(0x1008, 0, &mut buf), Ok(DEVICE_NAME.len()));
        assert_eq!(d.upload(0x6041, 1, &mut buf), Err(abort::NO_SUBINDEX));
    }
}
