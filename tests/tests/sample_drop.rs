//! A 10 % sample drop on one service (issue 16, item 5): the default graph
//! (deploy/graphs/sim.toml) drives the figure-of-eight on the realtime
//! clock while the runtime's test hook (`ETNA_TEST_DROP`,
//! `etna_runtime::sample_drop`) makes `lbmpc` drop 10 % of its velocity
//! commands, the OBC → RTC command stream the wheels and the steering act
//! on.
//!
//! The recording misses exactly the sequence numbers the hook selects, and
//! `lbmpc` counts them in its diagnostics. The RTC side rides through a
//! single lost command: 40 ms without one is within its watchdog of two
//! command periods. Two or more lost in a row trip the watchdog, and the
//! wheels hold their safe state until the next command: the safe ticks
//! stay within what the runs of lost commands explain. The mission still
//! tracks (within 5 cm; those stops cost it), and the run ends with exit 0.

use etna_runtime::sample_drop::{SampleDrop, DROP_ENV};
use etna_tests::{
    default_graph_scored_after_3_s, deploy_run_command, read_metrics, recorded_samples,
    unique_prefix, Guarded,
};
use serde_json::Value;
use std::collections::BTreeSet;
use std::time::Duration;

/// Realtime run length, s.
const DURATION_S: &str = "10";
/// The hook's rule: 10 % of `lbmpc`'s velocity commands.
const RULE: &str = "etna/obc/velocity_cmd:0.1:16";
/// The velocity command's period in the default scenario (50 Hz), ticks.
const COMMAND_PERIOD_TICKS: u64 = 20;
/// The wheels' command watchdog in the default scenario, ticks (40 ms).
const COMMAND_TIMEOUT_TICKS: u64 = 40;
/// Tracking RMSE after 3 s, realtime: 0.0175 m measured under the drop,
/// 0.0044 m without it (docs/reliability.md). The difference is the
/// watchdog's doing: each run of two lost commands stops the wheels for
/// 20 ms (five times in this run, about 2.6 mm of RMSE each), and the
/// controller then catches up. The bound leaves room for the stops that
/// [`SAFE_TICKS_NOISE`] allows on top.
const RMSE_AT_MOST_M: f64 = 0.05;
/// Safe ticks the scheduling noise of a loaded 2-core machine may add to
/// those the lost commands explain (a command late after a gap, `lbmpc`
/// being a best-effort process): ten more 20 ms stops.
const SAFE_TICKS_NOISE: u64 = 200;

const SAFE_STATE: u64 = 1 << 2;
const STALE_INPUT: u64 = 1 << 3;

/// `test_hook_drops` of the last `etna/diag/<process>` sample recorded.
fn last_test_hook_drops(rec: &etna_telemetry::mcap_reader::Recording, process: &str) -> u64 {
    let topic = format!("etna/diag/{process}");
    let last = rec
        .messages
        .iter()
        .rfind(|m| m.topic == topic)
        .unwrap_or_else(|| panic!("{topic} not recorded"));
    let d: Value = serde_json::from_slice(&last.payload).unwrap();
    d["test_hook_drops"]
        .as_u64()
        .unwrap_or_else(|| panic!("{topic}: no test_hook_drops in {d}"))
}

