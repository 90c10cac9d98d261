//! The cyclic process data of one Elmo drive in its cyclic synchronous
//! modes (CiA402: CSP 8, CSV 9, CST 10), packed little-endian as the
//! EtherCAT process image carries them. One RxPDO (MainDevice → drive) and
//! one TxPDO (drive → MainDevice) per axis, with the objects the adapter
//! uses:
//!
//! | RxPDO | object | bytes |
//! |---|---|---|
//! | controlword | 0x6040 | 0–1 |
//! | modes of operation | 0x6060 | 2 (3 padding) |
//! | target position | 0x607A | 4–7 |
//! | target velocity | 0x60FF | 8–11 |
//! | target torque | 0x6071 | 12–13 (14–15 padding) |
//!
//! | TxPDO | object | bytes |
//! |---|---|---|
//! | statusword | 0x6041 | 0–1 |
//! | modes of operation display | 0x6061 | 2 (3 padding) |
//! | position actual value | 0x6064 | 4–7 |
//! | velocity actual value | 0x606C | 8–11 |
//! | torque actual value | 0x6077 | 12–13 |
//! | current actual value | 0x6078 | 14–15 |
//! | error code | 0x603F | 16–17 |

/// Modes of operation (0x6060) the adapter uses.
pub mod mode {
    /// Cyclic synchronous position (steering).
    pub const CSP: i8 = 8;
    /// Cyclic synchronous velocity (wheels, velocity interface).
    pub const CSV: i8 = 9;
    /// Cyclic synchronous torque (wheels, torque interface).
    pub const CST: i8 = 10;
}

/// Size of one axis' RxPDO, bytes.
pub const RX_SIZE: usize = 16;
/// Size of one axis' TxPDO, bytes.
pub const TX_SIZE: usize = 18;

/// One axis' outputs (MainDevice → drive), in drive units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RxPdo {
    /// 0x6040.
    pub controlword: u16,
    /// 0x6060, see [`mode`].
    pub mode: i8,
    /// 0x607A, encoder counts.
    pub target_position: i32,
    /// 0x60FF, counts/s.
    pub target_velocity: i32,
    /// 0x6071, per mille of the rated torque.
    pub target_torque: i16,
}

/// One axis' inputs (drive → MainDevice), in drive units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TxPdo {
    /// 0x6041.
    pub statusword: u16,
    /// 0x6061.
    pub mode: i8,
    /// 0x6064, counts.
    pub position: i32,
    /// 0x606C, counts/s.
    pub velocity: i32,
    /// 0x6077, per mille of the rated torque.
    pub torque: i16,
    /// 0x6078, per mille of the rated current.
    pub current: i16,
    /// 0x603F.
    pub error_code: u16,
}

/// A process-image slice of the wrong length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrongSize {
    /// Bytes expected.
    pub expected: usize,
    /// Bytes given.
    pub got: usize,
}

impl std::fmt::Display for WrongSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "process data of {} bytes where the mapping has {}",
            self.got, self.expected
        )
    }
}

impl std::error::Error for WrongSize {}

fn check(bytes: &[u8], expected: usize) -> Result<(), WrongSize> {
    if bytes.len() == expected {
        Ok(())
    } else {
        Err(WrongSize {
            expected,
            got: bytes.len(),
        })
    }
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

fn i16_at(b: &[u8], i: usize) -> i16 {
    i16::from_le_bytes([b[i], b[i + 1]])
}

fn i32_at(b: &[u8], i: usize) -> i32 {
    i32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

impl RxPdo {
    /// Writes the PDO into `out` (exactly [`RX_SIZE`] bytes; padding zero).
    pub fn pack(&self, out: &mut [u8]) -> Result<(), WrongSize> {
        check(out, RX_SIZE)?;
        out.fill(0);
        out[0..2].copy_from_slice(&self.controlword.to_le_bytes());
        out[2] = self.mode.to_le_bytes()[0];
        out[4..8].copy_from_slice(&self.target_position.to_le_bytes());
        out[8..12].copy_from_slice(&self.target_velocity.to_le_bytes());
        out[12..14].copy_from_slice(&self.target_torque.to_le_bytes());
        Ok(())
    }

    /// Reads a PDO from `bytes` (the emulator's side).
    pub fn unpack(bytes: &[u8]) -> Result<Self, WrongSize> {
        check(bytes, RX_SIZE)?;
        Ok(Self {
            controlword: u16_at(bytes, 0),
            mode: bytes[2] as i8,
            target_position: i32_at(bytes, 4),
            target_velocity: i32_at(bytes, 8),
            target_torque: i16_at(bytes, 12),
        })
    }
}

impl TxPdo {
    /// Writes the PDO into `out` (the emulator's side; exactly [`TX_SIZE`]).
    pub fn pack(&self, out: &mut [u8]) -> Result<(), WrongSize> {
        check(out, TX_SIZE)?;
        out.fill(0);
        out[0..2].copy_from_slice(&self.statusword.to_le_bytes());
        out[2] = self.mode.to_le_bytes()[0];
        out[4..8].copy_from_slice(&self.position.to_le_bytes());
        out[8..12].copy_from_slice(&self.velocity.to_le_bytes());
        out[12..14].copy_from_slice(&self.torque.to_le_bytes());
        out[14..16].copy_from_slice(&self.current.to_le_bytes());
        out[16..18].copy_from_slice(&self.error_code.to_le_bytes());
        Ok(())
    }

    /// Reads a PDO from `bytes`.
    pub fn unpack(bytes: &[u8]) -> Result<Self, WrongSize> {
        check(bytes, TX_SIZE)?;
        Ok(Self {
            statusword: u16_at(bytes, 0),
            mode: bytes[2] as i8,
            position: i32_at(bytes, 4),
            velocity: i32_at(bytes, 8),
            torque: i16_at(bytes, 12),
            current: i16_at(bytes, 14),
            error_code: u16_at(bytes, 16),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pdos_round_trip_through_their_bytes_at_the_documented_offsets() {
        let rx = RxPdo {
            controlword: 0x000F,
            mode: mode::CST,
            target_position: -123_456,
            target_velocity: 7_654_321,
            target_torque: -250,
        };
        let mut b = [0xAA; RX_SIZE];
        rx.pack(&mut b).unwrap();
        assert_eq!(RxPdo::unpack(&b).unwrap(), rx);
        assert_eq!(&b[0..2], &[0x0F, 0x00]);
        assert_eq!(b[2], 10);
        assert_eq!(b[3], 0, "padding is zero");
        assert_eq!(&b[4..8], &(-123_456i32).to_le_bytes());
        assert_eq!(&b[14..16], &[0, 0]);

        let tx = TxPdo {
            statusword: 0x0237,
            mode: mode::CSV,
            position: i32::MIN,
            velocity: i32::MAX,
            torque: 1000,
            current: -1000,
            error_code: 0x2310,
        };
        let mut b = [0u8; TX_SIZE];
        tx.pack(&mut b).unwrap();
        assert_eq!(TxPdo::unpack(&b).unwrap(), tx);
        assert_eq!(&b[16..18], &[0x10, 0x23]);
    }

    #[test]
    fn a_process_image_of_the_wrong_size_is_refused() {
        let e = RxPdo::unpack(&[0u8; 12]).unwrap_err();
        assert_eq!(
            e,
            WrongSize {
                expected: RX_SIZE,
                got: 12
            }
        );
        assert!(TxPdo::default().pack(&mut [0u8; 20]).is_err());
        assert!(e.to_string().contains("12 bytes"));
    }
}
