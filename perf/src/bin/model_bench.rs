//! Compute benchmark of the arm model (6-DOF Jaco2): RNEA, CRBA, Coriolis
//! matrix, frame Jacobian and forward kinematics, each beside Pinocchio on
//! the same machine and URDF when `import pinocchio` works.
//!
//! ```text
//! cargo run --release -p etna-perf --bin model_bench -- [--json] [--out FILE.json] [--smoke] [--urdf FILE] [--tip FRAME]
//! ```
//! `--json` prints the result as one JSON line (Markdown table inside) for `perf_report`.
//! ```text
//! ```
//! Each sample times a batch of calls over varied states (inputs through
//! `black_box`); the table reports median and p99 of the per-call time.
//! Budget (ARCHITECTURE.md): RNEA / CRBA ≤ 3× Pinocchio.

use etna_model::arm::{self, ArmData, ArmModel};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Budget: etna / Pinocchio.
const BUDGET_RATIO: f64 = 3.0;

struct Args {
    out: Option<PathBuf>,
    smoke: bool,
    json: bool,
    urdf: PathBuf,
    tip: String,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        out: None,
        smoke: false,
        json: false,
        urdf: Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots/j2n6s300.urdf"),
        tip: "ee".to_string(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => args.out = Some(it.next().ok_or("--out needs a path")?.into()),
            "--urdf" => args.urdf = it.next().ok_or("--urdf needs a path")?.into(),
            "--tip" => args.tip = it.next().ok_or("--tip needs a frame name")?,
            "--smoke" => args.smoke = true,
            "--json" => args.json = true,
            "-h" | "--help" => {
                println!(
                    "model_bench [--json] [--out FILE.json] [--smoke] [--urdf FILE] [--tip FRAME]"
                );
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument `{other}` (see --help)")),
        }
    }
    Ok(args)
}

/// Deterministic states (xorshift64*), so that runs are comparable.
fn states(n: usize, count: usize) -> Vec<[Vec<f64>; 3]> {
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move |lo: f64, hi: f64| {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        let x = s.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (x as f64 / (1u64 << 53) as f64)
    };
    (0..count)
        .map(|_| {
            let q = (0..n)
                .map(|_| next(-std::f64::consts::PI, std::f64::consts::PI))
                .collect();
            let v = (0..n).map(|_| next(-1.0, 1.0)).collect();
            let a = (0..n).map(|_| next(-1.0, 1.0)).collect();
            [q, v, a]
        })
        .collect()
}

#[derive(Clone, Copy)]
struct Stats {
    median_ns: f64,
    p99_ns: f64,
}

fn time_calls(
    samples: usize,
    batch: usize,
    states: &[[Vec<f64>; 3]],
    mut f: impl FnMut(&[Vec<f64>; 3]) -> f64,
) -> Stats {
    let mut per_call = Vec::with_capacity(samples);
    let mut k = 0;
    let mut sink = 0.0;
    for _ in 0..samples {
        let t0 = Instant::now();
        for _ in 0..batch {
            sink += f(black_box(&states[k]));
            k = (k + 1) % states.len();
        }
        per_call.push(t0.elapsed().as_nanos() as f64 / batch as f64);
    }
    black_box(sink);
    let q = etna_runtime::percentile::quantiles_of(&per_call, &[0.5, 0.99])
        .expect("finite, non-negative call times");
    Stats {
        median_ns: q[0],
        p99_ns: q[1],
    }
}

