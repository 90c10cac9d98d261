//! The scenario of a run, stored in its recording (an MCAP metadata record
//! [`SCENARIO_METADATA`]) so that a replay rebuilds the nodes exactly as they
//! ran: the scenario text, the file it was read from (relative paths in it
//! resolve as they did), and the CSV trajectory's bytes and limits (also
//! when `--trajectory` replaced the scenario's).

use etna_control::trajectory::TrajectoryConfig;
use etna_scenario::Scenario;
use etna_telemetry::mcap_reader::Recording;
use std::collections::BTreeMap;
use std::path::Path;

/// Name of the metadata record holding the scenario.
pub const SCENARIO_METADATA: &str = "etna.scenario";
/// Name of the metadata record a replay adds (source recording, nodes).
pub const REPLAY_METADATA: &str = "etna.replay";

/// The metadata entries describing `scenario`.
pub fn scenario_metadata(scenario: &Scenario) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let file = std::path::absolute(&scenario.file).unwrap_or_else(|_| scenario.file.clone());
    m.insert("file".into(), file.display().to_string());
    m.insert("text".into(), scenario.text().to_string());
    if let TrajectoryConfig::Csv {
        path,
        max_speed,
        max_yaw_rate,
    } = &scenario.trajectory_config
    {
        if let Ok(csv) = std::fs::read_to_string(path) {
            m.insert("trajectory_csv_file".into(), path.display().to_string());
            m.insert("trajectory_csv".into(), csv);
            // `{:?}` is the shortest text that reads back to the same f64.
            m.insert("trajectory_max_speed".into(), format!("{max_speed:?}"));
            m.insert(
                "trajectory_max_yaw_rate".into(),
                format!("{max_yaw_rate:?}"),
            );
        }
    }
    m
}

/// The scenario stored in `recording` (read from `recording_path`); a CSV
/// trajectory is rebuilt from its stored copy, written to
/// `out_dir/recorded_trajectory.csv`.
pub fn scenario_from_recording(
    recording: &Recording,
    recording_path: &Path,
    out_dir: &Path,
) -> Result<Scenario, String> {
    let rec = recording_path.display();
    let Some(meta) = recording.metadata(SCENARIO_METADATA) else {
        return Err(format!(
            "{rec} holds no scenario (no `{SCENARIO_METADATA}` metadata record: recorded by \
             the recorder process of a graph, or by an older etna): pass `--scenario FILE`"
        ));
    };
    let entry = |key: &str| {
        meta.get(key)
            .ok_or_else(|| format!("{rec}: metadata `{SCENARIO_METADATA}` has no `{key}` entry"))
    };
    let file = Path::new(entry("file")?);
    let mut scenario = Scenario::parse(file, entry("text")?).map_err(|e| {
        format!("the scenario stored in {rec} does not load here: {e} (pass `--scenario FILE`)")
    })?;
    if let Some(csv) = meta.get("trajectory_csv") {
        let limit = |key: &str| {
            entry(key)?
                .parse::<f64>()
                .map_err(|e| format!("{rec}: metadata `{SCENARIO_METADATA}` `{key}`: {e}"))
        };
        let path = out_dir.join("recorded_trajectory.csv");
        std::fs::write(&path, csv).map_err(|e| format!("{}: {e}", path.display()))?;
        let path = std::path::absolute(&path).unwrap_or(path);
        let config = TrajectoryConfig::Csv {
            path: path.clone(),
            max_speed: limit("trajectory_max_speed")?,
            max_yaw_rate: limit("trajectory_max_yaw_rate")?,
        };
        scenario.trajectory = config.build(&path).map_err(|e| {
            format!(
                "the trajectory stored in {rec} ({}): {e}",
                meta.get("trajectory_csv_file").map_or("", |s| s.as_str())
            )
        })?;
        scenario.trajectory_config = config;
    }
    Ok(scenario)
}
