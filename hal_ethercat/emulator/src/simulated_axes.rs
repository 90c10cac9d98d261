//! The emulated drives' axes moved by hal_sim's simulator: the plant that
//! makes a mission through EtherCAT frames the same mission as on
//! `hal_sim`. Each process-data cycle the eight drives' commands (in drive
//! units, ring order) become one [`ActuatorCommand`], the simulator
//! ([`SimHardware`]) steps one bus cycle under it, and its measurements go
//! back into the drives' feedback: the encoders' angles, the rates, the
//! wheel torque and current. The IMU, VO and ground-truth samples of the
//! same step are kept for the emulator process, which publishes them as
//! the robot's sensors off the bus do (`etna/sensors/*`).
//!
//! A drive that is not in Operation enabled does not follow its target:
//! its steering holds where it stands, its wheel stands still (velocity
//! zero), as a disabled drive with its brake closed does.

use etna_contracts::N_WHEELS;
use etna_hal::{ActuatorCommand, Cycle, Hardware, HardwareState, WheelMode};
use etna_hal_ethercat::axis::{AxisUnits, OutOfRange};
use etna_hal_ethercat::bus_config::{AxisKind, BusConfig};
use etna_hal_ethercat::emulator::{AxisCommand, AxisFeedback, Plant};
use etna_hal_ethercat::pdo::mode;
use etna_hal_sim::SimHardware;

/// One ring position's axis.
#[derive(Debug, Clone, Copy)]
struct RingAxis {
    kind: AxisKind,
    index: usize,
    units: AxisUnits,
}

/// hal_sim's simulator behind the emulated drives.
pub struct SimulatedAxes {
    hardware: SimHardware,
    /// By ring position.
    axes: Vec<RingAxis>,
    command: ActuatorCommand,
    state: HardwareState,
    /// Process-data cycles stepped so far (the simulator's tick).
    steps: u64,
}

impl SimulatedAxes {
    /// The simulator `hardware` behind the drives of `config` (ring order
    /// by `position`). `Err` names a bus file that does not drive each of
    /// the four wheels and steering axes exactly once.
    pub fn new(hardware: SimHardware, config: &BusConfig) -> Result<Self, String> {
        let mut entries: Vec<_> = config.slave.iter().collect();
        entries.sort_by_key(|e| e.position);
        let mut seen = [[false; N_WHEELS]; 2];
        for e in &entries {
            let k = usize::from(e.axis == AxisKind::Steering);
            if e.index >= N_WHEELS || seen[k][e.index] {
                return Err(format!(
                    "slave `{}`: {:?} axis {} is not one of the {N_WHEELS} axes of its kind, \
                     or is driven twice",
                    e.name, e.axis, e.index
                ));
            }
            seen[k][e.index] = true;
        }
        if seen.iter().flatten().any(|s| !s) {
            return Err(format!(
                "the bus file drives {} axes; the simulator needs every wheel and steering axis",
                entries.len()
            ));
        }
        let mut plant = Self {
            hardware,
            axes: entries
                .iter()
                .map(|e| RingAxis {
                    kind: e.axis,
                    index: e.index,
                    units: e.units(),
                })
                .collect(),
            command: ActuatorCommand::default(),
            state: HardwareState::default(),
            steps: 0,
        };
        // The encoders before the first cycle, so that a disabled steering
        // drive holds the simulator's initial angle, not 0.
        let cycle = Cycle {
            tick: 0,
            period_s: etna_contracts::TICK_S,
        };
        plant
            .hardware
            .read(&cycle, &mut plant.state)
            .map_err(|e| e.to_string())?;
        plant.state.imu = None;
        plant.state.vo = None;
        plant.state.ground_truth = None;
        Ok(plant)
    }

    /// What the simulator measured at the last step (its IMU, VO and
    /// ground-truth samples only if they were due at that step).
    pub fn state(&self) -> &HardwareState {
        &self.state
    }