fn run_pinocchio(urdf: &Path, tip: &str, smoke: bool) -> Result<Value, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("pinocchio_bench.py");
    let mut cmd = Command::new("python3");
    cmd.arg(&script).arg(urdf).arg(tip);
    if smoke {
        cmd.arg("--smoke");
    }
    let out = cmd
        .output()
        .map_err(|e| format!("python3 not runnable: {e}"))?;
    if out.status.code() == Some(3) {
        return Err("Pinocchio not installed (pip install pin): ratio skipped".to_string());
    }
    if !out.status.success() {
        return Err(format!(
            "pinocchio_bench.py failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("pinocchio_bench.py printed invalid JSON: {e}"))
}

fn as_matrix(v: &Value) -> Vec<Vec<f64>> {
    serde_json::from_value(v.clone()).unwrap_or_default()
}

/// Largest deviation of etna's M, C, τ, g and tip position from Pinocchio's
/// at the state in `check`.
fn cross_check(model: &ArmModel, data: &mut ArmData, check: &Value) -> Option<f64> {
    let vec = |k: &str| -> Option<Vec<f64>> { serde_json::from_value(check[k].clone()).ok() };
    let (q, qd, qdd) = (vec("q")?, vec("qd")?, vec("qdd")?);
    let mut dev: f64 = 0.0;
    let m = arm::crba(model, data, &q).clone();
    for (r, row) in as_matrix(&check["mass_matrix"]).iter().enumerate() {
        for (c, x) in row.iter().enumerate() {
            dev = dev.max((m[(r, c)] - x).abs());
        }
    }
    let cm = arm::coriolis_matrix(model, data, &q, &qd).clone();
    for (r, row) in as_matrix(&check["coriolis_matrix"]).iter().enumerate() {
        for (c, x) in row.iter().enumerate() {
            dev = dev.max((cm[(r, c)] - x).abs());
        }
    }
    let tau = arm::rnea(model, data, &q, &qd, &qdd).clone();
    for (a, b) in tau.iter().zip(vec("tau")?) {
        dev = dev.max((a - b).abs());
    }
    let g = arm::gravity(model, data, &q).clone();
    for (a, b) in g.iter().zip(vec("gravity")?) {
        dev = dev.max((a - b).abs());
    }
    arm::forward_kinematics(model, data, &q);
    let p = arm::frame_placement(model, data, model.tip).translation;
    for (a, b) in p.iter().zip(vec("tip_position")?) {
        dev = dev.max((a - b).abs());
    }
    Some(dev)
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("model_bench: {e}");
            std::process::exit(2);
        }
    };
    let model = match ArmModel::from_urdf_file(&args.urdf, Some(&args.tip)) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("model_bench: {e}");
            std::process::exit(2);
        }
    };
    let mut data = ArmData::new(&model);
    let n = model.nq();
    let states = states(n, 256);
    let (samples, batch) = if args.smoke { (50, 10) } else { (2000, 50) };
    let tip = model.tip;

    // Warm-up (caches, branch predictors, CPU frequency).
    time_calls(samples / 4 + 1, batch, &states, |s| {
        arm::rnea(&model, &mut data, &s[0], &s[1], &s[2])[0]
    });

    let rows: Vec<(&str, &str, Stats)> = vec![
        (
            "rnea",
            "RNEA τ(q, q̇, q̈)",
            time_calls(samples, batch, &states, |s| {
                arm::rnea(&model, &mut data, &s[0], &s[1], &s[2])[0]
            }),
        ),
        (
            "crba",
            "CRBA M(q)",
            time_calls(samples, batch, &states, |s| {
                arm::crba(&model, &mut data, &s[0])[(0, 0)]
            }),
        ),
        (
            "coriolis",
            "Coriolis matrix C(q, q̇)",
            time_calls(samples, batch, &states, |s| {
                arm::coriolis_matrix(&model, &mut data, &s[0], &s[1])[(1, 0)]
            }),
        ),
        (
            "jacobian",
            "frame Jacobian J(q) (incl. FK)",
            time_calls(samples, batch, &states, |s| {
                arm::frame_jacobian(&model, &mut data, &s[0], tip)[(0, 0)]
            }),
        ),
        (
            "fk",
            "forward kinematics (joints)",
            time_calls(samples, batch, &states, |s| {
                arm::forward_kinematics(&model, &mut data, &s[0]);
                data.o_m_i[n - 1].translation.x
            }),
        ),
    ];
    for (name, _, st) in &rows {
        assert!(
            st.median_ns.is_finite() && st.median_ns > 0.0 && st.p99_ns >= st.median_ns,
            "{name}: no timing produced"
        );
    }

    let pin = run_pinocchio(&args.urdf, &args.tip, args.smoke);
    let pin_results = pin.as_ref().ok().map(|v| v["results"].clone());
    let deviation = pin
        .as_ref()
        .ok()
        .and_then(|v| cross_check(&model, &mut data, &v["check"]));

    let mut md = String::new();
    writeln!(
        md,
        "## Arm model compute, {} ({} DOF){}",
        model.name,
        n,
        if args.smoke { " — smoke run" } else { "" }
    )
    .expect("write to String");
    writeln!(md).expect("write to String");
    writeln!(
        md,"| algorithm | etna median ns | etna p99 ns | Pinocchio median ns (py, raw) | Pinocchio median ns (binding overhead subtracted) | ratio etna/Pinocchio | budget |").expect("write to String");
    writeln!(md, "|---|---|---|---|---|---|---|").expect("write to String");
    let mut json_rows = Vec::new();
    for (name, label, st) in &rows {
        let p = pin_results.as_ref().map(|r| &r[*name]);
        let raw = p.and_then(|p| p["median_ns"].as_f64());
        let corrected = p.and_then(|p| p["corrected_median_ns"].as_f64());
        let ratio = corrected.filter(|&c| c > 0.0).map(|c| st.median_ns / c);
        let budget = match (*name, ratio) {
            ("rnea" | "crba", Some(r)) => {
                if r <= BUDGET_RATIO {
                    format!("≤ {BUDGET_RATIO}×: ok")
                } else {
                    format!("≤ {BUDGET_RATIO}×: OVER")
                }
            }
            ("rnea" | "crba", None) => format!("≤ {BUDGET_RATIO}×"),
            _ => "–".to_string(),
        };
        let fmt = |v: Option<f64>, d: usize| v.map_or("–".to_string(), |x| format!("{x:.d$}"));
        writeln!(
            md,
            "| {label} | {:.0} | {:.0} | {} | {} | {} | {budget} |",
            st.median_ns,
            st.p99_ns,
            fmt(raw, 0),
            fmt(corrected, 0),
            fmt(ratio, 2)
        )
        .expect("write to String");
        json_rows.push(json!({
            "algorithm": name,
            "etna_median_ns": st.median_ns,
            "etna_p99_ns": st.p99_ns,
            "pinocchio": p.cloned(),
            "ratio_vs_corrected_pinocchio": ratio,
        }));
    }
    writeln!(md).expect("write to String");
    match &pin {
        Ok(v) => {
            writeln!(
        md,
                "Pinocchio {} via Python bindings; its per-call binding overhead (same call on an empty model) is subtracted for the ratio.",
                v["pinocchio_version"].as_str().unwrap_or("?")
            ).expect("write to String");
            if let Some(d) = deviation {
                writeln!(
        md,"Cross-check at q = (0.3, 2.5, 1.2, −0.5, 0.8, 1.1): max |etna − Pinocchio| over M, C, τ, g, tip position = {d:.2e}").expect("write to String");
            }
        }
        Err(msg) => writeln!(md, "{msg}").expect("write to String"),
    }

    // Both budget rows always: without Pinocchio (or without a usable
    // reference time) a row says why it was not measured instead of
    // vanishing from the report's budget table.
    let budgets: Vec<Value> = rows
        .iter()
        .filter(|(name, _, _)| matches!(*name, "rnea" | "crba"))
        .map(|(name, _, st)| {
            let what = format!("arm {} etna/Pinocchio (median)", name.to_uppercase());
            let budget = format!("≤ {BUDGET_RATIO}");
            let reference = pin_results
                .as_ref()
                .and_then(|r| r[*name]["corrected_median_ns"].as_f64())
                .filter(|&c| c > 0.0);
            match (reference, &pin) {
                (Some(c), _) => {
                    let r = st.median_ns / c;
                    json!({"what": what, "value": r, "budget": budget, "met": r <= BUDGET_RATIO})
                }
                (None, Err(why)) => {
                    json!({"what": what, "value": null, "budget": budget, "met": null, "not_measured": why})
                }
                (None, Ok(_)) => json!({"what": what, "value": null, "budget": budget, "met": null,
                    "not_measured": "Pinocchio's time less its binding overhead was not positive"}),
            }
        })
        .collect();
    let report = json!({
        "bench": "model",
        "title": format!("Arm model compute: {} ({} DOF) beside Pinocchio", model.name, n),
        "model": model.name,
        "dof": n,
        "smoke": args.smoke,
        "samples": samples,
        "batch": batch,
        "rows": json_rows,
        "pinocchio_version": pin.as_ref().ok().map(|v| v["pinocchio_version"].clone()),
        "pinocchio_status": match &pin { Ok(_) => "measured".to_string(), Err(e) => e.clone() },
        "max_deviation_from_pinocchio": deviation,
        "budget_ratio": BUDGET_RATIO,
        "budgets": budgets,
    });
    if let Some(path) = &args.out {
        if let Err(e) = std::fs::write(
            path,
            serde_json::to_string_pretty(&report).expect("serialisable"),
        ) {
            eprintln!("model_bench: cannot write {}: {e}", path.display());
            std::process::exit(2);
        }
        eprintln!("JSON written to {}", path.display());
    }
    if args.json {
        let mut line = report;
        line["markdown"] = json!(md);
        etna_perf::bench_line::print_result(&line);
    } else {
        print!("{md}");
    }
}
