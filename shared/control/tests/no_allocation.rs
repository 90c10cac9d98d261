//! The per-cycle step functions of etna-control never touch the heap.
//! (Counted per thread: see `etna_alloc_counter`.)

use etna_control::trajectory::{
    fill_window, interpolate_window, CsvLimits, CsvTrajectory, FigureEight, FigureEightConfig,
    PlatformTrajectory, Sinusoid, SinusoidConfig, WindowMut, WindowRef,
};
use etna_control::{
    JointPd, JointPdConfig, KanayamaNlc, NlcConfig, SteeringCommand, SteeringLoopConfig,
    SteeringPositionLoop, WheelVelocityInterface,
};
use etna_model::platform::{PlatformModel, SteeringParameters};
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn step_functions_do_not_allocate() {
    // Everything that may allocate is built before the profiler starts counting.
    let model = PlatformModel::lru();
    let mut steering = SteeringPositionLoop::new(&model, &SteeringLoopConfig::default()).unwrap();
    let mut wheels = WheelVelocityInterface::new(&model);
    let nlc = KanayamaNlc::new(&NlcConfig::default()).unwrap();
    let pd = JointPd::new(&JointPdConfig::default(), &[0.0, 3.0, 3.0, 0.0, 0.0, 0.0]).unwrap();
    let eight = FigureEight::new(&FigureEightConfig::default()).unwrap();
    let sinusoid = Sinusoid::new(&SinusoidConfig::default()).unwrap();
    let csv = CsvTrajectory::parse(
        Path::new("t.csv"),
        "t,x,y,theta\n0,0,0,0\n1,0.2,0,0.1\n2,0.4,0.05,0.2\n",
        &CsvLimits::default(),
    )
    .unwrap();
    let mut arrays = [[0.0f64; 64]; 5];

    etna_alloc_counter::assert_counter_installed();
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        let mut measured = [0.0; 4];
        let mut pose = [0.0, 0.05, 0.0];
        for k in 0..500 {
            let t = k as f64 * 0.02;
            let r = eight.sample(t);
            let out = nlc.step(&pose, &r);
            let v = [out.u[0], 0.0, out.u[1]];
            let s = steering.step(&SteeringCommand::BodyVelocity(v), &measured);
            let w = wheels.step(&v, &s);
            measured = s.setpoint;
            pose[0] += w.body_velocity[0] * 0.02 * pose[2].cos();
            pose[1] += w.body_velocity[0] * 0.02 * pose[2].sin();
            pose[2] += w.body_velocity[2] * 0.02;
            let p = SteeringParameters {
                beta: 0.1,
                kappa: 0.5,
                nu: 0.2,
            };
            steering.step(&SteeringCommand::Parameters(p), &measured);
            sinusoid.sample(t);
            csv.sample(t * 0.1);
            pd.step(&[0.1; 6], &[0.0; 6], Some(&[1.0; 6]));
        }
        let [x, y, theta, v, omega] = &mut arrays;
        fill_window(
            &eight,
            1.0,
            0.1,
            64,
            &mut WindowMut {
                x,
                y,
                theta,
                v,
                omega,
            },
        );
        let [x, y, theta, v, omega] = &arrays;
        let window = WindowRef {
            x,
            y,
            theta,
            v,
            omega,
        };
        assert!(interpolate_window(1.0, 0.1, 64, &window, 2.345).is_some());
    });
    assert_eq!(blocks, 0, "a step function allocated");
}
