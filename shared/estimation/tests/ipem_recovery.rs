//! Must-show of issue #11: IPEM calibration on a synthetic 19-drive
//! campaign with the exact Eq. (4.2) truth recovers the parameters within
//! 5 % or 0.002 absolute (whichever is larger), with endpoint noise.

use etna_estimation::ipem::synthetic::{etna_campaign, CampaignSpec};
use etna_estimation::ipem::{calibrate, Calibration, IpemOptions, JacobianMethod, DEFAULT_EPSILON};
use etna_model::slip::{BodySlipParams, PARAMETER_NAMES, TABLE_4_1};

fn within_tolerance(truth: &[f64; 6], got: &Calibration) {
    for j in 0..6 {
        let tol = (0.05 * truth[j].abs()).max(0.002);
        let err = (got.p[j] - truth[j]).abs();
        assert!(
            err <= tol,
            "{}: calibrated {:.5} vs true {:.5} (error {err:.5} > {tol:.5}); p = {:?}, std = {:?}",
            PARAMETER_NAMES[j],
            got.p[j],
            truth[j],
            got.p,
            got.std
        );
    }
}

fn recover(truth: [f64; 6], seed: u64, jacobian: JacobianMethod) -> Calibration {
    let spec = CampaignSpec {
        params: BodySlipParams::new(truth),
        seed,
        ..CampaignSpec::default()
    };
    let campaign = etna_campaign(&spec);
    assert_eq!(campaign.drives.len(), 19);
    let options = IpemOptions {
        jacobian,
        ..IpemOptions::default()
    };
    let cal = calibrate(&campaign.drives, &options, &BodySlipParams::ZERO).expect("calibrates");
    println!(
        "truth {truth:?}\n  p   {:?}\n  std {:?}\n  s² {:.3}",
        cal.p, cal.std, cal.variance_factor
    );
    within_tolerance(&truth, &cal);
    // The covariance is honest: every error within 5 standard deviations.
    for j in 0..6 {
        assert!(
            (cal.p[j] - truth[j]).abs() < 5.0 * cal.std[j],
            "{}: error {:.2e} vs std {:.2e}",
            PARAMETER_NAMES[j],
            cal.p[j] - truth[j],
            cal.std[j]
        );
    }
    // The endpoints fit to the noise level after calibration (start and end
    // noise of 1 cm, heading noise of 2 mrad over up to 40 m).
    let (mut before, mut after) = (0.0, 0.0);
    for d in &cal.drives {
        let b = d.error_before[0].hypot(d.error_before[1]);
        let a = d.error_after[0].hypot(d.error_after[1]);
        assert!(a < 0.15, "drive {}: {b:.3} m -> {a:.3} m", d.name);
        before += b;
        after += a;
    }
    assert!(after < 0.05 * before, "{before:.3} m -> {after:.3} m");
    cal
}

#[test]
fn table_4_1_is_recovered_with_the_analytic_jacobian() {
    let cal = recover(TABLE_4_1, 1, JacobianMethod::Analytic);
    for d in &cal.drives {
        let after = d.error_after[0].hypot(d.error_after[1]);
        let before = d.error_before[0].hypot(d.error_before[1]);
        println!("{}: {before:.3} m -> {after:.3} m", d.name);
    }
}

#[test]
fn a_sandy_parameter_set_is_recovered() {
    recover(
        [0.35, 0.06, 0.45, 0.012, -0.004, 0.12],
        7,
        JacobianMethod::Analytic,
    );
}

#[test]
fn a_firm_parameter_set_is_recovered_alike_with_the_numeric_and_the_analytic_jacobian() {
    let truth = [0.9, 0.02, 0.1, -0.02, 0.01, 0.03];
    let numeric = recover(
        truth,
        11,
        JacobianMethod::Numeric {
            epsilon: DEFAULT_EPSILON,
        },
    );
    let analytic = recover(truth, 11, JacobianMethod::Analytic);
    for (j, name) in PARAMETER_NAMES.iter().enumerate() {
        assert!(
            (numeric.p[j] - analytic.p[j]).abs() < 1e-3 * analytic.std[j],
            "{name}: numeric {} analytic {}",
            numeric.p[j],
            analytic.p[j]
        );
    }
}
