//! SyncManagers (0x0800 + 8 n, ETG.1000.4 §6.7, Table 58) and FMMUs
//! (0x0600 + 16 n, ETG.1000.4 §6.6, Table 56) as the MainDevice writes
//! them, and the logical → physical mapping LRD / LWR / LRW go through.

use super::esc::{reg, EscMemory, FMMUS};

/// One SyncManager's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncManager {
    /// Physical start address.
    pub start: u16,
    /// Length, bytes.
    pub length: u16,
    /// Control byte (bits 0–1 mode: 0 buffered, 2 mailbox; bits 2–3
    /// direction: 0 read by the MainDevice, 1 written by it).
    pub control: u8,
    /// Activate bit 0.
    pub enabled: bool,
}

impl SyncManager {
    /// SyncManager `n` as its registers hold it.
    pub fn read(mem: &EscMemory, n: usize) -> Self {
        let base = reg::SM0 + 8 * n as u16;
        Self {
            start: mem.u16(base),
            length: mem.u16(base + 2),
            control: mem.byte(base + 4),
            enabled: mem.byte(base + 6) & 0x01 != 0,
        }
    }

    /// Whether it is enabled on `start` with `length` and the control
    /// byte's mode and direction bits (0–3) as `control`.
    pub fn is(&self, start: u16, length: u16, control: u8) -> bool {
        self.enabled
            && self.start == start
            && self.length == length
            && self.control & 0x0F == control & 0x0F
    }

    /// Whether the physical byte `addr` lies in its buffer.
    pub fn contains(&self, addr: u16) -> bool {
        self.enabled
            && addr >= self.start
            && u32::from(addr) < u32::from(self.start) + u32::from(self.length)
    }

    /// The last byte of the buffer (accessing it completes a mailbox
    /// write or read, ETG.1000.4 §6.7.2).
    pub fn last(&self) -> u16 {
        self.start + self.length.saturating_sub(1)
    }
}

/// One FMMU's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fmmu {
    /// Logical start address.
    pub logical: u32,
    /// Length, bytes.
    pub length: u16,
    /// Physical start address.
    pub physical: u16,
    /// Type bit 0: the MainDevice reads through it.
    pub read: bool,
    /// Type bit 1: the MainDevice writes through it.
    pub write: bool,
    /// Activate bit 0.
    pub enabled: bool,
}

impl Fmmu {
    /// FMMU `n` as its registers hold it.
    pub fn read_from(mem: &EscMemory, n: usize) -> Self {
        let base = reg::FMMU0 + 16 * n as u16;
        let ty = mem.byte(base + 11);
        Self {
            logical: mem.u32(base),
            length: mem.u16(base + 4),
            physical: mem.u16(base + 8),
            read: ty & 0x01 != 0,
            write: ty & 0x02 != 0,
            enabled: mem.byte(base + 12) & 0x01 != 0,
        }
    }

    /// The overlap of a logical datagram at `address` of `len` bytes with
    /// this FMMU: (offset in the datagram, physical address, bytes).
    pub fn overlap(&self, address: u32, len: usize) -> Option<(usize, u16, usize)> {
        if !self.enabled || self.length == 0 {
            return None;
        }
        let (a0, a1) = (u64::from(address), u64::from(address) + len as u64);
        let (f0, f1) = (
            u64::from(self.logical),
            u64::from(self.logical) + u64::from(self.length),
        );
        let (s, e) = (a0.max(f0), a1.min(f1));
        if s >= e {
            return None;
        }
        Some((
            (s - a0) as usize,
            self.physical + (s - f0) as u16,
            (e - s) as usize,
        ))
    }
}

/// The enabled FMMUs of an ESC.
pub fn fmmus(mem: &EscMemory) -> impl Iterator<Item = Fmmu> + '_ {
    (0..FMMUS)
        .map(|n| Fmmu::read_from(mem, n))
        .filter(|f| f.enabled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_fmmu_maps_the_overlapping_part_of_a_logical_datagram() {
        let f = Fmmu {
            logical: 0x100,
            length: 16,
            physical: 0x1100,
            read: false,
            write: true,
            enabled: true,
        };
        assert_eq!(f.overlap(0x100, 16), Some((0, 0x1100, 16)));
        assert_eq!(f.overlap(0xF8, 16), Some((8, 0x1100, 8)));
        assert_eq!(f.overlap(0x108, 100), Some((0, 0x1108, 8)));
        assert_eq!(f.overlap(0x110, 4), None);
        assert_eq!(
            Fmmu {
                enabled: false,
                ..f
            }
            .overlap(0x100, 16),
            None
        );
    }

    #[test]
    fn registers_decode_as_etg1000_4_lays_them_out() {
        let mut m = EscMemory::new();
        m.set_u32(0x0610, 0x0000_0090);
        m.set_u16(0x0614, 18);
        m.set_u16(0x0618, 0x1180);
        m.set_byte(0x061B, 0x01);
        m.set_byte(0x061C, 0x01);
        let f = Fmmu::read_from(&m, 1);
        assert_eq!(
            (f.logical, f.length, f.physical, f.read, f.write, f.enabled),
            (0x90, 18, 0x1180, true, false, true)
        );
        assert_eq!(fmmus(&m).count(), 1);
        m.set_u16(0x0810, 0x1100);
        m.set_u16(0x0812, 16);
        m.set_byte(0x0814, 0x64);
        m.set_byte(0x0816, 0x01);
        let s = SyncManager::read(&m, 2);
        assert!(s.is(0x1100, 16, 0x04));
        assert!(!s.is(0x1100, 12, 0x04));
        assert!(s.contains(0x110F) && !s.contains(0x1110));
        assert_eq!(s.last(), 0x110F);
    }
}
