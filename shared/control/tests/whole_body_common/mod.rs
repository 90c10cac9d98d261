//! What the whole-body tests share: the LRU2 model, deterministic random
//! configurations and desired poses near the current one.

#![allow(dead_code)]

use etna_control::whole_body::{
    StaticSteering, WholeBodyDesired, WholeBodyImpedance, WholeBodyImpedanceConfig, WholeBodyInput,
    WholeBodyState, WholeBodyWorkspace,
};
use etna_model::arm::{self, ArmData, Pose};
use etna_model::task::pose_coordinates;
use etna_model::wmm::WmmModel;
use nalgebra::Vector6;
use std::path::Path;

/// The Jaco2 "Home" pose (config/sim/kinematic.toml).
pub const HOME: [f64; 6] = [4.8046852, 2.92482, 1.002, 4.2031852, 1.4458, 1.3233];

pub fn lru2() -> WmmModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/lru2.toml");
    WmmModel::from_file(&path).expect("lru2.toml builds")
}

/// xorshift64*: numbers in [lo, hi).
pub struct Rng(pub u64);

impl Rng {
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (x as f64 / (1u64 << 53) as f64)
    }
}

/// One test case: state and a desired pose offset from the current one.
#[derive(Debug, Clone)]
pub struct Case {
    pub q: [f64; 9],
    pub v: [f64; 7],
    pub wheel_speeds: [f64; 4],
    pub desired: Pose,
}

/// End-effector coordinates x(q) of the model's tip, computed directly.
pub fn ee_coordinates(model: &WmmModel, data: &mut ArmData, q: &[f64]) -> Vector6<f64> {
    arm::forward_kinematics(&model.tree, data, q);
    pose_coordinates(&arm::frame_placement(&model.tree, data, model.tree.tip))
}

/// Random cases around Home: η ± `spread` rad, desired pose `offset` m /
/// `offset` rad away in every coordinate (sign random).
pub fn cases(model: &WmmModel, n: usize, seed: u64, spread: f64, offset: f64) -> Vec<Case> {
    let mut r = Rng(seed);
    let mut data = ArmData::new(&model.tree);
    let mut out = Vec::new();
    while out.len() < n {
        let mut q = [0.0; 9];
        q[0] = r.uniform(-1.0, 1.0);
        q[1] = r.uniform(-1.0, 1.0);
        q[2] = r.uniform(-3.0, 3.0);
        for i in 0..6 {
            q[3 + i] = HOME[i] + r.uniform(-spread, spread);
        }
        let x = ee_coordinates(model, &mut data, &q);
        if x[4].cos().abs() < 0.2 {
            continue; // keep away from the yaw-pitch-roll singularity
        }
        let v: [f64; 7] =
            std::array::from_fn(|i| r.uniform(-0.2, 0.2) * if i == 0 { 1.0 } else { 2.0 });
        let wheel_speeds = [v[0]; 4].map(|s| s + r.uniform(-0.05, 0.05));
        let mut d = [0.0; 6];
        for k in d.iter_mut() {
            *k = if r.uniform(0.0, 1.0) < 0.5 {
                -offset
            } else {
                offset
            };
        }
        let desired = Pose::from_xyz_rpy(
            [x[0] + d[0], x[1] + d[1], x[2] + d[2]],
            [x[5] + d[5], x[4] + d[4], x[3] + d[3]],
        );
        out.push(Case {
            q,
            v,
            wheel_speeds,
            desired,
        });
    }
    out
}

/// Runs one step for `case` with φ_i = 0 and a resting desired pose.
pub fn step(
    wbc: &WholeBodyImpedance,
    ws: &mut WholeBodyWorkspace,
    case: &Case,
) -> etna_control::whole_body::WholeBodyStep {
    step_moving(wbc, ws, case, Vector6::zeros(), Vector6::zeros())
}

/// Runs one step for `case` with φ_i = 0 and ẋ_des, ẍ_des.
pub fn step_moving(
    wbc: &WholeBodyImpedance,
    ws: &mut WholeBodyWorkspace,
    case: &Case,
    velocity: Vector6<f64>,
    acceleration: Vector6<f64>,
) -> etna_control::whole_body::WholeBodyStep {
    wbc.step(
        ws,
        &WholeBodyInput {
            state: WholeBodyState {
                q: &case.q,
                v: &case.v,
                wheel_speeds: &case.wheel_speeds,
            },
            steering: StaticSteering::default(),
            desired: WholeBodyDesired {
                pose: case.desired,
                velocity,
                acceleration,
                posture: None,
            },
        },
    )
}

/// A controller with `config` on the LRU2.
pub fn controller(config: &WholeBodyImpedanceConfig) -> (WholeBodyImpedance, WholeBodyWorkspace) {
    let wbc = WholeBodyImpedance::new(lru2(), config).expect("valid config");
    let ws = WholeBodyWorkspace::new(&wbc);
    (wbc, ws)
}
