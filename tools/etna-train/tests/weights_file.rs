//! The weights file as PyTorch and the Python `safetensors` reader see it.

use etna_train::inference::CandleForward;
use etna_train::synthetic_drive::{simulate, SyntheticDrive};
use etna_train::training::Initialization;
use etna_train::weights_file::FORMAT;
use etna_train::{
    read_weights, train, write_weights, Dataset, SplitOptions, TrainOptions, TrainingProvenance,
    WeightsFile,
};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A briefly trained network on a 40 s synthetic drive.
fn trained_weights() -> (WeightsFile, Dataset) {
    let drive = SyntheticDrive::of_duration(40.0, 10.0, 7);
    let dataset = Dataset::from_cycles(
        &[(PathBuf::from("drive.mcap"), simulate(&drive))],
        SplitOptions::default(),
    )
    .unwrap();
    let options = TrainOptions {
        epochs: 2,
        ..TrainOptions::default()
    };
    let outcome = train(&dataset, &options, Initialization::Fresh).unwrap();
    let weights = WeightsFile {
        parameters: outcome
            .parameters
            .iter()
            .map(|(n, v)| (n.to_string(), v.clone()))
            .collect(),
        standardization: dataset.standardization.clone(),
        provenance: TrainingProvenance {
            recordings: vec![PathBuf::from("/data/drive1.mcap")],
            epochs_run: outcome.history.len(),
            best_epoch: outcome.best.epoch,
            train_loss: outcome.best.train,
            validation_loss: outcome.best.validation,
            train_windows: dataset.train_len(),
            validation_windows: dataset.validation_len(),
            learning_rate: options.learning_rate,
            batch: options.batch,
            patience: options.patience,
            max_epochs: options.epochs,
            validation_fraction: 0.2,
            seed: options.seed,
            training_s: outcome.wall_s,
        },
    };
    (weights, dataset)
}

const EXPECTED: [(&str, &[usize]); 12] = [
    ("lstm.weight_ih_l0", &[100, 59]),
    ("lstm.weight_hh_l0", &[100, 25]),
    ("lstm.bias_ih_l0", &[100]),
    ("lstm.bias_hh_l0", &[100]),
    ("dense1.weight", &[64, 25]),
    ("dense1.bias", &[64]),
    ("dense2.weight", &[30, 64]),
    ("dense2.bias", &[30]),
    ("standardization.feature_mean", &[59]),
    ("standardization.feature_std", &[59]),
    ("standardization.target_mean", &[30]),
    ("standardization.target_std", &[30]),
];

#[test]
fn written_file_has_exactly_the_pytorch_names_shapes_and_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    let (weights, _) = trained_weights();
    write_weights(&path, &weights).unwrap();

    // The safetensors layout read by hand: u64 LE header length, JSON header,
    // then the data; offsets are relative to the end of the header.
    let bytes = std::fs::read(&path).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let header = header.as_object().unwrap();
    let data_len = bytes.len() - 8 - n;
    let mut names: Vec<&str> = header
        .keys()
        .map(String::as_str)
        .filter(|k| *k != "__metadata__")
        .collect();
    names.sort_unstable();
    let mut expected_names: Vec<&str> = EXPECTED.iter().map(|(n, _)| *n).collect();
    expected_names.sort_unstable();
    assert_eq!(names, expected_names);
    let mut covered = 0;
    for (name, shape) in EXPECTED {
        let t = &header[name];
        assert_eq!(t["dtype"], "F32", "{name}");
        let got: Vec<usize> = t["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(got, shape, "{name}");
        let offsets = t["data_offsets"].as_array().unwrap();
        let (a, b) = (
            offsets[0].as_u64().unwrap() as usize,
            offsets[1].as_u64().unwrap() as usize,
        );
        assert_eq!(b - a, 4 * shape.iter().product::<usize>(), "{name}");
        assert!(b <= data_len, "{name}");
        covered += b - a;
    }
    assert_eq!(covered, data_len, "the tensors fill the data section");
    let metadata = &header["__metadata__"];
    assert_eq!(metadata["format"], FORMAT);
    assert_eq!(metadata["n_features"], "59");
    assert_eq!(metadata["sequence_length"], "10");
    let recordings: Vec<String> =
        serde_json::from_str(metadata["recordings"].as_str().unwrap()).unwrap();
    assert_eq!(recordings, ["/data/drive1.mcap"]);

    // The first value of dense2.bias is where the header says.
    let t = &header["dense2.bias"]["data_offsets"][0];
    let at = 8 + n + t.as_u64().unwrap() as usize;
    let first = f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!(first, weights.parameters[7].1[0]);
}

#[test]
fn weights_read_back_equal_and_a_wrong_shape_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    let (weights, _) = trained_weights();
    write_weights(&path, &weights).unwrap();
    assert_eq!(read_weights(&path).unwrap(), weights);

    let bad = dir.path().join("bad.safetensors");
    let data = vec![0u8; 4 * 64 * 24];
    let view =
        safetensors::tensor::TensorView::new(safetensors::tensor::Dtype::F32, vec![64, 24], &data)
            .unwrap();
    let metadata = [("format".to_string(), FORMAT.to_string())].into();
    safetensors::serialize_to_file([("dense1.weight", view)], Some(metadata), &bad).unwrap();
    let err = read_weights(&bad).unwrap_err().to_string();
    assert!(err.contains("bad.safetensors"), "{err}");
    assert!(
        err.contains("lstm.weight_ih_l0 missing") || err.contains("dense1.weight"),
        "{err}"
    );
}

fn python_with_safetensors() -> bool {
    Command::new("python3")
        .args(["-c", "import safetensors, numpy"])
        .status()
        .is_ok_and(|s| s.success())
}

/// The Python `safetensors` reader loads the file; an LSTM written in numpy
/// from PyTorch's equations (gates i, f, g, o) over its tensors gives
/// candle's outputs.
#[test]
fn python_safetensors_loads_the_file_and_a_numpy_pytorch_lstm_matches_candle() {
    if !python_with_safetensors() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have python3 with safetensors and numpy (.ci/run installs them)"
        );
        eprintln!("skipped: python3 with safetensors and numpy not available (pip install safetensors numpy)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    let (weights, dataset) = trained_weights();
    write_weights(&path, &weights).unwrap();
    // Three raw feature matrices: de-standardised validation windows.
    let s = &weights.standardization;
    let raw: Vec<f32> = dataset.validation_features[..3 * 590]
        .chunks_exact(59)
        .flat_map(|row| {
            row.iter()
                .zip(&s.feature_mean)
                .zip(&s.feature_std)
                .map(|((x, m), sd)| x * sd + m)
                .collect::<Vec<_>>()
        })
        .collect();
    let candle = CandleForward::new(&weights).unwrap().predict(&raw).unwrap();
    let io = dir.path().join("io.json");
    std::fs::write(
        &io,
        serde_json::json!({"inputs": raw, "candle": candle}).to_string(),
    )
    .unwrap();
    let out = Command::new("python3")
        .arg(script_path())
        .arg(&path)
        .arg(&io)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python check failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("max |numpy - candle|"), "{stdout}");
    eprintln!("{stdout}");
}

fn script_path() -> &'static Path {
    Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/pytorch_lstm_check.py"
    ))
}
