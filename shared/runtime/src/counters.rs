//! Named diagnostics counters: what a node counts, by name, without heap.
//!
//! A node keeps its counters in a typed struct declared with
//! [`named_counters!`](crate::named_counters) (pub fields that tests read by
//! name); [`crate::Node::counters`] hands them to the host as a
//! [`NamedCounters`], which the diagnostics sample carries as name/value
//! pairs (`Diag::counter_names`, `Diag::counters`).

use etna_contracts::{Diag, FixedName};

/// Most counters one node can publish (the slots of [`Diag::counters`]).
pub const MAX_COUNTERS: usize = 8;

/// Up to [`MAX_COUNTERS`] name/value pairs, in the node's declaration order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NamedCounters {
    names: [&'static str; MAX_COUNTERS],
    values: [u64; MAX_COUNTERS],
    len: usize,
}

impl Default for NamedCounters {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl NamedCounters {
    /// No counter.
    pub const EMPTY: NamedCounters = NamedCounters {
        names: [""; MAX_COUNTERS],
        values: [0; MAX_COUNTERS],
        len: 0,
    };

    /// This set plus `name = value`.
    ///
    /// # Panics
    /// With more than [`MAX_COUNTERS`] counters: a declaration error of the
    /// node, found by its first test.
    pub const fn with(mut self, name: &'static str, value: u64) -> Self {
        assert!(
            self.len < MAX_COUNTERS,
            "a node publishes at most MAX_COUNTERS counters"
        );
        self.names[self.len] = name;
        self.values[self.len] = value;
        self.len += 1;
        self
    }

    /// Number of counters.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` without counters.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The counters as (name, value), in declaration order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        self.names[..self.len]
            .iter()
            .copied()
            .zip(self.values[..self.len].iter().copied())
    }

    /// The value of counter `name`, if the node has it.
    pub fn get(&self, name: &str) -> Option<u64> {
        self.iter().find(|(n, _)| *n == name).map(|(_, v)| v)
    }

    /// Writes the pairs into `d` (unused slots: empty name, 0).
    pub fn write_into(&self, d: &mut Diag) {
        d.counter_names = [FixedName::new(""); MAX_COUNTERS];
        d.counters = [0; MAX_COUNTERS];
        for (i, (name, value)) in self.iter().enumerate() {
            d.counter_names[i] = FixedName::new(name);
            d.counters[i] = value;
        }
    }

    /// The named counters a diagnostics sample carries (slots with an empty
    /// name are unused).
    pub fn of_diag(d: &Diag) -> impl Iterator<Item = (&str, u64)> + '_ {
        d.counter_names
            .iter()
            .zip(d.counters.iter())
            .filter(|(n, _)| !n.as_str().is_empty())
            .map(|(n, v)| (n.as_str(), *v))
    }
}

/// Declares a node's counter struct: `Copy` + `Default`, one pub `u64` field
/// per counter, and `named()` giving the [`NamedCounters`] the diagnostics
/// publish under the field names.
///
/// ```
/// etna_runtime::named_counters! {
///     /// Counters of the example node.
///     pub struct ExampleCounters {
///         /// Ticks without a fresh command.
///         stale_command,
///         /// Commands clipped to the limits.
///         clipped,
///     }
/// }
/// let c = ExampleCounters { stale_command: 2, clipped: 0 };
/// assert_eq!(c.named().get("stale_command"), Some(2));
/// ```
#[macro_export]
macro_rules! named_counters {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* $field:ident, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: u64, )*
        }

        impl $name {
            /// The counters by name, for the diagnostics.
            pub const fn named(&self) -> $crate::NamedCounters {
                $crate::NamedCounters::EMPTY
                    $( .with(stringify!($field), self.$field) )*
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::Sample;

    crate::named_counters! {
        /// Test counters.
        pub struct Three {
            /// a
            first,
            /// b
            second,
            /// c
            third,
        }
    }

    #[test]
    fn counters_keep_their_names_through_the_diagnostics_sample() {
        let c = Three {
            first: 1,
            second: 0,
            third: 7,
        };
        let named = c.named();
        assert_eq!(named.len(), 3);
        assert_eq!(named.get("third"), Some(7));
        assert_eq!(named.get("fourth"), None);
        let mut d = Diag::zeroed();
        d.counters = [9; MAX_COUNTERS];
        named.write_into(&mut d);
        let back: Vec<_> = NamedCounters::of_diag(&d).collect();
        assert_eq!(back, vec![("first", 1), ("second", 0), ("third", 7)]);
        assert_eq!(d.counters[3..], [0; 5]);
    }

    #[test]
    #[should_panic(expected = "at most MAX_COUNTERS")]
    fn a_ninth_counter_is_a_declaration_error() {
        let mut c = NamedCounters::EMPTY;
        for _ in 0..=MAX_COUNTERS {
            c = c.with("x", 0);
        }
    }
}
