//! `[dnn_inference] poll_interval_s` is checked against its bounds before it
//! becomes a duration: a bad value is refused at its line, naming the key,
//! and never panics.

use etna_dnn_inference::DnnInferenceConfig;
use etna_scenario::{Scenario, DEFAULT_SCENARIO};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `from_scenario` of the default scenario with `poll_interval_s = value`,
/// and the line the key is on.
fn with_poll(value: &str) -> (Result<DnnInferenceConfig, String>, usize) {
    let text = format!(
        "{DEFAULT_SCENARIO}\n[dnn_inference]\nweights = \"w.safetensors\"\npoll_interval_s = {value}\n"
    );
    let line = 1 + text
        .lines()
        .position(|l| l.starts_with("poll_interval_s"))
        .unwrap();
    let s = Scenario::parse(Path::new("s.toml"), &text).unwrap();
    (DnnInferenceConfig::from_scenario(&s), line)
}

#[test]
fn a_poll_interval_out_of_bounds_is_refused_at_its_line() {
    for bad in ["1e300", "inf", "nan", "-1", "0", "1e-9", "3601"] {
        let (c, line) = with_poll(bad);
        let e = c.expect_err(bad);
        assert!(e.starts_with(&format!("s.toml:{line}:")), "{bad}: {e}");
        assert!(
            e.contains("[dnn_inference] `poll_interval_s`: must be within [0.001, 3600] s"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn a_poll_interval_within_bounds_is_the_duration_polled() {
    for (value, expected) in [
        ("0.001", Duration::from_millis(1)),
        ("0.5", Duration::from_millis(500)),
        ("3600", Duration::from_secs(3600)),
    ] {
        let c = with_poll(value).0.unwrap();
        assert_eq!(c.poll_interval(), expected, "{value}");
    }
}

#[test]
fn a_config_built_in_code_never_panics_on_its_interval() {
    let interval = |poll_interval_s| {
        DnnInferenceConfig {
            weights: PathBuf::from("w.safetensors"),
            poll_interval_s,
        }
        .poll_interval()
    };
    assert_eq!(interval(1e300), Duration::from_secs(3600));
    assert_eq!(interval(f64::INFINITY), Duration::from_secs(3600));
    assert_eq!(interval(-1.0), Duration::from_millis(1));
    assert_eq!(interval(f64::NAN), Duration::from_millis(500));
}
