//! The pose EKF's predict and updates and the slip adaption's steps never
//! touch the heap.

use etna_estimation::ekf::{
    AbsolutePoseInputConfig, AbsolutePoseMode, EkfConfig, EkfModel, PoseEkf,
    RelativeMotionMeasurement,
};
use etna_estimation::slip_adaption::{SlipAdaption, SlipAdaptionConfig};

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn ekf_and_slip_adaption_steps_do_not_allocate() {
    let config = EkfConfig {
        absolute_pose: AbsolutePoseInputConfig {
            mode: AbsolutePoseMode::Differential,
            ..AbsolutePoseInputConfig::default()
        },
        ..EkfConfig::default()
    };
    let mut ekf = PoseEkf::new(EkfModel::new(&config).unwrap());
    let mut adaption = SlipAdaption::new(
        &SlipAdaptionConfig {
            segment_length_m: 0.2,
            ..SlipAdaptionConfig::default()
        },
        &[0.1; 6],
    );
    let vo = RelativeMotionMeasurement {
        interval_s: 0.07,
        delta_position: [0.021, 0.0, 0.0],
        delta_rpy: [0.0, 0.0, 0.007],
        variance: [4e-6; 6],
    };
    etna_alloc_counter::assert_counter_installed();
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        ekf.start(0.0, &[0.0; 3], &[0.0; 3], &[0.3, 0.0, 0.0]);
        for k in 1..=1000 {
            let t = k as f64 * 0.01;
            ekf.imu(t, &[0.0, 0.0, 0.1], &[0.0, 0.03, 9.81], &[0.0; 3]);
            ekf.wheel_odometry(t, &[0.3, 0.0]);
            if k % 7 == 0 {
                ekf.vo(t, &vo, true);
                ekf.absolute_pose(t, &[0.003 * k as f64, 0.0, 0.0], &[0.0; 3]);
            }
            ekf.check_timeouts(t);
            adaption.odometry(0.01, &[0.3, 0.0, 0.1], 0.05, -0.02, 0.0);
            if k % 2 == 0 {
                adaption.reference(&[0.003 * k as f64, 0.0, 0.001 * k as f64]);
            }
        }
    });
    assert_eq!(blocks, 0, "the EKF or the slip adaption allocated");
    assert!(ekf.state().is_finite());
    assert!(adaption.counts().0 + adaption.counts().1 > 10);
}
