//! ethercrab's MainDevice against the SubDevice emulator in process,
//! through ethercrab's PDU hooks (`PduTx::next_sendable_frame` →
//! `send_blocking` into the emulator, its answer → `PduRx::receive_frame`),
//! no sockets. The loop is lockstep: poll the MainDevice's future, carry
//! every frame it has queued through the emulator and back, poll again.

use ethercrab::{
    MainDevice, MainDeviceConfig, PduStorage, RetryBehaviour, SubDeviceGroup, Timeouts,
};
use etna_hal_ethercat::bus_config::{BusConfig, DiscoveredSlave};
use etna_hal_ethercat::cia402::{DriveSequencer, State, Target};
use etna_hal_ethercat::emulator::{identities, AlState, Emulator, Identity, IntegratingAxes};
use etna_hal_ethercat::hardware::{lockstep, scan, EmulatedBus};
use etna_hal_ethercat::pdo::{mode, RxPdo, TxPdo, RX_SIZE, TX_SIZE};
use std::future::Future;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

const MAX_SUBDEVICES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
const MAX_FRAMES: usize = 16;
/// The whole process image: 8 × (16 B out + 18 B in).
const MAX_PDI: usize = 8 * (RX_SIZE + TX_SIZE);

type SafeOpGroup = SubDeviceGroup<
    MAX_SUBDEVICES,
    MAX_PDI,
    ethercrab::DefaultLock,
    ethercrab::subdevice_group::SafeOp,
>;

fn config() -> BusConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ethercat/lru2.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    BusConfig::parse(&path, &text).unwrap()
}

/// The wire between ethercrab and the emulator, and the MainDevice's
/// clock (the emulator's time).
struct Link<'sto> {
    bus: EmulatedBus<'sto>,
    clock: &'sto AtomicU64,
}

impl Link<'_> {
    /// Runs `fut` to completion in lockstep with the emulator.
    fn run<F: Future>(&mut self, fut: F) -> F::Output {
        lockstep(&mut self.bus, self.clock, fut)
    }

    fn emulator(&mut self) -> &mut Emulator {
        self.bus.emulator_mut()
    }

    fn frames(&self) -> u64 {
        self.bus.frames()
    }
}

fn timeouts() -> Timeouts {
    Timeouts {
        // Generous: the lockstep loop shares the machine with builds.
        state_transition: Duration::from_secs(20),
        pdu: Duration::from_secs(5),
        eeprom: Duration::from_secs(5),
        wait_loop_delay: Duration::ZERO,
        mailbox_echo: Duration::from_secs(5),
        mailbox_response: Duration::from_secs(5),
    }
}

fn main_device_config() -> MainDeviceConfig {
    MainDeviceConfig {
        dc_static_sync_iterations: 100,
        retry_behaviour: RetryBehaviour::None,
    }
}

type OpGroup =
    SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, ethercrab::DefaultLock, ethercrab::subdevice_group::Op>;

/// A MainDevice and its link to `emulator`, over `storage`.
fn connect<'s>(
    storage: &'s PduStorage<MAX_FRAMES, MAX_PDU_DATA>,
    clock: &'s AtomicU64,
    emulator: Emulator,
) -> (MainDevice<'s>, Link<'s>) {
    let (tx, rx, pdu_loop) = storage.try_split().unwrap();
    clock.store(emulator.now_ns(), Ordering::Relaxed);
    let md = MainDevice::new(pdu_loop, timeouts(), main_device_config());
    let bus = EmulatedBus::new(tx, rx, emulator);
    (md, Link { bus, clock })
}

/// INIT → PRE-OP → SAFE-OP: the group and what the scan found.
fn to_safe_op<'s>(
    md: &'s MainDevice<'s>,
    link: &mut Link<'s>,
) -> (SafeOpGroup, Vec<DiscoveredSlave>) {
    let clock = link.clock;
    let group = link
        .run(md.init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| clock.load(Ordering::Relaxed)))
        .expect("init");
    let group = link.run(group.into_safe_op(md)).expect("SAFE-OP");
    let found = scan(&group, md);
    (group, found)
}

