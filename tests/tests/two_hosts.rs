//! The RTC and the OBC on two "hosts" (issue 15): two network namespaces
//! joined by a veth pair (10.23.0.1 and 10.23.0.2, the endpoints of
//! deploy/graphs/sim_two_hosts.toml), each process of a host in a mount
//! namespace of its own with a private /dev/shm and iceoryx2 root, so that
//! no shared memory leaks between them: what crosses, crosses on
//! etna-link (iceoryx2's link over zenoh).
//!
//! - The link carries a 1 kHz stream of platform states from one host to
//!   the other with no sample lost or changed once the mirror is up, and
//!   its one-way latency is measured (both namespaces share the machine's
//!   CLOCK_MONOTONIC); the receiving process waits on the far link's
//!   arrival notifications, and they come with the samples.
//! - The default mission on two hosts (`etna-deploy run --host rtc` and
//!   `--host obc`, realtime, 10 s scored after 3 s) tracks as the same
//!   mission on one host, and the OBC's recording lost nothing; its report
//!   gives the RTC services' publish → record latency across the link.
//!
//! They need root, iproute2 and util-linux's unshare; without them they
//! say why and pass without running.

use etna_deploy::run_report::{latency_table, recorder_latencies};
use etna_tests::{bin, graph_scored_after_3_s, read_metrics, workspace, Guarded};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use etna_netns::{ip, TwoHosts};

/// `script` on host `ns` of `hosts`, from the workspace root.
fn on(hosts: &TwoHosts, ns: &str, script: &str) -> Command {
    let mut cmd = hosts.on(ns, script);
    cmd.current_dir(workspace());
    cmd
}

