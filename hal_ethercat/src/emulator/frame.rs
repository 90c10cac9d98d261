//! The EtherCAT frame and its datagrams as they travel the ring
//! (ETG.1000.4 §5.3–5.4): an Ethernet II frame of EtherType 0x88A4, a
//! 2-byte EtherCAT header (length 11 bits, type 4 bits, 1 = DLPDUs), then
//! datagrams of a 10-byte header, data and a 2-byte working counter.

/// EtherType of EtherCAT (ETG.1000.4 §5.3.1).
pub const ETHERTYPE: u16 = 0x88A4;
/// Ethernet II header: destination, source, EtherType.
pub const ETHERNET_HEADER: usize = 14;
/// The EtherCAT frame header (ETG.1000.4 Table 1).
pub const ECAT_HEADER: usize = 2;
/// A datagram's header (ETG.1000.4 Table 2).
pub const DATAGRAM_HEADER: usize = 10;
/// A datagram's working counter.
pub const WKC: usize = 2;

/// Datagram commands (ETG.1000.4 Table 3, "CMD").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cmd {
    /// No operation.
    Nop,
    /// Auto-increment physical read.
    Aprd,
    /// Auto-increment physical write.
    Apwr,
    /// Auto-increment physical read-write.
    Aprw,
    /// Configured-address physical read.
    Fprd,
    /// Configured-address physical write.
    Fpwr,
    /// Configured-address physical read-write.
    Fprw,
    /// Broadcast read.
    Brd,
    /// Broadcast write.
    Bwr,
    /// Broadcast read-write.
    Brw,
    /// Logical read.
    Lrd,
    /// Logical write.
    Lwr,
    /// Logical read-write.
    Lrw,
    /// Auto-increment read, multiple write.
    Armw,
    /// Configured-address read, multiple write.
    Frmw,
}

impl Cmd {
    /// Decodes the command byte; `None` for a reserved code.
    pub fn from_byte(b: u8) -> Option<Cmd> {
        Some(match b {
            0 => Cmd::Nop,
            1 => Cmd::Aprd,
            2 => Cmd::Apwr,
            3 => Cmd::Aprw,
            4 => Cmd::Fprd,
            5 => Cmd::Fpwr,
            6 => Cmd::Fprw,
            7 => Cmd::Brd,
            8 => Cmd::Bwr,
            9 => Cmd::Brw,
            10 => Cmd::Lrd,
            11 => Cmd::Lwr,
            12 => Cmd::Lrw,
            13 => Cmd::Armw,
            14 => Cmd::Frmw,
            _ => return None,
        })
    }

    /// The command byte.
    pub fn byte(self) -> u8 {
        match self {
            Cmd::Nop => 0,
            Cmd::Aprd => 1,
            Cmd::Apwr => 2,
            Cmd::Aprw => 3,
            Cmd::Fprd => 4,
            Cmd::Fpwr => 5,
            Cmd::Fprw => 6,
            Cmd::Brd => 7,
            Cmd::Bwr => 8,
            Cmd::Brw => 9,
            Cmd::Lrd => 10,
            Cmd::Lwr => 11,
            Cmd::Lrw => 12,
            Cmd::Armw => 13,
            Cmd::Frmw => 14,
        }
    }
}

/// A frame the emulator cannot answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// Shorter than its headers say.
    Truncated,
    /// Not EtherType 0x88A4.
    NotEthercat(u16),
    /// EtherCAT header type other than 1 (DLPDUs).
    UnsupportedType(u8),
    /// A reserved command code.
    UnknownCommand(u8),
    /// The answer does not fit the caller's buffer.
    OutputTooSmall,
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Truncated => write!(f, "frame shorter than its headers say"),
            FrameError::NotEthercat(t) => write!(f, "EtherType {t:#06x} is not EtherCAT"),
            FrameError::UnsupportedType(t) => write!(f, "EtherCAT frame type {t} (only 1, DLPDU)"),
            FrameError::UnknownCommand(c) => write!(f, "reserved datagram command {c}"),
            FrameError::OutputTooSmall => write!(f, "answer does not fit the output buffer"),
        }
    }
}

impl std::error::Error for FrameError {}

/// Where one datagram sits in the frame (offsets into the EtherCAT
/// payload, i.e. after the EtherCAT header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DatagramAt {
    /// Offset of the header.
    pub header: usize,
    /// Command.
    pub cmd: Cmd,
    /// Data length, bytes.
    pub len: usize,
}

impl DatagramAt {
    /// Offset of the data.
    pub fn data(&self) -> usize {
        self.header + DATAGRAM_HEADER
    }
    /// Offset of the working counter.
    pub fn wkc(&self) -> usize {
        self.data() + self.len
    }
}

/// Checks the Ethernet and EtherCAT headers; returns the range of the
/// datagrams in `frame`.
pub fn payload_range(frame: &[u8]) -> Result<std::ops::Range<usize>, FrameError> {
    if frame.len() < ETHERNET_HEADER + ECAT_HEADER {
        return Err(FrameError::Truncated);
    }
    let ethertype = u16::from_be_bytes([frame[12], frame[13]]);
    if ethertype != ETHERTYPE {
        return Err(FrameError::NotEthercat(ethertype));
    }
    let h = u16::from_le_bytes([frame[14], frame[15]]);
    let len = usize::from(h & 0x07FF);
    let kind = (h >> 12) as u8;
    if kind != 1 {
        return Err(FrameError::UnsupportedType(kind));
    }
    let start = ETHERNET_HEADER + ECAT_HEADER;
    if frame.len() < start + len {
        return Err(FrameError::Truncated);
    }
    Ok(start..start + len)
}

