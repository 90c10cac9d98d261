//! `EtherCatHardware`, the HAL's `Hardware` over ethercrab, against the
//! SubDevice emulator in process: configure (scan + bus check), activate
//! (every drive to Operation enabled), one PDO exchange per tick with SI
//! setpoints and measurements, a drive fault reported and reset, the
//! cycle free of allocations.

use etna_hal::command::ActuatorCommand;
use etna_hal::hardware::{Cycle, Hardware, HardwareStage, HardwareState};
use etna_hal::WheelMode;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::cia402::State;
use etna_hal_ethercat::emulator::{identities, AlState, Emulator, IntegratingAxes};
use etna_hal_ethercat::hardware::{EmulatedBus, EtherCatHardware};
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

fn config() -> BusConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ethercat/lru2.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    BusConfig::parse(&path, &text).unwrap()
}

fn adapter() -> EtherCatHardware<EmulatedBus<'static>> {
    let c = config();
    let e = Emulator::new(&c);
    EtherCatHardware::emulated(c, e)
}

fn cycle(tick: u64) -> Cycle {
    Cycle {
        tick,
        period_s: 1e-3,
    }
}

fn command() -> ActuatorCommand {
    ActuatorCommand {
        steering: [0.1, -0.2, 0.3, -0.4],
        wheel_mode: WheelMode::Velocity,
        wheel_speed: [1.0, 1.5, -1.0, 0.5],
        ..ActuatorCommand::default()
    }
}

/// The adapter configured and activated, then run for `ticks` error-free
/// ticks of [`command`].
fn running_adapter(ticks: u64) -> (EtherCatHardware<EmulatedBus<'static>>, HardwareState) {
    let mut hw = adapter();
    hw.configure().unwrap();
    hw.activate().unwrap();
    let mut state = HardwareState::default();
    run(&mut hw, &command(), &mut state, 0..ticks);
    (hw, state)
}

/// One write and one read per tick of `ticks`, none failing.
fn run(
    hw: &mut EtherCatHardware<EmulatedBus<'static>>,
    cmd: &ActuatorCommand,
    state: &mut HardwareState,
    ticks: std::ops::Range<u64>,
) {
    for tick in ticks {
        hw.write(&cycle(tick), cmd).unwrap();
        hw.read(&cycle(tick), state).unwrap();
    }
}

/// One encoder count at the joint: 2π / (4096 · 100) rad.
const COUNT: f64 = std::f64::consts::TAU / (4096.0 * 100.0);

#[test]
fn configured_and_activated_the_drives_follow_si_setpoints() {
    let mut hw = adapter();
    let info = hw.configure().expect("configure");
    assert_eq!(info.name, "hal_ethercat");
    assert!(info.simulated);
    hw.activate().expect("activate");
    for p in 0..8 {
        assert_eq!(
            State::from_statusword(hw.inputs(p).statusword),
            Some(State::OperationEnabled),
            "{}",
            hw.drive_name(p)
        );
    }
    let cmd = command();
    let mut state = HardwareState::default();
    for tick in 0..1000 {
        hw.write(&cycle(tick), &cmd).expect("write");
        hw.read(&cycle(tick), &mut state).expect("read");
    }
    let m = &state.platform;
    for i in 0..4 {
        assert!(
            (m.steering_angle[i] - cmd.steering[i]).abs() <= COUNT,
            "steering {i}: {}",
            m.steering_angle[i]
        );
        assert!(
            m.steering_rate[i].abs() <= 1e-9,
            "at rest: {}",
            m.steering_rate[i]
        );
        // Counts/s are integers: within one count per second.
        assert!(
            (m.wheel_speed[i] - cmd.wheel_speed[i]).abs() <= COUNT,
            "wheel {i}: {}",
            m.wheel_speed[i]
        );
    }
    // The wheel angle integrates the speed: ≈ 1 s of it, less the
    // cycles of enabling and bus delay.
    assert!(
        (m.wheel_angle[0] - 1.0).abs() < 0.01,
        "{}",
        m.wheel_angle[0]
    );

    // Torque mode at run time: the drives report the torque they realise.
    let torque = ActuatorCommand {
        wheel_mode: WheelMode::Torque,
        wheel_torque: [0.9, -0.45, 0.0, 2.25],
        ..cmd
    };
    for tick in 1000..1010 {
        hw.write(&cycle(tick), &torque).expect("write");
        hw.read(&cycle(tick), &mut state).expect("read");
    }
    // 1 ‰ of 0.05 N m · 100 · 0.9 = 4.5 mN m at the wheel.
    for i in 0..4 {
        assert!(
            (state.platform.wheel_torque[i] - torque.wheel_torque[i]).abs() <= 0.0045,
            "wheel {i}: {}",
            state.platform.wheel_torque[i]
        );
        // The emulated drive's current follows its torque (‰ of rated), and
        // the adapter reports amperes through the bus file's rated current.
        let per_mille = torque.wheel_torque[i] / (0.05 * 100.0 * 0.9) * 1000.0;
        let amperes = per_mille.round() * 1e-3 * 2.0;
        assert!(
            (state.platform.wheel_current[i] - amperes).abs() < 1e-9,
            "wheel {i}: {} A, expected {amperes} A",
            state.platform.wheel_current[i]
        );
    }
    let emu = hw.transport().emulator();
    assert_eq!(
        emu.slave(0).drive().tx().mode,
        etna_hal_ethercat::pdo::mode::CST
    );
    hw.deactivate().expect("deactivate");
    assert!((0..8)
        .all(|p| State::from_statusword(hw.inputs(p).statusword) == Some(State::SwitchOnDisabled)));
    println!(
        "{} PDO exchanges, {} frames, {} emulator cycles",
        hw.exchanges(),
        hw.transport().frames(),
        hw.transport().emulator().stats().cycles
    );
}

