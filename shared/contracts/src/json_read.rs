//! Reading a sample back from the JSON the recorder wrote
//! ([`crate::Sample::from_json`]), bit for bit: numbers are kept as their
//! text and converted by the standard library's correctly rounded parser, so
//! the shortest round-trip representation [`crate::field::Field::write_json`]
//! writes gives back the exact `f64`. (serde_json's default float parser may
//! be one unit in the last place off, which would make a replay differ.)

/// A parsed JSON value; numbers keep their text.
#[derive(Debug, Clone, PartialEq)]
pub enum JsonValue<'a> {
    /// `null` (how a non-finite float is recorded).
    Null,
    /// `true` / `false`.
    Bool(bool),
    /// A number as written.
    Number(&'a str),
    /// A string (escapes resolved).
    String(String),
    /// An array.
    Array(Vec<JsonValue<'a>>),
    /// An object, members in file order.
    Object(Vec<(String, JsonValue<'a>)>),
}

impl<'a> JsonValue<'a> {
    /// Parses one JSON document (trailing whitespace allowed).
    pub fn parse(text: &'a str) -> Result<Self, String> {
        let mut p = Parser { text, pos: 0 };
        let v = p.value(0)?;
        p.skip_ws();
        if p.pos != text.len() {
            return Err(format!("trailing characters at byte {}", p.pos));
        }
        Ok(v)
    }

    /// The member `key` of an object.
    pub fn get(&self, key: &str) -> Option<&JsonValue<'a>> {
        match self {
            JsonValue::Object(members) => members.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    /// What kind of value it is (for messages).
    pub fn kind(&self) -> &'static str {
        match self {
            JsonValue::Null => "null",
            JsonValue::Bool(_) => "a boolean",
            JsonValue::Number(_) => "a number",
            JsonValue::String(_) => "a string",
            JsonValue::Array(_) => "an array",
            JsonValue::Object(_) => "an object",
        }
    }
}

/// Nesting depth beyond which a document is refused (samples nest ≤ 3 deep).
const MAX_DEPTH: usize = 32;

struct Parser<'a> {
    text: &'a str,
    pos: usize,
}

impl<'a> Parser<'a> {
    fn skip_ws(&mut self) {
        let rest = &self.text[self.pos..];
        self.pos += rest.len() - rest.trim_start().len();
    }

    fn peek(&self) -> Option<u8> {
        self.text.as_bytes().get(self.pos).copied()
    }

    fn expect(&mut self, c: u8) -> Result<(), String> {
        self.skip_ws();
        if self.peek() == Some(c) {
            self.pos += 1;
            Ok(())
        } else {
            Err(format!("expected `{}` at byte {}", c as char, self.pos))
        }
    }

    fn value(&mut self, depth: usize) -> Result<JsonValue<'a>, String> {
        if depth > MAX_DEPTH {
            return Err(format!(
                "nested deeper than {MAX_DEPTH} at byte {}",
                self.pos
            ));
        }
        self.skip_ws();
        match self.peek() {
            Some(b'{') => {
                self.pos += 1;
                let mut members = Vec::new();
                self.skip_ws();
                if self.peek() == Some(b'}') {
                    self.pos += 1;
                    return Ok(JsonValue::Object(members));
                }
                loop {
                    self.skip_ws();
                    let key = self.string()?;
                    self.expect(b':')?;
                    members.push((key, self.value(depth + 1)?));
                    self.skip_ws();
                    match self.peek() {
                        Some(b',') => self.pos += 1,
                        Some(b'}') => {
                            self.pos += 1;
                            return Ok(JsonValue::Object(members));
                        }
                        _ => return Err(format!("expected `,` or `}}` at byte {}", self.pos)),
                    }
                }
            }
            Some(b'[') => {
                self.pos += 1;
                let mut items = Vec::new();
                self.skip_ws();
                if self.peek() == Some(b']') {
                    self.pos += 1;
                    return Ok(JsonValue::Array(items));
                }
                loop {
                    items.push(self.value(depth + 1)?);
                    self.skip_ws();
                    match self.peek() {
                        Some(b',') => self.pos += 1,
                        Some(b']') => {
                            self.pos += 1;
                            return Ok(JsonValue::Array(items));
                        }
                        _ => return Err(format!("expected `,` or `]` at byte {}", self.pos)),
                    }
                }
            }
            Some(b'"') => self.string().map(JsonValue::String),
            Some(b'-' | b'0'..=b'9') => {
                let start = self.pos;
                let bytes = self.text.as_bytes();
                while self.pos < bytes.len()
                    && matches!(
                        bytes[self.pos],
                        b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9'
                    )
                {
                    self.pos += 1;
                }
                Ok(JsonValue::Number(&self.text[start..self.pos]))
            }
            _ => {
                for (word, v) in [
                    ("null", JsonValue::Null),
                    ("true", JsonValue::Bool(true)),
                    ("false", JsonValue::Bool(false)),
                ] {
                    if self.text[self.pos..].starts_with(word) {
                        self.pos += word.len();
                        return Ok(v);
                    }
                }
                Err(format!("unexpected input at byte {}", self.pos))
            }
        }
    }

    fn string(&mut self) -> Result<String, String> {
        if self.peek() != Some(b'"') {
            return Err(format!("expected a string at byte {}", self.pos));
        }
        self.pos += 1;
        let mut out = String::new();
        let mut chars = self.text[self.pos..].char_indices();
        while let Some((i, c)) = chars.next() {
            match c {
                '"' => {
                    self.pos += i + 1;
                    return Ok(out);
                }
                '\\' => {
                    let Some((_, e)) = chars.next() else { break };
                    match e {
                        '"' | '\\' | '/' => out.push(e),
                        'n' => out.push('\n'),
                        't' => out.push('\t'),
                        'r' => out.push('\r'),
                        'b' => out.push('\u{8}'),
                        'f' => out.push('\u{c}'),
                        'u' => {
                            let hex: String = chars.by_ref().take(4).map(|(_, h)| h).collect();
                            let code = u32::from_str_radix(&hex, 16).map_err(|_| {
                                format!("bad \\u escape near byte {}", self.pos + i)
                            })?;
                            out.push(char::from_u32(code).unwrap_or('\u{fffd}'));
                        }
                        _ => return Err(format!("bad escape near byte {}", self.pos + i)),
                    }
                }
                c => out.push(c),
            }
        }
        Err(format!("unterminated string from byte {}", self.pos - 1))
    }
}

/// The number `v` as `T` (exact for the text `write_json` writes).
pub fn number<T: std::str::FromStr>(v: &JsonValue<'_>) -> Result<T, String> {
    match v {
        JsonValue::Number(text) => text
            .parse::<T>()
            .map_err(|_| format!("`{text}` is not a valid {}", std::any::type_name::<T>())),
        other => Err(format!("expected a number, found {}", other.kind())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_their_text_and_parse_exactly() {
        let v = JsonValue::parse(
            r#"{"a":[0.30000000000000004,-0.0,5e-324,1.7976931348623157e308],"b":null,"s":"x\"y"}"#,
        )
        .unwrap();
        let JsonValue::Array(a) = v.get("a").unwrap() else {
            panic!("{v:?}")
        };
        let got: Vec<f64> = a.iter().map(|x| number(x).unwrap()).collect();
        let want = [0.30000000000000004, -0.0, 5e-324, f64::MAX];
        for (g, w) in got.iter().zip(want) {
            assert_eq!(g.to_bits(), w.to_bits());
        }
        assert_eq!(v.get("b"), Some(&JsonValue::Null));
        assert_eq!(v.get("s"), Some(&JsonValue::String("x\"y".into())));
    }

    #[test]
    fn every_debug_printed_float_reads_back_bit_for_bit() {
        // A pseudo-random walk over bit patterns, every exponent range.
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let f = f64::from_bits(x);
            if !f.is_finite() {
                continue;
            }
            let text = format!("{f:?}");
            let back: f64 = number(&JsonValue::parse(&text).unwrap()).unwrap();
            assert_eq!(back.to_bits(), f.to_bits(), "{text}");
        }
    }

    #[test]
    fn malformed_documents_are_refused_with_the_position() {
        for (text, needle) in [
            ("{\"a\":1", "byte 6"),
            ("[1,2", "byte 4"),
            ("{\"a\" 1}", "`:`"),
            ("1 2", "trailing"),
            ("\"abc", "unterminated"),
            ("tru", "unexpected"),
        ] {
            let e = JsonValue::parse(text).unwrap_err();
            assert!(e.contains(needle), "{text}: {e}");
        }
        assert!(number::<u64>(&JsonValue::Number("1.5")).is_err());
        assert!(number::<f64>(&JsonValue::Null).is_err());
    }
}
