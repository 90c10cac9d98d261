//! Massless links as vendor URDFs write them (`world`, a fixed base link,
//! `ee_link`, `tool0`, a massless intermediate link on a revolute joint) are
//! accepted and contribute nothing, as in Pinocchio; a movable joint that
//! moves only massless links (column of M zero) is refused, naming the joint.

use etna_model::arm::{self, ArmData, ArmModel};
use std::path::{Path, PathBuf};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/urdf/ur_style_massless_links.urdf")
}

fn text() -> String {
    std::fs::read_to_string(fixture()).unwrap()
}

/// The same robot with every `<mass value="0"/>` inertial deleted.
fn without_massless_inertials(text: &str) -> String {
    // The header comment mentions <inertial>: start at the robot element.
    let robot = text.find("<robot").unwrap();
    let mut out = text[..robot].to_string();
    let mut rest = &text[robot..];
    while let Some(start) = rest.find("<inertial>") {
        let end = start + rest[start..].find("</inertial>").unwrap() + "</inertial>".len();
        out.push_str(&rest[..start]);
        if !rest[start..end].contains("<mass value=\"0\"/>") {
            out.push_str(&rest[start..end]);
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

fn mass_matrix(model: &ArmModel, q: &[f64]) -> nalgebra::DMatrix<f64> {
    let mut data = ArmData::new(model);
    arm::crba(model, &mut data, q).clone()
}

#[test]
fn vendor_style_massless_links_are_accepted_and_contribute_nothing() {
    let model = ArmModel::from_urdf_file(&fixture(), None).expect("vendor-style URDF builds");
    assert!(arm::check_urdf(&fixture(), &text()).is_empty());
    // Four movable joints; the fixed ones merged; the deepest leaf `tool0` is the tip.
    assert_eq!(model.nq(), 4);
    assert_eq!(model.frames[model.tip].name, "tool0");
    assert_eq!(model.base_name, "world");
    let stripped = without_massless_inertials(&text());
    // Three massive links, plus the mention in the header comment.
    assert_eq!(stripped.matches("<inertial>").count(), 4, "{stripped}");
    let reference = ArmModel::from_urdf_str(Path::new("stripped.urdf"), &stripped, None).unwrap();
    for q in [[0.0; 4], [0.3, -1.1, 0.7, 2.0], [-2.5, 0.4, -1.9, -0.6]] {
        let m = mass_matrix(&model, &q);
        assert_eq!(
            m,
            mass_matrix(&reference, &q),
            "massless links changed M at {q:?}"
        );
        assert!((&m - m.transpose()).amax() < 1e-14);
        let eig = m.symmetric_eigen().eigenvalues;
        assert!(eig.min() > 0.0, "M not positive definite at {q:?}: {eig}");
    }
}

#[test]
fn a_last_movable_joint_moving_only_massless_links_is_refused_by_name() {
    let text = text()
        .replacen("<mass value=\"1.219\"/>", "<mass value=\"0\"/>", 1)
        .replacen(
            "ixx=\"0.0021\" ixy=\"0\" ixz=\"0\" iyy=\"0.0021\" iyz=\"0\" izz=\"0.0021\"",
            "ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"",
            1,
        );
    let errors = arm::check_urdf(Path::new("robot.urdf"), &text);
    assert_eq!(errors.len(), 1, "{errors:?}");
    let message = errors[0].to_string();
    assert!(
        message.contains("joint `wrist_joint` moves only massless links")
            && message.contains("`wrist_link`")
            && message.contains("singular"),
        "{message}"
    );
    let line = text[..text.find("<joint name=\"wrist_joint\"").unwrap()]
        .matches('\n')
        .count()
        + 1;
    assert_eq!(errors[0].line, Some(line), "{message}");
}

#[test]
fn negative_mass_and_an_indefinite_massless_inertia_are_still_refused() {
    let negative = text().replacen("<mass value=\"2.275\"/>", "<mass value=\"-2.275\"/>", 1);
    let errors = arm::check_urdf(Path::new("robot.urdf"), &negative);
    assert!(
        errors.iter().any(|e| e
            .to_string()
            .contains("link `forearm_link`: <mass value> must be finite and ≥ 0, got -2.275")),
        "{errors:?}"
    );
    let indefinite = text().replacen(
        "<mass value=\"0\"/>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <inertia ixx=\"0\"",
        "<mass value=\"0\"/>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      <inertia ixx=\"-1\"",
        1,
    );
    assert_ne!(indefinite, text());
    let errors = arm::check_urdf(Path::new("robot.urdf"), &indefinite);
    assert!(
        errors.iter().any(|e| e.to_string().contains(
            "link `base_link`: <inertia> of a massless link is not positive semi-definite"
        )),
        "{errors:?}"
    );
}