#[test]
fn the_cycle_does_not_allocate() {
    let (mut hw, mut state) = running_adapter(10);
    let cmd = command();
    let (_, blocks) = etna_alloc_counter::allocations_during(|| {
        run(&mut hw, &cmd, &mut state, 10..210);
    });
    // The adapter allocates nothing. ethercrab's PDU timeout is an
    // async-io timer, registered and removed each cycle through a queue of
    // 1000 operations that async-io's own thread drains; when that thread
    // is starved (a loaded machine: seen once in about 40 runs) the queue
    // overflows and the cycle's thread updates the timer map itself, which
    // may allocate its one node. A per-cycle allocation would show 200.
    assert!(blocks <= 1, "{blocks} allocations in 200 cycles");
}

#[test]
fn a_drive_fault_is_an_error_naming_the_drive_and_a_reset_recovers_it() {
    let (mut hw, mut state) = running_adapter(20);
    let cmd = command();
    hw.transport_mut().emulator_mut().inject_fault(2, 0x2310);
    let mut error = None;
    for tick in 20..40 {
        hw.write(&cycle(tick), &cmd).unwrap();
        if let Err(e) = hw.read(&cycle(tick), &mut state) {
            error = Some(e);
            break;
        }
    }
    let e = error.expect("the fault is reported");
    assert_eq!(e.stage, HardwareStage::Read);
    assert!(e.reason.contains("ring position 2"), "{e}");
    assert_eq!(hw.drive_name(2), "wheel_fr");
    assert_eq!(hw.inputs(2).error_code, 0x2310);
    // The HAL's answer: every other drive quick-stops, the wheels halt.
    hw.on_error(&e).unwrap();
    for p in (0..8).filter(|&p| p != 2) {
        assert_eq!(
            State::from_statusword(hw.inputs(p).statusword),
            Some(State::QuickStopActive),
            "{p}"
        );
    }
    let emu = hw.transport().emulator();
    assert!((0..8).all(|p| emu.plant().velocity(p) == 0.0));
    // Reset on command: the faulted drive is reset, all re-enable.
    hw.reset_faults();
    let mut recovered = None;
    for tick in 40..80 {
        hw.write(&cycle(tick), &cmd).unwrap();
        if hw.read(&cycle(tick), &mut state).is_ok()
            && (0..8).all(|p| {
                State::from_statusword(hw.inputs(p).statusword) == Some(State::OperationEnabled)
            })
        {
            recovered = Some(tick - 40);
            break;
        }
    }
    let n = recovered.expect("recovered");
    assert!(n < 20, "after {n} cycles");
    assert_eq!(hw.inputs(2).error_code, 0);
}

#[test]
fn a_bus_that_does_not_match_the_file_is_refused_at_configure_naming_the_slave() {
    let c = config();
    let mut ids = identities(&c);
    ids[5].vendor_id = 0x2;
    let e = Emulator::with_plant(&ids, 1_000_000, IntegratingAxes::new(8));
    let mut hw = EtherCatHardware::emulated(c, e);
    let err = hw.configure().unwrap_err();
    assert_eq!(err.stage, HardwareStage::Configure);
    assert!(err.reason.contains("`steering_rl` at position 5"), "{err}");
    assert!(
        hw.activate().is_err(),
        "no activation after a refused configure"
    );
}

