//! Real-time factor of the physics core: simulated seconds per wall-clock
//! second for a 60 s drive on the Etna terrain at 1 kHz.
//!
//! `CARGO_TARGET_DIR=/work/target-physics cargo run --release -p etna-hal-sim --example physics_rtf`

use etna_hal_sim::physics::params::PhysicsParams;
use etna_hal_sim::physics::terrain::Terrain;
use etna_hal_sim::physics::PhysicsSim;
use etna_hal_sim::{ActuatorCommand, RobotSimulator, WheelMode};
use etna_model::{PlatformModel, N_WHEELS};
use std::time::Instant;

fn main() {
    let model = PlatformModel::lru();
    let mut sim = PhysicsSim::with_terrain(
        &model,
        &PhysicsParams::default(),
        Terrain::etna(),
        1,
        [10.0, 10.0, 0.7],
        &[],
    );
    let twist = [0.3, 0.0, 0.05];
    let mut cmd = ActuatorCommand {
        wheel_mode: WheelMode::Velocity,
        ..ActuatorCommand::default()
    };
    for i in 0..N_WHEELS {
        let [lx, ly] = model.wheel_positions[i];
        let (vx, vy) = (twist[0] - twist[2] * ly, twist[1] + twist[2] * lx);
        cmd.steering[i] = vy.atan2(vx);
        cmd.wheel_speed[i] = vx.hypot(vy) / model.wheel_radius;
    }
    let dt = 1e-3;
    let steps = 60_000;
    let start = Instant::now();
    for _ in 0..steps {
        sim.step(&cmd, dt);
    }
    let wall = start.elapsed().as_secs_f64();
    let s = sim.state();
    println!(
        "simulated {:.1} s in {:.3} s wall: real-time factor {:.1}x ({:.2} µs/step); final pose ({:.2}, {:.2}, {:.2}) m",
        steps as f64 * dt,
        wall,
        steps as f64 * dt / wall,
        wall / steps as f64 * 1e6,
        s.position[0],
        s.position[1],
        s.position[2]
    );
}
