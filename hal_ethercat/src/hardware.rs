//! [`EtherCatHardware`]: etna's HAL [`Hardware`] over ethercrab's
//! MainDevice (§2.1.3: the LRU's eight Elmo drives, EtherCAT at 1 kHz).
//!
//! - `configure`: bus scan (`MainDevice::init`, which also sets the
//!   drives' DC offsets and delays and compensates their drift once),
//!   INIT → PRE-OP, process data mapped, distributed clocks (every drive's
//!   SYNC0 at the bus cycle, started on a whole cycle), → SAFE-OP, and the
//!   scan checked against the bus file before any drive goes to OP
//!   ([`BusConfig::check_against`], errors name the slave);
//! - `activate`: SAFE-OP → OP, then the CiA402 sequencers bring every drive
//!   to Operation enabled (steering held where it stands, wheels at rest);
//! - `write`: one PDO exchange per tick, ethercrab's `tx_rx_dc`
//!   ([`CyclicExchange::DistributedClocks`]): the LRW and the AL status
//!   reads behind an FRMW that hands the DC reference clock's time to
//!   every other drive, whose clocks follow it (continuous drift
//!   compensation), and, in a second frame in flight with it, the
//!   MainDevice's time written to the reference, which locks SYNC0 to the
//!   HAL's tick with the frames half a cycle after it
//!   ([`crate::dc_phase`], [`EtherCatHardware::dc_phase`]). Each drive's
//!   controlword from its sequencer, the setpoint in drive units
//!   ([`crate::axis`]) — steering in CSP, wheels in CSV or CST by the
//!   command's wheel mode; a working counter other than 3 per drive, or a
//!   SubDevice reporting a state other than OP in the same frame, is an
//!   error (the HAL's safe state follows); up to [`MAX_LOST_EXCHANGES`]
//!   answers in a row not back within the frame timeout are bridged;
//! - `read`: the feedback of that exchange in SI units; a drive in fault is
//!   an error (naming its ring position), which the HAL answers with
//!   `on_error`;
//! - `on_error`: quick stop (CiA402 transition 11) on every drive;
//!   [`EtherCatHardware::reset_faults`] requests the fault reset.
//!
//! The frames travel through a [`Transport`]: in process,
//! [`EmulatedBus`] carries them through the SubDevice emulator;
//! [`RawSocketBus`] puts them on a network interface. The cycle (`read`,
//! `write`) does not allocate.

use crate::bus_config::{AxisKind, BusConfig, DiscoveredSlave, DRIVES};
use crate::cia402::{DriveSequencer, State, Target};
use crate::dc_phase::{DcPhase, PhaseLock};
use crate::emulator::{Emulator, IntegratingAxes, Plant};
use crate::pdo::{mode, RxPdo, TxPdo, RX_SIZE, TX_SIZE};
use crate::raw_socket::{RawSocket, RawSocketBus};
use crate::sensor_link::SensorFeed;
use ethercrab::subdevice_group::{DcConfiguration, HasDc, Op, SafeOp};
use ethercrab::{
    Command, DcSync, DefaultLock, MainDevice, MainDeviceConfig, PduRx, PduStorage, PduTx,
    RegisterAddress, RetryBehaviour, SubDeviceGroup, SubDeviceState, Timeouts,
};
use etna_hal::command::ActuatorCommand;
use etna_hal::hardware::{
    Cycle, Hardware, HardwareError, HardwareInfo, HardwareStage, HardwareState,
};
use etna_hal::WheelMode;
use std::future::Future;
use std::pin::pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

/// SubDevices the MainDevice can hold (a power of 2 ≥ [`DRIVES`]).
pub const MAX_SUBDEVICES: usize = 16;
/// The whole process image: every drive's RxPDO and TxPDO.
pub const MAX_PDI: usize = DRIVES * (RX_SIZE + TX_SIZE);
/// Frames in flight.
pub const MAX_FRAMES: usize = 16;
/// Bytes of one frame's PDUs.
pub const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
/// ethercrab's PDU storage as the adapter sizes it.
pub type Storage = PduStorage<MAX_FRAMES, MAX_PDU_DATA>;

/// A group of the adapter's sizes in ESM state `S`.
pub type Group<S> = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, DefaultLock, S, HasDc>;