#[test]
fn ten_percent_of_the_velocity_commands_lost_are_counted_and_the_wheels_ride_through() {
    let _realtime = etna_tests::realtime_slot();
    let rule = SampleDrop::parse(RULE).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let graph = default_graph_scored_after_3_s(dir.path());
    let out = dir.path().join("out");
    let log = dir.path().join("deploy.log");
    let prefix = unique_prefix("drop");
    let mut cmd = deploy_run_command(&graph, DURATION_S, &out);
    cmd.env(DROP_ENV, RULE);
    let mut g = Guarded::spawn(cmd, &prefix, &log);
    let status = g
        .wait_timeout(Duration::from_secs(90))
        .expect("etna-deploy did not finish within 90 s");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "the graph failed under the drop:\n{text}");
    let lbmpc_log = std::fs::read_to_string(out.join("logs/lbmpc.log")).unwrap();
    assert!(
        lbmpc_log.contains(
            "TEST HOOK ETNA_TEST_DROP: dropping 10.0 % of the samples published on \
             etna/obc/velocity_cmd"
        ),
        "lbmpc did not announce the hook:\n{lbmpc_log}"
    );

    let rec = etna_telemetry::read_recording(out.join("recording.mcap")).unwrap();
    let commands = recorded_samples(&rec, "etna/obc/velocity_cmd");
    let recorded: BTreeSet<u64> = commands.iter().map(|r| r.seq).collect();
    let (first, last) = (*recorded.first().unwrap(), *recorded.last().unwrap());
    // Exactly the selected sequence numbers are missing, no other.
    let selected: BTreeSet<u64> = (first..=last).filter(|&s| rule.drops(s)).collect();
    let missing: BTreeSet<u64> = (first..=last).filter(|s| !recorded.contains(s)).collect();
    assert_eq!(missing, selected, "recorded {first}..={last}");
    let published = last - first + 1;
    let fraction = selected.len() as f64 / published as f64;
    assert!(
        published > 400 && (0.06..=0.14).contains(&fraction),
        "{} of {published} dropped",
        selected.len()
    );
    // lbmpc counts them: those before the first recorded one and after the
    // last (its shutdown sample) are dropped too.
    let before = (0..first).filter(|&s| rule.drops(s)).count() as u64;
    let after = (last + 1..).take_while(|&s| rule.drops(s)).count() as u64;
    let counted = last_test_hook_drops(&rec, "lbmpc");
    let low = selected.len() as u64;
    assert!(
        (low..=low + before + after).contains(&counted),
        "lbmpc counted {counted}, the recording misses {low} (+{before} before, +{after} after)"
    );

    // Ticks without a fresh command beyond the watchdog, as the runs of
    // lost commands explain them: k lost in a row leave a gap of
    // (k + 1) periods, (k + 1)·20 − 40 ticks of it beyond the watchdog.
    let mut explained = 0u64;
    let mut run = 0u64;
    for s in first..=last {
        if selected.contains(&s) {
            run += 1;
        } else {
            explained += ((run + 1) * COMMAND_PERIOD_TICKS).saturating_sub(COMMAND_TIMEOUT_TICKS);
            run = 0;
        }
    }
    let (from_tick, to_tick) = (commands[0].tick + 500, commands.last().unwrap().tick - 500);
    let wheel = recorded_samples(&rec, "etna/hal/wheel_cmd");
    let mid_run: Vec<_> = wheel
        .iter()
        .filter(|r| (from_tick..to_tick).contains(&r.tick))
        .collect();
    assert!(mid_run.len() > 5_000, "{} wheel commands", mid_run.len());
    let safe = mid_run
        .iter()
        .filter(|r| r.flags & (SAFE_STATE | STALE_INPUT) == SAFE_STATE | STALE_INPUT)
        .count() as u64;
    assert!(
        safe <= explained + SAFE_TICKS_NOISE,
        "{safe} safe wheel ticks in {from_tick}..{to_tick}; the lost commands explain {explained}"
    );

    let m = read_metrics(&out);
    let rmse = m["rmse_translation_m"].as_f64().unwrap();
    assert!(
        m["samples"].as_u64().unwrap() > 100 && rmse <= RMSE_AT_MOST_M,
        "tracking under the drop: RMSE {rmse} m over {} samples",
        m["samples"]
    );
    eprintln!(
        "sample drop: {} of {published} velocity commands lost ({:.1} %), lbmpc counted {counted}; \
         {safe} safe wheel ticks of {} mid-run ({explained} explained by runs of losses); RMSE {rmse:.4} m",
        selected.len(),
        fraction * 100.0,
        mid_run.len()
    );
}
