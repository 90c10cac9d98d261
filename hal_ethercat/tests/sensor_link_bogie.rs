//! The bogie angles ρ_1, ρ_2 off the drive bus reach the EtherCAT HAL's
//! platform state: a sensor publisher (the emulator's, a driver's) → the
//! HAL's sensor subscriber over iceoryx2 (`etna/sensors/bogie`), in
//! process on an iceoryx2 prefix of this test's own. The angle crosses; an
//! invalid one (out of range, NaN) is refused and counted and the last
//! valid one stays; a tick without a new sample holds it too (the HAL
//! publishes `PlatformState` every tick, and a 0 would read as flat
//! ground); in `EtherCatHardware::read` the drives' fields do not
//! overwrite it, and the HAL's side of the cycle does not allocate.

use etna_hal::command::ActuatorCommand;
use etna_hal::hardware::{Cycle, Hardware, HardwareState};
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::emulator::Emulator;
use etna_hal_ethercat::hardware::EtherCatHardware;
use etna_hal_ethercat::sensor_link::{SensorFeed, SensorPublisher, SensorSubscriber};
use etna_runtime::ipc::PREFIX_ENV;
use etna_runtime::ipc_files::PrefixFiles;
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

/// The simulator's state as the emulator publishes it, with bogie angles `rho`.
fn sensed(rho: [f64; 2]) -> HardwareState {
    let mut s = HardwareState::default();
    s.platform.bogie_angle = rho;
    s
}

fn cycle(tick: u64) -> Cycle {
    Cycle {
        tick,
        period_s: 1e-3,
    }
}

#[test]
fn bogie_angles_cross_to_the_hal_invalid_ones_are_refused_and_the_last_valid_one_is_held() {
    etna_alloc_counter::assert_counter_installed();
    // The only test of this binary: the prefix is set before any iceoryx2
    // node exists and no other test reads the environment meanwhile.
    let prefix = format!("etbogie{}_", std::process::id());
    std::env::set_var(PREFIX_ENV, &prefix);
    let _cleanup = PrefixFiles::new(prefix);

    // The subscriber first: the services keep no history.
    let mut feed = SensorSubscriber::new("bogie_test_hal").expect("subscriber");
    let mut sensors = SensorPublisher::new("bogie_test_sensors").expect("publisher");

    // Before any sample: 0, flat ground.
    let mut hal = HardwareState::default();
    hal.platform.bogie_angle = [9.0, 9.0];
    feed.read(&mut hal);
    assert_eq!(hal.platform.bogie_angle, [0.0, 0.0]);

    // The angle crosses (and nothing else: the state has no IMU, VO, truth).
    sensors.publish(1, &sensed([0.12, -0.08])).unwrap();
    feed.read(&mut hal);
    assert_eq!(hal.platform.bogie_angle, [0.12, -0.08]);
    assert_eq!((hal.imu, hal.vo, hal.ground_truth), (None, None, None));
    assert_eq!(feed.refused(), 0);

    // A tick without a new sample holds it, into a fresh state too.
    let mut next = HardwareState::default();
    feed.read(&mut next);
    assert_eq!(next.platform.bogie_angle, [0.12, -0.08]);

    // Out of range (|ρ| > π/2) and NaN: refused, counted, the last valid one held.
    sensors.publish(2, &sensed([0.1, -2.0])).unwrap();
    feed.read(&mut hal);
    assert_eq!(hal.platform.bogie_angle, [0.12, -0.08]);
    assert_eq!(feed.refused(), 1);
    sensors.publish(3, &sensed([f64::NAN, 0.0])).unwrap();
    feed.read(&mut hal);
    assert_eq!(hal.platform.bogie_angle, [0.12, -0.08]);
    assert_eq!(feed.refused(), 2);

    // Several in one tick: the newest valid one, an invalid newest refused.
    sensors.publish(4, &sensed([0.2, 0.1])).unwrap();
    sensors.publish(5, &sensed([0.3, 0.2])).unwrap();
    sensors.publish(6, &sensed([f64::INFINITY, 0.2])).unwrap();
    feed.read(&mut hal);
    assert_eq!(hal.platform.bogie_angle, [0.3, 0.2]);
    assert_eq!(feed.refused(), 3);

    // In the HAL's read: the drives' fields from the PDOs, the bogie
    // angles from the feed, neither overwriting the other.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ethercat/lru2.toml");
    let config = BusConfig::parse(&path, &std::fs::read_to_string(&path).unwrap()).unwrap();
    let emulator = Emulator::new(&config);
    let mut hw = EtherCatHardware::emulated(config, emulator);
    hw.set_sensor_feed(Box::new(feed));
    hw.configure().expect("configure");
    hw.activate().expect("activate");
    let cmd = ActuatorCommand {
        steering: [0.1, -0.2, 0.3, -0.4],
        ..ActuatorCommand::default()
    };
    let mut state = HardwareState::default();
    for tick in 0..500 {
        hw.write(&cycle(tick), &cmd).unwrap();
        if tick == 400 {
            sensors.publish(tick, &sensed([-0.25, 0.15])).unwrap();
        }
        hw.read(&cycle(tick), &mut state).unwrap();
        let expected = if tick < 400 {
            [0.3, 0.2]
        } else {
            [-0.25, 0.15]
        };
        assert_eq!(state.platform.bogie_angle, expected, "tick {tick}");
    }
    assert!(
        (state.platform.steering_angle[2] - 0.3).abs() < 1e-3,
        "{:?}",
        state.platform.steering_angle
    );
    assert_eq!(hw.sensor_samples_refused(), 3);

    // The cycle with a valid bogie sample each tick: the HAL's side (write,
    // read with the feed) allocates nothing; the publisher is the
    // emulator's, another process, and runs outside the count.
    let mut blocks = 0;
    for tick in 500..700 {
        let rho = [0.001 * (tick - 500) as f64, -0.1];
        sensors.publish(tick, &sensed(rho)).unwrap();
        let ((), n) = etna_alloc_counter::allocations_during(|| {
            hw.write(&cycle(tick), &cmd).unwrap();
            hw.read(&cycle(tick), &mut state).unwrap();
        });
        blocks += n;
        assert_eq!(state.platform.bogie_angle, rho, "tick {tick}");
    }
    // At most ethercrab's one timer node on a starved async-io thread (see
    // hardware_emulated.rs); a per-cycle allocation would show 200.
    assert!(blocks <= 1, "{blocks} allocations in 200 cycles");
}