/// AL control register (ETG.1000.4, 0x0120) and its value "OP,
/// acknowledge the error" (state 8 | error acknowledge 0x10).
const AL_CONTROL: u16 = 0x0120;
const AL_OP_ACKNOWLEDGE: u16 = 0x0018;
/// How long a state read or request of [`EtherCatHardware::reset_faults`]
/// may wait for its frame.
const REQUEST_TIMEOUT: Duration = Duration::from_millis(100);

/// From the distributed-clock setup to the first SYNC0 pulse.
pub const DC_START_DELAY: Duration = Duration::from_millis(10);

/// What the cyclic exchange sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CyclicExchange {
    /// ethercrab's `tx_rx_dc`: the LRW and the AL status reads behind an
    /// FRMW that hands the reference clock's time to every other drive
    /// (each one's time control loop follows it), and, in a frame of its
    /// own, the MainDevice's time to the reference
    /// ([`crate::dc_phase`]): SYNC0 stays put against the HAL's tick.
    #[default]
    DistributedClocks,
    /// `tx_rx`: the LRW and the status reads alone. The drives' clocks
    /// then drift apart by their crystals' differences and SYNC0 against
    /// the tick; for comparisons (`ethercat_bench --plain-lrw-rounds`).
    PlainLrw,
}

/// Process name in graphs and diagnostics.
pub const NAME: &str = "hal_ethercat";

/// How the MainDevice's frames reach the SubDevices and come back.
pub trait Transport: Send {
    /// Carries every frame the MainDevice has queued and hands the answers
    /// back; whether any moved.
    fn carry(&mut self) -> bool;
    /// The MainDevice's clock, ns (EtherCAT DC time base).
    fn now_ns(&self) -> u64;
    /// The SubDevices are emulated (samples are then marked simulated).
    fn simulated(&self) -> bool;
    /// Nothing moved: waits at most `at_most` for an answer to arrive.
    /// The default gives the CPU to another thread of the same priority.
    fn wait(&mut self, at_most: Duration) {
        let _ = at_most;
        std::thread::yield_now();
    }
}

/// Longest [`Transport::wait`] between two polls of a MainDevice future:
/// short enough for ethercrab's own timers during setup, long enough that
/// a waiting adapter leaves its CPU to the kernel, which delivers its
/// frames (a spinning SCHED_FIFO thread starved the veth receive softirq
/// on its CPU for whole frame timeouts).
const MAX_WAIT: Duration = Duration::from_micros(100);

/// In process: ethercrab's PDU hooks wired to the SubDevice emulator.
pub struct EmulatedBus<'sto, P: Plant = IntegratingAxes> {
    tx: PduTx<'sto>,
    rx: PduRx<'sto>,
    emulator: Emulator<P>,
    answer: Vec<u8>,
    frames: u64,
}

impl<'sto, P: Plant> EmulatedBus<'sto, P> {
    /// ethercrab's PDU hooks `tx`, `rx` (of `PduStorage::try_split`)
    /// wired to `emulator`.
    pub fn new(tx: PduTx<'sto>, rx: PduRx<'sto>, emulator: Emulator<P>) -> Self {
        Self {
            tx,
            rx,
            emulator,
            answer: vec![0; 1600],
            frames: 0,
        }
    }

    /// The emulator.
    pub fn emulator(&self) -> &Emulator<P> {
        &self.emulator
    }

    /// The emulator, mutable (fault injection).
    pub fn emulator_mut(&mut self) -> &mut Emulator<P> {
        &mut self.emulator
    }

    /// Frames carried so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }
}

impl<P: Plant + Send> Transport for EmulatedBus<'_, P> {
    fn carry(&mut self) -> bool {
        let mut any = false;
        while let Some(frame) = self.tx.next_sendable_frame() {
            let (emulator, answer) = (&mut self.emulator, &mut self.answer);
            let mut len = 0;
            let sent = frame.send_blocking(|bytes| {
                len = emulator
                    .process(bytes, answer)
                    .map_err(|_| ethercrab::error::Error::SendFrame)?;
                Ok(bytes.len())
            });
            if sent.is_ok() {
                // A frame the MainDevice does not recognise is dropped, as
                // a real NIC would; its PDU then times out.
                let _ = self.rx.receive_frame(&self.answer[..len]);
            }
            self.frames += 1;
            any = true;
        }
        any
    }

    fn now_ns(&self) -> u64 {
        self.emulator.now_ns()
    }

    fn simulated(&self) -> bool {
        true
    }
}

