//! The embedded font: registered once with plotters' `ab_glyph` font table.

use std::sync::OnceLock;

/// DejaVu Sans Book (see `assets/README.md` for its origin and licence).
static FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

/// The family name every text style in this crate uses.
pub(crate) const FAMILY: &str = "sans-serif";

/// Register the embedded font (idempotent, thread-safe). Returns an error message when the
/// font bytes are not a valid font (impossible unless the asset is corrupted).
pub(crate) fn ensure() -> Result<(), crate::VizError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "embedded font assets/DejaVuSans.ttf is not a valid font".to_string())
        })
        .clone()
        .map_err(crate::VizError::Draw)
}
