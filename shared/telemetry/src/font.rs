//! The bundled font, registered with plotters so that PNGs have text on a
//! machine without system fonts (plotters' ab_glyph backend has no fonts of
//! its own).

use plotters::style::{register_font, FontStyle};
use std::sync::Once;

/// DejaVu Sans (Bitstream Vera licence, see `assets/LICENSE-DejaVuSans.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Family name to use in text styles.
pub const FAMILY: &str = "sans-serif";

/// Registers the bundled font under the generic family names; idempotent.
pub fn ensure_registered() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for family in [FAMILY, "serif", "monospace"] {
            for style in [FontStyle::Normal, FontStyle::Bold] {
                // The font is compiled in and the plot tests render with it:
                // a parse failure here means a broken asset, caught by them.
                if register_font(family, style, DEJAVU_SANS).is_err() {
                    panic!("bundled assets/DejaVuSans.ttf does not parse");
                }
            }
        }
    });
}
