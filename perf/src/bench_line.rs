//! The protocol between `perf_report` and the benchmarks: a benchmark run
//! with `--json` prints one JSON object as the last line of its stdout.
//! Everything else it prints (progress, tables) goes before that line or to
//! stderr.
//!
//! Keys the report understands (all optional but `bench`): `bench` (name),
//! `title`, `markdown` (its section of the report), `histograms`
//! (`[{file, title, x_label, bars: [[lo, hi, count]…], marker_us, marker_label}]`,
//! drawn as PNGs), `percentile_plots` (`[{file, title, series: [{name, points: [[nines, µs]…]}]}]`),
//! `budgets` (`[{what, value, budget, met}]`) and `notes` (strings).
//! A benchmark without `markdown` is shown as a table of its scalar keys.

use serde_json::Value;

/// The JSON object on the last non-empty line of `stdout` that parses as one.
pub fn last_json_line(stdout: &str) -> Option<Value> {
    stdout
        .lines()
        .rev()
        .filter(|l| l.trim_start().starts_with('{'))
        .find_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(Value::is_object)
}

/// Prints `value` as the benchmark's result line.
pub fn print_result(value: &Value) {
    println!(
        "{}",
        serde_json::to_string(value).expect("JSON value serialises")
    );
}

/// Prints a benchmark's result: the JSON line with `--json`, else its
/// `markdown`, what a person reads.
pub fn emit(value: &Value, json: bool) {
    if json {
        print_result(value);
    } else {
        println!("{}", value["markdown"].as_str().unwrap_or(""));
    }
}

/// The end of a benchmark's `main`: its result emitted (see [`emit`]) and
/// success, or why it failed on stderr after the benchmark's name, and
/// failure.
pub fn finish(bench: &str, json: bool, result: Result<Value, String>) -> std::process::ExitCode {
    match result {
        Ok(value) => {
            emit(&value, json);
            std::process::ExitCode::SUCCESS
        }
        Err(why) => {
            eprintln!("{bench}: {why}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Markdown for a benchmark that brought no `markdown` of its own: its
/// scalar keys (nested objects flattened with dots) as a table.
pub fn generic_markdown(v: &Value) -> String {
    let mut rows = Vec::new();
    flatten("", v, &mut rows);
    let mut s = String::from("| key | value |\n|---|---|\n");
    for (k, val) in rows.iter().take(200) {
        s.push_str(&format!("| {k} | {val} |\n"));
    }
    s
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate().take(50) {
                flatten(&format!("{prefix}[{i}]"), x, out);
            }
        }
        Value::Number(n) => out.push((prefix.to_string(), format_number(n.as_f64()))),
        Value::String(s) => out.push((prefix.to_string(), s.replace('|', "\\|"))),
        Value::Bool(b) => out.push((prefix.to_string(), b.to_string())),
        Value::Null => out.push((prefix.to_string(), "–".into())),
    }
}

fn format_number(x: Option<f64>) -> String {
    match x {
        Some(x) if x.fract() == 0.0 && x.abs() < 1e15 => format!("{x:.0}"),
        Some(x) if x.abs() >= 100.0 => format!("{x:.1}"),
        Some(x) => format!("{x:.4}"),
        None => "–".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_last_json_object_line_wins() {
        let out = "progress 1\n{\"bench\":\"a\"}\nsome text\n{\"bench\":\"b\",\"x\":1}\n\n";
        assert_eq!(last_json_line(out).unwrap()["bench"], "b");
        assert_eq!(last_json_line("no json here\n[1,2]\n"), None);
        assert_eq!(last_json_line("{broken\n"), None);
    }

    #[test]
    fn generic_markdown_flattens_nested_scalars() {
        let md =
            generic_markdown(&json!({"bench": "sim", "rtf": {"median": 3.25}, "rows": [{"n": 2}]}));
        assert!(md.contains("| bench | sim |"));
        assert!(md.contains("| rtf.median | 3.2500 |"));
        assert!(md.contains("| rows[0].n | 2 |"));
    }
}
