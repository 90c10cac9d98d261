//! Properties of the pose EKF on hand-made inputs.

use super::*;
use nalgebra::Vector3;
use std::f64::consts::PI;

const G: f64 = etna_model::STANDARD_GRAVITY;
const LEVEL_AT_REST: [f64; 3] = [0.0, 0.0, G];

fn filter(config: EkfConfig) -> PoseEkf {
    PoseEkf::new(EkfModel::new(&config).unwrap())
}

fn started(config: EkfConfig, yaw: f64) -> PoseEkf {
    let mut f = filter(config);
    assert!(matches!(
        f.start(0.0, &[0.0; 3], &[0.0, 0.0, yaw], &[0.0; 3]),
        Outcome::Accepted(_)
    ));
    f
}

/// Deterministic numbers in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

#[test]
fn joseph_form_keeps_the_covariance_symmetric_positive_semi_definite() {
    let mut f = started(EkfConfig::default(), 0.3);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for k in 1..=2000 {
        let t = k as f64 * 0.01;
        let gyro = [0.05 * rng.next(), 0.05 * rng.next(), 0.3 * rng.next()];
        let accel = [0.2 * rng.next(), 0.2 * rng.next(), G + 0.1 * rng.next()];
        f.imu(
            t,
            &gyro,
            &accel,
            &[0.01 * rng.next(), 0.01 * rng.next(), 0.0],
        );
        f.wheel_odometry(t, &[0.3 + 0.01 * rng.next(), 0.01 * rng.next()]);
        if k % 7 == 0 {
            let delta = RelativeMotionMeasurement {
                interval_s: 0.07,
                delta_position: [0.021 + 0.002 * rng.next(), 0.002 * rng.next(), 0.0],
                delta_rpy: [0.0, 0.0, 0.01 * rng.next()],
                variance: [1e-8; 6],
            };
            f.vo(t, &delta, true);
        }
        let p = f.covariance();
        assert_eq!(*p, p.transpose(), "P not symmetric at step {k}");
    }
    let eigen = f.covariance().symmetric_eigen();
    let min = eigen.eigenvalues.min();
    assert!(min >= -1e-15, "P has a negative eigenvalue {min}");
    assert!(f.state().is_finite());
    // Updates did happen (and shrink P below pure prediction).
    assert!(f.stats(Input::WheelOdometry).accepted > 1900);
    let vo = f.stats(Input::Vo);
    assert!(
        vo.accepted > 100 && vo.accepted + vo.rejected == 285,
        "{vo:?}"
    );
}

#[test]
fn an_attitude_measurement_across_pi_is_wrapped() {
    let config = EkfConfig {
        imu: ImuInputConfig {
            attitude_mask: vec![Component::Yaw],
            yaw_std: 0.001,
            ..ImuInputConfig::default()
        },
        ..EkfConfig::default()
    };
    let mut f = started(config, PI - 0.01);
    let outcome = f.imu(0.0, &[0.0; 3], &LEVEL_AT_REST, &[0.0, 0.0, -PI + 0.01]);
    let Outcome::Accepted(d2) = outcome else {
        panic!("{outcome:?}")
    };
    let y = f.stats(Input::ImuAttitude).last_innovation[5];
    assert!((y - 0.02).abs() < 1e-12, "innovation {y}, not 0.02 rad");
    // Yaw σ 0.01 (start) against 0.001 (measurement): d² = 0.02² / 1.01e-4.
    assert!((d2 - 4e-4 / 1.01e-4).abs() < 1e-9, "d² {d2}");
    // The estimate moved past +π, i.e. into (−π, −π + 0.01), not towards 0.
    let yaw = f.planar_pose()[2];
    assert!(yaw < -PI + 0.01 && yaw > -PI, "yaw {yaw}");
}

#[test]
fn masks_select_the_rows_an_input_feeds_and_refuse_foreign_ones() {
    let config = EkfConfig {
        wheel_odometry: WheelOdometryInputConfig {
            mask: vec![Component::Vx],
            ..WheelOdometryInputConfig::default()
        },
        ..EkfConfig::default()
    };
    let mut f = started(config, 0.0);
    assert!(matches!(
        f.wheel_odometry(0.0, &[0.1, 0.1]),
        Outcome::Accepted(_)
    ));
    let v = f.state().velocity;
    assert!(v.x > 0.05, "v_x fused: {v:?}");
    assert_eq!(v.y, 0.0, "v_y is not in the mask");
    assert_eq!(f.stats(Input::WheelOdometry).last_innovation[1], 0.0);
    let bad = EkfConfig {
        vo: VoInputConfig {
            mask: vec![Component::Vx, Component::X],
            ..VoInputConfig::default()
        },
        ..EkfConfig::default()
    };
    let e = EkfModel::new(&bad).unwrap_err();
    assert_eq!((e.table, e.key), ("vo", "mask"));
    assert!(e.reason.contains("X is not measured"), "{e}");
}

