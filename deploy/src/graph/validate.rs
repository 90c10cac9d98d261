//! Semantic checks of a parsed graph file. Each refusal is placed at the line
//! of the offending value, found through its TOML span.

use super::schema::{ClockName, GraphFile, ProcessEntry, Side};
use super::topology::start_order;
use super::{
    Graph, GraphError, LoadOptions, ProcessSpec, Readiness, DEFAULT_READINESS_TIMEOUT_S,
    DEFAULT_STOP_TIMEOUT_S, MAX_SECONDS,
};
use etna_config::ConfigError;
use std::collections::HashMap;
use std::ops::Range;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;
use toml::Spanned;

/// Collects errors, each at the position of a span in the graph text.
pub(super) struct Errors<'a> {
    file: &'a Path,
    text: &'a str,
    list: Vec<ConfigError>,
}

impl Errors<'_> {
    /// An error located in another file (the scenario).
    pub(super) fn push(&mut self, error: ConfigError) {
        self.list.push(error);
    }

    pub(super) fn at(&mut self, span: Range<usize>, reason: impl Into<String>) {
        let (line, column) = line_column(self.text, span.start);
        self.list.push(ConfigError {
            file: self.file.to_path_buf(),
            line: Some(line),
            column: Some(column),
            reason: reason.into(),
        });
    }
}

/// 1-based line and column of byte `offset` in `text`.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

pub(super) fn is_safe_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        && !name.starts_with('.')
}

/// A positive, finite number of seconds of at most [`MAX_SECONDS`] (a
/// year: beyond it the conversions to `Duration` panic), else an error at
/// its line.
pub(super) fn positive_seconds(
    errors: &mut Errors,
    value: &Spanned<f64>,
    key: &str,
) -> Option<f64> {
    let v = *value.get_ref();
    if v.is_finite() && v > 0.0 && v <= MAX_SECONDS {
        Some(v)
    } else if v > MAX_SECONDS {
        errors.at(
            value.span(),
            format!("`{key}` = {v} s is too long: at most {MAX_SECONDS} s (a year)"),
        );
        None
    } else {
        errors.at(
            value.span(),
            format!("`{key}` must be a positive number of seconds, got {v}"),
        );
        None
    }
}

/// Where a `binary` value points: a bare name lives next to `etna-deploy`,
/// anything with a `/` is a path (relative to the graph file's directory).
fn resolve_binary(binary: &str, graph_file: &Path, bin_dir: &Path) -> PathBuf {
    if binary.contains('/') {
        let p = PathBuf::from(binary);
        if p.is_absolute() {
            p
        } else {
            graph_file
                .parent()
                .map_or_else(|| p.clone(), |dir| dir.join(&p))
        }
    } else {
        bin_dir.join(binary)
    }
}

fn check_executable(path: &Path) -> Result<(), String> {
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(format!("binary `{}` does not exist", path.display()))
        }
        Err(e) => Err(format!(
            "binary `{}` cannot be inspected: {e}",
            path.display()
        )),
        Ok(m) if !m.is_file() => Err(format!("binary `{}` is not a file", path.display())),
        Ok(m) if m.permissions().mode() & 0o111 == 0 => Err(format!(
            "binary `{}` is not executable (mode {:o})",
            path.display(),
            m.permissions().mode() & 0o777
        )),
        Ok(_) => Ok(()),
    }
}