/// Timeouts of the MainDevice (ethercrab's defaults but the wait-loop
/// tick, which is 0: state and mailbox polls go out back to back).
pub fn timeouts() -> Timeouts {
    Timeouts {
        state_transition: Duration::from_secs(10),
        pdu: Duration::from_millis(100),
        eeprom: Duration::from_secs(1),
        wait_loop_delay: Duration::ZERO,
        mailbox_echo: Duration::from_secs(1),
        mailbox_response: Duration::from_secs(2),
    }
}

enum Bus {
    Unconfigured,
    SafeOp(Group<SafeOp>),
    Op(Group<Op>),
}

/// Fault messages per ring position (static: reporting does not allocate).
const DRIVE_FAULT: [&str; DRIVES] = [
    "drive fault at ring position 0",
    "drive fault at ring position 1",
    "drive fault at ring position 2",
    "drive fault at ring position 3",
    "drive fault at ring position 4",
    "drive fault at ring position 5",
    "drive fault at ring position 6",
    "drive fault at ring position 7",
];

/// Exchanges in a row whose answer may be lost (not back within the frame
/// timeout) before the bus counts as lost: the inputs of the last answered
/// one stand in for them, and the next one fails, so that a pulled cable
/// puts the robot in its safe state at the third cycle. One frame late is a
/// glitch of the wire (or of the machine), not a lost bus.
pub const MAX_LOST_EXCHANGES: u32 = 2;

/// Exchanges that went unanswered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LostExchanges {
    /// Lost since the last answered one.
    pub in_a_row: u32,
    /// The longest run of lost ones.
    pub most_in_a_row: u32,
    /// Lost in all.
    pub total: u64,
}

/// Cycles `activate` waits for every drive to be enabled.
pub const ENABLE_CYCLES: usize = 100;

/// The EtherCAT hardware adapter.
pub struct EtherCatHardware<T: Transport> {
    md: MainDevice<'static>,
    transport: T,
    clock: AtomicU64,
    config: BusConfig,
    /// Index into `config.slave` of each ring position.
    entry: [usize; DRIVES],
    bus: Bus,
    seq: [DriveSequencer; DRIVES],
    target: Target,
    inputs: [TxPdo; DRIVES],
    exchanges: u64,
    /// Exchanges lost (no answer within the frame timeout): in a row now,
    /// the most in a row, and in all.
    lost: LostExchanges,
    /// `[bus] frame_timeout_us`.
    frame_timeout: Duration,
    /// The sensors off the bus (IMU, VO, ground truth), if any.
    sensors: Option<Box<dyn SensorFeed>>,
    /// What the cyclic exchange sends.
    cyclic: CyclicExchange,
    /// The DC reference clock's configured address (the first SubDevice
    /// with distributed clocks), once configured.
    reference: Option<u16>,
    /// SYNC0 locked to the HAL's tick.
    phase: PhaseLock,
    /// Writes of the MainDevice's time to the reference that were not
    /// answered with its working counter.
    reference_writes_refused: u64,
}

/// Runs `fut` (a MainDevice operation) to completion in lockstep with
/// `transport`: poll, carry every queued frame, poll again; `clock`
/// follows the transport's time (the `now` of `MainDevice::init`).
pub fn lockstep<T: Transport, F: Future>(
    transport: &mut T,
    clock: &AtomicU64,
    fut: F,
) -> F::Output {
    let mut fut = pin!(fut);
    let mut cx = Context::from_waker(Waker::noop());
    loop {
        if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
            return v;
        }
        if !transport.carry() {
            transport.wait(MAX_WAIT);
        }
        clock.store(transport.now_ns(), Ordering::Relaxed);
    }
}

/// As [`lockstep`], but gives up at `deadline`: `None` then, and the
/// future is dropped, which releases its frame (ethercrab's own PDU
/// timeout does the same). The cyclic exchange waits so at most one
/// frame timeout (`[bus] frame_timeout_us`), however long the
/// MainDevice's setup timeouts are.
pub fn lockstep_until<T: Transport, F: Future>(
    transport: &mut T,
    clock: &AtomicU64,
    fut: F,
    deadline: Instant,
) -> Option<F::Output> {
    let mut fut = pin!(fut);
    let mut cx = Context::from_waker(Waker::noop());
    loop {
        if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
            return Some(v);
        }
        let late = Instant::now() >= deadline;
        let moved = transport.carry();
        clock.store(transport.now_ns(), Ordering::Relaxed);
        if late {
            // What arrived while this thread was off the CPU still counts.
            return match fut.as_mut().poll(&mut cx) {
                Poll::Ready(v) => Some(v),
                Poll::Pending => None,
            };
        }
        if !moved {
            let left = deadline.saturating_duration_since(Instant::now());
            transport.wait(left.min(MAX_WAIT));
        }
    }
}