#[test]
fn the_lru2_bus_is_discovered_and_its_identities_pass_the_bus_check() {
    let c = config();
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, Emulator::new(&c));
    let group = link
        .run(md.init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| clock.load(Ordering::Relaxed)))
        .expect("init");
    let init_frames = link.frames();
    assert_eq!(group.len(), 8);
    for (i, sd) in group.iter(&md).enumerate() {
        let e = c
            .slave
            .iter()
            .find(|e| usize::from(e.position) == i)
            .unwrap();
        assert_eq!(sd.identity().vendor_id, e.vendor_id, "{}", e.name);
        assert_eq!(sd.identity().product_id, e.product_code, "{}", e.name);
        assert_eq!(sd.identity().serial, 1000 + i as u32);
        assert_eq!(sd.configured_address(), 0x1000 + i as u16);
        assert_eq!(sd.name(), "Elmo Gold Twitter (emulated)");
    }
    assert!(link
        .emulator()
        .slaves()
        .iter()
        .all(|s| s.al_state() == AlState::PreOp));
    let group = link.run(group.into_safe_op(&md)).expect("SAFE-OP");
    assert!(link
        .emulator()
        .slaves()
        .iter()
        .all(|s| s.al_state() == AlState::SafeOp));
    let found = scan(&group, &md);
    assert!(found
        .iter()
        .all(|d| (d.output_bytes, d.input_bytes) == (RX_SIZE, TX_SIZE)));
    c.check_against(&found)
        .expect("the emulated bus is the configured one");
    let group = link.run(group.into_op(&md)).expect("OP");
    assert!(link
        .emulator()
        .slaves()
        .iter()
        .all(|s| s.al_state() == AlState::Op));
    println!(
        "bring-up: {init_frames} frames to PRE-OP, {} to OP, {} datagrams",
        link.frames(),
        link.emulator().stats().datagrams
    );
    drop(group);
}

/// An emulated bus of `ids` instead of the configured one.
fn emulator_of(ids: &[Identity]) -> Emulator {
    Emulator::with_plant(ids, 1_000_000, IntegratingAxes::new(ids.len()))
}

#[test]
fn a_bus_that_differs_from_the_file_is_refused_before_op_naming_the_slave() {
    let c = config();
    // A wrong product code at ring position 3.
    let mut ids = identities(&c);
    ids[3].product_code = 0x0003_0925;
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, emulator_of(&ids));
    let (_group, found) = to_safe_op(&md, &mut link);
    let e = c.check_against(&found).unwrap_err();
    assert!(
        e.contains("`steering_fr` at position 3") && e.contains("0x30925"),
        "{e}"
    );
    assert!(link
        .emulator()
        .slaves()
        .iter()
        .all(|s| s.al_state() != AlState::Op));

    // The last drive missing.
    let ids = identities(&c);
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, emulator_of(&ids[..7]));
    let (_group, found) = to_safe_op(&md, &mut link);
    assert_eq!(found.len(), 7);
    let e = c.check_against(&found).unwrap_err();
    assert!(
        e.contains("`steering_rr`: nothing at ring position 7"),
        "{e}"
    );
}

/// What the MainDevice commands each drive in a cycle.
#[derive(Clone, Copy)]
struct Setpoint {
    mode: i8,
    position: i32,
    velocity: i32,
    torque: i16,
}

/// The cyclic side of the adapter, for the tests: per cycle, each drive's
/// sequencer reads its statusword from the inputs and writes the
/// controlword and the setpoint into the outputs; then one LRW exchange.
struct Cyclic {
    seq: [DriveSequencer; 8],
    last: [TxPdo; 8],
    cycles: u64,
}

impl Cyclic {
    fn new() -> Self {
        Self {
            seq: [DriveSequencer::new(); 8],
            last: [TxPdo::default(); 8],
            cycles: 0,
        }
    }

    fn cycle<'s>(
        &mut self,
        md: &'s MainDevice<'s>,
        link: &mut Link<'s>,
        group: &OpGroup,
        setpoint: impl Fn(usize) -> Setpoint,
    ) {
        for (i, sd) in group.iter(md).enumerate() {
            let tx = TxPdo::unpack(&sd.inputs_raw()).unwrap();
            self.last[i] = tx;
            let out = self.seq[i].step(tx.statusword, Target::OperationEnabled);
            let sp = setpoint(i);
            RxPdo {
                controlword: out.controlword,
                mode: sp.mode,
                target_position: sp.position,
                target_velocity: sp.velocity,
                target_torque: sp.torque,
            }
            .pack(&mut sd.outputs_raw_mut())
            .unwrap();
        }
        let r = link.run(group.tx_rx(md)).expect("tx/rx");
        // Each drive reads its outputs (+2) and answers its inputs (+1).
        assert_eq!(r.working_counter, 3 * 8, "cycle {}", self.cycles);
        self.cycles += 1;
    }

    fn states(&self) -> Vec<Option<State>> {
        self.last
            .iter()
            .map(|t| State::from_statusword(t.statusword))
            .collect()
    }
}

