//! `metrics.json` of a run: the tracking metrics, plus one block per further
//! evaluation (`allocation`, `slip`), each also written on its own.

use std::path::Path;

/// Writes `value` as `<key>_metrics.json` in `out_dir` and adds it as `key`
/// to the run's `metrics.json` there, when that exists.
pub fn write_metrics_block(
    out_dir: &Path,
    key: &str,
    value: &serde_json::Value,
) -> Result<(), String> {
    let file = format!("{key}_metrics.json");
    let text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    std::fs::write(out_dir.join(&file), text + "\n")
        .map_err(|e| format!("cannot write {file}: {e}"))?;
    let metrics_path = out_dir.join("metrics.json");
    if let Ok(existing) = std::fs::read_to_string(&metrics_path) {
        if let Ok(serde_json::Value::Object(mut map)) = serde_json::from_str(&existing) {
            map.insert(key.into(), value.clone());
            let text = serde_json::to_string_pretty(&serde_json::Value::Object(map))
                .map_err(|e| e.to_string())?;
            std::fs::write(&metrics_path, text + "\n")
                .map_err(|e| format!("cannot write metrics.json: {e}"))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_is_written_alone_and_merged_into_metrics_json() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("metrics.json"), "{\"samples\": 3}\n").unwrap();
        let block = serde_json::json!({"flat_samples": 2});
        write_metrics_block(dir.path(), "slip", &block).unwrap();
        let alone: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("slip_metrics.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(alone, block);
        let all: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("metrics.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            all,
            serde_json::json!({"samples": 3, "slip": {"flat_samples": 2}})
        );
    }
}
