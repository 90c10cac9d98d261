//! Training on a simulated error process with a known slope-dependent bias
//! learns the residual.

use etna_train::synthetic_drive::{simulate, write_recording, SyntheticDrive};
use etna_train::training::{explained_variance, Initialization};
use etna_train::{train, Dataset, SplitOptions, TrainOptions};

#[test]
fn training_learns_the_slope_dependent_residual() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("drive.mcap");
    // 2.5 laps at 10 Hz: the two validation blocks fall on the slope (40–49 s
    // and 89–98 s of 40 s laps), where the residual varies.
    write_recording(
        &path,
        &simulate(&SyntheticDrive::of_duration(100.0, 10.0, 3)),
    )
    .unwrap();
    let dataset = Dataset::from_recordings(&[path], SplitOptions::default()).unwrap();
    assert!(dataset.train_len() > 500, "{}", dataset.train_len());
    let options = TrainOptions {
        epochs: 60,
        patience: 12,
        ..TrainOptions::default()
    };
    let outcome = train(&dataset, &options, Initialization::Fresh).unwrap();
    let first = outcome.history[0].validation;
    let best = outcome.best.validation;
    // Standardised targets have unit variance: the bias explains most of it.
    assert!(best < 0.3, "validation loss {best} (first epoch {first})");
    assert!(
        best < 0.5 * first,
        "validation loss {best} vs first epoch {first}"
    );
    let r2 = explained_variance(&outcome.parameters, &dataset).unwrap();
    // The lateral and heading drift are set by the roll on the slope.
    assert!(r2[1] > 0.7 && r2[2] > 0.7, "R² {r2:?}");
    // The kept epoch is the best one seen.
    assert!(outcome.history.iter().all(|h| h.validation >= best));
}

#[test]
fn the_same_seed_trains_the_same_network() {
    let drive = SyntheticDrive::of_duration(30.0, 10.0, 5);
    let dataset = Dataset::from_cycles(
        &[("d.mcap".into(), simulate(&drive))],
        SplitOptions::default(),
    )
    .unwrap();
    let options = TrainOptions {
        epochs: 2,
        ..TrainOptions::default()
    };
    let a = train(&dataset, &options, Initialization::Fresh).unwrap();
    let b = train(&dataset, &options, Initialization::Fresh).unwrap();
    assert_eq!(a.parameters, b.parameters);
    let c = train(
        &dataset,
        &TrainOptions { seed: 2, ..options },
        Initialization::Fresh,
    )
    .unwrap();
    assert_ne!(a.parameters, c.parameters);
}
