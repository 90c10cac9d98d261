//! The memory of one EtherCAT SubDevice controller (ESC): 4 KiB of
//! registers and the process-data RAM behind them, 64 KiB of physical
//! address space in all (ETG.1000.4 §6.1, "physical memory"), with the
//! register addresses the emulator implements (ETG.1000.4 Table 31 ff.).

/// Register addresses (ETG.1000.4 §6, ETG.1000.6 for the AL registers).
pub mod reg {
    /// Type (u8), revision, build (u16).
    pub const TYPE: u16 = 0x0000;
    /// Number of FMMUs supported (u8).
    pub const FMMU_COUNT: u16 = 0x0004;
    /// Number of SyncManagers supported (u8).
    pub const SM_COUNT: u16 = 0x0005;
    /// RAM size, KiB (u8).
    pub const RAM_SIZE: u16 = 0x0006;
    /// Port descriptor (u8).
    pub const PORT_DESCRIPTOR: u16 = 0x0007;
    /// ESC features supported (u16).
    pub const FEATURES: u16 = 0x0008;
    /// Configured station address (u16).
    pub const STATION_ADDRESS: u16 = 0x0010;
    /// Configured station alias (u16).
    pub const STATION_ALIAS: u16 = 0x0012;
    /// DL status (u16).
    pub const DL_STATUS: u16 = 0x0110;
    /// AL control (u16).
    pub const AL_CONTROL: u16 = 0x0120;
    /// AL status (u16).
    pub const AL_STATUS: u16 = 0x0130;
    /// AL status code (u16).
    pub const AL_STATUS_CODE: u16 = 0x0134;
    /// SII EEPROM configuration / owner (u16).
    pub const SII_CONFIG: u16 = 0x0500;
    /// SII EEPROM control / status (u16).
    pub const SII_CONTROL: u16 = 0x0502;
    /// SII EEPROM address, words (u32).
    pub const SII_ADDRESS: u16 = 0x0504;
    /// SII EEPROM data (8 bytes).
    pub const SII_DATA: u16 = 0x0508;
    /// FMMU 0 (16 bytes each).
    pub const FMMU0: u16 = 0x0600;
    /// SyncManager 0 (8 bytes each).
    pub const SM0: u16 = 0x0800;
    /// DC receive time of port 0 (u32; a write to it latches all ports).
    pub const DC_PORT0_TIME: u16 = 0x0900;
    /// DC system time (u64).
    pub const DC_SYSTEM_TIME: u16 = 0x0910;
    /// DC local time of the latch at port 0 (u64).
    pub const DC_RECEIVE_TIME: u16 = 0x0918;
    /// DC system time offset (u64).
    pub const DC_SYSTEM_TIME_OFFSET: u16 = 0x0920;
    /// DC system time delay (u32).
    pub const DC_SYSTEM_TIME_DELAY: u16 = 0x0928;
    /// DC system time difference (u32).
    pub const DC_SYSTEM_TIME_DIFFERENCE: u16 = 0x092C;
    /// DC speed counter start (u16): a write resets the time control
    /// loop (ETG.1000.4 Table 60, "control loop parameter 1").
    pub const DC_SPEED_COUNTER_START: u16 = 0x0930;
    /// DC cyclic unit control (u8).
    pub const DC_CYCLIC_UNIT_CONTROL: u16 = 0x0980;
    /// DC activation (u8): bit 0 cyclic operation, bit 1 SYNC0, bit 2 SYNC1.
    pub const DC_ACTIVATION: u16 = 0x0981;
    /// DC start time of cyclic operation (u64).
    pub const DC_START_TIME: u16 = 0x0990;
    /// DC SYNC0 cycle time, ns (u32).
    pub const DC_SYNC0_CYCLE: u16 = 0x09A0;
}

/// Size of the physical address space.
pub const MEMORY: usize = 0x1_0000;
/// Registers end here; process-data RAM starts.
pub const RAM_START: u16 = 0x1000;
/// FMMUs the emulated ESC has.
pub const FMMUS: usize = 8;
/// SyncManagers the emulated ESC has.
pub const SMS: usize = 8;

/// One ESC's physical memory.
#[derive(Debug, Clone)]
pub struct EscMemory {
    bytes: Vec<u8>,
}

impl Default for EscMemory {
    fn default() -> Self {
        Self::new()
    }
}

