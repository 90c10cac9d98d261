//! Configuration loading. Every configuration file of etna is TOML, parsed
//! into `#[serde(deny_unknown_fields)]` structs; a bad file is refused with
//! `file:line:column: reason`, where the reason names the key.
//!
//! (The architecture brief lists figment; we use `toml` + `serde` directly
//! because figment's errors lose the line number, which the issues require.)

use serde::de::DeserializeOwned;
use std::fmt;
use std::path::{Path, PathBuf};

/// A configuration file that could not be read, parsed or validated.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file (or `<inline>` for strings).
    pub file: PathBuf,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// 1-based column, if known.
    pub column: Option<usize>,
    /// What is wrong, naming the key.
    pub reason: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(col) = self.column {
                write!(f, ":{col}")?;
            }
        }
        write!(f, ": {}", self.reason)
    }
}

impl std::error::Error for ConfigError {}

impl ConfigError {
    /// An error about `file` without a position (e.g. a semantic check).
    pub fn new(file: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            line: None,
            column: None,
            reason: reason.into(),
        }
    }

    /// An error at the line where `key` is defined in `text` (first match of
    /// `key =` or `[key]`), falling back to no position.
    pub fn at_key(
        file: impl Into<PathBuf>,
        text: &str,
        key: &str,
        reason: impl Into<String>,
    ) -> Self {
        let line = find_key_line(text, key);
        Self {
            file: file.into(),
            line,
            column: line.map(|_| 1),
            reason: reason.into(),
        }
    }
}

/// 1-based line on which `key` (the last segment of a dotted key) is assigned
/// or opened as a table.
pub fn find_key_line(text: &str, key: &str) -> Option<usize> {
    let last = key.rsplit('.').next().unwrap_or(key);
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            let assigns = t
                .strip_prefix(last)
                .map(|rest| rest.trim_start().starts_with('='))
                .unwrap_or(false)
                || t.strip_prefix(&format!("\"{last}\""))
                    .map(|rest| rest.trim_start().starts_with('='))
                    .unwrap_or(false);
            let table =
                t.starts_with('[') && t.trim_matches(|c| c == '[' || c == ']').trim() == key;
            assigns || table
        })
        .map(|i| i + 1)
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rsplit('\n')
        .next()
        .map(|l| l.chars().count())
        .unwrap_or(0)
        + 1;
    (line, col)
}

/// Parses `text` (named `file` in errors) into `T`.
pub fn parse_toml<T: DeserializeOwned>(file: &Path, text: &str) -> Result<T, ConfigError> {
    toml::from_str::<T>(text).map_err(|e| {
        let (line, column) = match e.span() {
            Some(span) => {
                let (l, c) = line_col(text, span.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        ConfigError {
            file: file.to_path_buf(),
            line,
            column,
            reason: e.message().trim().to_string(),
        }
    })
}

/// Reads and parses the TOML file at `path` into `T`.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(path, format!("cannot read file: {e}")))?;
    parse_toml(path, &text)
}

/// Reads `path` and returns its text together with the parsed `T`
/// (callers use the text to place semantic errors with [`ConfigError::at_key`]).
pub fn load_toml_with_text<T: DeserializeOwned>(path: &Path) -> Result<(T, String), ConfigError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(path, format!("cannot read file: {e}")))?;
    let value = parse_toml(path, &text)?;
    Ok((value, text))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Gains {
        kx: f64,
        ky: f64,
    }

    #[test]
    fn unknown_key_is_reported_with_line_and_name() {
        let text = "kx = 1.0\nky = 2.0\nkz = 3.0\n";
        let err = parse_toml::<Gains>(Path::new("gains.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(3));
        assert!(err.reason.contains("kz"), "{err}");
        assert!(err.to_string().starts_with("gains.toml:3:"), "{err}");
    }

    #[test]
    fn wrong_type_is_reported_at_its_line() {
        let text = "kx = 1.0\nky = \"fast\"\n";
        let err = parse_toml::<Gains>(Path::new("g.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(2));
    }

    #[test]
    fn key_line_lookup_finds_assignments_and_tables() {
        let text = "[a]\nx = 1\n[[process]]\nname = \"hal\"\n";
        assert_eq!(find_key_line(text, "a"), Some(1));
        assert_eq!(find_key_line(text, "a.x"), Some(2));
        assert_eq!(find_key_line(text, "name"), Some(4));
        assert_eq!(find_key_line(text, "missing"), None);
    }
}
