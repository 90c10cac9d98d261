//! The adapter on its real raw-socket path: a veth pair, one end in a
//! network namespace of this test where `ethercat_emulator` answers as the
//! LRU's ring of eight drives, the other end the adapter's interface.
//! Every drive reaches Operation enabled, the cyclic exchange runs at
//! 1 kHz, an injected drive fault is reported and a fault reset recovers
//! it, and the link pulled (the adapter's end set down) fails the
//! exchange within three cycles, which is where the HAL's safe state
//! follows (`Hal::tick` answers a `write` error with `on_error`).
//!
//! It needs root (network namespaces, veth, CAP_NET_RAW) and `ip`
//! (iproute2); without them it says why and passes without running.

use etna_hal::command::ActuatorCommand;
use etna_hal::hardware::{Cycle, Hardware, HardwareState};
use etna_hal::WheelMode;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::cia402::State;
use etna_hal_ethercat::hardware::EtherCatHardware;
use etna_hal_ethercat::raw_socket::RawSocketBus;
use etna_hal_ethercat::veth_ring::{ip, VethRing};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

fn bus_file() -> PathBuf {
    etna_tests::workspace().join("config/ethercat/lru2.toml")
}

fn config() -> BusConfig {
    let path = bus_file();
    let text = std::fs::read_to_string(&path).unwrap();
    BusConfig::parse(&path, &text).unwrap()
}

fn command() -> ActuatorCommand {
    ActuatorCommand {
        steering: [0.1, -0.2, 0.3, -0.4],
        wheel_mode: WheelMode::Velocity,
        wheel_speed: [1.0, 1.5, -1.0, 0.5],
        ..ActuatorCommand::default()
    }
}

type Adapter = EtherCatHardware<RawSocketBus<'static>>;

/// One write and one read per 1 ms tick (absolute releases); the
/// wake-up lateness of each, µs, and the first error with its tick.
fn run_cycles(
    hw: &mut Adapter,
    ticks: std::ops::Range<u64>,
    state: &mut HardwareState,
) -> (Vec<f64>, Option<(u64, String)>) {
    let cmd = command();
    let mut lateness = Vec::with_capacity((ticks.end - ticks.start) as usize);
    let t0 = Instant::now();
    let first = ticks.start;
    for tick in ticks {
        let release = t0 + Duration::from_millis(tick - first);
        if let Some(d) = release.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        lateness.push(Instant::now().duration_since(release).as_secs_f64() * 1e6);
        let cycle = Cycle {
            tick,
            period_s: 1e-3,
        };
        if let Err(e) = hw.write(&cycle, &cmd).and_then(|_| hw.read(&cycle, state)) {
            return (lateness, Some((tick, e.to_string())));
        }
    }
    (lateness, None)
}

fn all_enabled(hw: &Adapter) -> bool {
    (0..8).all(|p| State::from_statusword(hw.inputs(p).statusword) == Some(State::OperationEnabled))
}

#[test]
fn over_a_veth_pair_the_drives_enable_a_fault_resets_and_a_pulled_link_fails_within_three_cycles() {
    // Its thread runs at SCHED_FIFO: not beside a realtime graph.
    let _realtime = etna_tests::realtime_slot();
    if let Some(why) = crate::hw_emulated_mission::cannot_make_netns_and_veth() {
        eprintln!("veth test skipped: {why}");
        return;
    }
    let mut ring = VethRing::new(&etna_tests::bin("ethercat_emulator"), &bus_file())
        .unwrap_or_else(|e| panic!("the emulator on a veth pair: {e}"));
    // The adapter's thread as the HAL's would run: SCHED_FIFO (below the
    // emulator), where chrt can grant it.
    let tid = nix::unistd::gettid().to_string();
    let _ = Command::new("chrt").args(["-f", "-p", "40", &tid]).status();
    let mut hw = EtherCatHardware::raw_socket(config(), Some(&ring.adapter_end))
        .unwrap_or_else(|e| panic!("adapter on {}: {e}", ring.adapter_end));
    // Until the link is pulled, a frame may take 20 ms: this VM stalls a
    // process for more than the default 2 ms a few times a minute
    // (cyclictest's max in perf/baseline), which would fail an exchange
    // that real drives answer within microseconds.
    hw.set_frame_timeout(Duration::from_millis(20));
    let info = hw.configure().expect("configure over the veth pair");
    assert!(!info.simulated, "a raw socket is the real path");
    hw.activate().expect("activate over the veth pair");
    assert!(all_enabled(&hw));

    // Cyclic exchange, 2 s at 1 kHz.
    let mut state = HardwareState::default();
    let (lateness, err) = run_cycles(&mut hw, 0..2000, &mut state);
    assert_eq!(err, None, "cyclic exchange");
    let cmd = command();
    for i in 0..4 {
        assert!(
            (state.platform.wheel_speed[i] - cmd.wheel_speed[i]).abs() < 1e-3,
            "wheel {i}: {}",
            state.platform.wheel_speed[i]
        );
        assert!((state.platform.steering_angle[i] - cmd.steering[i]).abs() < 1e-4);
    }
    let mut sorted = lateness.clone();
    sorted.sort_by(f64::total_cmp);
    let p99 = sorted[sorted.len() * 99 / 100];

    // A drive fault: reported by the next reads, reset on command.
    ring.inject("fault 2 0x2310");
    let (_, err) = run_cycles(&mut hw, 2000..2100, &mut state);
    let (fault_tick, why) = err.expect("the drive fault is reported");
    assert!(why.contains("ring position 2"), "{why}");
    hw.on_error(&etna_hal::hardware::HardwareError::new(
        etna_hal::hardware::HardwareStage::Read,
        "drive fault",
    ))
    .expect("quick stop reaches the drives");
    hw.reset_faults();
    let mut recovered = None;
    for tick in fault_tick + 1..fault_tick + 200 {
        let c = Cycle {
            tick,
            period_s: 1e-3,
        };
        if hw.write(&c, &cmd).is_ok() && hw.read(&c, &mut state).is_ok() && all_enabled(&hw) {
            recovered = Some(tick - fault_tick);
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let recovered = recovered.expect("the fault reset brings drive 2 back");

    // The link pulled: the adapter's end down.
    let (_, err) = run_cycles(&mut hw, 3000..3100, &mut state);
    assert_eq!(err, None, "after the reset");
    // The default frame timeout (2 ms) from here: how fast the pull is seen.
    hw.set_frame_timeout(Duration::from_micros(u64::from(
        config().bus.frame_timeout_us,
    )));
    ip(&["link", "set", &ring.adapter_end, "down"]).unwrap();
    let (_, err) = run_cycles(&mut hw, 4000..4100, &mut state);
    let (lost_tick, why) = err.expect("the pulled link fails the exchange");
    let cycles = lost_tick - 4000 + 1;
    assert!(cycles <= 3, "failed after {cycles} cycles: {why}");
    assert!(why.contains("bus lost"), "{why}");
    eprintln!(
        "veth: 8 drives enabled; 2000 cycles, wake-up lateness p99 {p99:.0} µs; \
         drive fault reported at tick {fault_tick}, recovered {recovered} cycles after the reset; \
         link down: exchange failed in cycle {cycles} ({why}); frames {:?}",
        hw.transport().stats
    );
}
