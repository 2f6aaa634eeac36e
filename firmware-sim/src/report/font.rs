//! The font every figure uses, compiled in (DejaVu Sans, see `assets/DejaVu-LICENSE.txt`)
//! so plots need no system fontconfig.

use std::sync::Once;

use plotters::style::FontStyle;

/// The family name figures ask for.
pub const FAMILY: &str = "sans-serif";

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the font with plotters once per process; later calls do nothing.
pub fn register() {
    static ONCE: Once = Once::new();
    // The bytes are a valid TrueType file shipped with the crate; a failure would only
    // mean text is not drawn, which the PNG tests would show.
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}
