//! The weights file that etna-train writes with etna-learning's writer, as
//! etna-learning, a hand reading of the safetensors layout (no PyTorch) and
//! the Python `safetensors` reader see it; and etna-learning's forward pass
//! on it against candle's.

use etna_learning::{load_weights, write_weights, NetworkParameters, WEIGHTS_FORMAT};
use etna_learning::{FEATURES, INPUTS, OUTPUTS, TENSOR_SHAPES};
use etna_train::inference::CandleForward;
use etna_train::synthetic_drive::{simulate, SyntheticDrive};
use etna_train::training::Initialization;
use etna_train::{
    read_trained_weights, train, write_trained_weights, Dataset, SplitOptions, TrainOptions,
    TrainingProvenance,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A briefly trained network on a 40 s synthetic drive, its dataset and provenance.
fn trained_weights() -> (NetworkParameters, Dataset, TrainingProvenance) {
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
    let provenance = TrainingProvenance::of(
        vec![PathBuf::from("/data/drive1.mcap")],
        &dataset,
        SplitOptions::default(),
        &options,
        &outcome,
    );
    (outcome.parameters, dataset, provenance)
}

/// [`trained_weights`] written to `w.safetensors` in a new temporary folder.
fn written_weights() -> (
    tempfile::TempDir,
    PathBuf,
    NetworkParameters,
    Dataset,
    TrainingProvenance,
) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    let (parameters, dataset, provenance) = trained_weights();
    write_trained_weights(&path, &parameters, &provenance).unwrap();
    (dir, path, parameters, dataset, provenance)
}

/// The validation windows of `dataset`, de-standardised: raw Γ as lbmpc sends them.
fn raw_validation_windows(dataset: &Dataset) -> Vec<f32> {
    let s = &dataset.standardization;
    dataset
        .validation_features
        .chunks_exact(FEATURES)
        .flat_map(|row| {
            row.iter()
                .zip(&s.feature_mean)
                .zip(&s.feature_std)
                .map(|((x, m), sd)| x * sd + m)
                .collect::<Vec<_>>()
        })
        .collect()
}

/// PyTorch's `state_dict` names and shapes of the network, written out.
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
    assert_eq!(
        TENSOR_SHAPES, EXPECTED,
        "etna-learning's tensors are PyTorch's"
    );
    let (_dir, path, parameters, _, _) = written_weights();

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
    assert_eq!(metadata["format"], WEIGHTS_FORMAT);
    assert_eq!(metadata["format"], "etna.lbmpc_residual.v1");
    let recordings: Vec<String> =
        serde_json::from_str(metadata["recordings"].as_str().unwrap()).unwrap();
    assert_eq!(recordings, ["/data/drive1.mcap"]);
    let training: serde_json::Value =
        serde_json::from_str(metadata["training"].as_str().unwrap()).unwrap();
    assert_eq!(training["max_epochs"], 2);

    // The first value of dense2.bias is where the header says.
    let t = &header["dense2.bias"]["data_offsets"][0];
    let at = 8 + n + t.as_u64().unwrap() as usize;
    let first = f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!(first, parameters.dense2_bias[0]);
}

#[test]
fn weights_and_provenance_read_back_equal_and_a_file_without_provenance_is_refused() {
    let (dir, path, parameters, _, provenance) = written_weights();
    assert_eq!(
        read_trained_weights(&path).unwrap(),
        (parameters.clone(), provenance)
    );

    // A valid weights file, but not from etna-train: no recordings to add to.
    let bare = dir.path().join("bare.safetensors");
    write_weights(&parameters, &BTreeMap::new(), &bare).unwrap();
    let err = read_trained_weights(&bare).unwrap_err();
    assert!(err.starts_with("weights file "), "{err}");
    assert!(
        err.contains("bare.safetensors: has no __metadata__ `training`"),
        "{err}"
    );
}

/// etna-learning's allocation-free forward pass on the file (as
/// dnn_inference loads it) against candle's forward pass with dropout off,
/// on the same inputs: issue #12's "checked against candle's forward pass
/// to 1e-5".
#[test]
fn etna_learnings_forward_on_the_loaded_file_matches_candles_to_1e_5() {
    let (_dir, path, parameters, dataset, _) = written_weights();
    let network = load_weights(&path).unwrap();

    // The validation windows, and the same scaled up 3× around their mean
    // (the network away from the data it was trained on).
    let mut raw = raw_validation_windows(&dataset);
    let s = &dataset.standardization;
    let far: Vec<f32> = raw
        .chunks_exact(FEATURES)
        .flat_map(|row| {
            row.iter()
                .zip(&s.feature_mean)
                .map(|(x, m)| m + 3.0 * (x - m))
                .collect::<Vec<_>>()
        })
        .collect();
    raw.extend(far);
    let windows = raw.len() / INPUTS;
    assert!(windows >= 100, "{windows} windows");
    let candle = CandleForward::new(&parameters)
        .unwrap()
        .predict(&raw)
        .unwrap();
    let mut max_diff = 0.0f32;
    let mut max_standardised = 0.0f32;
    let mut max_output = 0.0f32;
    for (w, input) in raw.chunks_exact(INPUTS).enumerate() {
        let etna = network.predict(input.try_into().unwrap());
        let reference = &candle[w * OUTPUTS..(w + 1) * OUTPUTS];
        for (o, (a, b)) in etna.iter().zip(reference).enumerate() {
            max_diff = max_diff.max((a - b).abs());
            max_standardised = max_standardised.max((a - b).abs() / s.target_std[o]);
            max_output = max_output.max(b.abs());
        }
    }
    eprintln!(
        "{windows} windows: max |etna − candle| = {max_diff:.1e} (outputs up to {max_output:.3}), \
         {max_standardised:.1e} in units of the target std"
    );
    assert!(
        max_output > 1e-3,
        "a network that outputs ~0 checks nothing"
    );
    assert!(max_diff <= 1e-5, "max |etna − candle| = {max_diff:e}");
    assert!(
        max_standardised <= 1e-5,
        "max |etna − candle| / target std = {max_standardised:e}"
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
    let (dir, path, parameters, dataset, _) = written_weights();
    // Three raw feature matrices: de-standardised validation windows.
    let raw = raw_validation_windows(&dataset)[..3 * INPUTS].to_vec();
    let candle = CandleForward::new(&parameters)
        .unwrap()
        .predict(&raw)
        .unwrap();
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