    /// Process-data cycles stepped so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The drives' commands as one actuator command: targets of enabled
    /// drives in their mode, the rest held. The wheels are in torque mode
    /// only when every enabled wheel drive is in CST (a disabled one then
    /// gets no torque).
    fn actuator_command(&mut self, commands: &[AxisCommand]) {
        let c = &mut self.command;
        *c = ActuatorCommand::safe(self.state.platform.steering_angle);
        let enabled = |a: &AxisCommand| a.enabled && !a.braking;
        let wheels = || {
            self.axes
                .iter()
                .zip(commands)
                .filter(|(a, _)| a.kind == AxisKind::Wheel)
        };
        let torque = wheels().any(|(_, d)| enabled(d))
            && wheels().all(|(_, d)| !enabled(d) || d.mode == mode::CST);
        c.wheel_mode = if torque {
            WheelMode::Torque
        } else {
            WheelMode::Velocity
        };
        for (a, d) in self.axes.iter().zip(commands) {
            if !enabled(d) {
                continue;
            }
            match (a.kind, d.mode) {
                (AxisKind::Steering, mode::CSP) => {
                    c.steering[a.index] = a.units.counts_to_position(d.target_position);
                }
                (AxisKind::Wheel, mode::CSV) if !torque => {
                    c.wheel_speed[a.index] = a.units.counts_to_velocity(d.target_velocity);
                }
                (AxisKind::Wheel, mode::CST) if torque => {
                    c.wheel_torque[a.index] = a.units.permille_to_torque(d.target_torque);
                }
                // Any other mode: the drive does not move its axis.
                _ => {}
            }
        }
    }
}

/// `r`, or the end of the integer range it overflowed (a drive's
/// feedback saturates; it does not wrap).
fn clamp<T: Copy>(r: Result<T, OutOfRange>, lo: T, hi: T) -> T {
    match r {
        Ok(v) => v,
        Err(e) if e.value < 0.0 => lo,
        Err(_) => hi,
    }
}

