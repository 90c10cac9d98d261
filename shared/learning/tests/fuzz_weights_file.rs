//! Fuzzing the weights reader (issue 16, Build item 6): byte mutations of
//! the shipped LB-MPC weights (bits flipped, a length or offset word
//! overwritten, bytes inserted, the file cut) never panic it; a refusal
//! names the tensor at fault or says why the file as a whole is not an
//! etna weights file; accepted weights give a finite network output.
//! `PROPTEST_CASES=N` for a longer run.

use etna_learning::weights_file::parse_weights;
use etna_learning::Network;
use etna_learning::{INPUTS, OUTPUTS};
use proptest::prelude::*;
use std::path::Path;

fn shipped_weights() -> Vec<u8> {
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/weights/lbmpc_seeded.safetensors");
    std::fs::read(p).unwrap()
}

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn mutated_weights_are_refused_naming_the_tensor_or_give_a_finite_network(
        bytes in etna_fuzz_support::mutated_bytes(shipped_weights())
    ) {
        match parse_weights(&bytes) {
            Err(e) => {
                let text = e.to_string();
                prop_assert!(!e.reason.is_empty(), "{text}");
                // Tensor-level refusals name the tensor; the others are
                // about the file as a whole (not safetensors, wrong format).
                if e.tensor.is_none() {
                    prop_assert!(
                        ["safetensors", "format", "metadata", "tensor"].iter().any(|w| text.contains(w)),
                        "a file-level refusal that says nothing of the file: {text}"
                    );
                }
            }
            Ok((parameters, _)) => {
                // A file parse_weights accepts is a valid parameter set.
                let network = Network::new(&parameters).unwrap();
                let out: [f32; OUTPUTS] = network.predict(&[0.1; INPUTS]);
                prop_assert!(out.iter().all(|v| v.is_finite()), "{out:?}");
            }
        }
    }
}