#[test]
fn the_gate_is_the_chi_square_quantile_of_the_active_rows() {
    let model = EkfModel::new(&EkfConfig::default()).unwrap();
    let vo = model.input(Input::Vo);
    assert_eq!(vo.dof(), 6);
    assert!((vo.gate - chi_square_quantile(6, 0.999)).abs() < 1e-9);
    assert!((vo.gate - 22.458).abs() < 2e-3);
    let wo = model.input(Input::WheelOdometry);
    assert_eq!(wo.dof(), 3);
    // An implausible wheel-odometry velocity is gated out and counted.
    let mut f = started(EkfConfig::default(), 0.0);
    let before = *f.state();
    assert!(matches!(
        f.wheel_odometry(0.0, &[5.0, 0.0]),
        Outcome::Rejected(d2) if d2 > wo.gate
    ));
    assert_eq!(f.stats(Input::WheelOdometry).rejected, 1);
    assert_eq!(*f.state(), before);
}

#[test]
fn differential_mode_follows_fix_motion_but_not_a_fix_offset() {
    let run = |mode: AbsolutePoseMode| {
        let config = EkfConfig {
            absolute_pose: AbsolutePoseInputConfig {
                mode,
                ..AbsolutePoseInputConfig::default()
            },
            ..EkfConfig::default()
        };
        let mut f = started(config, 0.0);
        // Standing still; the fixes sit 5 cm off the start and do not move.
        for k in 1..=200 {
            let t = k as f64 * 0.01;
            f.imu(t, &[0.0; 3], &LEVEL_AT_REST, &[0.0; 3]);
            f.wheel_odometry(t, &[0.0, 0.0]);
            if k % 5 == 0 {
                f.absolute_pose(t, &[0.05, 0.0, 0.0], &[0.0; 3]);
            }
        }
        (f.state().position.x, f.stats(Input::AbsolutePose).accepted)
    };
    let (x_abs, n_abs) = run(AbsolutePoseMode::Absolute);
    let (x_diff, n_diff) = run(AbsolutePoseMode::Differential);
    assert!(n_abs == 40 && n_diff == 39, "{n_abs} {n_diff}");
    assert!(
        (x_abs - 0.05).abs() < 0.005,
        "absolute mode pulls to the fix: {x_abs}"
    );
    assert!(
        x_diff.abs() < 1e-3,
        "differential mode only sees zero motion: {x_diff}"
    );
}

#[test]
fn two_d_mode_holds_the_out_of_plane_states_at_zero() {
    let config = EkfConfig {
        two_d_mode: true,
        ..EkfConfig::default()
    };
    // Started driving at the wheel-odometry speed, as the estimator node does.
    let mut f = filter(config);
    f.start(0.0, &[0.0; 3], &[0.0, 0.0, 0.5], &[0.3, 0.0, 0.0]);
    for k in 1..=100 {
        let t = k as f64 * 0.01;
        // A tilted, rolling IMU and a climbing delta: none of it may leak out of the plane.
        f.imu(t, &[0.1, -0.1, 0.2], &[0.5, 0.3, G + 1.0], &[0.2, 0.1, 0.5]);
        f.wheel_odometry(t, &[0.3, 0.0]);
    }
    let s = f.state();
    let rpy = s.rpy();
    assert_eq!((s.position.z, s.velocity.z), (0.0, 0.0));
    assert!(rpy[0].abs() < 1e-12 && rpy[1].abs() < 1e-12, "{rpy:?}");
    assert!(
        (rpy[2] - 0.5 - 0.2).abs() < 0.01,
        "yaw integrates the gyro: {rpy:?}"
    );
    for i in [2, 5, 6, 7, 9, 10, 14] {
        assert_eq!(f.covariance().row(i).norm(), 0.0, "state {i} not held");
    }
    // The roll/pitch rows of the IMU attitude are dropped in 2-D.
    assert_eq!(f.model().input(Input::ImuAttitude).dof(), 0);
}

