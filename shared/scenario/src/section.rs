//! One section of a scenario file, as the node that owns it reads it: the
//! node parses it into its own configuration type, and every refusal (parse
//! or semantic) names the scenario file and the line.

use etna_config::ConfigError;
use serde::de::{DeserializeOwned, DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// The top-level table `name` of the scenario `text` (read from `file`).
#[derive(Debug, Clone, Copy)]
pub struct Section<'a> {
    file: &'a Path,
    text: &'a str,
    name: &'a str,
}

impl<'a> Section<'a> {
    pub(crate) fn new(file: &'a Path, text: &'a str, name: &'a str) -> Self {
        Self { file, text, name }
    }

    /// The section's name (`wheels` for `[wheels]`).
    pub fn name(&self) -> &str {
        self.name
    }

    /// The scenario file.
    pub fn file(&self) -> &Path {
        self.file
    }

    /// The whole text of the scenario file.
    pub fn text(&self) -> &str {
        self.text
    }

    /// The section parsed into `T`; `T::default()` when the file has no such
    /// section. Unknown keys and bad values are refused (with
    /// `#[serde(deny_unknown_fields)]` on `T`) at their line in the file.
    pub fn parse<T: DeserializeOwned + Default>(&self) -> Result<T, ConfigError> {
        let refuse = |e: toml::de::Error| {
            let (line, column) = match e.span() {
                Some(span) => {
                    let (l, c) = line_column(self.text, span.start);
                    (Some(l), Some(c))
                }
                None => (None, None),
            };
            ConfigError {
                file: self.file.to_path_buf(),
                line,
                column,
                reason: e.message().trim().to_string(),
            }
        };
        let document = toml::Deserializer::parse(self.text).map_err(refuse)?;
        let picked = PickSection::<T> {
            name: self.name,
            section: PhantomData,
        }
        .deserialize(document)
        .map_err(refuse)?;
        Ok(picked.unwrap_or_default())
    }

    /// [`Section::parse`], then the semantic checks of `validate`, refused at
    /// the offending key's line.
    pub fn parse_checked<T: DeserializeOwned + Default>(
        &self,
        validate: impl FnOnce(&T) -> Result<(), etna_control::InvalidParameter>,
    ) -> Result<T, ConfigError> {
        let value = self.parse()?;
        validate(&value).map_err(|e| self.refuse(e))?;
        Ok(value)
    }

    /// An error at the line where `key` is set inside this section (or its
    /// sub-tables), else at the section's header, else without a line.
    pub fn error_at(&self, key: &str, reason: impl Into<String>) -> ConfigError {
        let header = self.text.lines().position(|l| {
            let t = l.trim_start();
            t.strip_prefix('[')
                .and_then(|rest| rest.strip_prefix(self.name))
                .is_some_and(|rest| rest.starts_with(']') || rest.starts_with('.'))
        });
        let lines: Vec<&str> = self.text.lines().collect();
        let line = header.map(|h| {
            let end = (h + 1..lines.len())
                .find(|&i| {
                    let t = lines[i].trim_start();
                    t.starts_with('[') && !self.opens_own_subtable(t)
                })
                .unwrap_or(lines.len());
            etna_config::find_key_line(&lines[h..end].join("\n"), key).map_or(h + 1, |l| l + h)
        });
        ConfigError {
            file: self.file.to_path_buf(),
            line,
            column: line.map(|_| 1),
            reason: reason.into(),
        }
    }

    fn opens_own_subtable(&self, trimmed: &str) -> bool {
        trimmed
            .strip_prefix('[')
            .and_then(|rest| rest.strip_prefix(self.name))
            .is_some_and(|rest| rest.starts_with('.'))
    }

    /// A refused parameter of this section, at its key's line.
    pub fn refuse(&self, e: etna_control::InvalidParameter) -> ConfigError {
        self.error_at(e.key, format!("[{}] `{}`: {}", self.name, e.key, e.reason))
    }

    /// `path` as written in the scenario, relative to the scenario file.
    pub fn resolve(&self, path: &Path) -> PathBuf {
        resolve(self.file, path)
    }
}

pub(crate) fn resolve(file: &Path, path: &Path) -> PathBuf {
    if path.is_absolute() {
        path.to_path_buf()
    } else {
        file.parent().unwrap_or(Path::new(".")).join(path)
    }
}

/// 1-based line and column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Deserializes the document's table `name` into `T` and skips every other
/// one, so that errors keep their position in the whole file.
struct PickSection<'n, T> {
    name: &'n str,
    section: PhantomData<T>,
}

impl<'de, T: DeserializeOwned> DeserializeSeed<'de> for PickSection<'_, T> {
    type Value = Option<T>;

    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de, T: DeserializeOwned> Visitor<'de> for PickSection<'_, T> {
    type Value = Option<T>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a scenario file (TOML tables)")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut picked = None;
        while let Some(key) = map.next_key::<String>()? {
            if key == self.name {
                picked = Some(map.next_value::<T>()?);
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(picked)
    }
}
