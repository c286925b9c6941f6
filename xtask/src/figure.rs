//! A figure and how it is written: as SVG and PNG, with the bundled font.

use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::output::OutputFolder;

/// DejaVu Sans (Bitstream Vera licence, see assets/DejaVuSans-LICENSE.txt),
/// bundled so that text renders without system fonts.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled bytes are a valid TTF; a failure would only lose text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

pub(crate) type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

pub(crate) trait Figure {
    fn name(&self) -> &str;
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Writes `<name>.svg` and `<name>.png` into the folder; returns the SVG
/// text.
pub(crate) fn save(fig: &impl Figure, out: &mut OutputFolder) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| anyhow!("drawing: {e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    out.write_bytes(&format!("{}.svg", fig.name()), svg.as_bytes())?;
    let png = png_bytes(fig)?;
    out.write_bytes(&format!("{}.png", fig.name()), &png)?;
    Ok(svg)
}

/// The figure as an 8-bit RGB PNG file. Encoded with the `png` crate
/// directly, at the settings plotters' own PNG writer used (the `image`
/// crate's defaults: fast compression, adaptive filter), so the files are
/// byte for byte those it wrote, without compiling the `image` crate.
fn png_bytes(fig: &impl Figure) -> Result<Vec<u8>> {
    let (width, height) = fig.size();
    let mut pixels = vec![0_u8; 3 * width as usize * height as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        fig.draw(&root).map_err(|e| anyhow!("drawing: {e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    let mut file = Vec::new();
    let mut encoder = png::Encoder::new(&mut file, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Fast);
    encoder.set_filter(png::FilterType::Sub);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    encoder.write_header()?.write_image_data(&pixels)?;
    Ok(file)
}

/// A written figure: its name (the file stem) and its SVG text.
pub(crate) type Drawn = (String, String);

/// Writes `fig` and returns it as [`Drawn`].
pub(crate) fn drawn(fig: &impl Figure, out: &mut OutputFolder) -> Result<Drawn> {
    Ok((fig.name().to_owned(), save(fig, out)?))
}
