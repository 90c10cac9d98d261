//! [`SimHardware`]: the simulated robot behind the generic HAL's
//! [`Hardware`] trait. A [`RobotSimulator`] plays the drives, the
//! [`SensorSuite`] the encoders, IMU, VO and ground truth. Every
//! HAL-boundary rule lives in `etna_hal::HalNode`.

use crate::config::SimConfig;
use crate::sensors::SensorSuite;
use crate::simulator::RobotSimulator;
use etna_hal::{
    ActuatorCommand, Cycle, GroundTruthMeasurement, Hardware, HardwareError, HardwareInfo,
    HardwareState, ImuMeasurement, VoMeasurement,
};

/// Name of the simulated HAL in graphs and diagnostics.
pub const HAL_SIM_NAME: &str = "hal_sim";

/// A simulator and its sensors as hardware.
pub struct SimHardware {
    sim: Box<dyn RobotSimulator>,
    sensors: SensorSuite,
}

impl SimHardware {
    /// `sim` with the sensors of `config`.
    pub fn new(sim: Box<dyn RobotSimulator>, config: &SimConfig) -> Self {
        Self {
            sim,
            sensors: SensorSuite::new(config),
        }
    }

    /// The simulator (for in-process inspection).
    pub fn simulator(&self) -> &dyn RobotSimulator {
        self.sim.as_ref()
    }
}

impl Hardware for SimHardware {
    fn configure(&mut self) -> Result<HardwareInfo, HardwareError> {
        Ok(HardwareInfo {
            name: HAL_SIM_NAME,
            simulated: true,
            arm_joints: self.sim.state().arm_joints,
        })
    }

    fn activate(&mut self) -> Result<(), HardwareError> {
        Ok(())
    }

    /// Steps the simulation over the command's period.
    fn write(&mut self, cycle: &Cycle, command: &ActuatorCommand) -> Result<(), HardwareError> {
        self.sim.step(command, cycle.period_s);
        Ok(())
    }

    /// Samples the sensors due at this tick: encoder angles, the drives'
    /// rates, currents and torque estimates, and the scheduled IMU, VO and
    /// ground-truth samples.
    fn read(&mut self, cycle: &Cycle, state: &mut HardwareState) -> Result<(), HardwareError> {
        let s = self.sim.state();
        let sensed = self.sensors.sample(cycle.tick, s);
        let p = &mut state.platform;
        p.steering_angle = sensed.encoders.steering_angle;
        p.steering_rate = s.steering_rate;
        p.wheel_angle = sensed.encoders.wheel_angle;
        p.wheel_speed = s.wheel_speed;
        p.wheel_current = s.wheel_current;
        p.wheel_torque = s.wheel_torque;
        p.bogie_angle = s.bogie_angle;
        let a = &mut state.arm;
        a.joints = s.arm_joints;
        a.q = s.arm_q;
        a.qd = s.arm_qd;
        a.tau = s.arm_tau;
        a.ee_wrench = s.arm_ee_wrench;
        state.imu = sensed.imu.map(|r| ImuMeasurement {
            angular_velocity: r.angular_velocity,
            linear_acceleration: r.linear_acceleration,
            orientation_rpy: r.orientation_rpy,
        });
        state.vo = sensed.vo.map(|r| VoMeasurement {
            interval_ticks: r.interval_ticks,
            delta_position: r.delta_position,
            delta_rpy: r.delta_rpy,
            variance: r.variance,
            valid: r.valid,
        });
        state.ground_truth = sensed.ground_truth.map(|g| GroundTruthMeasurement {
            position: g.position,
            orientation_rpy: g.orientation_rpy,
            orientation_xyzw: g.orientation_xyzw,
            body_velocity: g.body_velocity,
        });
        Ok(())
    }

    fn deactivate(&mut self) -> Result<(), HardwareError> {
        Ok(())
    }

    /// The simulation itself cannot fail; the safe commands the HAL writes
    /// from now on are the safe state.
    fn on_error(&mut self, _error: &HardwareError) -> Result<(), HardwareError> {
        Ok(())
    }
}