/// Steering (odd ring positions) in CSP on a ramp of 7 counts per cycle,
/// wheels in CSV at 4096 counts/s.
fn lru_setpoint(cycle: u64) -> impl Fn(usize) -> Setpoint {
    move |i| {
        if i % 2 == 1 {
            Setpoint {
                mode: mode::CSP,
                position: 7 * cycle as i32 + 100 * i as i32,
                velocity: 0,
                torque: 0,
            }
        } else {
            Setpoint {
                mode: mode::CSV,
                position: 0,
                velocity: 4096 * (1 + i as i32),
                torque: 0,
            }
        }
    }
}

/// The bus in OP and `cycles` cycles of [`lru_setpoint`] run.
fn running<'s>(md: &'s MainDevice<'s>, link: &mut Link<'s>, cycles: u64) -> (OpGroup, Cyclic) {
    let (group, _) = to_safe_op(md, link);
    let group = link.run(group.into_op(md)).expect("OP");
    let mut cy = Cyclic::new();
    for k in 0..cycles {
        cy.cycle(md, link, &group, lru_setpoint(k));
    }
    (group, cy)
}

#[test]
fn cyclic_exchange_enables_every_drive_and_the_axes_follow_csp_and_csv() {
    let c = config();
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, Emulator::new(&c));
    let (group, found) = to_safe_op(&md, &mut link);
    c.check_against(&found).unwrap();
    // The drives' mode is set by SDO in PRE-OP/SAFE-OP as well (the
    // RxPDO carries it too); read back through the mailbox.
    let sd = group.subdevice(&md, 1).unwrap();
    link.run(sd.sdo_write(0x6060, 0, mode::CSP as u8))
        .expect("SDO download");
    let m: u8 = link.run(sd.sdo_read(0x6060, 0)).expect("SDO upload");
    assert_eq!(m as i8, mode::CSP);
    let product: u32 = link.run(sd.sdo_read(0x1018, 2)).expect("identity by SDO");
    assert_eq!(product, c.slave[1].product_code);
    let group = link.run(group.into_op(&md)).expect("OP");
    let bring_up_frames = link.frames();

    let mut cy = Cyclic::new();
    let mut enabled_at = None;
    let cycles = 2000;
    for k in 0..cycles {
        cy.cycle(&md, &mut link, &group, lru_setpoint(k));
        if enabled_at.is_none()
            && cy
                .states()
                .iter()
                .all(|s| *s == Some(State::OperationEnabled))
        {
            enabled_at = Some(k);
        }
    }
    let enabled_at = enabled_at.expect("every drive reaches Operation enabled");
    // Power-up (2 cycles), three transitions, one cycle of delay each way.
    assert!(enabled_at <= 12, "enabled after {enabled_at} cycles");
    let plant = link.emulator().plant();
    for (i, tx) in cy.last.iter().enumerate() {
        if i % 2 == 1 {
            // The inputs read before exchange k came back with exchange
            // k − 1 and answer the outputs of exchange k − 2 (one cycle
            // of bus delay, as the sequencer tests assume, plus the
            // read-before-write of the cycle).
            let expected = 7 * (cycles as i32 - 3) + 100 * i as i32;
            assert_eq!(tx.mode, mode::CSP);
            assert_eq!(tx.position, expected, "steering at {i}");
            assert_eq!(tx.velocity, 7000, "7 counts per 1 ms cycle");
            assert_eq!(plant.position(i).round() as i32, expected + 2 * 7);
        } else {
            assert_eq!(tx.mode, mode::CSV);
            assert_eq!(tx.velocity, 4096 * (1 + i as i32), "wheel at {i}");
            assert_eq!(plant.velocity(i), f64::from(4096 * (1 + i as i32)));
        }
    }
    let stats = link.emulator().stats();
    assert!(stats.cycles >= cycles);
    println!(
        "{cycles} cycles; enabled after {enabled_at}; bring-up {bring_up_frames} frames, \
         {} frames in all, {} process-data cycles in the emulator",
        link.frames(),
        stats.cycles
    );
}