/// Validates `file`; on `clock_override` (a command line's `--clock`) as if
/// the file said that clock.
pub(super) fn validate(
    path: &Path,
    text: &str,
    file: GraphFile,
    options: &LoadOptions,
    clock_override: Option<ClockName>,
) -> Result<Graph, GraphError> {
    let mut errors = Errors {
        file: path,
        text,
        list: Vec::new(),
    };
    let g = &file.graph;
    let clock = super::failure_policy::Clock {
        name: clock_override.unwrap_or(g.clock),
        overridden: clock_override.is_some_and(|c| c != g.clock),
    };

    let name = g.name.get_ref().clone();
    if !is_safe_name(&name) {
        errors.at(
            g.name.span(),
            format!("graph `name` = {name:?} must be non-empty and use only letters, digits, `_`, `-`, `.`"),
        );
    }
    let duration_s = positive_seconds(&mut errors, &g.duration_s, "duration_s").unwrap_or(1.0);
    let wall_timeout_s = g
        .wall_timeout_s
        .as_ref()
        .and_then(|w| positive_seconds(&mut errors, w, "wall_timeout_s"));

    if file.processes.is_empty() {
        errors.list.push(ConfigError::new(
            path,
            "the graph has no `[[process]]` entries (add at least the HAL)",
        ));
    }

    let hosts = super::hosts::validate_hosts(&mut errors, &file);
    super::hosts::hint_nodes_named_like_hosts(&mut errors, &file);

    let mut first_line_of: HashMap<&str, usize> = HashMap::new();
    let mut hal_seen: Option<usize> = None;
    let mut specs: Vec<ProcessSpec> = Vec::with_capacity(file.processes.len());
    for (i, entry) in file.processes.iter().enumerate() {
        let pname = entry.name.get_ref().as_str();
        let (line, _) = line_column(text, entry.name.span().start);
        if !is_safe_name(pname) {
            errors.at(
                entry.name.span(),
                format!("process `name` = {pname:?} must be non-empty and use only letters, digits, `_`, `-`, `.` (it names the log file)"),
            );
        }
        if let Some(first) = first_line_of.get(pname) {
            errors.at(
                entry.name.span(),
                format!("duplicate process name `{pname}` (first defined on line {first})"),
            );
        } else {
            first_line_of.insert(pname, line);
        }
        if *entry.side.get_ref() == Side::Hal {
            if let Some(first) = hal_seen {
                errors.at(
                    entry.side.span(),
                    format!("process `{pname}`: a second process with side = \"hal\" (the first is on line {first}); exactly one process ends the run"),
                );
            } else {
                hal_seen = Some(line);
            }
        }
        let mut spec = validate_process(&mut errors, entry, path, options, clock);
        spec.host = super::hosts::process_host(&mut errors, &file, i);
        specs.push(spec);
    }

    // Every node name (a process, or a node a process hosts) is one lockstep
    // participant and one diagnostics service: it must be unique.
    let mut node_owner: HashMap<String, &str> = HashMap::new();
    for (entry, spec) in file.processes.iter().zip(&specs) {
        for node in spec.nodes() {
            let owner = entry.name.get_ref().as_str();
            match node_owner.get(node) {
                Some(&other) if other != owner => errors.at(
                    entry
                        .hosts
                        .as_ref()
                        .map_or_else(|| entry.name.span(), |h| h.span()),
                    format!(
                        "node `{node}` of process `{owner}` is also a node of process `{other}`"
                    ),
                ),
                _ => {
                    node_owner.insert(node.to_string(), owner);
                }
            }
        }
    }

    // Dependencies: names must exist; the relation must be acyclic.
    let index_of: HashMap<&str, usize> = file
        .processes
        .iter()
        .enumerate()
        .rev() // the first definition wins for duplicates
        .map(|(i, p)| (p.name.get_ref().as_str(), i))
        .collect();
    let mut depends_on: Vec<Vec<usize>> = vec![Vec::new(); file.processes.len()];
    for (i, entry) in file.processes.iter().enumerate() {
        for dep in &entry.depends_on {
            match index_of.get(dep.get_ref().as_str()) {
                Some(&d) => depends_on[i].push(d),
                None => errors.at(
                    dep.span(),
                    format!(
                        "process `{}` depends on `{}`, which is not a process of this graph",
                        entry.name.get_ref(),
                        dep.get_ref()
                    ),
                ),
            }
        }
    }
    let order = match start_order(&depends_on) {
        Ok(order) => order,
        Err(cycle) if !cycle.is_empty() => {
            let mut names: Vec<&str> = cycle
                .iter()
                .map(|&i| file.processes[i].name.get_ref().as_str())
                .collect();
            names.push(names[0]);
            let first = &file.processes[cycle[0]];
            let second = cycle.get(1).copied().unwrap_or(cycle[0]);
            let second_name = file.processes[second].name.get_ref();
            let span = first
                .depends_on
                .iter()
                .find(|d| d.get_ref() == second_name)
                .map_or_else(|| first.name.span(), |d| d.span());
            errors.at(
                span,
                format!(
                    "dependency cycle: {} (each depends on the next)",
                    names.join(" -> ")
                ),
            );
            Vec::new()
        }
        Err(_) => Vec::new(),
    };

    let scenario_path = g.scenario.as_ref().map(|s| {
        let p = Path::new(s);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            path.parent().unwrap_or(Path::new(".")).join(p)
        }
    });
    // The data flow is checked on an otherwise valid graph.
    if errors.list.is_empty() {
        match etna_scenario::load_or_default(scenario_path.as_deref(), None) {
            Ok(scenario) => {
                let nodes: Vec<Vec<&str>> = specs.iter().map(ProcessSpec::nodes).collect();
                let ports = super::wiring::check(&mut errors, &file, &nodes, &index_of, &scenario);
                super::hosts::check_forwarding(&mut errors, &file, &ports);
                super::watchdogs::check(&mut errors, &file, &ports, &scenario);
            }
            Err(e) => errors.list.push(e),
        }
    }

    if !errors.list.is_empty() {
        return Err(GraphError {
            errors: errors.list,
        });
    }
    let mut slots: Vec<Option<ProcessSpec>> = specs.into_iter().map(Some).collect();
    let processes = order.iter().filter_map(|&i| slots[i].take()).collect();
    Ok(Graph {
        source: path.to_path_buf(),
        out_dir: g
            .out_dir
            .as_ref()
            .map_or_else(|| Path::new("out").join(&name), PathBuf::from),
        name,
        clock: clock.name,
        duration_s,
        wall_timeout_s,
        scenario: scenario_path,
        hosts,
        processes,
    })
}

