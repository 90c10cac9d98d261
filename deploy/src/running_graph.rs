//! One graph per iceoryx2 prefix: a graph started on the prefix of one that
//! is running would share its services (two HALs ticking, two producers per
//! command service), so it is refused before it starts anything, and the
//! running graph is left untouched (nothing of it is opened or cleaned).
//!
//! After the supervisor's dead-node sweep, a graph is running on the prefix
//! if `etna/diag/` services exist (every etna process publishes one) and a
//! live iceoryx2 node of another process holds resources there. Both are
//! required: etna-deploy's own ports (and, in tests, ports of threads of
//! the same process) are not a graph, and neither is another iceoryx2
//! application that shares the default prefix without etna services.

use crate::cyclictest::MachineFloor;
use crate::iceoryx::{self, NodeInfo};
use crate::supervisor::{EndReason, IpcReport, RunOutcome};
use etna_contracts::services::DIAG_PREFIX;
use etna_runtime::ipc::PREFIX_ENV;
use std::time::Duration;

/// The prefix as the graph's processes use it, for messages.
fn prefix_text() -> String {
    match std::env::var(PREFIX_ENV) {
        Ok(p) => format!("`{p}` ({PREFIX_ENV})"),
        Err(_) => format!("iceoryx2's default (set {PREFIX_ENV} to choose one)"),
    }
}

/// Why a graph must not start beside the diagnostics services `services` of
/// a running graph whose live nodes (of other processes) are `nodes`, or
/// `None` if there are no such services.
pub fn refusal_reason(services: &[String], nodes: &[NodeInfo]) -> Option<String> {
    if services.is_empty() {
        return None;
    }
    let shown: Vec<&str> = services.iter().take(4).map(String::as_str).collect();
    let more = services.len().saturating_sub(shown.len());
    let held_by = if nodes.is_empty() {
        String::new()
    } else {
        format!(
            ", held by {}",
            nodes
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    Some(format!(
        "another etna graph is running on iceoryx2 prefix {}: its services {}{}{held_by}; \
         this graph was not started (the running one is left alone): stop that graph, or \
         give this one a prefix of its own with {PREFIX_ENV}",
        prefix_text(),
        shown.join(", "),
        if more > 0 {
            format!(" and {more} more")
        } else {
            String::new()
        },
    ))
}

/// The outcome of a run refused because a graph is running on the same
/// prefix (see the module docs), or `None` if the prefix is free. `ipc` is
/// the supervisor's sweep before the start; it is reported as it is.
pub fn refusal(ipc: &IpcReport) -> Option<RunOutcome> {
    let me = std::process::id() as i32;
    // etna-deploy's own diagnostics (`etna/diag/etna_deploy`, opened by its
    // diagnostics watch before the start) are no sign of a running graph.
    let own = etna_contracts::services::diag_service(crate::diag_watch::DEPLOY_DIAG_NAME);
    let checked = iceoryx::services_with_prefix(DIAG_PREFIX)
        .map(|services| {
            services
                .into_iter()
                .filter(|s| *s != own)
                .collect::<Vec<_>>()
        })
        .and_then(|services| Ok((services, iceoryx::live_nodes(|pid| pid != me)?)));
    match checked {
        Err(e) => Some(refused(
            ipc,
            format!("cannot check the iceoryx2 prefix: {e}"),
        )),
        Ok((_, nodes)) if nodes.is_empty() => None,
        Ok((services, nodes)) => refusal_reason(&services, &nodes).map(|r| refused(ipc, r)),
    }
}

fn refused(ipc: &IpcReport, reason: String) -> RunOutcome {
    RunOutcome {
        end: EndReason::Setup(reason),
        started: Vec::new(),
        statuses: Vec::new(),
        cyclictest: MachineFloor::Skipped,
        ipc: ipc.clone(),
        run_time: Duration::ZERO,
        incidents: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_refusal_names_the_prefix_the_running_graph_and_the_way_out() {
        assert_eq!(refusal_reason(&[], &[]), None);
        let services: Vec<String> = ["hal_sim", "ekf", "planner", "lbmpc", "recorder"]
            .iter()
            .map(|n| format!("etna/diag/{n}"))
            .collect();
        let nodes = [NodeInfo {
            name: "hal_sim".into(),
            pid: 4242,
            executable: "hal_sim".into(),
        }];
        let reason = refusal_reason(&services, &nodes).unwrap();
        for part in [
            "another etna graph is running on iceoryx2 prefix",
            "etna/diag/hal_sim, etna/diag/ekf, etna/diag/planner, etna/diag/lbmpc and 1 more",
            "held by hal_sim (pid 4242, hal_sim)",
            "this graph was not started",
            PREFIX_ENV,
        ] {
            assert!(reason.contains(part), "`{part}` missing in: {reason}");
        }
    }
}
