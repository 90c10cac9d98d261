//! Building an [`ArmModel`] from URDF (urdf-rs 0.10), with validation: every
//! problem names the joint or link and its line in the file.
//!
//! Accepted: a tree (one root link, every other link the child of exactly one
//! joint) of `revolute`, `continuous`, `prismatic` and `fixed` joints. Fixed
//! joints are merged: the child link's inertia is added to the body of its
//! parent and the link stays available as a frame.
//!
//! Massless links are accepted as Pinocchio accepts them: a link without
//! `<inertial>`, or with `<mass value="0"/>` (vendor descriptions have them
//! for `world`, fixed base links, `ee_link`, `tool0`), contributes nothing.
//! Refused is only what leaves the joint-space inertia matrix M singular: a
//! movable joint whose subtree carries neither mass nor rotational inertia.

use super::model::{ArmModel, Frame, Joint, JointKind, JointLimits};
use super::spatial::{Inertia, Pose};
use crate::STANDARD_GRAVITY;
use etna_config::ConfigError;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::HashMap;
use std::path::Path;

impl ArmModel {
    /// Loads a URDF file; `tip` names the task frame (a link), default: the
    /// deepest leaf link.
    pub fn from_urdf_file(path: &Path, tip: Option<&str>) -> Result<ArmModel, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path, format!("cannot read file: {e}")))?;
        Self::from_urdf_str(path, &text, tip)
    }

    /// Parses URDF text (`file` names it in errors). Returns the first
    /// problem found; [`check_urdf`] lists all of them.
    pub fn from_urdf_str(
        file: &Path,
        text: &str,
        tip: Option<&str>,
    ) -> Result<ArmModel, ConfigError> {
        build(file, text, tip).map_err(|mut errors| errors.swap_remove(0))
    }
}

/// All problems of a URDF description (empty = it builds a valid model).
pub fn check_urdf(file: &Path, text: &str) -> Vec<ConfigError> {
    match build(file, text, None) {
        Ok(_) => Vec::new(),
        Err(errors) => errors,
    }
}

