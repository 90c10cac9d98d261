//! The IPEM calibration refuses campaigns it cannot calibrate, with a
//! message that names the drive (or the unobservable parameters), and the
//! analytic Jacobian (4.30) agrees with the numeric one (4.31).

use etna_estimation::ipem::synthetic::{
    campaign_of, etna_campaign, CampaignSpec, DrivePlan, Segment,
};
use etna_estimation::ipem::{calibrate, IpemError, IpemOptions, ResampledDrive, DEFAULT_EPSILON};
use etna_model::slip::BodySlipParams;

fn flat(name: &'static str, y: f64, segments: Vec<Segment>) -> DrivePlan {
    DrivePlan {
        name,
        start: [-60.0, y, 0.0],
        segments,
        weight: 1.0,
        bogie_levelling: false,
    }
}

fn spec() -> CampaignSpec {
    CampaignSpec {
        sample_period_s: 0.05,
        truth_step_s: 0.01,
        ..CampaignSpec::default()
    }
}

fn refuse(drives: &[etna_estimation::ipem::CalibrationDrive]) -> (IpemError, String) {
    let e = calibrate(drives, &IpemOptions::default(), &BodySlipParams::ZERO)
        .expect_err("the campaign must be refused");
    let m = e.to_string();
    println!("{m}");
    (e, m)
}

#[test]
fn a_drive_that_closes_a_loop_is_refused_by_name() {
    let plans = vec![
        flat("straight", 0.0, vec![Segment::car(6.0, 0.0)]),
        flat(
            "circle",
            10.0,
            vec![Segment::car(std::f64::consts::TAU * 2.0, 0.5)],
        ),
    ];
    let c = campaign_of(&plans, &spec());
    let (e, m) = refuse(&c.drives);
    assert!(matches!(e, IpemError::LoopClosure { .. }), "{e:?}");
    assert!(
        m.contains("drive `circle` (synthetic drive circle) closes a loop"),
        "{m}"
    );
    assert!(m.contains("10 %") && m.contains("footnote 3"), "{m}");
}

#[test]
fn too_few_drives_are_refused() {
    let c = campaign_of(&[flat("only", 0.0, vec![Segment::car(6.0, 0.0)])], &spec());
    let (e, m) = refuse(&c.drives);
    assert_eq!(e, IpemError::TooFewConstraints { drives: 1 });
    assert!(
        m.contains("1 drive(s) = 3 endpoint constraints") && m.contains("at least 2 drives"),
        "{m}"
    );
    let (_, m) = refuse(&[]);
    assert!(m.contains("0 drive(s)"), "{m}");
}

#[test]
fn non_finite_endpoints_and_samples_are_refused_by_name() {
    let plans = vec![
        flat("a", 0.0, vec![Segment::car(6.0, 0.0)]),
        flat("b", 10.0, vec![Segment::car(6.0, 0.1)]),
    ];
    let c = campaign_of(&plans, &spec());
    let mut drives = c.drives.clone();
    drives[1].end[1] = f64::NAN;
    drives[1].source = "campaign/endpoints.csv:3".into();
    let (e, m) = refuse(&drives);
    assert!(matches!(e, IpemError::InvalidDrive { .. }), "{e:?}");
    assert!(
        m.starts_with("drive `b` (campaign/endpoints.csv:3): measured end pose is not finite"),
        "{m}"
    );

    let mut drives = c.drives.clone();
    drives[0].samples[10].twist[0] = f64::INFINITY;
    let (_, m) = refuse(&drives);
    assert!(
        m.contains("drive `a`") && m.contains("odometry sample 10"),
        "{m}"
    );

    let mut drives = c.drives.clone();
    drives[0].samples[5].t = drives[0].samples[4].t;
    let (_, m) = refuse(&drives);
    assert!(
        m.contains("odometry sample 5") && m.contains("does not increase"),
        "{m}"
    );

    let mut drives = c.drives.clone();
    for s in &mut drives[0].samples {
        s.twist = [0.0; 3];
    }
    let (_, m) = refuse(&drives);
    assert!(
        m.contains("drive `a`") && m.contains("does not move"),
        "{m}"
    );

    let mut drives = c.drives.clone();
    drives[1].endpoint_std[2] = 0.0;
    let (_, m) = refuse(&drives);
    assert!(
        m.contains("drive `b`") && m.contains("endpoint noise std"),
        "{m}"
    );
}