impl EscMemory {
    /// All zero.
    pub fn new() -> Self {
        Self {
            bytes: vec![0; MEMORY],
        }
    }

    /// The byte at `addr`.
    pub fn byte(&self, addr: u16) -> u8 {
        self.bytes[usize::from(addr)]
    }

    /// Sets the byte at `addr`.
    pub fn set_byte(&mut self, addr: u16, v: u8) {
        self.bytes[usize::from(addr)] = v;
    }

    /// `len` bytes from `addr` (clamped to the address space).
    pub fn slice(&self, addr: u16, len: usize) -> &[u8] {
        let a = usize::from(addr);
        &self.bytes[a..(a + len).min(MEMORY)]
    }

    /// Mutable `len` bytes from `addr` (clamped).
    pub fn slice_mut(&mut self, addr: u16, len: usize) -> &mut [u8] {
        let a = usize::from(addr);
        &mut self.bytes[a..(a + len).min(MEMORY)]
    }

    /// u16 at `addr`.
    pub fn u16(&self, addr: u16) -> u16 {
        u16::from_le_bytes([self.byte(addr), self.byte(addr + 1)])
    }

    /// Sets the u16 at `addr`.
    pub fn set_u16(&mut self, addr: u16, v: u16) {
        self.slice_mut(addr, 2).copy_from_slice(&v.to_le_bytes());
    }

    /// u32 at `addr`.
    pub fn u32(&self, addr: u16) -> u32 {
        let s = self.slice(addr, 4);
        u32::from_le_bytes([s[0], s[1], s[2], s[3]])
    }

    /// Sets the u32 at `addr`.
    pub fn set_u32(&mut self, addr: u16, v: u32) {
        self.slice_mut(addr, 4).copy_from_slice(&v.to_le_bytes());
    }

    /// u64 at `addr`.
    pub fn u64(&self, addr: u16) -> u64 {
        let mut b = [0u8; 8];
        b.copy_from_slice(self.slice(addr, 8));
        u64::from_le_bytes(b)
    }

    /// Sets the u64 at `addr`.
    pub fn set_u64(&mut self, addr: u16, v: u64) {
        self.slice_mut(addr, 8).copy_from_slice(&v.to_le_bytes());
    }
}

/// Whether the MainDevice may write the byte at `addr` (the read-only
/// registers of ETG.1000.4 §6: identification, DL status, AL status and
/// code, SyncManager status, the DC system time (a write to it goes to
/// the time control loop, [`super::dc`]) and receive times, SII status
/// bits are set by the ESC alone).
pub fn writable(addr: u16) -> bool {
    use reg::*;
    let sm_status = (SM0..SM0 + 8 * SMS as u16).contains(&addr) && (addr - SM0) % 8 == 5;
    !(addr < STATION_ADDRESS
        || (DL_STATUS..DL_STATUS + 2).contains(&addr)
        || (AL_STATUS..AL_STATUS + 6).contains(&addr)
        || sm_status
        || (DC_SYSTEM_TIME..DC_RECEIVE_TIME + 8).contains(&addr)
        || (DC_PORT0_TIME + 4..DC_PORT0_TIME + 16).contains(&addr))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identification_and_status_registers_are_read_only() {
        for a in [
            reg::TYPE,
            reg::FEATURES,
            reg::DL_STATUS,
            reg::AL_STATUS,
            reg::AL_STATUS_CODE,
            0x080D,
            reg::DC_SYSTEM_TIME,
            reg::DC_SYSTEM_TIME + 7,
        ] {
            assert!(!writable(a), "{a:#06x}");
        }
        for a in [
            reg::STATION_ADDRESS,
            reg::AL_CONTROL,
            reg::SII_CONTROL,
            0x0808,
            reg::FMMU0,
            RAM_START,
        ] {
            assert!(writable(a), "{a:#06x}");
        }
    }

    #[test]
    fn multi_byte_values_are_little_endian() {
        let mut m = EscMemory::new();
        m.set_u32(0x1000, 0x1234_5678);
        assert_eq!(m.slice(0x1000, 4), &[0x78, 0x56, 0x34, 0x12]);
        assert_eq!(m.u16(0x1002), 0x1234);
        m.set_u64(0x0910, u64::MAX - 1);
        assert_eq!(m.u64(0x0910), u64::MAX - 1);
    }
}
