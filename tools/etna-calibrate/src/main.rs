//! `etna-calibrate`: calibrate the body-slip model (4.2) from drives with
//! measured start and end poses (IPEM, §4.1.2–4.1.3).
//!
//! ```text
//! etna-calibrate generate --campaign deploy/scenarios/calibration_campaign.toml --profiles deploy/trajectories/calibration
//! etna-calibrate campaign deploy/scenarios/calibration_campaign.toml --out out/calibration
//! etna-calibrate fit out/calibration [--json] [--jacobian analytic|numeric]
//! etna-calibrate validate out/calibration --params out/calibration/params.toml [--json]
//! ```

use clap::{Parser, Subcommand, ValueEnum};
use etna_calibrate::campaign::Campaign;
use etna_calibrate::campaign_run::{run_drive, write_outputs};
use etna_calibrate::generator;
use etna_calibrate::report;
use etna_estimation::ipem::{IpemOptions, JacobianMethod, DEFAULT_EPSILON};
use etna_model::slip::BodySlipParams;
use etna_model::PlatformModel;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "etna-calibrate",
    about = "IPEM calibration of the body-slip model (4.2), §4.1.2-4.1.3"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Jacobian {
    /// Eq. (4.30).
    Analytic,
    /// Eq. (4.31), forward differences.
    Numeric,
}

