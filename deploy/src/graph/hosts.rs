//! The computers of a graph (`[[host]]`) and what crosses between them.
//!
//! The LRU runs its real-time loops on one computer (the RTC) and its
//! planner, estimator and MPC on another (the OBC), §2.1.3. A graph without
//! `[[host]]` runs on one computer. With hosts:
//!
//! - every process names its `host`, a declared one;
//! - every host names the zenoh endpoint its link listens on;
//! - every service a process reads from another host is in that host's
//!   `exports`: its link forwards exactly those, so a service that nothing
//!   forwards is refused here, at load, and not discovered as a silent
//!   staleness on the robot;
//! - an export is a service of the etna bus, or one of the
//!   [`EXPORTABLE_EVENTS`] (the HAL's tick, which wakes the other host's
//!   recorder per tick), published on the exporting host.
//!
//! `etna-deploy run --host NAME` then starts the part of one host
//! ([`crate::graph::Graph::part_on`]).

use super::schema::{GraphFile, HostEntry, Side};
use super::validate::Errors;
use super::wiring::Ports;
use etna_runtime::Topic;
use std::collections::HashMap;
use std::net::SocketAddr;

/// One computer of the graph, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostSpec {
    /// `name`, as processes name it in `host`.
    pub name: String,
    /// Zenoh endpoint its link listens on, e.g. `tcp/10.23.0.1:7447`.
    pub link_endpoint: String,
    /// Services its link forwards to the other hosts.
    pub exports: Vec<String>,
}

/// Event services a host may export, each with the side of the process
/// that notifies it: the HAL's tick (the link forwards a notification
/// after the samples that went out before it, so a recorder on another
/// host woken by it finds the tick's state there).
pub const EXPORTABLE_EVENTS: [(&str, Side); 1] =
    [(etna_contracts::services::HAL_TICK_EVENT, Side::Hal)];

/// The side whose process notifies `service`, if it is an [`EXPORTABLE_EVENTS`] one.
fn event_notifier(service: &str) -> Option<Side> {
    EXPORTABLE_EVENTS
        .iter()
        .find(|(name, _)| *name == service)
        .map(|(_, side)| *side)
}

/// Transports a link endpoint may use: what zenoh's TCP and UDP links accept.
const LINK_PROTOCOLS: [&str; 2] = ["tcp", "udp"];

/// `Ok` for `<protocol>/<ip>:<port>` with a protocol of [`LINK_PROTOCOLS`].
fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let Some((protocol, address)) = endpoint.split_once('/') else {
        return Err(format!(
            "`link_endpoint` = {endpoint:?} must be `<protocol>/<ip>:<port>`, e.g. \"tcp/10.23.0.1:7447\""
        ));
    };
    if !LINK_PROTOCOLS.contains(&protocol) {
        return Err(format!(
            "`link_endpoint` = {endpoint:?}: protocol `{protocol}` is not one of {}",
            LINK_PROTOCOLS.join(", ")
        ));
    }
    match address.parse::<SocketAddr>() {
        Ok(a) if a.port() != 0 => Ok(()),
        Ok(_) => Err(format!(
            "`link_endpoint` = {endpoint:?}: port 0 is not a port another host can reach"
        )),
        Err(_) => Err(format!(
            "`link_endpoint` = {endpoint:?}: `{address}` is not an IP address with a port"
        )),
    }
}

/// The `[[host]]` entries, each checked: unique safe names, valid
/// endpoints (no two alike), exports that are services of the etna bus.
pub(super) fn validate_hosts(errors: &mut Errors, file: &GraphFile) -> Vec<HostSpec> {
    let mut first: HashMap<&str, std::ops::Range<usize>> = HashMap::new();
    let mut endpoints: HashMap<&str, &str> = HashMap::new();
    let mut specs = Vec::with_capacity(file.hosts.len());
    for host in &file.hosts {
        let name = host.name.get_ref().as_str();
        if !super::validate::is_safe_name(name) {
            errors.at(
                host.name.span(),
                format!("host `name` = {name:?} must be non-empty and use only letters, digits, `_`, `-`, `.`"),
            );
        }
        if first.contains_key(name) {
            errors.at(host.name.span(), format!("duplicate host name `{name}`"));
        } else {
            first.insert(name, host.name.span());
        }
        let endpoint = host.link_endpoint.get_ref().as_str();
        if let Err(reason) = check_endpoint(endpoint) {
            errors.at(
                host.link_endpoint.span(),
                format!("host `{name}`: {reason}"),
            );
        } else if let Some(other) = endpoints.insert(endpoint, name) {
            errors.at(
                host.link_endpoint.span(),
                format!(
                    "host `{name}`: `link_endpoint` {endpoint:?} is also that of host `{other}`"
                ),
            );
        }
        let mut exports: Vec<String> = Vec::with_capacity(host.exports.len());
        for e in &host.exports {
            let service = e.get_ref();
            if Topic::from_service_name(service).is_none() && event_notifier(service).is_none() {
                let events: Vec<&str> = EXPORTABLE_EVENTS.iter().map(|(n, _)| *n).collect();
                errors.at(
                    e.span(),
                    format!(
                        "host `{name}`: exports `{service}`, which is not a service of the etna bus \
                         nor an event a host exports ({})",
                        events.join(", ")
                    ),
                );
            } else if exports.contains(service) {
                errors.at(
                    e.span(),
                    format!("host `{name}`: `{service}` is exported twice"),
                );
            } else {
                exports.push(service.clone());
            }
        }
        specs.push(HostSpec {
            name: name.to_string(),
            link_endpoint: endpoint.to_string(),
            exports,
        });
    }
    specs
}

