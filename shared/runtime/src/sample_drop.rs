//! The sample-drop test hook (issue 16): `ETNA_TEST_DROP=<service>:<fraction>[:<seed>]`
//! makes the publisher of `<service>` in every process of a graph drop that
//! fraction of its samples instead of sending them, as a lossy link would.
//!
//! Which samples are dropped is a pure function of the seed and the
//! sample's sequence number ([`SampleDrop::drops`]), so that a test reading
//! the recording can tell exactly which sequence numbers must be missing,
//! and that the consumers' handling of the gaps is what it checks, not
//! the hook's randomness. A process whose publisher drops says so on
//! stderr when it starts and counts the drops in its diagnostics
//! (`Diag::test_hook_drops`): the hook cannot be left on unnoticed.

use crate::bus::Topic;

/// Environment variable of the hook.
pub const DROP_ENV: &str = "ETNA_TEST_DROP";

/// Seed when the variable names none.
pub const DEFAULT_SEED: u64 = 16;

/// The drop rule of one service.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleDrop {
    /// Service whose published samples are dropped.
    pub topic: Topic,
    /// Fraction dropped, in [0, 1].
    pub fraction: f64,
    /// Seed of the selection.
    pub seed: u64,
}

impl SampleDrop {
    /// Parses `<service>:<fraction>[:<seed>]`; the refusal names the variable
    /// and the part that is wrong.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = |why: String| format!("{DROP_ENV}=`{text}`: {why}");
        let mut parts = text.split(':');
        let service = parts.next().unwrap_or("");
        let topic = Topic::from_service_name(service).ok_or_else(|| {
            bad(format!(
                "`{service}` is not an etna service (for example etna/obc/velocity_cmd)"
            ))
        })?;
        let fraction_text = parts
            .next()
            .ok_or_else(|| bad("expected <service>:<fraction>[:<seed>]".into()))?;
        let fraction: f64 = fraction_text
            .parse()
            .map_err(|_| bad(format!("fraction `{fraction_text}` is not a number")))?;
        if !(0.0..=1.0).contains(&fraction) {
            return Err(bad(format!("fraction {fraction} is not in [0, 1]")));
        }
        let seed = match parts.next() {
            None => DEFAULT_SEED,
            Some(s) => s
                .parse()
                .map_err(|_| bad(format!("seed `{s}` is not an unsigned integer")))?,
        };
        if let Some(extra) = parts.next() {
            return Err(bad(format!("unexpected `:{extra}`")));
        }
        Ok(Self {
            topic,
            fraction,
            seed,
        })
    }

    /// The rule of this process' environment for the publisher of
    /// `service`: `None` without the variable or for another service.
    pub fn from_env(service: &str) -> Result<Option<Self>, String> {
        match std::env::var(DROP_ENV) {
            Err(_) => Ok(None),
            Ok(text) => {
                let rule = Self::parse(&text)?;
                Ok((rule.topic.service_name() == service).then_some(rule))
            }
        }
    }

    /// `true` if the sample with sequence number `seq` is dropped: a
    /// SplitMix64 hash of (seed, seq) below `fraction` of the u64 range.
    pub fn drops(&self, seq: u64) -> bool {
        let mut z = self
            .seed
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(seq);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        // 53 bits, as an f64 in [0, 1).
        ((z >> 11) as f64 / (1u64 << 53) as f64) < self.fraction
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_service_fraction_and_seed() {
        let r = SampleDrop::parse("etna/obc/velocity_cmd:0.1:7").unwrap();
        assert_eq!(r.topic, Topic::velocity_cmd);
        assert_eq!(r.fraction, 0.1);
        assert_eq!(r.seed, 7);
        let r = SampleDrop::parse("etna/hal/platform_state:0.5").unwrap();
        assert_eq!(r.seed, DEFAULT_SEED);
    }

    #[test]
    fn refusals_name_the_wrong_part() {
        for (text, part) in [
            (
                "etna/obc/nothing:0.1",
                "`etna/obc/nothing` is not an etna service",
            ),
            ("etna/obc/velocity_cmd", "expected <service>:<fraction>"),
            ("etna/obc/velocity_cmd:ten", "fraction `ten`"),
            ("etna/obc/velocity_cmd:1.5", "not in [0, 1]"),
            ("etna/obc/velocity_cmd:NaN", "not in [0, 1]"),
            ("etna/obc/velocity_cmd:0.1:-1", "seed `-1`"),
            ("etna/obc/velocity_cmd:0.1:1:2", "unexpected `:2`"),
        ] {
            let e = SampleDrop::parse(text).unwrap_err();
            assert!(e.contains(DROP_ENV) && e.contains(part), "{text}: {e}");
        }
    }

    #[test]
    fn drops_the_fraction_deterministically() {
        let r = SampleDrop::parse("etna/obc/velocity_cmd:0.1:3").unwrap();
        let n = 100_000u64;
        let dropped = (0..n).filter(|&s| r.drops(s)).count() as f64;
        // Binomial: σ = √(n·0.1·0.9) ≈ 95; 5σ either side.
        assert!((dropped - 10_000.0).abs() < 475.0, "{dropped}");
        let again = (0..n).filter(|&s| r.drops(s)).count() as f64;
        assert_eq!(dropped, again);
        let other_seed = SampleDrop { seed: 4, ..r };
        assert!((0..1000).any(|s| r.drops(s) != other_seed.drops(s)));
        assert!(!(0..n).any(|s| SampleDrop { fraction: 0.0, ..r }.drops(s)));
        assert!((0..n).all(|s| SampleDrop { fraction: 1.0, ..r }.drops(s)));
    }
}
