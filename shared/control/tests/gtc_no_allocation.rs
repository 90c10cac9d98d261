//! One GTC step (all laws and H_m / K_m choices, the hold path), one
//! task-space GTC step and one observer step never touch the heap.

use etna_control::gtc::{
    ArmState, DampingGain, Gtc, GtcConfig, GtcDesired, GtcWorkspace, Law, MomentumObserver,
    ObserverWorkspace, StiffnessGain, TaskDesired, TaskSpaceGtc, TaskSpaceGtcConfig,
    TaskSpaceWorkspace,
};
use etna_model::arm::ArmModel;
use nalgebra::{Matrix3, Vector3, Vector6};
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn gtc_and_observer_steps_do_not_allocate() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/j2n6s300.urdf");
    let model = ArmModel::from_urdf_file(&path, Some("ee")).unwrap();
    let d = GtcConfig::default();
    let configs = [
        d.clone(),
        d.slc(),
        GtcConfig {
            damping: DampingGain::Inertia { alpha: 10.0 },
            stiffness: Some(StiffnessGain::Effective {
                values: vec![0.0; 6],
            }),
            ..d.clone()
        },
        GtcConfig {
            damping: DampingGain::InertiaBoosted { alpha: 10.0 },
            stiffness: Some(StiffnessGain::Diagonal {
                values: vec![50.0; 6],
            }),
            ..d.clone()
        },
        GtcConfig {
            law: Law::PdPlus,
            pd_damping: Some(vec![5.0; 6]),
            stiffness: Some(StiffnessGain::Diagonal {
                values: vec![100.0; 6],
            }),
            ..d.clone()
        },
    ];
    let mut controllers: Vec<(Gtc, GtcWorkspace)> = configs
        .iter()
        .map(|c| {
            let g = Gtc::new(model.clone(), c).unwrap();
            let ws = GtcWorkspace::new(&g);
            (g, ws)
        })
        .collect();
    let observer = MomentumObserver::new(model.clone(), 25.0, 1e-3, &[0.02; 6]).unwrap();
    let mut ows = ObserverWorkspace::new(&observer);
    let task = TaskSpaceGtc::new(model.clone(), &TaskSpaceGtcConfig::default()).unwrap();
    let mut tws = TaskSpaceWorkspace::new(&task);
    let tip = TaskDesired {
        position: Vector3::new(0.3, 0.1, 0.5),
        rotation: Matrix3::identity(),
        twist: Vector6::repeat(0.05),
        acceleration: Vector6::repeat(0.1),
    };
    let q = [0.3, 2.8, 2.2, 0.7, -0.4, 0.9];
    let qd = [0.2, -0.3, 0.4, 0.5, -0.6, 0.7];
    let good = [0.25, 2.85, 2.1, 0.6, -0.3, 0.8];
    let nan = [f64::NAN; 6];
    let v = [0.1; 6];

    etna_alloc_counter::assert_counter_installed();
    let mut sum = 0.0;
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        for k in 0..200 {
            for (gtc, ws) in &mut controllers {
                let position = if k % 10 == 9 { &nan } else { &good };
                let s = gtc.step(
                    ws,
                    &ArmState {
                        position: &q,
                        velocity: &qd,
                    },
                    &GtcDesired {
                        position,
                        velocity: &v,
                        acceleration: &v,
                        beta: 0.5,
                    },
                );
                sum += s.storage.map_or(0.0, |s| s.v_gtc) + ws.torque()[0];
            }
            sum += observer.step(&mut ows, &q, &qd, controllers[0].1.torque())[0];
            task.step(&mut tws, &q, &qd, &tip);
            sum += tws.torque()[0];
        }
    });
    assert!(sum.is_finite());
    assert_eq!(blocks, 0, "a GTC or observer step allocated");
}