fn json_line(text: &str) -> serde_json::Value {
    let line = text
        .lines()
        .rfind(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in:\n{text}"));
    serde_json::from_str(line).unwrap()
}

#[test]
fn the_link_carries_a_1_khz_stream_between_two_hosts_unchanged() {
    // Its links run at SCHED_FIFO: not beside a realtime graph.
    let _realtime = etna_tests::realtime_slot();
    let hosts = match TwoHosts::new("p") {
        Ok(h) => h,
        Err(why) => {
            eprintln!("two-host link test skipped: {why}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let (link, probe) = (bin("etna-link"), bin("etna-link-probe"));
    const SERVICE: &str = "etna/hal/platform_state";
    const COUNT: u64 = 3000;
    // The OBC's link notifies it once the RTC's samples are in its mirror;
    // the subscriber waits on that (10 ms at most a wait).
    const ARRIVALS: &str = "etna/test/arrivals";
    let link_args = |host: &str, listen: &str, connect: &str| {
        format!(
            "{} --host {host} --listen tcp/{listen}:7447 --connect tcp/{connect}:7447 \
             --allow {SERVICE} --notify-arrivals {ARRIVALS} --priority 60 --duration-s 20",
            link.display()
        )
    };
    let rtc = on(
        &hosts,
        &hosts.rtc,
        &format!(
            "{} & L=$!; sleep 1; {} pub --service {SERVICE} --count {COUNT} --period-us 1000 --wait-s 10; \
             sleep 1; kill $L; wait",
            link_args("rtc", "10.23.0.1", "10.23.0.2"),
            probe.display()
        ),
    );
    let obc = on(
        &hosts,
        &hosts.obc,
        &format!(
            "{} & L=$!; sleep 1; {} sub --service {SERVICE} --count {COUNT} --timeout-s 16 --wait-on {ARRIVALS}; kill $L; wait",
            link_args("obc", "10.23.0.2", "10.23.0.1"),
            probe.display()
        ),
    );
    let (rtc_log, obc_log) = (dir.path().join("rtc.log"), dir.path().join("obc.log"));
    let mut rtc = Guarded::spawn(rtc, "etna_2h_probe", &rtc_log);
    let mut obc = Guarded::spawn(obc, "etna_2h_probe", &obc_log);
    let obc_status = obc.wait_timeout(Duration::from_secs(40));
    let rtc_status = rtc.wait_timeout(Duration::from_secs(40));
    let (rtc_text, obc_text) = (
        std::fs::read_to_string(&rtc_log).unwrap(),
        std::fs::read_to_string(&obc_log).unwrap(),
    );
    assert!(
        obc_status.is_some() && rtc_status.is_some(),
        "did not end:\nrtc:\n{rtc_text}\nobc:\n{obc_text}"
    );
    let r = json_line(&obc_text);
    let received = r["received"].as_u64().unwrap();
    let last = r["last_seq"].as_u64().unwrap();
    assert_eq!(r["corrupt"].as_u64(), Some(0), "{r}");
    assert_eq!(
        last, COUNT,
        "the last sample did not arrive: {r}\n{obc_text}"
    );
    // Only samples before the mirror was up may be missing: the publisher
    // starts when the local link subscribes, the far link opens its mirror
    // at its next discovery (every 100 ms) once the offer came, and what is
    // sent before that has no one to go to (0-19 samples alone here, more
    // than 50 once beside the two-host mission test, which the earlier
    // bound of 50 failed on). From the first sample on, none is missing.
    let first = r["first_seq"].as_u64().unwrap();
    assert_eq!(
        received,
        last - first + 1,
        "samples missing after the first one that came: {r}\n{rtc_text}\n{obc_text}"
    );
    assert!(
        first <= 1000,
        "the mirror was up only at sample {first} (1 kHz): {r}\n{rtc_text}\n{obc_text}"
    );
    // Without the link's notifications the stream's samples are found by a
    // wait's 10 ms timeout (186 timeouts in its 3 s, one-way p50 8.8 ms,
    // tried here); with them, a timeout only where the stream itself
    // paused 10 ms.
    let timed_out = r["waits_timed_out"].as_u64().unwrap();
    assert!(
        timed_out <= 15,
        "{timed_out} waits for an arrival notification timed out while the stream ran: {r}\n{obc_text}"
    );
    eprintln!(
        "two hosts, etna/hal/platform_state at 1 kHz: {received} of {COUNT} received (from \
         sample {first} on, none missing), 0 corrupt, {timed_out} waits for the link's arrival \
         notification timed out, one-way latency p50 {} µs, p99 {} µs, max {} µs",
        r["p50_us"], r["p99_us"], r["max_us"]
    );
}

/// One run of `graph` on both hosts: the OBC (with the recorder) first and
/// 4 s longer, so that it records the RTC's whole 10 s; `during` runs while
/// they do (after the RTC started). Both must exit 0; returns the output
/// folders (OBC, RTC) and their etna-deploy logs.
fn run_on_two_hosts(
    hosts: &TwoHosts,
    graph: &Path,
    dir: &Path,
    during: impl FnOnce(),
) -> ([std::path::PathBuf; 2], [String; 2]) {
    let deploy = bin("etna-deploy");
    let run_on = |host: &str, duration: &str, out: &Path| {
        format!(
            "exec {} run {} --host {host} --duration {duration} --no-cyclictest --progress off --out {}",
            deploy.display(),
            graph.display(),
            out.display()
        )
    };
    let (obc_out, rtc_out) = (dir.join("obc"), dir.join("rtc"));
    let (obc_log, rtc_log) = (dir.join("obc.log"), dir.join("rtc.log"));
    let mut obc = Guarded::spawn(
        on(hosts, &hosts.obc, &run_on("obc", "14", &obc_out)),
        "etna_2h",
        &obc_log,
    );
    std::thread::sleep(Duration::from_secs(2));
    let mut rtc = Guarded::spawn(
        on(hosts, &hosts.rtc, &run_on("rtc", "10", &rtc_out)),
        "etna_2h",
        &rtc_log,
    );
    during();
    let rtc_status = rtc.wait_timeout(Duration::from_secs(90));
    let obc_status = obc.wait_timeout(Duration::from_secs(90));
    let text = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    let (obc_text, rtc_text) = (text(&obc_log), text(&rtc_log));
    assert!(
        rtc_status.is_some_and(|s| s.success()) && obc_status.is_some_and(|s| s.success()),
        "rtc:\n{rtc_text}\nobc:\n{obc_text}"
    );
    ([obc_out, rtc_out], [obc_text, rtc_text])
}

#[test]
fn the_default_mission_on_two_hosts_tracks_as_on_one_and_loses_nothing() {
    let _realtime = etna_tests::realtime_slot();
    let hosts = match TwoHosts::new("m") {
        Ok(h) => h,
        Err(why) => {
            eprintln!("two-host mission test skipped: {why}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    // One host first, on the machine's own namespaces.
    let one = graph_scored_after_3_s(dir.path(), "sim");
    let one_out = dir.path().join("one");
    let mut g = Guarded::spawn(
        etna_tests::deploy_run_command(&one, "10", &one_out),
        &etna_tests::unique_prefix("two_hosts_one"),
        &dir.path().join("one.log"),
    );
    let status = g
        .wait_timeout(Duration::from_secs(90))
        .expect("one-host run did not end");
    assert!(
        status.success(),
        "{}",
        std::fs::read_to_string(dir.path().join("one.log")).unwrap()
    );
    let rmse_one = read_metrics(&one_out)["rmse_translation_m"]
        .as_f64()
        .unwrap();
    let latency_one = recorder_latencies(&one_out.join("recording.mcap")).unwrap();

    let two = graph_scored_after_3_s(dir.path(), "sim_two_hosts");
    let ([obc_out, _], _) = run_on_two_hosts(&hosts, &two, dir.path(), || {});
    let m = read_metrics(&obc_out);
    let rmse_two = m["rmse_translation_m"].as_f64().unwrap();
    assert!(m["samples"].as_u64().unwrap() > 300, "{m}");
    let losses = etna_deploy::run_report::recorder_losses(&obc_out.join("recording.mcap")).unwrap();
    let lost: Vec<_> = losses.iter().filter(|(_, (_, l))| *l > 0).collect();
    let link_logs = format!(
        "{}\n{}",
        std::fs::read_to_string(obc_out.join("logs/link.log")).unwrap_or_default(),
        std::fs::read_to_string(dir.path().join("rtc/logs/link.log")).unwrap_or_default()
    );
    // A stream may lose samples only in its first 0.5 s, while the links
    // open their bridges (one discovery of up to 0.3 s in the debug build,
    // during which arrivals beyond the carrier's 64 per service are
    // dropped); after that, none.
    let rec = etna_telemetry::read_recording(obc_out.join("recording.mcap")).unwrap();
    let mut startup_losses = 0u64;
    for (topic, (_, n)) in &lost {
        let samples = etna_tests::recorded_samples(&rec, topic);
        let first = samples.first().map_or(0, |s| s.tick);
        let late: Vec<(u64, u64)> = samples
            .windows(2)
            .filter(|w| w[1].seq > w[0].seq + 1 && w[0].tick > first + 500)
            .map(|w| (w[0].tick, w[1].tick))
            .collect();
        assert!(
            late.is_empty(),
            "{topic}: samples lost after its start (ticks {late:?}, stream from {first}); \
             all losses {lost:?}\n{link_logs}"
        );
        startup_losses += n;
    }
    // The RTC's 1 kHz state reached the OBC's recorder, every tick of it.
    let state = losses.get("etna/hal/platform_state").map_or(0, |v| v.0);
    assert!(state > 9_000, "{state} platform states recorded on the OBC");
    // Realtime runs of one host alone vary from 1.2 to 11 mm here (see
    // docs/architecture.md): the bound is the larger of 1.2× this run's
    // one-host RMSE and 5 mm.
    let bound = (1.2 * rmse_one).max(0.005);
    assert!(
        rmse_two <= bound,
        "RMSE on two hosts {rmse_two:.4} m, on one {rmse_one:.4} m (bound {bound:.4} m)"
    );
    eprintln!(
        "two hosts: RMSE {rmse_two:.4} m, one host {rmse_one:.4} m; {state} platform states, \
         on {} channels at the OBC 0 lost after the first 0.5 s of each stream ({startup_losses} \
         in those first 0.5 s)",
        losses.len()
    );
    // The OBC's recorder, woken by the HAL's tick across the link, records
    // the RTC's samples with their publish → record latency (both
    // namespaces share CLOCK_MONOTONIC). 20 ms is the recorder's own
    // timeout: a p50 above it would mean it is not woken per tick.
    let latency_two = recorder_latencies(&obc_out.join("recording.mcap")).unwrap();
    eprintln!(
        "publish → record latency, one host:\n{}\ntwo hosts, at the OBC:\n{}",
        latency_table(&latency_one),
        latency_table(&latency_two)
    );
    for service in ["etna/hal/platform_state", "etna/hal/ground_truth"] {
        let l = latency_two
            .get(service)
            .unwrap_or_else(|| panic!("no latency of {service} at the OBC: {latency_two:?}"));
        assert!(
            l.count > 0 && l.min_ns > 0 && l.p50_ns < 20_000_000,
            "{service} across the link: {l:?}"
        );
    }
    // The OBC's link is woken by what the RTC's sends (the tunnel's wake),
    // not only by its 1 ms interval: an iceoryx2 event left "notified"
    // with nothing to read stops waking it for good unless the loop
    // re-arms it (services/link/src/main.rs); then 14 of 9665 wakes were
    // the peers' and every RTC sample waited up to a tick at the OBC. The
    // RTC streams at 1 kHz for 10 s.
    let obc_link = std::fs::read_to_string(obc_out.join("logs/link.log")).unwrap_or_default();
    let by_peers = wakes_by_peers(&obc_link)
        .unwrap_or_else(|| panic!("no wake count in the OBC's link log:\n{obc_link}"));
    assert!(
        by_peers > 3_000,
        "the OBC's link was woken {by_peers} times by the RTC's:\n{obc_link}"
    );
}

/// From etna-link's closing line (`… wakes in … s (N by the peers, …`), N.
fn wakes_by_peers(log: &str) -> Option<u64> {
    let line = log.lines().rev().find(|l| l.contains(" wakes in "))?;
    let (before, _) = line.split_once(" by the peers")?;
    before.rsplit('(').next()?.trim().parse().ok()
}

const SAFE_STATE: u64 = 1 << 2;
const STALE_INPUT: u64 = 1 << 3;
/// The wheels' command watchdog of the default scenario (40 ms), ticks.
const COMMAND_TIMEOUT_TICKS: u64 = 40;

/// sim_two_hosts.toml (scored after 3 s) with a second recorder on the RTC,
/// which records what the RTC loops do while the link is cut.
fn two_hosts_with_an_rtc_recorder(dir: &Path) -> std::path::PathBuf {
    let graph = graph_scored_after_3_s(dir, "sim_two_hosts");
    let text = std::fs::read_to_string(&graph).unwrap();
    let rtc_recorder = "[[process]]\nname = \"recorder_rtc\"\nbinary = \"recorder\"\n\
        args = [\"--out\", \"{out_dir}/recording.mcap\", \"--clock\", \"{clock}\"]\n\
        side = \"tool\"\nhost = \"rtc\"\n\
        readiness = { service = \"etna/diag/recorder\", timeout_s = 10.0 }\nstop_timeout_s = 5.0\n\n";
    let at = text.find("[[process]]").unwrap();
    std::fs::write(
        &graph,
        format!("{}{rtc_recorder}{}", &text[..at], &text[at..]),
    )
    .unwrap();
    graph
}

#[test]
fn a_cut_link_puts_the_rtc_in_its_safe_state_and_a_restored_one_recovers_without_restarts() {
    let _realtime = etna_tests::realtime_slot();
    let hosts = match TwoHosts::new("c") {
        Ok(h) => h,
        Err(why) => {
            eprintln!("two-host cut test skipped: {why}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let graph = two_hosts_with_an_rtc_recorder(dir.path());
    let ([obc_out, rtc_out], [obc_text, rtc_text]) =
        run_on_two_hosts(&hosts, &graph, dir.path(), || {
            // Mid-run, the cable between the computers is pulled for 1 s
            // (early enough for TCP's retransmission backoff to bring the
            // link back well before the end).
            std::thread::sleep(Duration::from_secs(4));
            ip(&["-n", &hosts.rtc, "link", "set", &hosts.rtc_end, "down"]).unwrap();
            std::thread::sleep(Duration::from_secs(1));
            ip(&["-n", &hosts.rtc, "link", "set", &hosts.rtc_end, "up"]).unwrap();
        });
    for (host, log) in [("rtc", &rtc_text), ("obc", &obc_text)] {
        assert!(
            !log.contains("restarting") && !log.contains("died"),
            "{host}: a process died or was restarted:\n{log}"
        );
    }

    let rec = etna_telemetry::read_recording(rtc_out.join("recording.mcap")).unwrap();
    let commands = etna_tests::recorded_samples(&rec, "etna/obc/velocity_cmd");
    let wheels = etna_tests::recorded_samples(&rec, "etna/hal/wheel_cmd");
    // The cut: the longest gap between two velocity commands at the RTC.
    let (before, after) = commands
        .windows(2)
        .map(|w| (w[0].tick, w[1].tick))
        .max_by_key(|(a, b)| b - a)
        .unwrap();
    assert!(
        after - before >= 500,
        "no cut seen in the commands: {before}..{after}"
    );
    let safe = |r: &&etna_tests::Recorded| {
        r.flags & (SAFE_STATE | STALE_INPUT) == SAFE_STATE | STALE_INPUT
    };
    let onset = wheels
        .iter()
        .filter(|r| r.tick > before)
        .find(safe)
        .map(|r| r.tick)
        .expect("the wheels never went to their safe state during the cut");
    assert!(
        onset <= before + COMMAND_TIMEOUT_TICKS + 2,
        "safe state at tick {onset}, the last command before the cut at {before}"
    );
    // Restored: the commands come back and the wheels follow them again.
    // In the last 1.5 s (before the stop's own safe outputs) a safe tick
    // may only be the watchdog's answer to a command that came late (as on
    // one host; a command stamped in time may also arrive late across the
    // link), in short runs, never a link still down.
    let end = wheels.last().unwrap().tick;
    let tail = (end - 1_500)..(end - 50);
    assert!(
        after < tail.start,
        "commands back only at tick {after} of {end}"
    );
    let in_tail: Vec<u64> = wheels
        .iter()
        .filter(|r| tail.contains(&r.tick))
        .filter(safe)
        .map(|r| r.tick)
        .collect();
    let mut runs: Vec<(u64, u64)> = Vec::new();
    for &t in &in_tail {
        match runs.last_mut() {
            Some((_, last)) if *last + 1 == t => *last = t,
            _ => runs.push((t, t)),
        }
    }
    assert!(
        in_tail.len() <= 45 && runs.iter().all(|(a, b)| b - a < 20),
        "the wheels do not follow the commands again: safe runs {runs:?} in {tail:?} \
         (commands back at {after})"
    );
    let m = read_metrics(&obc_out);
    eprintln!(
        "two hosts, link cut for 1 s: last command before the cut at tick {before}, wheels safe \
         from tick {onset} ({} ticks later), commands back at tick {after}; {} safe ticks in \
         the last 1.5 s (runs {runs:?}); no restarts; OBC RMSE {:.4} m",
        onset - before,
        in_tail.len(),
        m["rmse_translation_m"].as_f64().unwrap_or(f64::NAN)
    );
}
