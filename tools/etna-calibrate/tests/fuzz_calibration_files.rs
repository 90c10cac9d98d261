//! Fuzzing the calibration inputs (issue 16, Build item 6): the measured
//! endpoints CSV and the campaign file. Mutations never panic the readers;
//! a refusal names the file and the line or key; accepted endpoints are
//! finite with positive noise. `PROPTEST_CASES=N` for a longer run.

use etna_calibrate::campaign::Campaign;
use etna_calibrate::endpoints::{parse_endpoints, ENDPOINTS_HEADER};
use proptest::prelude::*;
use std::path::Path;

/// Three drives as a field crew writes them down.
fn endpoints_text() -> String {
    format!(
        "# total station, 2026-11-30\n{ENDPOINTS_HEADER}\n\
         b_uphill,b_uphill/recording.mcap,0.0,41.2,20.0,30.0,0.785,27.1,37.0,0.79,0.02,0.0087,1.0\n\
         c_downhill,c_downhill/recording.mcap,0.5,40.0,27.1,37.0,0.79,20.3,30.2,0.78,0.02,0.0087,1.0\n\
         d_crab,d_crab/recording.mcap,0.0,38.5,20.0,30.0,0.0,20.1,36.0,0.01,0.005,0.0017,2.0\n"
    )
}

fn campaign_text() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../deploy/scenarios/calibration_campaign.toml");
    std::fs::read_to_string(path).unwrap()
}

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn mutated_endpoints_are_refused_naming_where_or_are_finite(
        text in etna_fuzz_support::mutated_text(&endpoints_text())
    ) {
        match parse_endpoints(Path::new("endpoints.csv"), &text) {
            Err(e) => etna_fuzz_support::assert_names_where_or_whole_file(
                &e.to_string(),
                "endpoints.csv",
                &["no drives", "header"],
            ),
            Ok(drives) => {
                for d in &drives {
                    let values = [d.t_start, d.t_end, d.position_std, d.heading_std, d.weight];
                    prop_assert!(
                        values.iter().chain(&d.start).chain(&d.end).all(|v| v.is_finite()),
                        "{d:?}"
                    );
                    prop_assert!(d.t_end > d.t_start, "{d:?}");
                    prop_assert!(d.position_std > 0.0 && d.heading_std > 0.0 && d.weight > 0.0, "{d:?}");
                }
            }
        }
    }

    #[test]
    fn a_mutated_campaign_is_refused_naming_where(
        text in etna_fuzz_support::mutated_text(&campaign_text())
    ) {
        let file = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../deploy/scenarios/fuzzed.toml");
        if let Err(e) = Campaign::parse(&file, &text) {
            etna_fuzz_support::assert_names_where(&e.to_string(), "fuzzed.toml");
        }
    }
}