/// Builds the model or returns every problem found (at least one).
fn build(file: &Path, text: &str, tip: Option<&str>) -> Result<ArmModel, Vec<ConfigError>> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| {
        vec![ConfigError::new(
            file,
            format!("not a valid URDF document: {e}"),
        )]
    })?;
    let at = |tag: &str, name: &str, reason: String| ConfigError {
        file: file.to_path_buf(),
        line: element_line(text, tag, name),
        column: None,
        reason,
    };
    let mut errors = Vec::new();

    // --- Tree structure -------------------------------------------------
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            errors.push(at(
                "link",
                &l.name,
                format!("link `{}` is defined twice", l.name),
            ));
        }
    }
    if robot.links.is_empty() {
        errors.push(ConfigError::new(file, "the robot has no <link>"));
        return Err(errors);
    }
    let mut seen_joint: HashMap<&str, ()> = HashMap::new();
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let name = j.name.as_str();
        if seen_joint.insert(name, ()).is_some() {
            errors.push(at(
                "joint",
                name,
                format!("joint `{name}` is defined twice"),
            ));
        }
        let parent = link_index.get(j.parent.link.as_str()).copied();
        let child = link_index.get(j.child.link.as_str()).copied();
        if parent.is_none() {
            errors.push(at(
                "joint",
                name,
                format!(
                    "joint `{name}`: parent link `{}` does not exist",
                    j.parent.link
                ),
            ));
        }
        if child.is_none() {
            errors.push(at(
                "joint",
                name,
                format!(
                    "joint `{name}`: child link `{}` does not exist",
                    j.child.link
                ),
            ));
        }
        let (Some(p), Some(c)) = (parent, child) else {
            continue;
        };
        if p == c {
            errors.push(at(
                "joint",
                name,
                format!("joint `{name}` connects link `{}` to itself", j.child.link),
            ));
            continue;
        }
        if let Some(first) = parent_joint[c] {
            // A second parent either closes a loop or joins two trees.
            let closes_loop = is_ancestor(c, p, &parent_joint, &robot.joints, &link_index);
            let reason = if closes_loop {
                format!(
                    "joint `{name}` closes a kinematic loop: link `{}` is already an ancestor of `{}` (only trees are supported)",
                    j.child.link, j.parent.link
                )
            } else {
                format!(
                    "link `{}` has two parents: joints `{}` and `{name}` (only trees are supported)",
                    j.child.link, robot.joints[first].name
                )
            };
            errors.push(at("joint", name, reason));
            continue;
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    if errors.is_empty() {
        match roots.len() {
            1 => {}
            0 => errors.push(ConfigError::new(
                file,
                "every link has a parent joint: the joints form a loop (only trees are supported)",
            )),
            _ => {
                let names: Vec<&str> = roots
                    .iter()
                    .map(|&l| robot.links[l].name.as_str())
                    .collect();
                errors.push(at(
                    "link",
                    names[1],
                    format!(
                        "more than one root link ({}): the tree must be connected",
                        names.join(", ")
                    ),
                ));
            }
        }
    }
    // Links on a loop that never reaches the root.
    if errors.is_empty() {
        let mut reached = vec![false; robot.links.len()];
        let mut stack = vec![roots[0]];
        while let Some(l) = stack.pop() {
            reached[l] = true;
            for &ji in &children[l] {
                stack.push(link_index[robot.joints[ji].child.link.as_str()]);
            }
        }
        if let Some(l) = (0..robot.links.len()).find(|&l| !reached[l]) {
            errors.push(at(
                "link",
                &robot.links[l].name,
                format!(
                    "link `{}` lies on a kinematic loop not connected to the root `{}`",
                    robot.links[l].name, robot.links[roots[0]].name
                ),
            ));
        }
    }

    // --- Joints ----------------------------------------------------------
    for j in &robot.joints {
        let name = j.name.as_str();
        use urdf_rs::JointType as T;
        match j.joint_type {
            T::Revolute | T::Continuous | T::Prismatic | T::Fixed => {}
            T::Floating | T::Planar | T::Spherical => errors.push(at(
                "joint",
                name,
                format!(
                    "joint `{name}`: type `{}` is not supported (revolute, continuous, prismatic, fixed)",
                    format!("{:?}", j.joint_type).to_lowercase()
                ),
            )),
        }
        if j.mimic.is_some() {
            errors.push(at(
                "joint",
                name,
                format!("joint `{name}`: <mimic> joints are not supported"),
            ));
        }
        let pose_ok = j
            .origin
            .xyz
            .iter()
            .chain(j.origin.rpy.iter())
            .all(|v| v.is_finite());
        if !pose_ok {
            errors.push(at(
                "joint",
                name,
                format!("joint `{name}`: <origin> is not finite"),
            ));
        }
        let movable = matches!(j.joint_type, T::Revolute | T::Continuous | T::Prismatic);
        let axis = Vector3::from(j.axis.xyz.0);
        if movable && !(axis.iter().all(|v| v.is_finite()) && axis.norm() > 1e-9) {
            errors.push(at(
                "joint",
                name,
                format!("joint `{name}`: <axis xyz> must be a non-zero vector, got {axis:?}"),
            ));
        }
        if matches!(j.joint_type, T::Revolute | T::Prismatic) {
            let l = &j.limit;
            if l.lower.is_nan() || l.upper.is_nan() {
                errors.push(at(
                    "joint",
                    name,
                    format!("joint `{name}`: <limit> lower/upper must be numbers"),
                ));
            } else if l.lower > l.upper {
                errors.push(at(
                    "joint",
                    name,
                    format!(
                        "joint `{name}`: <limit> lower = {} > upper = {}",
                        l.lower, l.upper
                    ),
                ));
            }
        }
        if movable {
            let l = &j.limit;
            if l.velocity.is_nan() || l.velocity < 0.0 || l.effort.is_nan() || l.effort < 0.0 {
                errors.push(at(
                    "joint",
                    name,
                    format!(
                        "joint `{name}`: <limit> velocity = {} and effort = {} must be ≥ 0",
                        l.velocity, l.effort
                    ),
                ));
            }
        }
    }

    // --- Inertials -------------------------------------------------------
    for l in &robot.links {
        if !has_inertial(text, &l.name) {
            continue;
        }
        if let Err(reason) = check_inertial(&l.inertial) {
            errors.push(at("link", &l.name, format!("link `{}`: {reason}", l.name)));
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }

    // --- Build (DFS from the root: parents before children) --------------
    let root = roots[0];
    let mut joints: Vec<Joint> = Vec::new();
    let mut inertias: Vec<Inertia> = Vec::new();
    let mut base_inertia = Inertia::zero();
    let mut frames: Vec<Frame> = Vec::new();
    // Per link: owning joint (None = base) and pose in that joint's frame.
    let mut owner: Vec<(Option<usize>, Pose)> = vec![(None, Pose::identity()); robot.links.len()];
    let mut depth = vec![0usize; robot.links.len()];
    let mut stack = vec![root];
    let mut order = Vec::new();
    while let Some(l) = stack.pop() {
        order.push(l);
        let (own, pose) = owner[l];
        let link = &robot.links[l];
        let present = has_inertial(text, &link.name);
        if present {
            let y = pose.act_inertia(&link_inertia(&link.inertial));
            match own {
                Some(k) => inertias[k] = inertias[k].add(&y),
                None => base_inertia = base_inertia.add(&y),
            }
        }
        frames.push(Frame {
            name: link.name.clone(),
            parent: own,
            placement: pose,
        });
        // Reverse so that the first child joint is visited first.
        for &ji in children[l].iter().rev() {
            let j = &robot.joints[ji];
            let c = link_index[j.child.link.as_str()];
            let origin = pose.compose(&Pose::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0));
            depth[c] = depth[l];
            use urdf_rs::JointType as T;
            let kind = match j.joint_type {
                T::Revolute | T::Continuous => Some(JointKind::Revolute),
                T::Prismatic => Some(JointKind::Prismatic),
                _ => None,
            };
            match kind {
                None => owner[c] = (own, origin),
                Some(kind) => {
                    let limits = if j.joint_type == T::Continuous {
                        JointLimits {
                            lower: f64::NEG_INFINITY,
                            upper: f64::INFINITY,
                            ..limits_of(&j.limit)
                        }
                    } else {
                        limits_of(&j.limit)
                    };
                    // Placeholder index; fixed below once DFS order is known.
                    joints.push(Joint {
                        name: j.name.clone(),
                        kind,
                        axis: Vector3::from(j.axis.xyz.0).normalize(),
                        placement: origin,
                        parent: own,
                        limits,
                    });
                    inertias.push(Inertia::zero());
                    owner[c] = (Some(joints.len() - 1), Pose::identity());
                    depth[c] = depth[l] + 1;
                }
            }
            stack.push(c);
        }
    }
    // Joints were created when their parent link was expanded, so a joint's
    // parent always has a smaller index: the order is topological.
    debug_assert!(joints
        .iter()
        .enumerate()
        .all(|(i, j)| j.parent.is_none_or(|p| p < i)));

    // Column k of M is zero when nothing moved by joint k has mass or
    // rotational inertia (Pinocchio would factorise a singular M).
    let mut subtree_content: Vec<f64> = inertias
        .iter()
        .map(|y| y.mass + y.rotational.trace())
        .collect();
    for i in (0..joints.len()).rev() {
        if let Some(p) = joints[i].parent {
            subtree_content[p] += subtree_content[i];
        }
    }
    for (k, j) in joints.iter().enumerate() {
        if subtree_content[k] <= 0.0 {
            let link = &robot.joints[robot.joints.iter().position(|u| u.name == j.name).unwrap()]
                .child
                .link;
            errors.push(at(
                "joint",
                &j.name,
                format!(
                    "joint `{}` moves only massless links (`{link}` and everything beyond it have no mass and no inertia): the inertia matrix M would be singular",
                    j.name
                ),
            ));
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }

    let tip = match tip {
        Some(name) => match frames.iter().position(|f| f.name == name) {
            Some(id) => id,
            None => {
                return Err(vec![ConfigError::new(
                    file,
                    format!("tip frame `{name}` is not a link of the robot"),
                )])
            }
        },
        None => {
            // Deepest leaf link (most movable joints on its path), last wins.
            let leaf = order
                .iter()
                .copied()
                .filter(|&l| children[l].is_empty())
                .max_by_key(|&l| depth[l])
                .unwrap_or(root);
            frames
                .iter()
                .position(|f| f.name == robot.links[leaf].name)
                .unwrap_or(0)
        }
    };

    Ok(ArmModel {
        name: robot.name.clone(),
        joints,
        inertias,
        base_inertia,
        base_name: robot.links[root].name.clone(),
        frames,
        tip,
        gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
    })
}

fn limits_of(l: &urdf_rs::JointLimit) -> JointLimits {
    let or_inf = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
    JointLimits {
        lower: l.lower,
        upper: l.upper,
        velocity: or_inf(l.velocity),
        effort: or_inf(l.effort),
    }
}

/// Whether `ancestor` lies on the parent chain of `link` (or is `link`).
fn is_ancestor(
    ancestor: usize,
    link: usize,
    parent_joint: &[Option<usize>],
    joints: &[urdf_rs::Joint],
    link_index: &HashMap<&str, usize>,
) -> bool {
    let mut l = link;
    for _ in 0..=parent_joint.len() {
        if l == ancestor {
            return true;
        }
        match parent_joint[l] {
            Some(j) => l = link_index[joints[j].parent.link.as_str()],
            None => return false,
        }
    }
    true
}

fn inertia_tensor(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// Spatial inertia of a URDF `<inertial>` in its link frame.
fn link_inertia(inertial: &urdf_rs::Inertial) -> Inertia {
    let frame = Pose::from_xyz_rpy(inertial.origin.xyz.0, inertial.origin.rpy.0);
    let ic = frame.rotation * inertia_tensor(&inertial.inertia) * frame.rotation.transpose();
    Inertia::from_com(inertial.mass.value, frame.translation, ic)
}

/// Physical consistency of an inertial: m ≥ 0; for m > 0 the inertia about
/// the COM positive definite with principal moments satisfying the triangle
/// inequality (I₁ + I₂ ≥ I₃); for a massless link (m = 0) only positive
/// semi-definite, since vendor files write zeros or placeholder moments there.
fn check_inertial(inertial: &urdf_rs::Inertial) -> Result<(), String> {
    let m = inertial.mass.value;
    if !m.is_finite() || m < 0.0 {
        return Err(format!("<mass value> must be finite and ≥ 0, got {m}"));
    }
    let pose_ok = inertial
        .origin
        .xyz
        .iter()
        .chain(inertial.origin.rpy.iter())
        .all(|v| v.is_finite());
    if !pose_ok {
        return Err("<inertial><origin> is not finite".to_string());
    }
    let t = inertia_tensor(&inertial.inertia);
    if !t.iter().all(|v| v.is_finite()) {
        return Err("<inertia> has non-finite entries".to_string());
    }
    let eig = SymmetricEigen::new(t).eigenvalues;
    let scale = t.trace().abs().max(f64::MIN_POSITIVE);
    if m == 0.0 {
        if eig.iter().any(|&e| e < -1e-12 * scale) {
            return Err(format!(
                "<inertia> of a massless link is not positive semi-definite (principal moments {:.6e}, {:.6e}, {:.6e})",
                eig[0], eig[1], eig[2]
            ));
        }
        return Ok(());
    }
    if eig.iter().any(|&e| e <= 1e-12 * scale) || t.trace() <= 0.0 {
        return Err(format!(
            "<inertia> is not positive definite (principal moments {:.6e}, {:.6e}, {:.6e})",
            eig[0], eig[1], eig[2]
        ));
    }
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    let tol = 1e-9 * scale;
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Err(format!(
            "<inertia> violates the triangle inequality of principal moments ({a:.6e}, {b:.6e}, {c:.6e}): no rigid body has it"
        ));
    }
    Ok(())
}

/// Byte ranges of the opening tags `<tag ...>` in `text` with `name="…"`.
fn find_element(text: &str, tag: &str, name: &str) -> Option<(usize, usize)> {
    let open = format!("<{tag}");
    let mut from = 0;
    while let Some(rel) = text[from..].find(&open) {
        let start = from + rel;
        let after = start + open.len();
        from = after;
        if !text[after..].starts_with(|c: char| c.is_whitespace()) {
            continue;
        }
        let Some(end_rel) = text[after..].find('>') else {
            break;
        };
        let end = after + end_rel + 1;
        let head = &text[start..end];
        if head.contains(&format!("name=\"{name}\"")) || head.contains(&format!("name='{name}'")) {
            return Some((start, end));
        }
    }
    None
}

/// 1-based line of the element `<tag name="name">`.
fn element_line(text: &str, tag: &str, name: &str) -> Option<usize> {
    find_element(text, tag, name).map(|(start, _)| text[..start].matches('\n').count() + 1)
}

/// Whether link `name` has an `<inertial>` child (urdf-rs fills a missing
/// one with zeros, which must not be confused with a zero mass).
fn has_inertial(text: &str, name: &str) -> bool {
    let Some((_, end)) = find_element(text, "link", name) else {
        return false;
    };
    if text[..end].ends_with("/>") {
        return false;
    }
    let body_end = text[end..].find("</link>").map_or(text.len(), |e| end + e);
    text[end..body_end].contains("<inertial")
}

/// The Jaco2 j2n6s300 of the LRU2 (`config/robots/j2n6s300.urdf`, built into
/// the binary), with its tip frame `ee`.
pub fn jaco2() -> ArmModel {
    ArmModel::from_urdf_str(
        Path::new("config/robots/j2n6s300.urdf"),
        include_str!("../../../../config/robots/j2n6s300.urdf"),
        Some("ee"),
    )
    .expect("the built-in j2n6s300.urdf is valid (tested)")
}
