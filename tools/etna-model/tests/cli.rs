//! Runs the `etna-model` binary on good and bad descriptions.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo_file(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_etna-model"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn jaco_text() -> String {
    std::fs::read_to_string(repo_file("config/robots/j2n6s300.urdf")).unwrap()
}

/// Writes `text` to a fresh temp dir and runs `etna-model check` on it.
fn check_text(text: &str) -> (Output, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot.urdf");
    std::fs::write(&path, text).unwrap();
    let out = run(&["check", "--urdf", path.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    (out, stderr)
}

fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn check_accepts_the_project_urdf() {
    let urdf = repo_file("config/robots/j2n6s300.urdf");
    let out = run(&["check", "--urdf", urdf.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("6 joints") && stdout.contains("4.256734"),
        "{stdout}"
    );
}

#[test]
fn negative_mass_is_refused_naming_the_link_and_line() {
    let text = jaco_text().replacen("<mass value=\"0.99\"/>", "<mass value=\"-0.99\"/>", 1);
    let (out, err) = check_text(&text);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("link `link2`") && err.contains("mass"),
        "{err}"
    );
    let line = line_of(&text, "<link name=\"link2\">");
    assert!(err.contains(&format!("robot.urdf:{line}:")), "{err}");
}

#[test]
fn missing_parent_link_is_refused_naming_the_joint() {
    let text = jaco_text().replace("<parent link=\"link2\"/>", "<parent link=\"link2_typo\"/>");
    let (out, err) = check_text(&text);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("joint `joint3`") && err.contains("parent link `link2_typo` does not exist"),
        "{err}"
    );
}

#[test]
fn kinematic_loop_is_refused() {
    let extra = r#"
  <joint name="loop_back" type="revolute">
    <parent link="link4"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>"#;
    let text = jaco_text().replace("</robot>", extra);
    let (out, err) = check_text(&text);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("joint `loop_back` closes a kinematic loop"),
        "{err}"
    );
}

#[test]
fn other_defects_are_named() {
    let cases: [(String, &str); 4] = [
        (
            jaco_text().replace(
                "lower=\"0.3316125578789226\" upper=\"5.951572749300664\"",
                "lower=\"2\" upper=\"1\"",
            ),
            "joint `joint3`: <limit> lower = 2 > upper = 1",
        ),
        (
            jaco_text().replace(
                "type=\"continuous\">\n    <parent link=\"link3\"/>",
                "type=\"floating\">\n    <parent link=\"link3\"/>",
            ),
            "joint `joint4`: type `floating` is not supported",
        ),
        (
            jaco_text().replace(
                "ixx=\"1.05022e-2\" ixy=\"0\" ixz=\"0\" iyy=\"7.92e-4\"",
                "ixx=\"1e-3\" ixy=\"0\" ixz=\"0\" iyy=\"7.92e-4\"",
            ),
            "link `link2`: <inertia> violates the triangle inequality",
        ),
        (
            jaco_text().replace("ixx=\"3.45324e-4\"", "ixx=\"-3.45324e-4\""),
            "link `link6`: <inertia> is not positive definite",
        ),
    ];
    for (text, expected) in cases {
        let (out, err) = check_text(&text);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(expected), "expected `{expected}` in:\n{err}");
    }
}

#[test]
fn eval_json_reports_the_reference_state() {
    let urdf = repo_file("config/robots/j2n6s300.urdf");
    let out = run(&[
        "eval",
        "--urdf",
        urdf.to_str().unwrap(),
        "--tip",
        "ee",
        "--q",
        "0.3,2.5,1.2,-0.5,0.8,1.1",
        "--qd",
        "0.1,-0.2,0.3,-0.1,0.2,0.05",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let g: Vec<f64> = serde_json::from_value(v["gravity"].clone()).unwrap();
    let cqd: Vec<f64> = serde_json::from_value(v["coriolis_times_qd"].clone()).unwrap();
    let reference_nle = [0.003767, 0.471426, 6.740460, 0.791954, -0.934020, 0.000043];
    for k in 0..6 {
        assert!((g[k] + cqd[k] - reference_nle[k]).abs() < 1e-6);
    }
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 6);
    assert_eq!(v["mass_matrix"].as_array().unwrap().len(), 6);
}

#[test]
fn eval_wmm_and_bad_arguments() {
    let cfg = repo_file("config/robots/lru2.toml");
    let out = run(&[
        "eval",
        "--wmm",
        cfg.to_str().unwrap(),
        "--q",
        "0,0,0,0,3.14,3.14,0,0,0",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["mass_matrix"].as_array().unwrap().len(), 9);
    let m00 = v["mass_matrix"][0][0].as_f64().unwrap();
    assert!((m00 - (42.0 + 4.256734 + 0.46784)).abs() < 1e-9, "{m00}");

    let urdf = repo_file("config/robots/j2n6s300.urdf");
    let out = run(&["eval", "--urdf", urdf.to_str().unwrap(), "--q", "0,1,2"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--q has 3 values but the model has 6 coordinates"),
        "{err}"
    );
}

#[test]
fn check_accepts_a_vendor_style_urdf_with_massless_links() {
    let urdf = repo_file("shared/model/tests/urdf/ur_style_massless_links.urdf");
    let out = run(&["check", "--urdf", urdf.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("4 joints"), "{stdout}");
}
