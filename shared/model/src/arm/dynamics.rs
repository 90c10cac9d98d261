//! Rigid-body dynamics of the tree, Eq. (2.25):
//! M(q) q̈ + C(q, q̇) q̇ + g(q) = τ.
//!
//! - [`rnea`]: recursive Newton–Euler (Featherstone, RBDA Table 5.1) in the
//!   joint frames, gravity as a fictitious base acceleration.
//! - [`crba`]: composite-rigid-body algorithm (RBDA Table 6.2).
//! - [`coriolis_matrix`]: the Christoffel-consistent C with Ṁ − 2C skew,
//!   built in the base frame like Pinocchio's `computeCoriolisMatrix`
//!   (Echeandia & Wensing 2021, "Numerical methods to compute the Coriolis
//!   matrix"): with Vᵢ, Iᵢ the twist and spatial inertia of body i in base
//!   coordinates and Sⱼ the base-frame joint axes,
//!   `C = Σᵢ Jᵢᵀ (Iᵢ J̇ᵢ + Bᵢ Jᵢ)`, `Bᵢ = ½ (Vᵢ×* Iᵢ − Iᵢ Vᵢ× + (IᵢVᵢ)⊼)`
//!   where `(h)⊼ V := V ×* h`. Because `Bᵢ + Bᵢᵀ = İᵢ = Vᵢ×* Iᵢ − Iᵢ Vᵢ×`,
//!   `C + Cᵀ = Ṁ` (skew-symmetry of Ṁ − 2C), and `C q̇` equals the Newton–Euler
//!   velocity terms. Column j of every Jᵢ is Sⱼ with rate `Ṡⱼ = Vⱼ × Sⱼ`, so
//!   with composite sums over the subtree of i, `Iᶜᵢ = Σ I`, `Bᶜᵢ = Σ B`:
//!   `C_ij = (Iᶜᵢ Sᵢ)ᵀ Ṡⱼ + (Bᶜᵢᵀ Sᵢ)ᵀ Sⱼ` for j ancestor of (or equal to) i,
//!   `C_ji = Sⱼᵀ (Iᶜᵢ Ṡᵢ + Bᶜᵢ Sᵢ)`.

use super::data::ArmData;
use super::kinematics::{forward_kinematics, world_velocities};
use super::model::ArmModel;
use super::spatial::{skew, Motion};
use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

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

/// Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q) (RNEA), into `data.tau`.
pub fn rnea<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> &'d DVector<f64> {
    check_len(model, q, "q");
    check_len(model, qd, "q̇");
    check_len(model, qdd, "q̈");
    rnea_passes(model, data, q, Some(qd), Some(qdd));
    for i in 0..model.nq() {
        data.tau[i] = data.f[i].dot(&model.joints[i].motion_subspace());
    }
    &data.tau
}

/// C(q, q̇) q̇ + g(q) (RNEA with q̈ = 0), into `data.nonlinear_effects`.
pub fn nonlinear_effects<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
    qd: &[f64],
) -> &'d DVector<f64> {
    check_len(model, q, "q");
    check_len(model, qd, "q̇");
    rnea_passes(model, data, q, Some(qd), None);
    for i in 0..model.nq() {
        data.nonlinear_effects[i] = data.f[i].dot(&model.joints[i].motion_subspace());
    }
    &data.nonlinear_effects
}

/// g(q) = ∂V_g/∂q (RNEA at rest), into `data.gravity`.
pub fn gravity<'d>(model: &ArmModel, data: &'d mut ArmData, q: &[f64]) -> &'d DVector<f64> {
    check_len(model, q, "q");
    rnea_passes(model, data, q, None, None);
    for i in 0..model.nq() {
        data.gravity[i] = data.f[i].dot(&model.joints[i].motion_subspace());
    }
    &data.gravity
}

/// Forward (twists, accelerations, body wrenches) and backward (wrench
/// accumulation) passes; leaves the joint wrenches in `data.f`.
fn rnea_passes(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: Option<&[f64]>,
    qdd: Option<&[f64]>,
) {
    let a0 = Motion::new(-model.gravity, nalgebra::Vector3::zeros());
    for (i, joint) in model.joints.iter().enumerate() {
        let li = joint.transform(q[i]);
        data.li_m_i[i] = li;
        let s = joint.motion_subspace();
        let (v_parent, a_parent) = match joint.parent {
            Some(p) => (li.act_inv_motion(&data.v[p]), li.act_inv_motion(&data.a[p])),
            None => (Motion::zero(), li.act_inv_motion(&a0)),
        };
        let (v, mut a) = match qd {
            Some(qd) => {
                let vj = s.scale(qd[i]);
                let v = v_parent.add(&vj);
                (v, a_parent.add(&v.cross_motion(&vj)))
            }
            None => (Motion::zero(), a_parent),
        };
        if let Some(qdd) = qdd {
            a = a.add(&s.scale(qdd[i]));
        }
        let y = &model.inertias[i];
        let mut f = y.apply(&a);
        if qd.is_some() {
            f = f.add(&v.cross_force(&y.apply(&v)));
        }
        data.v[i] = v;
        data.a[i] = a;
        data.f[i] = f;
    }
    for i in (0..model.nq()).rev() {
        if let Some(p) = model.joints[i].parent {
            let fp = data.li_m_i[i].act_force(&data.f[i]);
            data.f[p] = data.f[p].add(&fp);
        }
    }
}