#[test]
fn a_pulled_cable_is_a_working_counter_error_and_the_reachable_drives_quick_stop() {
    let (mut hw, _) = running_adapter(20);
    let cmd = command();
    // The cable after wheel_rl (ring position 4) is pulled.
    hw.transport_mut().emulator_mut().cut_after(5);
    let e = hw.write(&cycle(20), &cmd).unwrap_err();
    assert_eq!(e.stage, HardwareStage::Write);
    assert!(e.reason.contains("working counter"), "{e}");
    // The HAL's answer reaches the drives still on the bus at once.
    assert!(hw.on_error(&e).is_err(), "the bus is still cut");
    let emu = hw.transport().emulator();
    for p in 0..5 {
        assert_eq!(emu.slave(p).drive_state(), State::QuickStopActive, "{p}");
        assert_eq!(emu.plant().velocity(p), 0.0);
    }
    // Cut off, drives 5–7 lost their outputs: SAFE-OP with the watchdog
    // code, and their axes stop.
    for p in 5..8 {
        assert_eq!(emu.slave(p).al_state(), AlState::SafeOp, "{p}");
        assert_eq!(emu.slave(p).al_status_code(), 0x001B);
        assert_eq!(emu.plant().velocity(p), 0.0);
    }
    // Cable back: the exchange is whole again, and the reset acknowledges
    // the cut SubDevices' error and requests OP for them; until they are
    // there the exchange fails as "left OP", then every drive is enabled
    // again and follows the setpoints.
    hw.transport_mut().emulator_mut().cut_after(8);
    assert_eq!(
        hw.reset_faults(),
        3,
        "the three cut SubDevices are asked back"
    );
    let emu = hw.transport().emulator();
    assert!((0..8).all(|p| emu.slave(p).al_state() == AlState::Op));
    let mut state = HardwareState::default();
    let mut back = None;
    for tick in 21..121 {
        let exchanged =
            hw.write(&cycle(tick), &cmd).is_ok() && hw.read(&cycle(tick), &mut state).is_ok();
        let enabled = (0..8).all(|p| {
            State::from_statusword(hw.inputs(p).statusword) == Some(State::OperationEnabled)
        });
        if exchanged && enabled {
            back = Some(tick);
            break;
        }
    }
    let back = back.expect("every drive enabled again after the reset");
    run(&mut hw, &cmd, &mut state, back + 1..back + 200);
    for i in 0..4 {
        assert!(
            (state.platform.wheel_speed[i] - cmd.wheel_speed[i]).abs() <= COUNT,
            "wheel {i}"
        );
        assert!(
            (state.platform.steering_angle[i] - cmd.steering[i]).abs() <= COUNT,
            "steering {i}"
        );
    }
}

#[test]
fn configure_sets_every_drive_to_sync0_at_the_bus_cycle() {
    use etna_hal_ethercat::emulator::esc::reg;
    let mut hw = adapter();
    hw.configure().unwrap();
    hw.activate().unwrap();
    for (i, s) in hw.transport().emulator().slaves().iter().enumerate() {
        let m = s.memory();
        assert_eq!(m.byte(reg::DC_ACTIVATION), 0x03, "drive {i}: cyclic, SYNC0");
        assert_eq!(m.u32(reg::DC_SYNC0_CYCLE), 1_000_000, "drive {i}: 1 ms");
        assert_eq!(m.u64(reg::DC_START_TIME) % 1_000_000, 0, "drive {i}");
    }
    // The emulated drives run one SYNC0 cycle per exchange.
    let before = hw.transport().emulator().stats().cycles;
    let mut state = HardwareState::default();
    run(&mut hw, &command(), &mut state, 0..100);
    assert_eq!(hw.transport().emulator().stats().cycles - before, 100);
}

/// The drives' clock drifts of [`clocks_over`], ppb: the reference (ring
/// position 0) 40 ppm fast against the MainDevice's clock, the others
/// within ±70 ppm.
const DRIFTS_PPB: [i64; 8] = [40_000, -70_000, 55_000, 0, -20_000, 70_000, -45_000, 10_000];

