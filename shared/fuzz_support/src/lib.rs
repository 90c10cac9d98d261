//! Property-based fuzzing of etna's input parsers (graph, scenario,
//! trajectory CSV, URDF, terrain, calibration files, weights files, and
//! the samples a process receives).
//!
//! A parser sees mostly *almost valid* input in the field: a file someone
//! edited by hand, a truncated copy, a value in the wrong unit. So the
//! strategies here start from a valid file shipped with etna and mutate
//! it (drop, repeat or swap lines, replace a value by a hostile token,
//! truncate), which reaches far deeper into a parser than random text.
//! Random text and bytes are covered as well.
//!
//! The property every parser must have: it returns (never panics), and a
//! refusal names the file and where in it ([`assert_names_where`]).
//!
//! Cases per property: [`CI_CASES`] in CI; `PROPTEST_CASES=N` for a
//! longer run (docs/reliability.md).

use proptest::prelude::*;
use proptest::test_runner::Config;

/// The text of every file in `dir` whose name ends in `.{extension}` and
/// that is shorter than `max_bytes` (the seeds: files etna ships), in name
/// order. Panics if there is none, so that a moved folder fails loudly.
pub fn shipped_files(dir: &std::path::Path, extension: &str, max_bytes: u64) -> Vec<String> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == extension))
        .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.len() < max_bytes))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no *.{extension} in {}", dir.display());
    files
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect()
}

/// Cases per property in the test suite (bounded: CI runs every parser).
pub const CI_CASES: u32 = 64;

/// The proptest configuration of etna's fuzz tests: [`CI_CASES`] cases, or
/// `PROPTEST_CASES` from the environment; no failure-persistence files in
/// the source tree (a failing case is printed with its input).
pub fn config() -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(CI_CASES);
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}

/// Values a hand-edited or corrupted file puts where a value belongs.
pub const HOSTILE_TOKENS: &[&str] = &[
    "",
    "0",
    "-0.0",
    "-1",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "18446744073709551616",
    "-9223372036854775809",
    "0x7fffffff",
    "1_000",
    "\"\"",
    "\"text\"",
    "\"ünïcødé ✓\"",
    "true",
    "[]",
    "[1, 2, 3]",
    "{}",
    "{ a = 1 }",
    "[[",
    "]]",
    "=",
    ",",
    ",,",
    ";",
    "\"unterminated",
    "# comment",
    "\\",
    "\u{0}",
];

/// One edit of a text file.
#[derive(Debug, Clone)]
enum TextEdit {
    DeleteLine(usize),
    RepeatLine(usize),
    SwapLines(usize, usize),
    /// Replace the value of line `0` (after `=`, or its `1`-th CSV cell) by a token.
    ReplaceValue(usize, usize, String),
    InsertLine(usize, String),
    /// Cut the text at this fraction of its length.
    Truncate(f64),
}

fn hostile_token() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(HOSTILE_TOKENS).prop_map(str::to_string),
        2 => any::<f64>().prop_map(|v| format!("{v:e}")),
        1 => any::<i64>().prop_map(|v| v.to_string()),
        1 => "[ -~]{0,12}",
    ]
}

fn text_edit() -> impl Strategy<Value = TextEdit> {
    let line = any::<usize>();
    prop_oneof![
        2 => line.prop_map(TextEdit::DeleteLine),
        1 => line.prop_map(TextEdit::RepeatLine),
        1 => (line, any::<usize>()).prop_map(|(a, b)| TextEdit::SwapLines(a, b)),
        4 => (line, any::<usize>(), hostile_token())
            .prop_map(|(l, c, t)| TextEdit::ReplaceValue(l, c, t)),
        1 => (line, prop_oneof![hostile_token(), "[ -~]{0,40}"])
            .prop_map(|(l, t)| TextEdit::InsertLine(l, t)),
        1 => (0.0..1.0f64).prop_map(TextEdit::Truncate),
    ]
}

fn apply(lines: &mut Vec<String>, edit: &TextEdit) {
    let n = lines.len();
    if n == 0 {
        return;
    }
    match edit {
        TextEdit::DeleteLine(i) => {
            lines.remove(i % n);
        }
        TextEdit::RepeatLine(i) => {
            let l = lines[i % n].clone();
            lines.insert(i % n, l);
        }
        TextEdit::SwapLines(a, b) => lines.swap(a % n, b % n),
        TextEdit::ReplaceValue(i, cell, token) => {
            let l = &mut lines[i % n];
            if let Some(eq) = l.find('=') {
                *l = format!("{}= {token}", &l[..eq]);
            } else if l.contains(',') {
                let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
                let k = cell % cells.len();
                cells[k] = token.clone();
                *l = cells.join(",");
            } else {
                *l = token.clone();
            }
        }
        TextEdit::InsertLine(i, text) => lines.insert(i % (n + 1), text.clone()),
        TextEdit::Truncate(f) => {
            let text = lines.join("\n");
            let mut cut = ((text.len() as f64) * f) as usize;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            *lines = text[..cut].split('\n').map(str::to_string).collect();
        }
    }
}