#[test]
fn a_wheel_switches_from_csv_to_cst_at_run_time() {
    let c = config();
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, Emulator::new(&c));
    let (group, mut cy) = running(&md, &mut link, 100);
    assert_eq!(cy.last[0].velocity, 4096);
    // wheel_fl to torque mode: 50 ‰, the default plant's 100 counts/s² per ‰.
    let torque_mode = |k: u64| {
        move |i: usize| {
            if i == 0 {
                Setpoint {
                    mode: mode::CST,
                    position: 0,
                    velocity: 0,
                    torque: 50,
                }
            } else {
                lru_setpoint(k)(i)
            }
        }
    };
    let mut v = vec![];
    for k in 100..300 {
        cy.cycle(&md, &mut link, &group, torque_mode(k));
        v.push(cy.last[0]);
    }
    let last = v.last().unwrap();
    assert_eq!(last.mode, mode::CST);
    assert_eq!(last.torque, 50);
    assert_eq!(
        State::from_statusword(last.statusword),
        Some(State::OperationEnabled)
    );
    // 5000 counts/s² for 1 ms per cycle: +5 counts/s per cycle.
    let (a, b) = (v[50].velocity, v[150].velocity);
    assert_eq!(b - a, 500, "{a} → {b}");
    assert!(
        cy.last[2].velocity == 3 * 4096,
        "the other wheels stay in CSV"
    );
}

#[test]
fn an_injected_fault_is_reported_with_its_error_code_and_a_reset_recovers_it() {
    let c = config();
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, Emulator::new(&c));
    let (group, mut cy) = running(&md, &mut link, 50);
    // Overcurrent (CiA402 error code 0x2310) on steering_fr.
    link.emulator().inject_fault(3, 0x2310);
    for k in 50..80 {
        cy.cycle(&md, &mut link, &group, lru_setpoint(k));
    }
    let states = cy.states();
    assert_eq!(states[3], Some(State::Fault));
    assert_eq!(cy.last[3].error_code, 0x2310, "0x603F in the TxPDO");
    assert!(states
        .iter()
        .enumerate()
        .all(|(i, s)| i == 3 || *s == Some(State::OperationEnabled)));
    let sd = group.subdevice(&md, 3).unwrap();
    let code: u16 = link.run(sd.sdo_read(0x603F, 0)).expect("0x603F by SDO");
    assert_eq!(code, 0x2310);
    // The faulted axis does not move.
    let held = link.emulator().plant().position(3);
    for k in 80..90 {
        cy.cycle(&md, &mut link, &group, lru_setpoint(k));
    }
    assert_eq!(link.emulator().plant().position(3), held);
    assert_eq!(
        cy.states()[3],
        Some(State::Fault),
        "no reset without a request"
    );
    cy.seq[3].request_fault_reset();
    for k in 90..120 {
        cy.cycle(&md, &mut link, &group, lru_setpoint(k));
    }
    assert_eq!(cy.states()[3], Some(State::OperationEnabled));
    assert_eq!(cy.last[3].error_code, 0);
    let code: u16 = link.run(sd.sdo_read(0x603F, 0)).expect("0x603F by SDO");
    assert_eq!(code, 0);
    assert!(!cy.seq[3].reset_pending());
}

#[test]
fn distributed_clocks_are_set_up_and_sync0_runs_the_drives_at_1_khz() {
    use ethercrab::subdevice_group::DcConfiguration;
    use ethercrab::DcSync;
    use etna_hal_ethercat::emulator::esc::reg;
    let c = config();
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, Emulator::new(&c));
    let mut group = link
        .run(md.init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| clock.load(Ordering::Relaxed)))
        .expect("init");
    // ethercrab's DC setup: propagation delays from the port receive
    // times grow along the line, every clock got an offset.
    let mems: Vec<_> = link
        .emulator()
        .slaves()
        .iter()
        .map(|s| s.memory().clone())
        .collect();
    let delays: Vec<u32> = mems
        .iter()
        .map(|m| m.u32(reg::DC_SYSTEM_TIME_DELAY))
        .collect();
    assert_eq!(delays[0], 0, "the reference clock");
    assert!(delays.windows(2).all(|w| w[1] > w[0]), "{delays:?}");
    assert!(mems.iter().all(|m| m.u64(reg::DC_SYSTEM_TIME_OFFSET) != 0));
    for mut sd in group.iter_mut(&md) {
        sd.set_dc_sync(DcSync::Sync0);
    }
    let group = link.run(group.into_pre_op_pdi(&md)).expect("PDI");
    let period = Duration::from_millis(1);
    let group = link
        .run(group.configure_dc_sync(
            &md,
            DcConfiguration {
                start_delay: Duration::from_millis(10),
                sync0_period: period,
                sync0_shift: Duration::ZERO,
            },
        ))
        .expect("DC sync");
    let group = link.run(group.into_safe_op(&md)).expect("SAFE-OP");
    let group = link.run(group.into_op(&md)).expect("OP");
    for s in link.emulator().slaves() {
        let m = s.memory();
        assert_eq!(m.byte(reg::DC_ACTIVATION), 0x03, "cyclic operation, SYNC0");
        assert_eq!(m.u32(reg::DC_SYNC0_CYCLE), 1_000_000);
        assert_eq!(
            m.u64(reg::DC_START_TIME) % 1_000_000,
            0,
            "start on a whole cycle"
        );
    }
    let t0 = link.emulator().now_ns();
    let mut waits = vec![];
    for _ in 0..100 {
        let r = link.run(group.tx_rx_dc(&md)).expect("tx/rx with DC");
        assert_eq!(r.working_counter, 24);
        waits.push(r.extra.next_cycle_wait);
    }
    // The emulated drives run one SYNC0 cycle per exchange: 100 ms.
    let elapsed = link.emulator().now_ns() - t0;
    assert!(
        (100_000_000..101_000_000).contains(&elapsed),
        "{elapsed} ns"
    );
    assert!(waits.iter().all(|w| *w <= period), "{:?}", &waits[..5]);
}

