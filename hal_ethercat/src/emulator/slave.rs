//! One emulated SubDevice: its ESC memory and the behaviour behind the
//! registers — AL state machine, SII EEPROM interface, mailbox with the
//! CoE server, DC latch, SyncManager-guarded process data — and the drive
//! it runs. Physical accesses come from the datagrams addressed to it
//! (ETG.1000.4 §5.4), logical ones through its FMMUs.

use super::al::{AlState, Esm, Readiness};
use super::coe;
use super::dc;
use super::drive::{AxisCommand, AxisFeedback, Drive};
use super::esc::{reg, writable, EscMemory, FMMUS, SMS};
use super::sii::{self, layout, Identity};
use super::sync_manager::{Fmmu, SyncManager};
use crate::cia402::State;
use crate::pdo::{RX_SIZE, TX_SIZE};

/// Where a SubDevice sits and what time it is, for accesses with timing.
#[derive(Debug, Clone, Copy)]
pub struct Ctx {
    /// Emulator time, ns.
    pub now_ns: u64,
    /// Ring position.
    pub index: usize,
    /// SubDevices in the ring.
    pub count: usize,
}

/// One SubDevice.
#[derive(Debug, Clone)]
pub struct Slave {
    identity: Identity,
    mem: EscMemory,
    sii: Vec<u8>,
    esm: Esm,
    drive: Drive,
    /// SM1 holds an answer the MainDevice has not read yet.
    mailbox_answer: bool,
    /// The local clock of its distributed clocks.
    clock: dc::LocalClock,
    /// Outputs were written since the last cycle.
    outputs_written: bool,
    mbx_request: Vec<u8>,
    mbx_answer: Vec<u8>,
}

/// Bits of the ESC feature register 0x0008 (ETG.1000.4 Table 33): DC
/// supported (2), 64-bit DC (3).
pub const FEATURES: u16 = (1 << 2) | (1 << 3);

impl Slave {
    /// A SubDevice at ring position `index` of `count`, powered up
    /// `clock_start_ns` after the emulator's epoch.
    pub fn new(identity: Identity, index: usize, count: usize, clock_start_ns: u64) -> Self {
        let mut mem = EscMemory::new();
        mem.set_byte(reg::TYPE, 0x04);
        mem.set_byte(reg::FMMU_COUNT, FMMUS as u8);
        mem.set_byte(reg::SM_COUNT, SMS as u8);
        mem.set_byte(reg::RAM_SIZE, 60);
        mem.set_byte(reg::PORT_DESCRIPTOR, 0x0F); // ports 0, 1: MII
        mem.set_u16(reg::FEATURES, FEATURES);
        // DL status: PDI operational, link and communication on port 0
        // and, but at the end of the line, port 1; the last one's port 1
        // is looped back (ETG.1000.4 Table 36).
        let last = index + 1 == count;
        let dl = 0x0001 | 0x0010 | 0x0200 | if last { 0x0400 } else { 0x0020 | 0x0800 };
        mem.set_u16(reg::DL_STATUS, dl);
        let esm = Esm::new();
        mem.set_u16(reg::AL_STATUS, esm.status());
        mem.set_u16(reg::SII_CONTROL, 0x00C0);
        Self {
            identity,
            mem,
            sii: sii::image(&identity),
            esm,
            drive: Drive::new(identity, 2, 2),
            mailbox_answer: false,
            clock: dc::LocalClock::new(clock_start_ns, 0),
            outputs_written: false,
            mbx_request: vec![0; usize::from(layout::MBX_SIZE)],
            mbx_answer: vec![0; usize::from(layout::MBX_SIZE)],
        }
    }

    /// The identity.
    pub fn identity(&self) -> Identity {
        self.identity
    }

    /// The ESC memory.
    pub fn memory(&self) -> &EscMemory {
        &self.mem
    }

    /// The ESM state.
    pub fn al_state(&self) -> AlState {
        self.esm.state()
    }

    /// AL status code (0x0134).
    pub fn al_status_code(&self) -> u16 {
        self.esm.code()
    }

    /// The drive.
    pub fn drive(&self) -> &Drive {
        &self.drive
    }

    /// The drive, mutable (fault injection).
    pub fn drive_mut(&mut self) -> &mut Drive {
        &mut self.drive
    }

    /// The configured station address (0x0010).
    pub fn station_address(&self) -> u16 {
        self.mem.u16(reg::STATION_ADDRESS)
    }

    fn local_time(&self, ctx: &Ctx) -> u64 {
        self.clock.time(ctx.now_ns)
    }

    /// The local clock.
    pub fn clock(&self) -> &dc::LocalClock {
        &self.clock
    }