/// The host a process runs on: required (and declared) once the graph has
/// hosts, refused without them.
pub(super) fn process_host(
    errors: &mut Errors,
    file: &GraphFile,
    process: usize,
) -> Option<String> {
    let entry = &file.processes[process];
    let pname = entry.name.get_ref();
    let declared = || {
        file.hosts
            .iter()
            .map(|h| h.name.get_ref().as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match &entry.host {
        None if file.hosts.is_empty() => None,
        None => {
            errors.at(
                entry.name.span(),
                format!(
                    "process `{pname}` names no `host`; the graph declares the hosts {} and every process runs on one",
                    declared()
                ),
            );
            None
        }
        Some(h) if file.hosts.is_empty() => {
            errors.at(
                h.span(),
                format!(
                    "process `{pname}`: host `{}`, but the graph declares no [[host]] (add one, or drop the key)",
                    h.get_ref()
                ),
            );
            None
        }
        Some(h) => {
            if file.hosts.iter().any(|d| d.name.get_ref() == h.get_ref()) {
                Some(h.get_ref().clone())
            } else {
                errors.at(
                    h.span(),
                    format!(
                        "process `{pname}`: host `{}` is not declared (the [[host]] entries are {})",
                        h.get_ref(),
                        declared()
                    ),
                );
                None
            }
        }
    }
}

/// `hosts` (the nodes a process runs) naming a `[[host]]` is almost
/// certainly the machine meant: say which key that is.
pub(super) fn hint_nodes_named_like_hosts(errors: &mut Errors, file: &GraphFile) {
    for entry in &file.processes {
        let Some(nodes) = &entry.hosts else { continue };
        for n in nodes.get_ref() {
            if file.hosts.iter().any(|h| h.name.get_ref() == n) {
                errors.at(
                    nodes.span(),
                    format!(
                        "process `{}`: `hosts` lists the nodes a process runs, and `{n}` is a [[host]]; \
                         the computer a process runs on is `host = \"{n}\"`",
                        entry.name.get_ref()
                    ),
                );
            }
        }
    }
}

/// Checks what crosses between hosts: every export is published on its
/// host, and every service a process reads from another host is exported
/// there. `ports[i]` are the ports of process `i` (`None`: unknown).
pub(super) fn check_forwarding(errors: &mut Errors, file: &GraphFile, ports: &[Option<Ports>]) {
    if file.hosts.is_empty() {
        return;
    }
    let host_of = |i: usize| {
        file.processes[i]
            .host
            .as_ref()
            .map(|h| h.get_ref().as_str())
    };
    // Producers of each topic: (process index, its host).
    let producers = |t: Topic| {
        ports
            .iter()
            .enumerate()
            .filter(move |(_, p)| p.as_ref().is_some_and(|p| p.outputs.contains(t)))
            .map(move |(i, _)| (i, host_of(i)))
    };

    for host in &file.hosts {
        let hname = host.name.get_ref().as_str();
        for e in &host.exports {
            // An event is published by the process of its side, a sample
            // service by the processes with it among their outputs.
            let publishers: Vec<(usize, Option<&str>)> = match (
                Topic::from_service_name(e.get_ref()),
                event_notifier(e.get_ref()),
            ) {
                (Some(t), _) => producers(t).collect(),
                (None, Some(side)) => (0..file.processes.len())
                    .filter(|&i| *file.processes[i].side.get_ref() == side)
                    .map(|i| (i, host_of(i)))
                    .collect(),
                (None, None) => continue,
            };
            let mut elsewhere: Vec<String> = Vec::new();
            let mut here = false;
            for (i, h) in publishers {
                if h == Some(hname) {
                    here = true;
                } else {
                    elsewhere.push(format!(
                        "`{}` on host `{}`",
                        file.processes[i].name.get_ref(),
                        h.unwrap_or("?")
                    ));
                }
            }
            if !here {
                let by = if elsewhere.is_empty() {
                    "no process of the graph publishes it".to_string()
                } else {
                    format!("it is published by {}", elsewhere.join(", "))
                };
                errors.at(
                    e.span(),
                    format!(
                        "host `{hname}` exports `{}`, but no process on `{hname}` publishes it ({by})",
                        e.get_ref()
                    ),
                );
            }
        }
    }

    for (i, (entry, p)) in file.processes.iter().zip(ports).enumerate() {
        let Some(p) = p else { continue };
        // A tool (the recorder) reads whatever reaches its host.
        if *entry.side.get_ref() == Side::Tool {
            continue;
        }
        let Some(here) = host_of(i) else { continue };
        for t in p.inputs.iter() {
            let remote: Vec<(usize, &str)> = producers(t)
                .filter_map(|(j, h)| h.filter(|h| *h != here).map(|h| (j, h)))
                .collect();
            if remote.is_empty() || producers(t).any(|(_, h)| h == Some(here)) {
                continue;
            }
            for (j, there) in remote {
                let host: &HostEntry = file
                    .hosts
                    .iter()
                    .find(|h| h.name.get_ref() == there)
                    .expect("process_host accepted only declared hosts");
                if host.exports.iter().any(|e| e.get_ref() == t.service_name()) {
                    continue;
                }
                let span = entry
                    .host
                    .as_ref()
                    .map_or_else(|| entry.name.span(), |h| h.span());
                errors.at(
                    span,
                    format!(
                        "process `{}` on host `{here}` reads `{}`, which `{}` publishes on host `{there}`, \
                         but nothing forwards it: add it to the `exports` of host `{there}`",
                        entry.name.get_ref(),
                        t.service_name(),
                        file.processes[j].name.get_ref()
                    ),
                );
            }
        }
    }
}

/// SCHED_FIFO priority of the link processes.
pub const LINK_PRIORITY: u8 = 60;

/// Name of the link process etna-deploy adds to each host's part.
pub const LINK_PROCESS: &str = "link";

impl super::Graph {
    /// The link of host `name` (`etna-link`, in `bin_dir`): it listens on
    /// the host's endpoint, connects to every other host's, forwards every
    /// host's exports (what this host exports goes out, what the others
    /// export comes in), and on the host of the HAL wakes on its tick, so
    /// that the state of each tick leaves at once. Ready once
    /// `etna/diag/link_<name>` exists; a tool, started before the host's
    /// processes and stopped after them. `None` for a host the graph does
    /// not declare.
    pub fn link_process(
        &self,
        name: &str,
        bin_dir: &std::path::Path,
    ) -> Option<super::ProcessSpec> {
        let here = self.hosts.iter().find(|h| h.name == name)?;
        let mut args = vec![
            "--host".to_string(),
            name.to_string(),
            "--listen".to_string(),
            here.link_endpoint.clone(),
        ];
        for other in self.hosts.iter().filter(|h| h.name != name) {
            args.extend(["--connect".to_string(), other.link_endpoint.clone()]);
        }
        let mut allowed: Vec<&str> = self
            .hosts
            .iter()
            .flat_map(|h| h.exports.iter().map(String::as_str))
            .collect();
        allowed.sort_unstable();
        allowed.dedup();
        for s in allowed {
            args.extend(["--allow".to_string(), s.to_string()]);
        }
        let has_hal = self
            .processes
            .iter()
            .any(|p| p.side == Side::Hal && p.host.as_deref() == Some(name));
        if has_hal {
            args.extend([
                "--wake-on".to_string(),
                etna_contracts::services::HAL_TICK_EVENT.to_string(),
            ]);
        }
        Some(super::ProcessSpec {
            name: LINK_PROCESS.to_string(),
            binary: bin_dir.join("etna-link"),
            args,
            side: Side::Tool,
            cpu: None,
            // Above the OBC's best-effort processes, below the RTC loops: a
            // link kept off its CPU drops what arrives meanwhile.
            priority: Some(LINK_PRIORITY),
            depends_on: Vec::new(),
            readiness: Some(super::Readiness {
                service: format!("etna/diag/link_{name}"),
                timeout: std::time::Duration::from_secs(10),
            }),
            restart: super::RestartPolicy::Never,
            stop_timeout: std::time::Duration::from_secs(3),
            hosts: None,
            host: Some(name.to_string()),
            takes_scenario: false,
        })
    }
}