/// Visits the datagrams of an EtherCAT payload in order, following the
/// "more datagrams follow" bit (bit 15 of the length field).
pub fn for_each_datagram(
    payload: &[u8],
    mut visit: impl FnMut(DatagramAt) -> Result<(), FrameError>,
) -> Result<(), FrameError> {
    let mut at = 0;
    loop {
        if payload.len() < at + DATAGRAM_HEADER {
            return Err(FrameError::Truncated);
        }
        let cmd = Cmd::from_byte(payload[at]).ok_or(FrameError::UnknownCommand(payload[at]))?;
        let lf = u16::from_le_bytes([payload[at + 6], payload[at + 7]]);
        let len = usize::from(lf & 0x07FF);
        let more = lf & 0x8000 != 0;
        let d = DatagramAt {
            header: at,
            cmd,
            len,
        };
        if payload.len() < d.wkc() + WKC {
            return Err(FrameError::Truncated);
        }
        visit(d)?;
        at = d.wkc() + WKC;
        if !more {
            return Ok(());
        }
    }
}

/// Address field of a datagram header: ADP (position or station address)
/// in bytes 2–3 and ADO (register offset) in bytes 4–5, or one 32-bit
/// logical address in bytes 2–5 (ETG.1000.4 Table 2).
pub fn adp(payload: &[u8], d: &DatagramAt) -> u16 {
    u16::from_le_bytes([payload[d.header + 2], payload[d.header + 3]])
}

/// Sets ADP (auto-increment: every SubDevice increments it on the way).
pub fn set_adp(payload: &mut [u8], d: &DatagramAt, v: u16) {
    payload[d.header + 2..d.header + 4].copy_from_slice(&v.to_le_bytes());
}

/// ADO, the physical register offset.
pub fn ado(payload: &[u8], d: &DatagramAt) -> u16 {
    u16::from_le_bytes([payload[d.header + 4], payload[d.header + 5]])
}

/// The 32-bit logical address of LRD/LWR/LRW.
pub fn logical(payload: &[u8], d: &DatagramAt) -> u32 {
    u32::from_le_bytes([
        payload[d.header + 2],
        payload[d.header + 3],
        payload[d.header + 4],
        payload[d.header + 5],
    ])
}

/// The working counter.
pub fn wkc(payload: &[u8], d: &DatagramAt) -> u16 {
    u16::from_le_bytes([payload[d.wkc()], payload[d.wkc() + 1]])
}

/// Adds to the working counter.
pub fn add_wkc(payload: &mut [u8], d: &DatagramAt, n: u16) {
    let w = wkc(payload, d).wrapping_add(n);
    payload[d.wkc()..d.wkc() + 2].copy_from_slice(&w.to_le_bytes());
}

/// Builds a frame of one datagram (for tests and tools): broadcast
/// destination, `src` as source.
pub fn build_single(cmd: Cmd, address: u32, data: &[u8], src: [u8; 6]) -> Vec<u8> {
    let mut f =
        Vec::with_capacity(ETHERNET_HEADER + ECAT_HEADER + DATAGRAM_HEADER + data.len() + WKC);
    f.extend_from_slice(&[0xFF; 6]);
    f.extend_from_slice(&src);
    f.extend_from_slice(&ETHERTYPE.to_be_bytes());
    let len = (DATAGRAM_HEADER + data.len() + WKC) as u16;
    f.extend_from_slice(&(len | 0x1000).to_le_bytes());
    f.push(cmd.byte());
    f.push(0); // index
    f.extend_from_slice(&address.to_le_bytes());
    f.extend_from_slice(&(data.len() as u16).to_le_bytes());
    f.extend_from_slice(&[0, 0]); // IRQ
    f.extend_from_slice(data);
    f.extend_from_slice(&[0, 0]);
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_built_frame_parses_back_to_its_datagram() {
        let f = build_single(Cmd::Fprd, 0x0130_0010, &[0, 0], [0x10; 6]);
        let r = payload_range(&f).unwrap();
        let p = &f[r];
        let mut seen = vec![];
        for_each_datagram(p, |d| {
            seen.push((d.cmd, adp(p, &d), ado(p, &d), d.len, wkc(p, &d)));
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, vec![(Cmd::Fprd, 0x0010, 0x0130, 2, 0)]);
    }

    #[test]
    fn malformed_frames_are_refused() {
        let mut f = build_single(Cmd::Brd, 0, &[0], [0x10; 6]);
        assert_eq!(payload_range(&f[..10]), Err(FrameError::Truncated));
        f[12] = 0x08;
        f[13] = 0x00;
        assert_eq!(payload_range(&f), Err(FrameError::NotEthercat(0x0800)));
        let mut g = build_single(Cmd::Brd, 0, &[0], [0x10; 6]);
        g[16] = 0x55;
        let r = payload_range(&g).unwrap();
        assert_eq!(
            for_each_datagram(&g[r], |_| Ok(())),
            Err(FrameError::UnknownCommand(0x55))
        );
    }
}