    /// From emulator time `now_ns` on, the local clock runs `drift_ppb`
    /// fast (negative: slow).
    pub fn set_clock_drift(&mut self, now_ns: u64, drift_ppb: i64) {
        self.clock.set_drift(now_ns, drift_ppb);
    }

    /// The system time at emulator time `now_ns`.
    pub fn system_time(&self, now_ns: u64) -> u64 {
        dc::system_time(&self.mem, self.clock.time(now_ns))
    }

    /// Refreshes the registers that change with time as the frame
    /// arrives (the DC system time).
    pub fn on_frame(&mut self, ctx: &Ctx) {
        let t = dc::system_time(&self.mem, self.local_time(ctx));
        self.mem.set_u64(reg::DC_SYSTEM_TIME, t);
    }

    /// A physical read of `out.len()` bytes at `addr`.
    pub fn read(&mut self, addr: u16, out: &mut [u8]) {
        let src = self.mem.slice(addr, out.len());
        out[..src.len()].copy_from_slice(src);
        let sm1 = SyncManager::read(&self.mem, 1);
        let end = u32::from(addr) + out.len() as u32;
        if self.mailbox_answer
            && u32::from(sm1.last()) >= u32::from(addr)
            && u32::from(sm1.last()) < end
            && sm1.enabled
        {
            // Reading the last byte of the read mailbox frees it.
            self.mailbox_answer = false;
            self.refresh_sm_status();
        }
    }

    /// A physical write of `data` at `addr`; read-only bytes are left.
    pub fn write(&mut self, addr: u16, data: &[u8], ctx: &Ctx) {
        for (i, &b) in data.iter().enumerate() {
            let Some(a) = addr.checked_add(i as u16) else {
                break;
            };
            if writable(a) {
                self.mem.set_byte(a, b);
            }
        }
        self.after_write(addr, data.len(), data, ctx);
    }

    fn after_write(&mut self, addr: u16, len: usize, data: &[u8], ctx: &Ctx) {
        let a = u32::from(addr);
        let e = a + len as u32;
        let hits = |r: u16, n: u32| a < u32::from(r) + n && e > u32::from(r);
        if hits(reg::AL_CONTROL, 2) {
            let ready = self.readiness();
            self.esm.request(self.mem.u16(reg::AL_CONTROL), ready);
            self.mem.set_u16(reg::AL_STATUS, self.esm.status());
            self.mem.set_u16(reg::AL_STATUS_CODE, self.esm.code());
        }
        if hits(reg::SII_CONTROL, 2) {
            sii::on_control_write(&mut self.mem, &self.sii);
        }
        if hits(reg::DC_PORT0_TIME, 4) {
            let local = self.local_time(ctx);
            dc::latch(&mut self.mem, local, ctx.index, ctx.count);
        }
        if addr == reg::DC_SYSTEM_TIME && (len == 4 || len == 8) {
            // The time control loop (see `dc`): the written time is not
            // stored, the clock slews towards it.
            let mut b = [0u8; 8];
            b[..len].copy_from_slice(data);
            let local = self.local_time(ctx);
            let d = dc::difference(&mut self.mem, u64::from_le_bytes(b), len, local);
            self.clock.slew(ctx.now_ns, d);
        }
        if hits(reg::DC_SPEED_COUNTER_START, 2) {
            // The time control loop starts afresh: nothing left to slew.
            self.clock.slew(ctx.now_ns, 0);
        }
        if hits(reg::SM0, 8 * SMS as u32) {
            self.refresh_sm_status();
        }
        let sm0 = SyncManager::read(&self.mem, 0);
        if sm0.enabled
            && a <= u32::from(sm0.last())
            && e > u32::from(sm0.last())
            && self.esm.state() != AlState::Init
        {
            self.serve_mailbox();
        }
        let sm2 = SyncManager::read(&self.mem, 2);
        if sm2.enabled
            && a < u32::from(sm2.start) + u32::from(sm2.length)
            && e > u32::from(sm2.start)
        {
            self.outputs_written = true;
        }
    }

    fn serve_mailbox(&mut self) {
        let sm0 = SyncManager::read(&self.mem, 0);
        let sm1 = SyncManager::read(&self.mem, 1);
        let n = usize::from(sm0.length).min(self.mbx_request.len());
        self.mbx_request[..n].copy_from_slice(self.mem.slice(sm0.start, n));
        let m = usize::from(sm1.length).min(self.mbx_answer.len());
        if !sm1.enabled || m == 0 {
            return;
        }
        if coe::serve(
            &self.mbx_request[..n],
            &mut self.drive,
            &mut self.mbx_answer[..m],
        ) {
            self.mem
                .slice_mut(sm1.start, m)
                .copy_from_slice(&self.mbx_answer[..m]);
            self.mailbox_answer = true;
        }
        self.refresh_sm_status();
    }