/// What a cyclic exchange brought back.
struct Answer {
    working_counter: u16,
    all_op: bool,
    /// The reference clock's system time as the frame passed it (with
    /// [`CyclicExchange::DistributedClocks`]).
    dc_time: Option<u64>,
}

/// Both futures, polled in turn until each is ready: two frames in flight
/// at once. Allocation-free (both live in the caller's future).
async fn both<A: Future, B: Future>(a: A, b: B) -> (A::Output, B::Output) {
    let (mut a, mut b) = (pin!(a), pin!(b));
    let (mut ra, mut rb) = (None, None);
    std::future::poll_fn(|cx| {
        if ra.is_none() {
            if let Poll::Ready(v) = a.as_mut().poll(cx) {
                ra = Some(v);
            }
        }
        if rb.is_none() {
            if let Poll::Ready(v) = b.as_mut().poll(cx) {
                rb = Some(v);
            }
        }
        match (ra.take(), rb.take()) {
            (Some(x), Some(y)) => Poll::Ready((x, y)),
            (x, y) => {
                (ra, rb) = (x, y);
                Poll::Pending
            }
        }
    })
    .await
}

/// What the bus scan found of a group in SAFE-OP (process data mapped),
/// for [`BusConfig::check_against`]: ring position, identity and the
/// process-data sizes.
pub fn scan<DC>(
    group: &SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, DefaultLock, SafeOp, DC>,
    md: &MainDevice<'_>,
) -> Vec<DiscoveredSlave> {
    group
        .iter(md)
        .enumerate()
        .map(|(i, sd)| DiscoveredSlave {
            position: i as u16,
            vendor_id: sd.identity().vendor_id,
            product_code: sd.identity().product_id,
            output_bytes: sd.outputs_raw().len(),
            input_bytes: sd.inputs_raw().len(),
        })
        .collect()
}

/// A MainDevice with its PDU hooks. The PDU storage is allocated once per
/// adapter and lives as long as the process (ethercrab's MainDevice
/// borrows it for `'static`).
fn main_device(
    retry_behaviour: RetryBehaviour,
) -> (MainDevice<'static>, PduTx<'static>, PduRx<'static>) {
    let storage: &'static Storage = Box::leak(Box::new(Storage::new()));
    let (tx, rx, pdu_loop) = storage.try_split().expect("a fresh storage splits");
    let md = MainDevice::new(
        pdu_loop,
        timeouts(),
        MainDeviceConfig {
            dc_static_sync_iterations: 100,
            retry_behaviour,
        },
    );
    (md, tx, rx)
}

impl<P: Plant + Send> EtherCatHardware<EmulatedBus<'static, P>> {
    /// The adapter for the bus of `config`, its frames answered in process
    /// by `emulator`.
    pub fn emulated(config: BusConfig, emulator: Emulator<P>) -> Self {
        let (md, tx, rx) = main_device(RetryBehaviour::None);
        Self::new(md, EmulatedBus::new(tx, rx, emulator), config)
    }
}

impl EtherCatHardware<RawSocketBus<'static>> {
    /// The adapter for the bus of `config` on its network interface
    /// (`[bus] interface`, or `interface` if given): the robot's NIC, or
    /// one end of a veth pair with the emulator on the other. Needs
    /// CAP_NET_RAW; the error names the interface.
    pub fn raw_socket(config: BusConfig, interface: Option<&str>) -> std::io::Result<Self> {
        let socket = RawSocket::open(interface.unwrap_or(&config.bus.interface))?;
        // A frame lost on a real wire during setup is sent again.
        let (md, tx, rx) = main_device(RetryBehaviour::Count(3));
        Ok(Self::new(md, RawSocketBus::new(tx, rx, socket), config))
    }
}

