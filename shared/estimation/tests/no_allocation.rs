//! The estimator's step never touches the heap.

use etna_estimation::{OdometryPoseConfig, OdometryPoseEstimator};
use etna_model::platform::PlatformModel;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn estimator_step_does_not_allocate() {
    let model = PlatformModel::lru();
    let mut est =
        OdometryPoseEstimator::new(&model, &OdometryPoseConfig::default(), [0.0; 3]).unwrap();
    etna_alloc_counter::assert_counter_installed();
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        for k in 0..1000 {
            let gyro = if k % 10 == 0 { Some(0.1) } else { None };
            est.step(0.001, &[0.1, 0.1, -0.1, -0.1], &[3.0; 4], gyro);
        }
    });
    assert_eq!(blocks, 0, "the estimator step allocated");
}