/// Drifts of the emulated drives' clocks, ppb: up to ±70 ppm, the
/// reference (ring position 0) among them.
const DRIFTS_PPB: [i64; 8] = [30_000, -70_000, 55_000, 0, -20_000, 70_000, -45_000, 10_000];

/// The spread of the eight drives' DC system times (latest − earliest, at
/// the same instant), ns, after each of `cycles` exchanges of a bus at
/// OP whose clocks drift by [`DRIFTS_PPB`]: with `tx_rx_dc` (the
/// reference's time handed to the others each cycle) or `tx_rx`.
fn clock_spread(cycles: usize, dc: bool) -> Vec<u64> {
    use ethercrab::subdevice_group::DcConfiguration;
    use ethercrab::DcSync;
    let c = config();
    let mut e = Emulator::new(&c);
    for (i, d) in DRIFTS_PPB.iter().enumerate() {
        e.set_clock_drift(i, *d);
    }
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let clock = AtomicU64::new(0);
    let (md, mut link) = connect(&storage, &clock, e);
    let mut group = link
        .run(md.init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| clock.load(Ordering::Relaxed)))
        .expect("init");
    for mut sd in group.iter_mut(&md) {
        sd.set_dc_sync(DcSync::Sync0);
    }
    let group = link.run(group.into_pre_op_pdi(&md)).expect("PDI");
    let group = link
        .run(group.configure_dc_sync(
            &md,
            DcConfiguration {
                start_delay: Duration::from_millis(10),
                sync0_period: Duration::from_millis(1),
                sync0_shift: Duration::ZERO,
            },
        ))
        .expect("DC sync");
    let group = link.run(group.into_safe_op(&md)).expect("SAFE-OP");
    let group = link.run(group.into_op(&md)).expect("OP");
    let mut spread = Vec::with_capacity(cycles);
    for _ in 0..cycles {
        let wkc = if dc {
            link.run(group.tx_rx_dc(&md))
                .expect("tx/rx")
                .working_counter
        } else {
            link.run(group.tx_rx(&md)).expect("tx/rx").working_counter
        };
        assert_eq!(wkc, 24);
        let e = link.emulator();
        let times: Vec<u64> = (0..8).map(|i| e.system_time(i)).collect();
        spread.push(times.iter().max().unwrap() - times.iter().min().unwrap());
    }
    spread
}

#[test]
fn tx_rx_dc_keeps_drifting_clocks_together_and_tx_rx_lets_them_drift_apart() {
    // 2 s of 1 kHz exchanges.
    let n = 2000;
    let with = clock_spread(n, true);
    let without = clock_spread(n, false);
    println!(
        "clock spread with tx_rx_dc: first {} ns, max after 100 cycles {} ns; with tx_rx: first {} ns, last {} ns",
        with[0],
        with[100..].iter().max().unwrap(),
        without[0],
        without[n - 1]
    );
    // Each follower slews away what it drifted in one cycle against the
    // reference (at most 140 ppm · 1 ms = 140 ns) once the setup's
    // offsets are gone.
    assert!(with[100..].iter().all(|s| *s < 300), "{:?}", &with[95..110]);
    // Without, the fastest and the slowest clock part at 140 ppm: 280 µs
    // in 2 s, still growing.
    assert!(without[n - 1] > 250_000, "{}", without[n - 1]);
    assert!(without[n - 1] > without[n / 2] + 100_000);
}