impl<T: Transport> EtherCatHardware<T> {
    /// The adapter over `md`, whose frames `transport` carries.
    pub fn new(md: MainDevice<'static>, transport: T, config: BusConfig) -> Self {
        let mut entry = [0; DRIVES];
        for (i, s) in config.slave.iter().enumerate() {
            if let Some(e) = entry.get_mut(usize::from(s.position)) {
                *e = i;
            }
        }
        let clock = AtomicU64::new(transport.now_ns());
        let config_frame_timeout_us = config.bus.frame_timeout_us;
        let phase = PhaseLock::new(
            u64::from(config.bus.cycle_us) * 1000,
            u64::from(config.bus.sync0_shift_us()) * 1000,
        );
        Self {
            md,
            transport,
            clock,
            config,
            entry,
            bus: Bus::Unconfigured,
            seq: [DriveSequencer::new(); DRIVES],
            target: Target::Disabled,
            inputs: [TxPdo::default(); DRIVES],
            exchanges: 0,
            lost: LostExchanges::default(),
            frame_timeout: Duration::from_micros(u64::from(config_frame_timeout_us)),
            sensors: None,
            cyclic: CyclicExchange::default(),
            reference: None,
            phase,
            reference_writes_refused: 0,
        }
    }

    /// Takes the off-bus sensors' samples from `feed` into every
    /// [`Hardware::read`] (without one, a read has only the drives).
    pub fn set_sensor_feed(&mut self, feed: Box<dyn SensorFeed>) {
        self.sensors = Some(feed);
    }

