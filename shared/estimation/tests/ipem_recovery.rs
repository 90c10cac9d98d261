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
    cal
}

#[test]
fn table_4_1_is_recovered_with_the_analytic_jacobian() {
    let cal = recover(TABLE_4_1, 1, JacobianMethod::Analytic);
    // The endpoints fit to the noise level after calibration.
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
fn a_firm_parameter_set_with_the_numeric_jacobian_is_recovered() {
    recover(
        [0.9, 0.02, 0.1, -0.02, 0.01, 0.03],
        11,
        JacobianMethod::Numeric {
            epsilon: DEFAULT_EPSILON,
        },
    );
}
