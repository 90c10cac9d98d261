//! Distributed clocks of an emulated ESC (ETG.1000.4 §9.1, registers
//! 0x0900–0x09A7): a 64-bit local clock per SubDevice that starts at its
//! own power-up, receive times latched at every port by a write to 0x0900,
//! the system time (local time + offset 0x0920) and the SYNC0 cycle
//! (0x09A0) once cyclic operation is activated (0x0981).
//!
//! The emulated clocks run at exactly the MainDevice's rate: there is no
//! drift to compensate, and a write of the system time (0x0910, the
//! MainDevice's FRMW distribution) only records the difference in 0x092C.

use super::esc::{reg, EscMemory};

/// Forwarding delay of one SubDevice and its cable, ns.
pub const HOP_NS: u64 = 500;

/// The local time of a SubDevice powered up `start_ns` after the
/// emulator's epoch, at emulator time `now_ns`.
pub fn local_time(now_ns: u64, start_ns: u64) -> u64 {
    now_ns.wrapping_sub(start_ns)
}

/// The latch of a write to 0x0900 in a line of `n` SubDevices: the frame
/// reaches SubDevice `i` at port 0 after `i` hops and, unless it is the
/// last, comes back through port 1 after `2 (n − 1) − i` hops.
pub fn latch(mem: &mut EscMemory, local_ns: u64, i: usize, n: usize) {
    let (i, n) = (i as u64, n as u64);
    let t0 = local_ns + i * HOP_NS;
    mem.set_u32(reg::DC_PORT0_TIME, t0 as u32);
    let t1 = if i + 1 < n {
        (local_ns + (2 * (n - 1) - i) * HOP_NS) as u32
    } else {
        0
    };
    mem.set_u32(reg::DC_PORT0_TIME + 4, t1);
    mem.set_u32(reg::DC_PORT0_TIME + 8, 0);
    mem.set_u32(reg::DC_PORT0_TIME + 12, 0);
    mem.set_u64(reg::DC_RECEIVE_TIME, t0);
}

/// The system time a SubDevice reports at local time `local_ns`.
pub fn system_time(mem: &EscMemory, local_ns: u64) -> u64 {
    local_ns.wrapping_add(mem.u64(reg::DC_SYSTEM_TIME_OFFSET))
}

/// SYNC0 cycle, ns, when cyclic operation and SYNC0 are active.
pub fn sync0_cycle_ns(mem: &EscMemory) -> Option<u64> {
    let active = mem.byte(reg::DC_ACTIVATION) & 0x03 == 0x03;
    let cycle = mem.u32(reg::DC_SYNC0_CYCLE);
    (active && cycle > 0).then_some(u64::from(cycle))
}

/// A write of `written` to the system time: records |difference| with its
/// sign in bit 31 (ETG.1000.4 Table 62, 0x092C).
pub fn record_difference(mem: &mut EscMemory, written: u64, local_ns: u64) {
    let own = system_time(mem, local_ns);
    let d = written.wrapping_sub(own) as i64;
    let mag = d.unsigned_abs().min(0x7FFF_FFFF) as u32;
    let v = if d < 0 { mag | 0x8000_0000 } else { mag };
    mem.set_u32(reg::DC_SYSTEM_TIME_DIFFERENCE, v);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latch_sees_the_frame_go_out_and_come_back() {
        let n = 8;
        let mut times = vec![];
        for i in 0..n {
            let mut m = EscMemory::new();
            latch(&mut m, 1_000_000, i, n);
            times.push((m.u32(0x0900), m.u32(0x0904)));
            assert_eq!(m.u64(reg::DC_RECEIVE_TIME), u64::from(m.u32(0x0900)));
        }
        // The loop time through port 1 shrinks by two hops per SubDevice.
        for i in 0..n - 2 {
            let a = times[i].1 - times[i].0;
            let b = times[i + 1].1 - times[i + 1].0;
            assert_eq!(a - b, 2 * HOP_NS as u32);
        }
        assert_eq!(times[n - 1].1, 0, "the last one's port 1 is open");
    }

    #[test]
    fn system_time_is_local_time_plus_offset_and_sync0_needs_activation() {
        let mut m = EscMemory::new();
        m.set_u64(reg::DC_SYSTEM_TIME_OFFSET, 5_000);
        assert_eq!(system_time(&m, 1_000), 6_000);
        record_difference(&mut m, 5_900, 1_000);
        assert_eq!(m.u32(reg::DC_SYSTEM_TIME_DIFFERENCE), 0x8000_0000 | 100);
        m.set_u32(reg::DC_SYNC0_CYCLE, 1_000_000);
        assert_eq!(sync0_cycle_ns(&m), None);
        m.set_byte(reg::DC_ACTIVATION, 0x03);
        assert_eq!(sync0_cycle_ns(&m), Some(1_000_000));
    }
}
