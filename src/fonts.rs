//! The one font every figure draws its text with (plotters' `sans-serif`): DejaVu Sans,
//! embedded at compile time so that a plot reads the same on a headless robot computer without
//! fontconfig as on a desktop. The analysis plots, the map pictures, the experiment figures and
//! the soak plot all register it here.

use std::sync::Once;

use plotters::style::FontStyle;

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as `sans-serif` (once per process).
pub fn register_plot_font() {
    REGISTER.call_once(|| {
        // The font is a known-good file embedded at compile time; a failure would only lose
        // text, so it is logged rather than propagated.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            tracing::error!("embedded DejaVuSans.ttf was rejected by plotters: plots lack text");
        }
    });
}
