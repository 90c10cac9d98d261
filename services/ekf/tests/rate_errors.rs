//! A rate of `[estimator]` that does not divide the tick rate is refused at
//! its own line, naming its own key: the section's `rate_hz` (publication)
//! and `[estimator.wheel_odometry] rate_hz` share the key's last segment.

use etna_ekf::EkfNode;
use etna_scenario::Scenario;
use std::path::Path;

/// Lines 1–7: `[estimator]` is line 6, its `rate_hz` line 7.
const HEAD: &str = "[scenario]\nname = \"estimator\"\nduration_s = 1.0\n\
                    [trajectory]\nkind = \"figure_eight\"\n[estimator]\nrate_hz = 100\n";

fn refusal(estimator: &str) -> String {
    let text = format!("{HEAD}{estimator}");
    let s = Scenario::parse(Path::new("estimator.toml"), &text).unwrap();
    EkfNode::from_scenario(&s).err().expect("refused")
}

#[test]
fn a_bad_wheel_odometry_rate_names_its_key_and_line() {
    const REASON: &str = "`wheel_odometry.rate_hz` = 7 must divide the tick rate, 1000 Hz";
    // In its own table, after another key.
    let e = refusal("[estimator.wheel_odometry]\nvelocity_std_per_speed = 0.05\nrate_hz = 7\n");
    assert!(e.starts_with("estimator.toml:10:"), "{e}");
    assert!(e.contains(REASON), "{e}");
    // As a dotted key of `[estimator]`, after the publication rate.
    let e = refusal("two_d_mode = false\nwheel_odometry.rate_hz = 7\n");
    assert!(e.starts_with("estimator.toml:9:"), "{e}");
    assert!(e.contains(REASON), "{e}");
    // As an inline table.
    let e = refusal("wheel_odometry = { enabled = true, rate_hz = 7 }\n");
    assert!(e.starts_with("estimator.toml:8:"), "{e}");
    assert!(e.contains(REASON), "{e}");
    // Zero is no rate either.
    let e = refusal("[estimator.wheel_odometry]\nrate_hz = 0\n");
    assert!(e.starts_with("estimator.toml:9:"), "{e}");
    assert!(
        e.contains("`wheel_odometry.rate_hz` = 0 must divide"),
        "{e}"
    );
}

#[test]
fn a_bad_publication_rate_keeps_its_own_line() {
    let text = format!("{HEAD}[estimator.wheel_odometry]\nrate_hz = 100\n")
        .replace("[estimator]\nrate_hz = 100", "[estimator]\nrate_hz = 300");
    let s = Scenario::parse(Path::new("estimator.toml"), &text).unwrap();
    let e = EkfNode::from_scenario(&s).err().expect("refused");
    assert!(e.starts_with("estimator.toml:7:"), "{e}");
    assert!(e.contains("[estimator] `rate_hz` = 300 must divide"), "{e}");
}