/// Joint-space inertia matrix M(q) (CRBA), both triangles, into
/// `data.mass_matrix`.
pub fn crba<'d>(model: &ArmModel, data: &'d mut ArmData, q: &[f64]) -> &'d DMatrix<f64> {
    forward_kinematics(model, data, q);
    let n = model.nq();
    data.ycrb.copy_from_slice(&model.inertias);
    for i in (0..n).rev() {
        if let Some(p) = model.joints[i].parent {
            let y = data.li_m_i[i].act_inertia(&data.ycrb[i]);
            data.ycrb[p] = data.ycrb[p].add(&y);
        }
    }
    for i in 0..n {
        let mut f = data.ycrb[i].apply(&model.joints[i].motion_subspace());
        data.mass_matrix[(i, i)] = f.dot(&model.joints[i].motion_subspace());
        let mut j = i;
        while let Some(p) = model.joints[j].parent {
            f = data.li_m_i[j].act_force(&f);
            j = p;
            let m = f.dot(&model.joints[j].motion_subspace());
            data.mass_matrix[(i, j)] = m;
            data.mass_matrix[(j, i)] = m;
        }
    }
    // Entries of joints on different branches are never written: they stay
    // at the zero of `ArmData::new`.
    &data.mass_matrix
}

/// The Coriolis/centrifugal matrix C(q, q̇) with Ṁ − 2C skew-symmetric (see
/// the module documentation for the construction), into
/// `data.coriolis_matrix`.
pub fn coriolis_matrix<'d>(
    model: &ArmModel,
    data: &'d mut ArmData,
    q: &[f64],
    qd: &[f64],
) -> &'d DMatrix<f64> {
    world_velocities(model, data, q, qd);
    let n = model.nq();
    for i in 0..n {
        let y = data.o_m_i[i].act_inertia(&model.inertias[i]).to_matrix();
        let v = data.o_v[i];
        // P = V×* I; then V×* I − I V× = P + Pᵀ since (V×)ᵀ = −V×*.
        let p = v.cross_force_matrix() * y;
        let h = y * v.to_vector();
        let hl = skew(&nalgebra::Vector3::new(h[0], h[1], h[2]));
        let ha = skew(&nalgebra::Vector3::new(h[3], h[4], h[5]));
        // (h)⊼ as a matrix: V ↦ V ×* h = [[0, −[f]×], [−[f]×, −[n]×]] V.
        let mut hbar = Matrix6::zeros();
        hbar.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hl));
        hbar.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-hl));
        hbar.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-ha));
        data.o_bcrb[i] = 0.5 * (p + p.transpose() + hbar);
        data.o_ycrb[i] = y;
    }
    for i in (0..n).rev() {
        if let Some(p) = model.joints[i].parent {
            let (y, b) = (data.o_ycrb[i], data.o_bcrb[i]);
            data.o_ycrb[p] += y;
            data.o_bcrb[p] += b;
        }
    }
    data.coriolis_matrix.fill(0.0);
    for i in 0..n {
        let s_i: Vector6<f64> = data.o_s[i].to_vector();
        let ds_i: Vector6<f64> = data.o_ds[i].to_vector();
        let ycs = data.o_ycrb[i] * s_i;
        let bts = data.o_bcrb[i].tr_mul(&s_i);
        let col = data.o_ycrb[i] * ds_i + data.o_bcrb[i] * s_i;
        let mut j = Some(i);
        while let Some(k) = j {
            let s_k = data.o_s[k].to_vector();
            let ds_k = data.o_ds[k].to_vector();
            data.coriolis_matrix[(i, k)] = ycs.dot(&ds_k) + bts.dot(&s_k);
            if k != i {
                data.coriolis_matrix[(k, i)] = s_k.dot(&col);
            }
            j = model.joints[k].parent;
        }
    }
    &data.coriolis_matrix
}