    /// Off-bus sensor samples refused so far (0 without a feed).
    pub fn sensor_samples_refused(&self) -> u64 {
        self.sensors.as_ref().map_or(0, |f| f.refused())
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// The transport, mutable.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    /// The last TxPDO of ring position `p`.
    pub fn inputs(&self, p: usize) -> TxPdo {
        self.inputs[p]
    }

    /// Sets how long a cyclic exchange waits for its frame (the bus file's
    /// `[bus] frame_timeout_us` until then).
    pub fn set_frame_timeout(&mut self, timeout: Duration) {
        self.frame_timeout = timeout;
    }

    /// PDO exchanges so far.
    pub fn exchanges(&self) -> u64 {
        self.exchanges
    }

    /// The exchanges lost so far, each within [`MAX_LOST_EXCHANGES`] in a row.
    pub fn lost_exchanges(&self) -> LostExchanges {
        self.lost
    }

    /// The bus cycle, µs (`[bus] cycle_us`).
    pub fn cycle_us(&self) -> u32 {
        self.config.bus.cycle_us
    }

    /// Sends `cyclic` from the next exchange on.
    pub fn set_cyclic_exchange(&mut self, cyclic: CyclicExchange) {
        self.cyclic = cyclic;
    }

    /// What the cyclic exchange sends.
    pub fn cyclic_exchange(&self) -> CyclicExchange {
        self.cyclic
    }

    /// Where the HAL's frames pass the DC reference clock in the SYNC0
    /// cycle (counted over the ticks, [`Hardware::write`]).
    pub fn dc_phase(&self) -> DcPhase {
        self.phase.stats()
    }

    /// Writes of the MainDevice's time to the reference clock not
    /// answered by it (the exchange itself went through).
    pub fn reference_writes_refused(&self) -> u64 {
        self.reference_writes_refused
    }

    /// The name of the drive at ring position `p`.
    pub fn drive_name(&self, p: usize) -> &str {
        &self.config.slave[self.entry[p]].name
    }

    /// Requests a fault reset of every drive in fault and follows the
    /// setpoints again once they are enabled (the operator's command
    /// after a drive fault).
    ///
    /// A SubDevice that left OP (its process-data watchdog expired while a
    /// cable was pulled) is asked back: its AL error acknowledged and OP
    /// requested (AL control 0x0120 = OP | acknowledge, ETG.1000.6); the
    /// exchanges then fail as "left OP" until it is there. Returns the
    /// SubDevices so asked.
    pub fn reset_faults(&mut self) -> usize {
        for (p, s) in self.seq.iter_mut().enumerate() {
            if State::from_statusword(self.inputs[p].statusword).is_none_or(State::faulted) {
                s.request_fault_reset();
            }
        }
        self.target = Target::OperationEnabled;
        let Bus::Op(group) = &self.bus else {
            return 0;
        };
        let mut asked = 0;
        for sd in group.iter(&self.md) {
            let deadline = Instant::now() + REQUEST_TIMEOUT;
            let status = lockstep_until(&mut self.transport, &self.clock, sd.status(), deadline);
            if matches!(status, Some(Ok((SubDeviceState::Op, _)))) {
                continue;
            }
            let request = sd.register_write(AL_CONTROL, AL_OP_ACKNOWLEDGE);
            let deadline = Instant::now() + REQUEST_TIMEOUT;
            if let Some(Ok(_)) = lockstep_until(&mut self.transport, &self.clock, request, deadline)
            {
                asked += 1;
            }
        }
        asked
    }

    /// One exchange: controlwords from the sequencers towards `target`,
    /// setpoints from `setpoint`, LRW, inputs back.
    fn exchange(
        &mut self,
        stage: HardwareStage,
        command: Option<&ActuatorCommand>,
    ) -> Result<(), HardwareError> {
        let Bus::Op(group) = &self.bus else {
            return Err(HardwareError::new(stage, "the bus is not in OP"));
        };
        for (p, sd) in group.iter(&self.md).enumerate().take(DRIVES) {
            let e = &self.config.slave[self.entry[p]];
            let u = e.units();
            let tx = self.inputs[p];
            let out = self.seq[p].step(tx.statusword, self.target);
            let mut rx = RxPdo {
                controlword: out.controlword,
                ..RxPdo::default()
            };
            match e.axis {
                AxisKind::Steering => {
                    rx.mode = mode::CSP;
                    // Hold where the axis stands unless a command says otherwise.
                    rx.target_position = match command {
                        Some(c) if out.enabled => {
                            u.position_to_counts(c.steering[e.index]).map_err(|_| {
                                HardwareError::new(
                                    stage,
                                    "steering setpoint beyond the encoder range",
                                )
                            })?
                        }
                        _ => tx.position,
                    };
                }
                AxisKind::Wheel => match command {
                    Some(c) if c.wheel_mode == WheelMode::Torque => {
                        rx.mode = mode::CST;
                        rx.target_torque =
                            u.torque_to_permille(c.wheel_torque[e.index]).map_err(|_| {
                                HardwareError::new(stage, "wheel torque beyond the drive's range")
                            })?;
                    }
                    Some(c) => {
                        rx.mode = mode::CSV;
                        rx.target_velocity =
                            u.velocity_to_counts(c.wheel_speed[e.index]).map_err(|_| {
                                HardwareError::new(stage, "wheel speed beyond the drive's range")
                            })?;
                    }
                    None => rx.mode = mode::CSV,
                },
            }
            rx.pack(&mut sd.outputs_raw_mut()).map_err(|_| {
                HardwareError::new(stage, "a drive's output image has the wrong size")
            })?;
        }
        let deadline = Instant::now() + self.frame_timeout;
        let sent = self.transport.now_ns();
        let answer = match (self.cyclic, self.reference) {
            (CyclicExchange::DistributedClocks, Some(reference)) => {
                let to_reference = self.phase.reference_time(sent);
                // Both frames must come back: one lost is the exchange lost.
                let steer = async {
                    match to_reference {
                        Some(t) => Some(
                            Command::fpwr(reference, RegisterAddress::DcSystemTime.into())
                                .send(&self.md, t)
                                .await,
                        ),
                        None => None,
                    }
                };
                lockstep_until(
                    &mut self.transport,
                    &self.clock,
                    both(steer, group.tx_rx_dc(&self.md)),
                    deadline,
                )
                .map(|(steered, r)| {
                    if matches!(steered, Some(Err(_))) {
                        self.reference_writes_refused += 1;
                    }
                    r.map(|r| Answer {
                        working_counter: r.working_counter,
                        all_op: r.all_op(),
                        dc_time: Some(r.extra.dc_system_time),
                    })
                })
            }
            _ => lockstep_until(
                &mut self.transport,
                &self.clock,
                group.tx_rx(&self.md),
                deadline,
            )
            .map(|r| {
                r.map(|r| Answer {
                    working_counter: r.working_counter,
                    all_op: r.all_op(),
                    dc_time: None,
                })
            }),
        };
        let Some(r) = answer else {
            let lost = &mut self.lost;
            lost.in_a_row += 1;
            lost.most_in_a_row = lost.most_in_a_row.max(lost.in_a_row);
            lost.total += 1;
            if lost.in_a_row <= MAX_LOST_EXCHANGES {
                // The last answer's inputs stand in for this cycle's.
                return Ok(());
            }
            return Err(HardwareError::new(
                stage,
                "no answer to three PDO exchanges in a row within the frame timeout (bus lost?)",
            ));
        };
        let r = r.map_err(|_| HardwareError::new(stage, "PDO exchange failed (bus lost?)"))?;
        self.lost.in_a_row = 0;
        self.exchanges += 1;
        if usize::from(r.working_counter) != 3 * DRIVES {
            // Some drive did not see its outputs or answer its inputs:
            // the inputs are not trusted.
            return Err(HardwareError::new(stage, "working counter error"));
        }
        if stage == HardwareStage::Write {
            if let Some(dc) = r.dc_time {
                // The HAL's ticks, not the exchanges of the transitions.
                self.phase.observe(sent, dc);
            }
        }
        if !r.all_op {
            // E.g. a process-data watchdog dropped one to SAFE-OP.
            return Err(HardwareError::new(stage, "a SubDevice left OP"));
        }
        for (p, sd) in group.iter(&self.md).enumerate().take(DRIVES) {
            self.inputs[p] = TxPdo::unpack(&sd.inputs_raw()).map_err(|_| {
                HardwareError::new(stage, "a drive's input image has the wrong size")
            })?;
        }
        Ok(())
    }

    /// The first drive not in Operation enabled, as the error of `stage`.
    fn not_enabled(&self, stage: HardwareStage) -> HardwareError {
        let p = (0..DRIVES)
            .find(|&p| {
                State::from_statusword(self.inputs[p].statusword) != Some(State::OperationEnabled)
            })
            .unwrap_or(0);
        HardwareError::new(
            stage,
            format!(
                "drive `{}` not enabled after {ENABLE_CYCLES} cycles (statusword {:#06x})",
                self.drive_name(p),
                self.inputs[p].statusword
            ),
        )
    }

    fn all_in(&self, want: State) -> bool {
        self.inputs
            .iter()
            .all(|t| State::from_statusword(t.statusword) == Some(want))
    }
}

impl<T: Transport> Hardware for EtherCatHardware<T> {
    fn configure(&mut self) -> Result<HardwareInfo, HardwareError> {
        let err = |r: String| HardwareError::new(HardwareStage::Configure, r);
        let clock = &self.clock;
        let group = lockstep(
            &mut self.transport,
            clock,
            self.md
                .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| clock.load(Ordering::Relaxed)),
        )
        .map_err(|e| err(format!("bus scan failed: {e}")))?;
        // Distributed clocks: every drive's SYNC0 at the bus cycle, started
        // on a whole cycle, the clocks' offsets and drift compensated at
        // setup (`dc_static_sync_iterations`).
        let mut group = group;
        for mut sd in group.iter_mut(&self.md) {
            sd.set_dc_sync(DcSync::Sync0);
        }
        let group = lockstep(&mut self.transport, clock, group.into_pre_op_pdi(&self.md))
            .map_err(|e| err(format!("process data mapping (PRE-OP) failed: {e}")))?;
        let dc = DcConfiguration {
            start_delay: DC_START_DELAY,
            sync0_period: Duration::from_micros(u64::from(self.config.bus.cycle_us)),
            sync0_shift: Duration::from_micros(u64::from(self.config.bus.sync0_shift_us())),
        };
        // ethercrab's reference clock: the first SubDevice with DC.
        self.reference = group
            .iter(&self.md)
            .find(|sd| sd.dc_support().any())
            .map(|sd| sd.configured_address());
        let group = lockstep(
            &mut self.transport,
            clock,
            group.configure_dc_sync(&self.md, dc),
        )
        .map_err(|e| err(format!("distributed-clock setup failed: {e}")))?;
        let group = lockstep(&mut self.transport, clock, group.into_safe_op(&self.md))
            .map_err(|e| err(format!("PRE-OP → SAFE-OP failed: {e}")))?;
        self.config
            .check_against(&scan(&group, &self.md))
            .map_err(err)?;
        self.bus = Bus::SafeOp(group);
        Ok(HardwareInfo {
            name: NAME,
            simulated: self.transport.simulated(),
            arm_joints: 0,
        })
    }

