//! The weights file: a round trip, and every refusal names the file, the
//! tensor and what is wrong.

use etna_learning::network::TENSOR_SHAPES;
use etna_learning::{
    load_weights, parse_weights, read_parameters, weights_bytes, write_weights, NetworkParameters,
    WEIGHTS_FORMAT,
};
use safetensors::tensor::TensorView;
use safetensors::Dtype;
use std::collections::{BTreeMap, HashMap};

/// A safetensors buffer of `tensors` (name, dtype, shape, little-endian bytes).
fn encode(tensors: &[(String, Dtype, Vec<usize>, Vec<u8>)], format: Option<&str>) -> Vec<u8> {
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, d, s, b)| (n.clone(), TensorView::new(*d, s.clone(), b).unwrap()))
        .collect();
    let info = format.map(|f| HashMap::from([("format".to_string(), f.to_string())]));
    safetensors::serialize(views, info).unwrap()
}

/// The tensors of `p` as (name, F32, shape, bytes), to be altered by a test.
fn tensors_of(p: &NetworkParameters) -> Vec<(String, Dtype, Vec<usize>, Vec<u8>)> {
    p.tensors()
        .iter()
        .map(|(n, s, v)| {
            (
                n.to_string(),
                Dtype::F32,
                s.to_vec(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            )
        })
        .collect()
}

fn refusal(tensors: &[(String, Dtype, Vec<usize>, Vec<u8>)]) -> String {
    let e = parse_weights(&encode(tensors, Some(WEIGHTS_FORMAT))).unwrap_err();
    e.to_string()
}

#[test]
fn parameters_survive_a_round_trip_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("weights.safetensors");
    let p = NetworkParameters::seeded(11);
    let meta = BTreeMap::from([("epochs".to_string(), "12".to_string())]);
    write_weights(&p, &meta, &path).unwrap();
    let (back, back_meta) = read_parameters(&path).unwrap();
    assert_eq!(back, p);
    assert_eq!(
        back_meta.get("format").map(String::as_str),
        Some(WEIGHTS_FORMAT)
    );
    assert_eq!(back_meta.get("epochs").map(String::as_str), Some("12"));
    let net = load_weights(&path).unwrap();
    let input = [0.1f32; etna_learning::INPUTS];
    assert_eq!(
        net.predict(&input),
        etna_learning::Network::new(&p).unwrap().predict(&input)
    );
    // No temporary file is left beside it.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn the_file_holds_the_pytorch_names_and_shapes() {
    let bytes = weights_bytes(&NetworkParameters::zeros(), &BTreeMap::new()).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut names = st.names();
    names.sort_unstable();
    let mut expected: Vec<&str> = TENSOR_SHAPES.iter().map(|(n, _)| *n).collect();
    expected.sort_unstable();
    assert_eq!(names, expected);
    assert_eq!(st.tensor("lstm.weight_ih_l0").unwrap().shape(), &[100, 59]);
    assert_eq!(st.tensor("dense2.weight").unwrap().shape(), &[30, 64]);
}

#[test]
fn a_misnamed_tensor_is_refused_by_name() {
    let mut t = tensors_of(&NetworkParameters::seeded(1));
    t[4].0 = "dense_1.weight".into();
    let e = refusal(&t);
    assert!(
        e.contains("`dense_1.weight`") && e.contains("unknown"),
        "{e}"
    );
}

#[test]
fn a_missing_tensor_is_refused_by_name() {
    let mut t = tensors_of(&NetworkParameters::seeded(1));
    t.retain(|(n, ..)| n != "lstm.bias_hh_l0");
    let e = refusal(&t);
    assert!(e.contains("`lstm.bias_hh_l0` is missing"), "{e}");
}

#[test]
fn a_wrong_shape_is_refused_with_both_shapes() {
    let mut t = tensors_of(&NetworkParameters::seeded(1));
    // A transposed recurrent matrix: the same number of values.
    t[1].2 = vec![25, 100];
    let e = refusal(&t);
    assert!(
        e.contains("`lstm.weight_hh_l0` has shape [25, 100], expected [100, 25]"),
        "{e}"
    );
}

#[test]
fn a_wrong_dtype_is_refused() {
    let mut t = tensors_of(&NetworkParameters::seeded(1));
    let values: Vec<u8> = (0..30).flat_map(|_| 0.5f64.to_le_bytes()).collect();
    t[7] = ("dense2.bias".into(), Dtype::F64, vec![30], values);
    let e = refusal(&t);
    assert!(
        e.contains("`dense2.bias` has dtype F64, expected F32"),
        "{e}"
    );
}

#[test]
fn a_nan_is_refused_with_its_element() {
    let mut p = NetworkParameters::seeded(1);
    p.dense1_weight[17] = f32::NAN;
    let e = refusal(&tensors_of(&p));
    assert!(e.contains("`dense1.weight` element 17 is NaN"), "{e}");
}

#[test]
fn a_zero_standard_deviation_is_refused() {
    let mut p = NetworkParameters::seeded(1);
    p.feature_std[3] = 0.0;
    let e = refusal(&tensors_of(&p));
    assert!(
        e.contains(
            "`standardization.feature_std` element 3 is 0: a standard deviation must be > 0"
        ),
        "{e}"
    );
}

#[test]
fn a_file_of_another_format_or_none_is_refused() {
    let t = tensors_of(&NetworkParameters::seeded(1));
    let e = parse_weights(&encode(&t, Some("pt")))
        .unwrap_err()
        .to_string();
    assert!(e.contains("format `pt`"), "{e}");
    let e = parse_weights(&encode(&t, None)).unwrap_err().to_string();
    assert!(e.contains("no __metadata__ format"), "{e}");
    let e = parse_weights(b"not a safetensors file")
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not a safetensors file"), "{e}");
}

#[test]
fn a_refusal_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.safetensors");
    let mut p = NetworkParameters::seeded(1);
    p.target_mean[0] = f32::INFINITY;
    std::fs::write(&path, encode(&tensors_of(&p), Some(WEIGHTS_FORMAT))).unwrap();
    let e = load_weights(&path).unwrap_err();
    assert_eq!(e.tensor.as_deref(), Some("standardization.target_mean"));
    let text = e.to_string();
    assert!(
        text.starts_with(&format!("weights file {}: ", path.display())),
        "{text}"
    );
    let e = load_weights(&dir.path().join("absent.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("absent.safetensors: cannot be read"), "{e}");
}

#[test]
fn a_tensor_is_set_by_name_and_a_wrong_name_or_length_is_refused() {
    let mut p = NetworkParameters::zeros();
    p.set_tensor("dense2.bias", &[0.5; 30]).unwrap();
    assert_eq!(p.dense2_bias, vec![0.5; 30]);
    let e = p.set_tensor("dense2.bias", &[0.5; 29]).unwrap_err();
    assert_eq!(e.tensor.as_deref(), Some("dense2.bias"));
    assert!(e.reason.contains("has 29 values, expected 30"), "{e}");
    let e = p.set_tensor("dense3.bias", &[0.5; 30]).unwrap_err();
    assert_eq!(e.tensor.as_deref(), Some("dense3.bias"));
    // The trainable tensors come first, the standardisation buffers after.
    assert!(TENSOR_SHAPES[..etna_learning::TRAINABLE_TENSORS]
        .iter()
        .all(|(n, _)| !n.starts_with("standardization.")));
    assert!(TENSOR_SHAPES[etna_learning::TRAINABLE_TENSORS..]
        .iter()
        .all(|(n, _)| n.starts_with("standardization.")));
}
