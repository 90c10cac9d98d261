//! Forward kinematics and frame Jacobians of the kinematic tree.
//!
//! Jacobians are 6×n with rows (linear, angular), axes aligned with the base
//! frame and the linear part taken at the frame origin (Pinocchio's
//! `LOCAL_WORLD_ALIGNED`): `(ṗ, ω) = J q̇`, Eq. (2.37).

use super::data::ArmData;
use super::model::{ArmModel, FrameId};
use super::spatial::{Motion, Pose};
use nalgebra::{DMatrix, Vector3, Vector6};

#[inline]
fn check_len(model: &ArmModel, v: &[f64], what: &str) {
    assert_eq!(
        v.len(),
        model.nq(),
        "{what} has length {} but the model has {} joints",
        v.len(),
        model.nq()
    );
}

/// Joint placements `data.li_m_i`, `data.o_m_i` at `q`.
pub fn forward_kinematics(model: &ArmModel, data: &mut ArmData, q: &[f64]) {
    check_len(model, q, "q");
    for (i, joint) in model.joints.iter().enumerate() {
        let li = joint.transform(q[i]);
        data.li_m_i[i] = li;
        data.o_m_i[i] = match joint.parent {
            Some(p) => data.o_m_i[p].compose(&li),
            None => li,
        };
    }
}

/// Pose of `frame` in the base frame from the joint placements of the last
/// [`forward_kinematics`].
#[inline]
pub fn frame_placement(model: &ArmModel, data: &ArmData, frame: FrameId) -> Pose {
    let f = &model.frames[frame];
    match f.parent {
        Some(p) => data.o_m_i[p].compose(&f.placement),
        None => f.placement,
    }
}

/// Every frame's pose `data.o_m_f` from the last [`forward_kinematics`].
pub fn update_frame_placements(model: &ArmModel, data: &mut ArmData) {
    for id in 0..model.frames.len() {
        data.o_m_f[id] = frame_placement(model, data, id);
    }
}

/// Runs [`forward_kinematics`] and fills `data.jacobian` for `frame`.
pub fn frame_jacobian<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
    frame: FrameId,
) -> &'d DMatrix<f64> {
    forward_kinematics(model, data, q);
    fill_jacobian(model, data, frame);
    &data.jacobian
}

fn fill_jacobian(model: &ArmModel, data: &mut ArmData, frame: FrameId) {
    let p_f = frame_placement(model, data, frame).translation;
    data.jacobian.fill(0.0);
    let mut j = model.frames[frame].parent;
    while let Some(i) = j {
        let s = data.o_m_i[i].act_motion(&model.joints[i].motion_subspace());
        let lin = s.linear + s.angular.cross(&p_f);
        let mut col = data.jacobian.column_mut(i);
        col[0] = lin.x;
        col[1] = lin.y;
        col[2] = lin.z;
        col[3] = s.angular.x;
        col[4] = s.angular.y;
        col[5] = s.angular.z;
        j = model.joints[i].parent;
    }
}

/// Twists of every body in base coordinates (`data.o_v`) and world-frame
/// joint axes `data.o_s` with their rates `data.o_ds` = `o_v × o_s`.
pub(crate) fn world_velocities(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64]) {
    forward_kinematics(model, data, q);
    check_len(model, qd, "q̇");
    for (i, joint) in model.joints.iter().enumerate() {
        let s = data.o_m_i[i].act_motion(&joint.motion_subspace());
        let v = match joint.parent {
            Some(p) => data.o_v[p].add(&s.scale(qd[i])),
            None => s.scale(qd[i]),
        };
        data.o_s[i] = s;
        data.o_v[i] = v;
        data.o_ds[i] = v.cross_motion(&s);
    }
}

/// Fills `data.jacobian` and its time derivative `data.jacobian_dot` for
/// `frame` at (q, q̇). Column i of the world-frame Jacobian is fixed in
/// body i, so its rate is `v_i × S_i`; the world-aligned column at the
/// moving frame origin p adds `ω_i × ṗ`.
pub fn frame_jacobian_time_variation(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    frame: FrameId,
) {
    world_velocities(model, data, q, qd);
    fill_jacobian(model, data, frame);
    let p_f = frame_placement(model, data, frame).translation;
    data.jacobian_dot.fill(0.0);
    let Some(k) = model.frames[frame].parent else {
        return;
    };
    let v_k = data.o_v[k];
    let p_dot = v_k.linear + v_k.angular.cross(&p_f);
    let mut j = Some(k);
    while let Some(i) = j {
        let s = data.o_s[i];
        let ds = data.o_ds[i];
        let lin = ds.linear + ds.angular.cross(&p_f) + s.angular.cross(&p_dot);
        let mut col = data.jacobian_dot.column_mut(i);
        col[0] = lin.x;
        col[1] = lin.y;
        col[2] = lin.z;
        col[3] = ds.angular.x;
        col[4] = ds.angular.y;
        col[5] = ds.angular.z;
        j = model.joints[i].parent;
    }
}

/// Twist (ṗ, ω) of `frame`, world-aligned, at its origin.
pub fn frame_velocity(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    frame: FrameId,
) -> Vector6<f64> {
    world_velocities(model, data, q, qd);
    let p_f = frame_placement(model, data, frame).translation;
    match model.frames[frame].parent {
        Some(k) => {
            let v = data.o_v[k];
            Motion::new(v.linear + v.angular.cross(&p_f), v.angular).to_vector()
        }
        None => Vector6::zeros(),
    }
}

/// J̇(q, q̇) q̇ of `frame`: the classical acceleration (p̈, ω̇) of the frame
/// origin at q̈ = 0. Computed without forming J̇, by a velocity/acceleration
/// recursion in the joint frames: p̈ = R (a + ω × v) for body-frame spatial
/// acceleration a and twist (v, ω).
pub fn frame_acceleration_bias(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    frame: FrameId,
) -> Vector6<f64> {
    forward_kinematics(model, data, q);
    check_len(model, qd, "q̇");
    for (i, joint) in model.joints.iter().enumerate() {
        let li = &data.li_m_i[i];
        let vj = joint.motion_subspace().scale(qd[i]);
        let (v, a) = match joint.parent {
            Some(p) => (
                li.act_inv_motion(&data.v[p]).add(&vj),
                li.act_inv_motion(&data.a[p]),
            ),
            None => (vj, Motion::zero()),
        };
        data.a[i] = a.add(&v.cross_motion(&vj));
        data.v[i] = v;
    }
    let f = &model.frames[frame];
    let Some(k) = f.parent else {
        return Vector6::zeros();
    };
    // Twist and acceleration of the frame in its own coordinates.
    let v = f.placement.act_inv_motion(&data.v[k]);
    let a = f.placement.act_inv_motion(&data.a[k]);
    let r = frame_placement(model, data, frame).rotation;
    let lin: Vector3<f64> = r * (a.linear + v.angular.cross(&v.linear));
    let ang: Vector3<f64> = r * a.angular;
    Motion::new(lin, ang).to_vector()
}