fn validate_process(
    errors: &mut Errors,
    entry: &ProcessEntry,
    path: &Path,
    options: &LoadOptions,
    clock: super::failure_policy::Clock,
) -> ProcessSpec {
    let pname = entry.name.get_ref();

    let binary = resolve_binary(entry.binary.get_ref(), path, &options.bin_dir);
    if let Err(reason) = check_executable(&binary) {
        errors.at(entry.binary.span(), format!("process `{pname}`: {reason}"));
    }

    let cpu = entry.cpu.as_ref().and_then(|c| {
        let v = *c.get_ref();
        if v < 0 || v as u64 >= options.cpu_count as u64 {
            errors.at(
                c.span(),
                format!(
                    "process `{pname}`: cpu = {v}, but this machine has {} CPUs (valid: 0..={})",
                    options.cpu_count,
                    options.cpu_count.saturating_sub(1)
                ),
            );
            None
        } else {
            Some(v as usize)
        }
    });

    let priority = entry.priority.as_ref().and_then(|p| {
        let v = *p.get_ref();
        if (1..=99).contains(&v) {
            Some(v as u8)
        } else {
            errors.at(
                p.span(),
                format!("process `{pname}`: priority = {v} is out of range (SCHED_FIFO priorities are 1..=99)"),
            );
            None
        }
    });

    let readiness = entry.readiness.as_ref().map(|r| {
        let service = r.service.get_ref().clone();
        if let Err(e) = iceoryx2::prelude::ServiceName::new(&service) {
            errors.at(
                r.service.span(),
                format!("process `{pname}`: readiness service {service:?} is not a valid iceoryx2 service name ({e})"),
            );
        }
        let timeout_s = r.timeout_s.as_ref().map_or(Some(DEFAULT_READINESS_TIMEOUT_S), |t| {
            positive_seconds(errors, t, "readiness.timeout_s")
        });
        Readiness {
            service,
            timeout: Duration::from_secs_f64(timeout_s.unwrap_or(DEFAULT_READINESS_TIMEOUT_S)),
        }
    });

    let restart = super::failure_policy::restart_policy(errors, entry, clock);

    let stop_timeout_s = entry
        .stop_timeout_s
        .as_ref()
        .map_or(Some(DEFAULT_STOP_TIMEOUT_S), |t| {
            positive_seconds(errors, t, "stop_timeout_s")
        })
        .unwrap_or(DEFAULT_STOP_TIMEOUT_S);

    let hosts = entry.hosts.as_ref().map(|h| {
        let names = h.get_ref();
        if names.is_empty() {
            errors.at(
                h.span(),
                format!("process `{pname}`: `hosts` is empty (list the nodes it runs, or drop the key)"),
            );
        }
        if names.len() > 1 && *entry.side.get_ref() != Side::Rtc {
            errors.at(
                h.span(),
                format!("process `{pname}`: only side = \"rtc\" processes host several nodes (one wake-up per HAL tick)"),
            );
        }
        for (i, n) in names.iter().enumerate() {
            if !is_safe_name(n) {
                errors.at(h.span(), format!("process `{pname}`: hosted node name {n:?} must use only letters, digits, `_`, `-`, `.`"));
            } else if names[..i].contains(n) {
                errors.at(h.span(), format!("process `{pname}`: `{n}` is listed twice in `hosts`"));
            }
        }
        names.clone()
    });

    ProcessSpec {
        name: pname.clone(),
        binary,
        args: entry.args.clone(),
        side: *entry.side.get_ref(),
        cpu,
        priority,
        depends_on: entry
            .depends_on
            .iter()
            .map(|d| d.get_ref().clone())
            .collect(),
        readiness,
        restart,
        stop_timeout: Duration::from_secs_f64(stop_timeout_s),
        hosts,
        host: None,
        takes_scenario: entry
            .takes_scenario
            .as_ref()
            .map_or(*entry.side.get_ref() != Side::Tool, |t| *t.get_ref()),
    }
}
