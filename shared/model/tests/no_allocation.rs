//! The per-cycle algorithms allocate nothing once the data is created: heap
//! blocks are counted per thread by `etna_alloc_counter`.

use etna_model::arm::{self, ArmData, ArmModel};
use etna_model::platform::constraints::steering_from_icr;
use etna_model::task::TaskProjections;
use etna_model::wmm::{self, SteeringConfiguration, WmmData, WmmModel};
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn algorithms_do_not_allocate_after_data_creation() {
    etna_alloc_counter::assert_counter_installed();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots");
    let arm_model = ArmModel::from_urdf_file(&root.join("j2n6s300.urdf"), Some("ee")).unwrap();
    let wmm_model = WmmModel::from_file(&root.join("lru2.toml")).unwrap();
    let mut data = ArmData::new(&arm_model);
    let mut wdata = WmmData::new(&wmm_model);
    let mut proj = TaskProjections::new(6, wmm_model.nv());
    let mut js = nalgebra::DMatrix::zeros(6, wmm_model.nv());
    let q = [0.3, 2.5, 1.2, -0.5, 0.8, 1.1];
    let qd = [0.1, -0.2, 0.3, -0.1, 0.2, 0.05];
    let qw = [0.5, 0.2, 0.3, 0.3, 2.5, 1.2, -0.5, 0.8, 1.1];
    let vw = [0.2, 0.1, -0.2, 0.3, -0.1, 0.2, 0.05];
    let phi = SteeringConfiguration {
        beta: 0.2,
        kappa: 0.4,
        beta_dot: 0.1,
        kappa_dot: -0.1,
    };
    let steering = steering_from_icr(&wmm_model.platform, phi.beta, phi.kappa);

    let mut offenders = Vec::new();
    let mut count = |name: &'static str, f: &mut dyn FnMut()| {
        let ((), blocks) = etna_alloc_counter::allocations_during(|| {
            for _ in 0..3 {
                f();
            }
        });
        if blocks > 0 {
            offenders.push((name, blocks));
        }
    };
    count("rnea", &mut || {
        arm::rnea(&arm_model, &mut data, &q, &qd, &qd);
    });
    count("crba", &mut || {
        arm::crba(&arm_model, &mut data, &q);
    });
    count("coriolis_matrix", &mut || {
        arm::coriolis_matrix(&arm_model, &mut data, &q, &qd);
    });
    count("gravity", &mut || {
        arm::gravity(&arm_model, &mut data, &q);
    });
    count("nonlinear_effects", &mut || {
        arm::nonlinear_effects(&arm_model, &mut data, &q, &qd);
    });
    count("frame_jacobian", &mut || {
        arm::frame_jacobian(&arm_model, &mut data, &q, arm_model.tip);
    });
    count("frame_jacobian_time_variation", &mut || {
        arm::frame_jacobian_time_variation(&arm_model, &mut data, &q, &qd, arm_model.tip);
    });
    count("frame_acceleration_bias", &mut || {
        arm::frame_acceleration_bias(&arm_model, &mut data, &q, &qd, arm_model.tip);
    });
    count("update_frame_placements", &mut || {
        arm::update_frame_placements(&arm_model, &mut data);
    });
    count("wmm::reduced_dynamics", &mut || {
        wmm::reduced_dynamics(&wmm_model, &mut wdata, &qw, &vw, &phi, &steering);
    });
    count("frame_jacobian (WMM)", &mut || {
        arm::frame_jacobian(&wmm_model.tree, &mut wdata.tree, &qw, wmm_model.tree.tip);
    });
    count("small_gemm", &mut || {
        etna_model::task::small_gemm(&mut js, 1.0, &wdata.tree.jacobian, &wdata.s, 0.0);
    });
    count("TaskProjections::compute", &mut || {
        proj.compute(&js, &wdata.mass_matrix).unwrap();
    });
    assert!(
        offenders.is_empty(),
        "heap blocks allocated in 3 calls: {offenders:?}"
    );
}