    /// SyncManager status bytes (0x0805 + 8 n): bit 3 "mailbox full" of
    /// SM1 while an answer waits; SM0 is consumed at once.
    fn refresh_sm_status(&mut self) {
        for n in 0..SMS as u16 {
            let at = reg::SM0 + 8 * n + 5;
            let full = n == 1 && self.mailbox_answer;
            self.mem.set_byte(at, if full { 0x08 } else { 0 });
        }
    }

    /// What the configuration written so far allows (ETG.1000.6 §6.4.1.4).
    pub fn readiness(&self) -> Readiness {
        let sm = |n| SyncManager::read(&self.mem, n);
        let pd_ok = |s: SyncManager, start: u16, len: usize, ctl: u8| {
            if len == 0 {
                !s.enabled || s.length == 0
            } else {
                s.is(start, len as u16, ctl)
            }
        };
        Readiness {
            mailbox_ok: sm(0).is(layout::MBX_OUT, layout::MBX_SIZE, layout::SM_CONTROL[0])
                && sm(1).is(layout::MBX_IN, layout::MBX_SIZE, layout::SM_CONTROL[1]),
            outputs_ok: pd_ok(
                sm(2),
                layout::OUTPUTS,
                self.drive.rx_len(),
                layout::SM_CONTROL[2],
            ),
            inputs_ok: pd_ok(
                sm(3),
                layout::INPUTS,
                self.drive.tx_len(),
                layout::SM_CONTROL[3],
            ),
        }
    }

    /// A logical datagram at `address` through the FMMUs: writes first
    /// (the data as it arrived), then reads. Returns the working-counter
    /// increment (ETG.1000.4 §5.4.3: +1 read, +2 written).
    pub fn logical(
        &mut self,
        address: u32,
        data: &mut [u8],
        can_read: bool,
        can_write: bool,
        ctx: &Ctx,
    ) -> u16 {
        let (mut read, mut written) = (false, false);
        for n in 0..FMMUS {
            let f = Fmmu::read_from(&self.mem, n);
            if !f.write || !can_write {
                continue;
            }
            if let Some((off, phys, len)) = f.overlap(address, data.len()) {
                self.write(phys, &data[off..off + len], ctx);
                written = true;
            }
        }
        for n in 0..FMMUS {
            let f = Fmmu::read_from(&self.mem, n);
            if !f.read || !can_read {
                continue;
            }
            if let Some((off, phys, len)) = f.overlap(address, data.len()) {
                self.read(phys, &mut data[off..off + len]);
                read = true;
            }
        }
        u16::from(read) + 2 * u16::from(written)
    }

    /// The process-data watchdog expired (no frame reaches the
    /// SubDevice): OP drops to SAFE-OP with AL status code 0x001B
    /// (ETG.1000.6 §6.4.1.5), the drive's outputs are no longer valid.
    pub fn watchdog_expired(&mut self) {
        if self.esm.state() == AlState::Op {
            self.esm.local_error(super::al::status_code::SM_WATCHDOG);
            self.mem.set_u16(reg::AL_STATUS, self.esm.status());
            self.mem.set_u16(reg::AL_STATUS_CODE, self.esm.code());
        }
    }

    /// Whether the outputs were written since the last cycle.
    pub fn outputs_written(&self) -> bool {
        self.outputs_written
    }

    /// The first half of a process-data cycle: the drive reads its
    /// outputs (valid in OP only) and steps its state machine. `None`
    /// before SAFE-OP: no cycle runs.
    pub fn cycle_command(&mut self) -> Option<AxisCommand> {
        self.outputs_written = false;
        match self.esm.state() {
            AlState::Op => {
                let out = self.mem.slice(layout::OUTPUTS, RX_SIZE);
                let mut b = [0u8; RX_SIZE];
                b.copy_from_slice(out);
                Some(self.drive.command(Some(&b)))
            }
            AlState::SafeOp => Some(self.drive.command(None)),
            _ => None,
        }
    }

    /// The second half: the TxPDO into SM3's buffer.
    pub fn cycle_answer(&mut self, feedback: &AxisFeedback) {
        let mut b = [0u8; TX_SIZE];
        self.drive.answer(feedback, &mut b);
        self.mem
            .slice_mut(layout::INPUTS, TX_SIZE)
            .copy_from_slice(&b);
    }

    /// The drive's CiA402 state.
    pub fn drive_state(&self) -> State {
        self.drive.state()
    }
}