/// `valid` with one to four edits (lines dropped, repeated, swapped or
/// inserted, values replaced by hostile tokens, the text truncated), or
/// once in eight cases a random printable text.
pub fn mutated_text(valid: &str) -> impl Strategy<Value = String> {
    let valid = valid.to_string();
    prop_oneof![
        7 => proptest::collection::vec(text_edit(), 1..=4).prop_map(move |edits| {
            let mut lines: Vec<String> = valid.split('\n').map(str::to_string).collect();
            for e in &edits {
                apply(&mut lines, e);
            }
            lines.join("\n")
        }),
        1 => "(?s).{0,400}",
    ]
}

/// One edit of a binary file.
#[derive(Debug, Clone)]
enum ByteEdit {
    Flip(usize, u8),
    Truncate(f64),
    Insert(usize, Vec<u8>),
    /// Overwrite eight bytes (a length or offset field) with this value.
    Word(usize, u64),
}

/// `valid` with one to four byte edits (bits flipped, bytes inserted, a
/// 64-bit word overwritten, the file truncated), or once in eight cases
/// random bytes.
pub fn mutated_bytes(valid: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let edit = prop_oneof![
        3 => (any::<usize>(), 1..=255u8).prop_map(|(i, m)| ByteEdit::Flip(i, m)),
        1 => (0.0..1.0f64).prop_map(ByteEdit::Truncate),
        1 => (any::<usize>(), proptest::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| ByteEdit::Insert(i, b)),
        2 => (any::<usize>(), any::<u64>()).prop_map(|(i, w)| ByteEdit::Word(i, w)),
    ];
    prop_oneof![
        7 => proptest::collection::vec(edit, 1..=4).prop_map(move |edits| {
            let mut b = valid.clone();
            for e in &edits {
                let n = b.len().max(1);
                match e {
                    ByteEdit::Flip(i, m) if !b.is_empty() => b[i % n] ^= m,
                    ByteEdit::Flip(..) => {}
                    ByteEdit::Truncate(f) => b.truncate((b.len() as f64 * f) as usize),
                    ByteEdit::Insert(i, bytes) => {
                        let at = i % (b.len() + 1);
                        b.splice(at..at, bytes.iter().copied());
                    }
                    ByteEdit::Word(i, w) if b.len() >= 8 => {
                        let at = i % (b.len() - 7);
                        b[at..at + 8].copy_from_slice(&w.to_le_bytes());
                    }
                    ByteEdit::Word(..) => {}
                }
            }
            b
        }),
        1 => proptest::collection::vec(any::<u8>(), 0..512),
    ]
}

/// [`assert_names_where`], or a refusal of the file as a whole that
/// contains one of `whole_file` (what a file lacks has no line: "a
/// trajectory needs at least 2 points").
pub fn assert_names_where_or_whole_file(refusal: &str, file: &str, whole_file: &[&str]) {
    if refusal.contains(file) && whole_file.iter().any(|w| refusal.contains(w)) {
        return;
    }
    assert_names_where(refusal, file);
}

/// Asserts that a refusal (its `Display`) names the file `file` and where
/// in it: a line (`file:N:`), a key, field or tensor in backticks, or an
/// XML element (`<joint name="j2">`).
pub fn assert_names_where(refusal: &str, file: &str) {
    assert!(
        refusal.contains(file),
        "the refusal does not name the file `{file}`: {refusal}"
    );
    let after = &refusal[refusal.find(file).map_or(0, |i| i + file.len())..];
    let line = after
        .strip_prefix(':')
        .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit()));
    let named = after.matches('`').count() >= 2
        || after
            .split('<')
            .skip(1)
            .any(|r| r.starts_with(|c: char| c.is_ascii_alphabetic()));
    assert!(
        line || named,
        "the refusal names neither a line nor a key: {refusal}"
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;

    #[test]
    fn mutations_change_the_valid_text_and_stay_valid_utf8() {
        let valid = "a = 1\nb = \"x\"\n[t]\nc = [1, 2]\n";
        let mut runner = TestRunner::deterministic();
        let strategy = mutated_text(valid);
        let changed = (0..200)
            .filter(|_| strategy.new_tree(&mut runner).unwrap().current() != valid)
            .count();
        // Repeating or swapping identical lines can leave the text as it
        // was; almost every case must differ.
        assert!(changed > 180, "{changed} of 200 mutations changed the text");
    }

    #[test]
    fn byte_mutations_change_the_bytes() {
        let valid: Vec<u8> = (0..64).collect();
        let mut runner = TestRunner::deterministic();
        let strategy = mutated_bytes(valid.clone());
        let changed = (0..200)
            .filter(|_| strategy.new_tree(&mut runner).unwrap().current() != valid)
            .count();
        assert!(
            changed > 190,
            "{changed} of 200 mutations changed the bytes"
        );
    }

    #[test]
    fn a_refusal_must_name_the_file_and_a_line_or_key() {
        assert_names_where("g.toml:3:1: bad value", "g.toml");
        assert_names_where("g.toml: `duration_s` must be positive", "g.toml");
        for bad in [
            "g.toml: bad value",
            "other.toml:3: bad",
            "g.toml: one `tick",
        ] {
            let caught = std::panic::catch_unwind(|| assert_names_where(bad, "g.toml"));
            assert!(caught.is_err(), "accepted {bad:?}");
        }
    }
}