#[derive(Subcommand)]
enum Command {
    /// Runs every drive of a campaign on the simulator: DIR/<drive>/recording.mcap, DIR/endpoints.csv.
    Campaign {
        /// The campaign file.
        campaign: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Calibrates p1…p6 from DIR/endpoints.csv and the recordings it names.
    Fit {
        /// Directory with endpoints.csv.
        dir: PathBuf,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        /// Parameter Jacobian.
        #[arg(long, value_enum, default_value = "analytic")]
        jacobian: Jacobian,
        /// Platform description (TOML); the LRU otherwise.
        #[arg(long)]
        platform: Option<PathBuf>,
        /// Do not write the plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// Endpoint errors of plain against slip-aware wheel odometry.
    Validate {
        /// Directory with endpoints.csv.
        dir: PathBuf,
        /// Parameter file (params.toml or params.json, key `p`).
        #[arg(long)]
        params: PathBuf,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        /// Platform description (TOML); the LRU otherwise.
        #[arg(long)]
        platform: Option<PathBuf>,
        /// Do not write the plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// Writes the 19-drive campaign of Fig. 4.2 (campaign file and profiles).
    Generate {
        /// Campaign file to write.
        #[arg(long)]
        campaign: PathBuf,
        /// Directory of the profiles (written; the campaign refers to it relatively).
        #[arg(long)]
        profiles: PathBuf,
        /// Drive speed, m/s.
        #[arg(long, default_value_t = 0.25)]
        speed: f64,
        /// True slip parameters, comma-separated (default Table 4.1).
        #[arg(long, value_delimiter = ',', num_args = 6)]
        p: Option<Vec<f64>>,
        /// 1σ endpoint position noise, m.
        #[arg(long, default_value_t = 0.01)]
        position_noise: f64,
        /// 1σ endpoint heading noise, deg.
        #[arg(long, default_value_t = 0.1)]
        heading_noise_deg: f64,
        /// Seed of the endpoint noise.
        #[arg(long, default_value_t = 7)]
        seed: u64,
    },
}

fn progress(len: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

fn platform(path: &Option<PathBuf>) -> Result<PlatformModel, String> {
    match path {
        Some(p) => PlatformModel::from_file(p).map_err(|e| e.to_string()),
        None => Ok(PlatformModel::lru()),
    }
}

fn campaign(file: &Path, out: &Path) -> Result<(), String> {
    let campaign = Campaign::load(file).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let bar = progress(campaign.drives.len() as u64);
    let mut runs = Vec::with_capacity(campaign.drives.len());
    for (i, d) in campaign.drives.iter().enumerate() {
        bar.set_message(d.name.clone());
        let run = run_drive(&campaign, i, out)?;
        let line = format!(
            "drive {:<20} {:>5.1} m  true end ({:.3}, {:.3}, {:.2}°), measured ({:.3}, {:.3}, {:.2}°)",
            d.name,
            d.profile.path_length(),
            run.true_end[0],
            run.true_end[1],
            run.true_end[2].to_degrees(),
            run.measured.end[0],
            run.measured.end[1],
            run.measured.end[2].to_degrees()
        );
        bar.println(&line);
        if bar.is_hidden() {
            println!("{line}");
        }
        runs.push(run);
        bar.inc(1);
    }
    bar.finish_and_clear();
    write_outputs(&campaign, &runs, out)?;
    println!(
        "{} drives in {}: endpoints.csv, one recording.mcap per drive",
        runs.len(),
        out.display()
    );
    Ok(())
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Campaign {
            campaign: file,
            out,
        } => campaign(&file, &out),
        Command::Fit {
            dir,
            json,
            jacobian,
            platform: p,
            no_plots,
        } => {
            let options = IpemOptions {
                jacobian: match jacobian {
                    Jacobian::Analytic => JacobianMethod::Analytic,
                    Jacobian::Numeric => JacobianMethod::Numeric {
                        epsilon: DEFAULT_EPSILON,
                    },
                },
                ..IpemOptions::default()
            };
            let bar = progress(1);
            bar.set_message("reading drives and calibrating");
            let fit = report::fit(&dir, &platform(&p)?, &options, &BodySlipParams::ZERO)?;
            bar.finish_and_clear();
            fit.write_params(&dir)?;
            if !no_plots {
                report::write_plots(&dir, &fit.drives, &fit.calibration.params(), options.step_s)?;
            }
            if json {
                println!("{}", fit.to_json());
            } else {
                print!("{}", fit.table());
                println!(
                    "wrote {0}/params.toml, {0}/params.json{1}",
                    dir.display(),
                    if no_plots { "" } else { ", plots/" }
                );
            }
            Ok(())
        }
        Command::Validate {
            dir,
            params,
            json,
            platform: p,
            no_plots,
        } => {
            let params = report::read_params(&params)?;
            let (drives, rows) = report::validate(&dir, &platform(&p)?, &params)?;
            if !no_plots {
                report::write_plots(&dir, &drives, &params, IpemOptions::default().step_s)?;
            }
            if json {
                println!("{}", report::validation_json(&rows));
            } else {
                print!("{}", report::validation_table(&rows));
            }
            Ok(())
        }
        Command::Generate {
            campaign: file,
            profiles,
            speed,
            p,
            position_noise,
            heading_noise_deg,
            seed,
        } => {
            let truth = match p {
                Some(v) => <[f64; 6]>::try_from(v.as_slice())
                    .map_err(|_| "--p needs six comma-separated numbers".to_string())?,
                None => etna_model::slip::TABLE_4_1,
            };
            let terrain = etna_hal_sim::physics::Terrain::etna();
            let drives = generator::place_drives(&terrain, &generator::thesis_drives(), speed)?;
            std::fs::create_dir_all(&profiles)
                .map_err(|e| format!("{}: {e}", profiles.display()))?;
            for d in &drives {
                let path = profiles.join(format!("{}.csv", d.design.name));
                std::fs::write(&path, generator::profile_text(d, speed))
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            let campaign_dir = file.parent().unwrap_or(Path::new("."));
            let relative = relative_path(campaign_dir, &profiles);
            let options = generator::CampaignOptions {
                name: file
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "calibration_campaign".into()),
                terrain: "etna".into(),
                truth,
                speed,
                position_noise,
                heading_noise_deg,
                seed,
                profile_dir: relative,
            };
            std::fs::write(&file, generator::campaign_text(&options, &drives))
                .map_err(|e| format!("{}: {e}", file.display()))?;
            println!(
                "wrote {} and {} profiles in {}",
                file.display(),
                drives.len(),
                profiles.display()
            );
            Ok(())
        }
    }
}

/// `to` relative to `from` (both made absolute), with `/` separators.
fn relative_path(from: &Path, to: &Path) -> String {
    let a = std::path::absolute(from).unwrap_or_else(|_| from.to_path_buf());
    let b = std::path::absolute(to).unwrap_or_else(|_| to.to_path_buf());
    let (a, b): (Vec<_>, Vec<_>) = (a.components().collect(), b.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = vec!["..".into(); a.len() - common];
    parts.extend(
        b[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    parts.join("/")
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("etna-calibrate: {e}");
            ExitCode::FAILURE
        }
    }
}