impl Plant for SimulatedAxes {
    fn step(&mut self, dt_s: f64, commands: &[AxisCommand], feedback: &mut [AxisFeedback]) {
        self.actuator_command(commands);
        let cycle = Cycle {
            tick: self.steps,
            period_s: dt_s,
        };
        // SimHardware's write and read cannot fail (the simulation has no
        // bus to lose); an error would leave the last state in place.
        let _ = self.hardware.write(&cycle, &self.command);
        self.state.imu = None;
        self.state.vo = None;
        self.state.ground_truth = None;
        let _ = self.hardware.read(&cycle, &mut self.state);
        self.steps += 1;
        let p = &self.state.platform;
        for (a, f) in self.axes.iter().zip(feedback.iter_mut()) {
            let u = &a.units;
            let i = a.index;
            let (angle, rate) = match a.kind {
                AxisKind::Steering => (p.steering_angle[i], p.steering_rate[i]),
                AxisKind::Wheel => (p.wheel_angle[i], p.wheel_speed[i]),
            };
            f.position = clamp(u.position_to_counts(angle), i32::MIN, i32::MAX);
            f.velocity = clamp(u.velocity_to_counts(rate), i32::MIN, i32::MAX);
            (f.torque, f.current) = match a.kind {
                AxisKind::Steering => (0, 0),
                AxisKind::Wheel => {
                    let current = u.per_mille_from_current(p.wheel_current[i]);
                    (
                        clamp(u.torque_to_permille(p.wheel_torque[i]), i16::MIN, i16::MAX),
                        clamp(current, i16::MIN, i16::MAX),
                    )
                }
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn plant() -> (SimulatedAxes, BusConfig) {
        let bus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/ethercat/lru2.toml");
        let config = BusConfig::parse(&bus, &std::fs::read_to_string(&bus).unwrap()).unwrap();
        let scenario = etna_scenario::load_or_default(None, None).unwrap();
        let sim_config = etna_hal_sim::config::SimConfig::from_scenario(&scenario).unwrap();
        let sim = etna_hal_sim::build_simulator(&scenario.platform, &sim_config).unwrap();
        let hardware = SimHardware::new(sim, &sim_config);
        (SimulatedAxes::new(hardware, &config).unwrap(), config)
    }

    /// The commands of enabled drives: steering to `steer` rad (CSP),
    /// wheels at `speed` rad/s (CSV), in ring order.
    fn commands(config: &BusConfig, steer: f64, speed: f64, enabled: bool) -> Vec<AxisCommand> {
        let mut entries: Vec<_> = config.slave.iter().collect();
        entries.sort_by_key(|e| e.position);
        entries
            .iter()
            .map(|e| {
                let u = e.units();
                let mut c = AxisCommand {
                    enabled,
                    ..AxisCommand::default()
                };
                match e.axis {
                    AxisKind::Steering => {
                        c.mode = mode::CSP;
                        c.target_position = u.position_to_counts(steer).unwrap();
                    }
                    AxisKind::Wheel => {
                        c.mode = mode::CSV;
                        c.target_velocity = u.velocity_to_counts(speed).unwrap();
                    }
                }
                c
            })
            .collect()
    }

    #[test]
    fn the_simulator_follows_enabled_drives_and_its_feedback_comes_back_in_drive_units() {
        let (mut p, config) = plant();
        let mut feedback = vec![AxisFeedback::default(); 8];
        let held = commands(&config, 0.3, 2.0, false);
        for _ in 0..200 {
            p.step(1e-3, &held, &mut feedback);
        }
        // Disabled drives: the wheels stand, the steering holds.
        let s = p.state().platform;
        assert!(s.wheel_speed.iter().all(|w| w.abs() < 1e-9), "{s:?}");
        assert!(s.steering_angle.iter().all(|a| a.abs() < 1e-6), "{s:?}");

        let go = commands(&config, 0.3, 2.0, true);
        let mut imu = 0;
        for _ in 0..1000 {
            p.step(1e-3, &go, &mut feedback);
            imu += usize::from(p.state().imu.is_some());
        }
        let s = p.state().platform;
        for i in 0..N_WHEELS {
            assert!((s.steering_angle[i] - 0.3).abs() < 0.01, "{s:?}");
            assert!((s.wheel_speed[i] - 2.0).abs() < 0.05, "{s:?}");
        }
        // Feedback in counts: what the simulator measured, converted back.
        let mut entries: Vec<_> = config.slave.iter().collect();
        entries.sort_by_key(|e| e.position);
        for (e, f) in entries.iter().zip(&feedback) {
            let u = e.units();
            let (angle, rate) = match e.axis {
                AxisKind::Steering => (s.steering_angle[e.index], s.steering_rate[e.index]),
                AxisKind::Wheel => (s.wheel_angle[e.index], s.wheel_speed[e.index]),
            };
            assert!(
                (u.counts_to_position(f.position) - angle).abs() < 1e-4,
                "{}",
                e.name
            );
            assert!(
                (u.counts_to_velocity(f.velocity) - rate).abs() < 1e-4,
                "{}",
                e.name
            );
        }
        // The IMU's 100 Hz over 1 s of steps, for the sensor publisher.
        assert!((99..=101).contains(&imu), "{imu} IMU samples");
        assert_eq!(p.steps(), 1200);
    }

    #[test]
    fn a_bus_file_without_every_axis_is_refused_naming_the_slave() {
        let (_, mut config) = plant();
        config.slave[1].index = 0;
        config.slave[3].index = 0;
        let scenario = etna_scenario::load_or_default(None, None).unwrap();
        let sim_config = etna_hal_sim::config::SimConfig::from_scenario(&scenario).unwrap();
        let sim = etna_hal_sim::build_simulator(&scenario.platform, &sim_config).unwrap();
        let err = SimulatedAxes::new(SimHardware::new(sim, &sim_config), &config)
            .err()
            .unwrap();
        assert!(err.contains("slave `steering_fr`"), "{err}");
    }
}