#[test]
fn straight_drives_on_level_ground_leave_the_slope_and_skid_parameters_unobservable() {
    let plans = vec![
        flat("a", 0.0, vec![Segment::car(8.0, 0.0)]),
        flat("b", 10.0, vec![Segment::car(12.0, 0.0)]),
        flat(
            "c",
            20.0,
            vec![Segment::crab(6.0, std::f64::consts::FRAC_PI_2)],
        ),
    ];
    let c = campaign_of(&plans, &spec());
    let (e, m) = refuse(&c.drives);
    assert_eq!(
        e,
        IpemError::RankDeficient {
            rank: 2,
            unobservable: vec![0, 2, 3, 5]
        }
    );
    assert!(m.contains("p1 (slope-dependent longitudinal slip)"), "{m}");
    assert!(m.contains("p3 (slope-dependent lateral slip)"), "{m}");
    assert!(m.contains("p6 (skidding)") && m.contains("turns"), "{m}");
    assert!(!m.contains("p2 ("), "{m}");
}

#[test]
fn turning_on_level_ground_makes_only_the_skid_parameter_observable_in_addition() {
    let plans = vec![
        flat("a", 0.0, vec![Segment::car(8.0, 0.2)]),
        flat("b", 10.0, vec![Segment::car(12.0, -0.1)]),
    ];
    let c = campaign_of(&plans, &spec());
    let (e, _) = refuse(&c.drives);
    assert_eq!(
        e,
        IpemError::RankDeficient {
            rank: 3,
            unobservable: vec![0, 2, 3]
        }
    );
}

#[test]
fn bad_options_are_refused() {
    let c = campaign_of(
        &[
            flat("a", 0.0, vec![Segment::car(6.0, 0.0)]),
            flat("b", 10.0, vec![Segment::car(6.0, 0.1)]),
        ],
        &spec(),
    );
    for options in [
        IpemOptions {
            alpha: 0.0,
            ..IpemOptions::default()
        },
        IpemOptions {
            step_s: -0.01,
            ..IpemOptions::default()
        },
        IpemOptions {
            iterations: 0,
            ..IpemOptions::default()
        },
    ] {
        let e = calibrate(&c.drives, &options, &BodySlipParams::ZERO).unwrap_err();
        assert!(matches!(e, IpemError::Options(_)), "{e:?}");
    }
}

/// Analytic (4.30) and numeric (4.31) Jacobians of every drive of the
/// campaign agree. The analytic sum is the exact derivative of the
/// discrete end pose (see `integration`), so the difference is the
/// forward-difference error ε/2 · ∂²g/∂p² plus round-off ~1e-16 |g| / ε.
/// The largest curvature is in the heading parameters: ∂²x/∂p5² ~ L³ for a
/// drive of length L ≤ 40 m, i.e. ≈ 3e4 m, an error of ≈ 2e-2 against
/// entries of ≈ L²/2 ≈ 800; so 1e-4 of the column's largest entry bounds
/// it with margin. The round-off of the two integrations accumulates over
/// the n steps: n · max|ξ| · f64::EPSILON / ε, added as an absolute term
/// (it dominates for nearly zero columns, e.g. p1 on level ground).
#[test]
fn analytic_and_numeric_jacobians_agree() {
    let c = etna_campaign(&CampaignSpec::default());
    let p = BodySlipParams::TABLE_4_1;
    let mut worst: f64 = 0.0;
    for d in &c.drives {
        let r = ResampledDrive::new(&d.samples, 0.01);
        let (end_a, a) = r.analytic_jacobian(&d.start, &p);
        let (end_n, n) = r.numeric_jacobian(&d.start, &p, DEFAULT_EPSILON);
        assert_eq!(end_a, end_n);
        let largest_pose = end_a.iter().map(|x| x.abs()).fold(1.0, f64::max);
        let round_off = r.steps.len() as f64 * largest_pose * f64::EPSILON / DEFAULT_EPSILON;
        for j in 0..6 {
            let scale = a.column(j).abs().max();
            let diff = (a.column(j) - n.column(j)).abs().max();
            if round_off < 1e-3 * scale {
                worst = worst.max(diff / scale);
            }
            assert!(
                diff <= 1e-4 * scale + round_off,
                "drive {} column p{}: analytic {} numeric {}",
                d.name,
                j + 1,
                a.column(j),
                n.column(j)
            );
        }
    }
    println!("largest relative difference of the well-excited columns {worst:.2e}");
}