/// What `ticks` ticks of the adapter sending `cyclic` did to the drives'
/// distributed clocks, each drifting by [`DRIFTS_PPB`]: after each tick,
/// the spread of their system times (latest − earliest at the same
/// instant), how far the reference's time is from the MainDevice's
/// clock (the emulator's time in process) and the frame's phase error
/// against the target (`dc_phase`), ns.
fn clocks_over(
    ticks: u64,
    cyclic: etna_hal_ethercat::hardware::CyclicExchange,
) -> (
    EtherCatHardware<EmulatedBus<'static>>,
    Vec<u64>,
    Vec<i64>,
    Vec<i64>,
) {
    let c = config();
    let mut e = Emulator::new(&c);
    for (i, d) in DRIFTS_PPB.iter().enumerate() {
        e.set_clock_drift(i, *d);
    }
    let mut hw = EtherCatHardware::emulated(c, e);
    hw.set_cyclic_exchange(cyclic);
    hw.configure().unwrap();
    hw.activate().unwrap();
    let (mut spread, mut reference, mut error) = (vec![], vec![], vec![]);
    let mut state = HardwareState::default();
    for tick in 0..ticks {
        hw.write(&cycle(tick), &command()).unwrap();
        hw.read(&cycle(tick), &mut state).unwrap();
        let e = hw.transport().emulator();
        let t: Vec<u64> = (0..8).map(|i| e.system_time(i)).collect();
        spread.push(t.iter().max().unwrap() - t.iter().min().unwrap());
        reference.push(t[0].wrapping_sub(e.now_ns()) as i64);
        error.push(hw.dc_phase().last_error_ns);
    }
    (hw, spread, reference, error)
}

#[test]
fn the_cycle_keeps_the_drives_clocks_together_and_sync0_in_its_place_against_the_tick() {
    use etna_hal_ethercat::hardware::CyclicExchange;
    let n = 4000;
    let (hw, spread, reference, error) = clocks_over(n, CyclicExchange::DistributedClocks);
    let phase = hw.dc_phase();
    let settled = phase.settled_at.expect("the phase lock settles") as usize;
    let last = n as usize - 1000;
    let max = |v: &[i64]| v.iter().map(|e| e.abs()).max().unwrap();
    println!(
        "DC: {phase:?}; spread max {} ns, {} ns after settling; reference − MainDevice {} … {} ns \
         in the last 1000 ticks, phase error max {} ns",
        spread.iter().max().unwrap(),
        spread[settled..].iter().max().unwrap(),
        reference[last..].iter().min().unwrap(),
        reference[last..].iter().max().unwrap(),
        max(&error[last..])
    );
    // Acquired over 64 ticks, SYNC0 ramped by at most half a cycle (2000
    // ticks), then settled at the target: half a cycle after SYNC0, where
    // the frames stay (nothing jitters in process).
    assert_eq!(phase.target_ns, 500_000);
    assert_eq!(phase.locked_at, Some(64));
    assert!(settled < 64 + 2000 + 100, "{phase:?}");
    assert!(phase.max_error_ns < 20_000, "{phase:?}");
    // The two frames go out in the order of ethercrab's frame slots, so
    // the reference is written before or after the FRMW reads it: one
    // frame's round trip in process (8 µs) either way.
    assert!(max(&error[last..]) < 10_000);
    assert_eq!(phase.off_by_a_quarter, 0);
    assert_eq!(hw.reference_writes_refused(), 0);
    // The clocks within 2 µs throughout (while SYNC0 ramps, the drives'
    // control loops lag the reference a little), within 500 ns once
    // settled (the reference and the slowest part by 110 ns a cycle).
    assert!(
        spread.iter().all(|s| *s < 2_000),
        "{}",
        spread.iter().max().unwrap()
    );
    assert!(spread[settled..].iter().all(|s| *s < 500));
    // The reference follows the MainDevice's clock: its 40 ppm would have
    // moved it by 40 µs in a second.
    let r = &reference[last..];
    assert!(r.iter().max().unwrap() - r.iter().min().unwrap() < 1_000);
}

#[test]
fn a_plain_lrw_lets_the_clocks_and_sync0_drift() {
    use etna_hal_ethercat::hardware::CyclicExchange;
    let n = 2000;
    let (hw, spread, reference, _) = clocks_over(n, CyclicExchange::PlainLrw);
    println!(
        "plain LRW: spread {} → {} ns; reference − MainDevice {} → {} ns",
        spread[0],
        spread[n as usize - 1],
        reference[0],
        reference[n as usize - 1]
    );
    assert_eq!(hw.dc_phase().cycles, 0, "no reference time comes back");
    // The fastest and the slowest clock part at 140 ppm, the reference
    // leaves the MainDevice's clock at 40 ppm: 280 and 80 µs in 2 s.
    assert!(spread[n as usize - 1] > 250_000);
    assert!((reference[n as usize - 1] - reference[0]).abs() > 70_000);
}