    fn activate(&mut self) -> Result<(), HardwareError> {
        let stage = HardwareStage::Activate;
        let bus = std::mem::replace(&mut self.bus, Bus::Unconfigured);
        let Bus::SafeOp(group) = bus else {
            self.bus = bus;
            return Err(HardwareError::new(stage, "activate before configure"));
        };
        let group = lockstep(&mut self.transport, &self.clock, group.into_op(&self.md))
            .map_err(|e| HardwareError::new(stage, format!("SAFE-OP → OP failed: {e}")))?;
        self.bus = Bus::Op(group);
        self.target = Target::OperationEnabled;
        for _ in 0..ENABLE_CYCLES {
            self.exchange(stage, None)?;
            if self.all_in(State::OperationEnabled) {
                return Ok(());
            }
        }
        Err(self.not_enabled(stage))
    }

    fn read(&mut self, _cycle: &Cycle, state: &mut HardwareState) -> Result<(), HardwareError> {
        let m = &mut state.platform;
        for p in 0..DRIVES {
            let e = &self.config.slave[self.entry[p]];
            let u = e.units();
            let tx = &self.inputs[p];
            match e.axis {
                AxisKind::Steering => {
                    m.steering_angle[e.index] = u.counts_to_position(tx.position);
                    m.steering_rate[e.index] = u.counts_to_velocity(tx.velocity);
                }
                AxisKind::Wheel => {
                    m.wheel_angle[e.index] = u.counts_to_position(tx.position);
                    m.wheel_speed[e.index] = u.counts_to_velocity(tx.velocity);
                    m.wheel_torque[e.index] = u.permille_to_torque(tx.torque);
                    m.wheel_current[e.index] = u.current_from_per_mille(tx.current);
                }
            }
        }
        // After the drives' fields, which it leaves alone: the feed sets
        // the sensors off the bus, the bogie angles of `state.platform`
        // among them (the LRU reads its bogie encoders off this bus).
        if let Some(feed) = self.sensors.as_mut() {
            feed.read(state);
        }
        if self.target == Target::OperationEnabled {
            if let Some(p) = (0..DRIVES).find(|&p| {
                State::from_statusword(self.inputs[p].statusword).is_none_or(State::faulted)
            }) {
                return Err(HardwareError::new(HardwareStage::Read, DRIVE_FAULT[p]));
            }
        }
        Ok(())
    }

