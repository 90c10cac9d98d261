//! etna-model: evaluate and check robot descriptions from the command line.
//!
//! ```text
//! etna-model eval --urdf FILE [--tip FRAME] --q v1,...,vn [--qd ...] [--json]
//! etna-model eval --wmm CONFIG --q x,y,θ,η1,...  [--qd ...] [--json]
//! etna-model check --urdf FILE
//! ```
//! Exit codes: 0 success, 2 invalid description or arguments.

use clap::{Parser, Subcommand};
use etna_model::arm::{self, ArmData, ArmModel};
use etna_model::task::pose_coordinates;
use etna_model::wmm::WmmModel;
use nalgebra::{DMatrix, DVector};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "etna-model",
    about = "Evaluate and check robot descriptions (URDF arms, WMM configs)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Tip pose, Jacobian J, M(q), C(q, q̇) q̇ and g(q) at one state.
    Eval {
        /// Arm description (URDF).
        #[arg(long, conflicts_with = "wmm", required_unless_present = "wmm")]
        urdf: Option<PathBuf>,
        /// Combined WMM description (TOML: platform, urdf, mount); q = (x, y, θ, η).
        #[arg(long)]
        wmm: Option<PathBuf>,
        /// Task frame (a link name); default: the deepest leaf link.
        #[arg(long)]
        tip: Option<String>,
        /// Joint positions, comma separated (rad or m).
        #[arg(long, allow_hyphen_values = true)]
        q: String,
        /// Joint velocities, comma separated; default zero.
        #[arg(long, allow_hyphen_values = true)]
        qd: Option<String>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Validate a URDF description; exit code 2 and one line per problem.
    Check {
        #[arg(long)]
        urdf: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval {
            urdf,
            wmm,
            tip,
            q,
            qd,
            json,
        } => eval(urdf, wmm, tip, &q, qd.as_deref(), json),
        Command::Check { urdf } => check(&urdf),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("etna-model: {message}");
            ExitCode::from(2)
        }
    }
}

fn check(path: &PathBuf) -> Result<(), String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read file: {e}", path.display()))?;
    let errors = arm::check_urdf(path, &text);
    if errors.is_empty() {
        let model = ArmModel::from_urdf_str(path, &text, None).map_err(|e| e.to_string())?;
        println!(
            "{}: OK: robot `{}`, {} joints ({}), {} frames, moving mass {:.6} kg, default tip `{}`",
            path.display(),
            model.name,
            model.nq(),
            model
                .joints
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            model.frames.len(),
            model.moving_mass(),
            model.frames[model.tip].name
        );
        Ok(())
    } else {
        let lines: Vec<String> = errors.iter().map(|e| e.to_string()).collect();
        Err(format!(
            "{} problem(s):\n{}",
            errors.len(),
            lines.join("\n")
        ))
    }
}

fn parse_vector(arg: &str, what: &str, n: usize, names: &[&str]) -> Result<Vec<f64>, String> {
    let values: Result<Vec<f64>, String> = arg
        .split(',')
        .map(|s| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("--{what}: `{s}` is not a finite number"))
        })
        .collect();
    let values = values?;
    if values.len() != n {
        return Err(format!(
            "--{what} has {} values but the model has {n} coordinates ({})",
            values.len(),
            names.join(", ")
        ));
    }
    Ok(values)
}

fn matrix_json(m: &DMatrix<f64>) -> Value {
    Value::from(
        (0..m.nrows())
            .map(|r| m.row(r).iter().copied().collect::<Vec<f64>>())
            .collect::<Vec<_>>(),
    )
}

fn vector_json(v: &DVector<f64>) -> Value {
    Value::from(v.iter().copied().collect::<Vec<f64>>())
}

fn eval(
    urdf: Option<PathBuf>,
    wmm: Option<PathBuf>,
    tip: Option<String>,
    q: &str,
    qd: Option<&str>,
    as_json: bool,
) -> Result<(), String> {
    let (model, kind) = match (urdf, wmm) {
        (Some(path), None) => (
            ArmModel::from_urdf_file(&path, tip.as_deref()).map_err(|e| e.to_string())?,
            "arm",
        ),
        (None, Some(path)) => {
            let w = WmmModel::from_file(&path).map_err(|e| e.to_string())?;
            let mut tree = w.tree;
            if let Some(name) = tip.as_deref() {
                let id = tree
                    .frame_id(name)
                    .ok_or_else(|| format!("--tip `{name}` is not a frame of the model"))?;
                tree = tree.with_tip(id);
            }
            (tree, "wmm")
        }
        _ => return Err("give exactly one of --urdf or --wmm".to_string()),
    };
    let n = model.nq();
    let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
    let q = parse_vector(q, "q", n, &names)?;
    let qd = match qd {
        Some(s) => parse_vector(s, "qd", n, &names)?,
        None => vec![0.0; n],
    };
    let mut data = ArmData::new(&model);
    arm::forward_kinematics(&model, &mut data, &q);
    let pose = arm::frame_placement(&model, &data, model.tip);
    let x = pose_coordinates(&pose);
    let j = arm::frame_jacobian(&model, &mut data, &q, model.tip).clone();
    let m = arm::crba(&model, &mut data, &q).clone();
    let g = arm::gravity(&model, &mut data, &q).clone();
    let nle = arm::nonlinear_effects(&model, &mut data, &q, &qd).clone();
    let c_qd = &nle - &g;

    if as_json {
        let out = json!({
            "model": model.name,
            "kind": kind,
            "joints": names,
            "q": q,
            "qd": qd,
            "tip": {
                "frame": model.frames[model.tip].name,
                "position": [pose.translation.x, pose.translation.y, pose.translation.z],
                "rotation": (0..3).map(|r| vec![pose.rotation[(r, 0)], pose.rotation[(r, 1)], pose.rotation[(r, 2)]]).collect::<Vec<_>>(),
                "yaw_pitch_roll": [x[3], x[4], x[5]],
            },
            "jacobian": matrix_json(&j),
            "jacobian_convention": "rows (vx, vy, vz, wx, wy, wz), base-aligned axes, at the tip origin",
            "mass_matrix": matrix_json(&m),
            "coriolis_times_qd": vector_json(&c_qd),
            "gravity": vector_json(&g),
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "model {} ({kind}), {n} joints: {}",
            model.name,
            names.join(", ")
        );
        println!(
            "tip `{}` position {:.6?}",
            model.frames[model.tip].name,
            pose.translation.as_slice()
        );
        println!("tip yaw/pitch/roll {:.6?}", [x[3], x[4], x[5]]);
        println!("J (rows vx vy vz wx wy wz) ={j:.6}");
        println!("M ={m:.6}");
        println!("C q̇ = {:.6?}", c_qd.as_slice());
        println!("g   = {:.6?}", g.as_slice());
    }
    Ok(())
}