#[test]
fn silent_inputs_time_out_once_per_silence() {
    let mut f = started(EkfConfig::default(), 0.0);
    let delta = RelativeMotionMeasurement {
        interval_s: 0.0714,
        delta_position: [0.0; 3],
        delta_rpy: [0.0; 3],
        variance: [1e-6; 6],
    };
    for k in 1..=300 {
        let t = k as f64 * 0.01;
        f.imu(t, &[0.0; 3], &LEVEL_AT_REST, &[0.0; 3]);
        f.wheel_odometry(t, &[0.0, 0.0]);
        // VO every 70 ms, except for a second from t = 1 s.
        if k % 7 == 0 && !(100..200).contains(&k) {
            f.vo(t, &delta, true);
        }
        f.check_timeouts(t);
        if k == 150 {
            assert!(f.stats(Input::Vo).silent);
        }
    }
    let s = f.stats(Input::Vo);
    assert_eq!(s.timeouts, 1);
    assert!(!s.silent);
    assert_eq!(f.stats(Input::Imu).timeouts, 0);
}

#[test]
fn non_finite_inputs_are_refused_and_the_state_stays_finite() {
    let config = EkfConfig {
        absolute_pose: AbsolutePoseInputConfig {
            mode: AbsolutePoseMode::Absolute,
            ..AbsolutePoseInputConfig::default()
        },
        ..EkfConfig::default()
    };
    let mut f = started(config, 0.0);
    assert_eq!(
        f.imu(0.01, &[f64::NAN, 0.0, 0.0], &LEVEL_AT_REST, &[0.0; 3]),
        Outcome::Refused
    );
    assert_eq!(
        f.wheel_odometry(0.02, &[f64::INFINITY, 0.0]),
        Outcome::Refused
    );
    let delta = RelativeMotionMeasurement {
        interval_s: 0.07,
        delta_position: [f64::NAN, 0.0, 0.0],
        delta_rpy: [0.0; 3],
        variance: [1e-6; 6],
    };
    assert_eq!(f.vo(0.03, &delta, true), Outcome::Refused);
    assert_eq!(
        f.absolute_pose(0.04, &[0.0; 3], &[0.0, f64::NAN, 0.0]),
        Outcome::Refused
    );
    assert!(f.state().is_finite());
    assert!(f.planar_pose().iter().all(|v| v.is_finite()));
    assert_eq!(f.stats(Input::Imu).refused, 1);
    assert_eq!(f.stats(Input::Vo).refused, 1);
}

#[test]
fn a_circle_with_consistent_sensors_is_tracked_and_the_gyro_bias_estimated() {
    // Constant twist v = 0.3 m/s, ω = 0.2 rad/s on flat ground; the gyro
    // reads ω + 0.01 rad/s bias, the accelerometer the centripetal force.
    let (v, w, bias) = (0.3, 0.2, 0.01);
    let config = EkfConfig {
        initial_std: InitialStdConfig {
            gyro_bias: 0.02,
            ..InitialStdConfig::default()
        },
        ..EkfConfig::default()
    };
    let mut f = started(config, 0.0);
    let truth = |t: f64| {
        let th = w * t;
        (
            Vector3::new(v / w * th.sin(), v / w * (1.0 - th.cos()), 0.0),
            th,
        )
    };
    let mut last_vo = 0.0;
    for k in 1..=3000 {
        let t = k as f64 * 0.01;
        f.imu(t, &[0.0, 0.0, w + bias], &[0.0, v * w, G], &[0.0, 0.0, 0.0]);
        f.wheel_odometry(t, &[v, 0.0]);
        if k % 7 == 0 {
            let (p0, th0) = truth(last_vo);
            let (p1, th1) = truth(t);
            let d = nalgebra::Rotation3::from_euler_angles(0.0, 0.0, -th0) * (p1 - p0);
            let delta = RelativeMotionMeasurement {
                interval_s: t - last_vo,
                delta_position: [d.x, d.y, d.z],
                delta_rpy: [0.0, 0.0, th1 - th0],
                variance: [1e-6, 1e-6, 1e-6, 4e-6, 4e-6, 4e-6],
            };
            assert!(matches!(f.vo(t, &delta, true), Outcome::Accepted(_)));
            last_vo = t;
        }
    }
    let (p, th) = truth(30.0);
    let e = (f.state().position - p).norm();
    assert!(e < 0.05, "position error {e} m after 9 m");
    assert!(
        (f.state().gyro_bias.z - bias).abs() < 2e-3,
        "{:?}",
        f.state().gyro_bias
    );
    let yaw_error = etna_model::angle::wrap_angle(f.planar_pose()[2] - th);
    assert!(yaw_error.abs() < 0.02, "yaw error {yaw_error}");
}
