//! The estimator's step never touches the heap.

use etna_estimation::{OdometryPoseConfig, OdometryPoseEstimator};
use etna_model::platform::PlatformModel;

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

#[test]
fn estimator_step_does_not_allocate() {
    let model = PlatformModel::lru();
    let mut est =
        OdometryPoseEstimator::new(&model, &OdometryPoseConfig::default(), [0.0; 3]).unwrap();
    let _profiler = dhat::Profiler::builder().testing().build();
    let before = dhat::HeapStats::get();
    for k in 0..1000 {
        let gyro = if k % 10 == 0 { Some(0.1) } else { None };
        est.step(0.001, &[0.1, 0.1, -0.1, -0.1], &[3.0; 4], gyro);
    }
    let after = dhat::HeapStats::get();
    assert_eq!(
        after.total_blocks, before.total_blocks,
        "the estimator step allocated"
    );
}