    fn write(&mut self, _cycle: &Cycle, command: &ActuatorCommand) -> Result<(), HardwareError> {
        self.exchange(HardwareStage::Write, Some(command))
    }

    fn deactivate(&mut self) -> Result<(), HardwareError> {
        self.target = Target::Disabled;
        for _ in 0..ENABLE_CYCLES {
            self.exchange(HardwareStage::Deactivate, None)?;
            if self.all_in(State::SwitchOnDisabled) {
                return Ok(());
            }
        }
        Err(HardwareError::new(
            HardwareStage::Deactivate,
            "drives not disabled",
        ))
    }

    /// [`EtherCatHardware::reset_faults`], then exchanges (setpoints held)
    /// until every drive is in Operation enabled again, at most
    /// [`ENABLE_CYCLES`] of them. An exchange may fail while a SubDevice
    /// that had left OP comes back (after a restored cable); that is waited
    /// out within the same bound.
    fn reset(&mut self) -> Result<(), HardwareError> {
        let stage = HardwareStage::Reset;
        self.reset_faults();
        let mut last = None;
        for _ in 0..ENABLE_CYCLES {
            match self.exchange(stage, None) {
                Ok(()) if self.all_in(State::OperationEnabled) => return Ok(()),
                Ok(()) => {}
                Err(e) => last = Some(e),
            }
        }
        if let Some(e) = last.filter(|_| !self.all_in(State::OperationEnabled)) {
            return Err(HardwareError::new(
                stage,
                format!(
                    "drives not enabled after {ENABLE_CYCLES} cycles: {}",
                    e.reason
                ),
            ));
        }
        Err(self.not_enabled(stage))
    }

    fn on_error(&mut self, _error: &HardwareError) -> Result<(), HardwareError> {
        // Quick stop every drive that is enabled; the others stay off.
        // A working-counter error does not stop the quick stop: the
        // drives still reachable get it (and the last error is returned).
        self.target = Target::QuickStop;
        let mut last = Ok(());
        for _ in 0..3 {
            last = self.exchange(HardwareStage::OnError, None);
        }
        last
    }
}
