//! What every chart shares: the font (DejaVu Sans, registered once from the system's fonts), a
//! palette, the legend, and the writer that puts a [`Figure`] on disk as SVG and PNG, each file
//! whole or not at all. plotters needs a registered font before it can write any label.

use image::ImageEncoder;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Why a figure (learning curves, `sr_ct`, a comparison of runs) was not written. Each is one line
/// naming the file and, for bad input, what to point the command at.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The folder or log is missing, unreadable, malformed or holds nothing to draw yet.
    #[error("{0}")]
    Input(String),
    /// No font to draw text with.
    #[error("{0}")]
    Font(String),
    /// plotters or the PNG encoder failed on a figure.
    #[error("cannot draw {}: {reason}", path.display())]
    Draw {
        /// The figure being drawn.
        path: PathBuf,
        /// What plotters or the encoder said.
        reason: String,
    },
    /// The figure could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The figure's file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The log readers (`telemetry::scalars::read_csv`) name the file and line in their messages.
impl From<String> for PlotError {
    fn from(message: String) -> PlotError {
        PlotError::Input(message)
    }
}

/// What drawing on a plotters backend returns.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A chart that can draw itself on any plotters backend (SVG and bitmap alike).
pub trait Figure {
    /// Draws the whole figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Writes `figure` as `dir/<stem>.svg` and `dir/<stem>.png`, both drawn in memory first and each
/// written atomically ([`crate::atomic`]), so a viewer never sees half a picture; returns their paths.
pub fn write_figure_as(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    figure: &impl Figure,
) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    let svg_path = dir.join(format!("{stem}.svg"));
    let png_path = dir.join(format!("{stem}.png"));
    let fail =
        |path: &Path, e: &dyn std::fmt::Display| PlotError::Draw { path: path.to_path_buf(), reason: e.to_string() };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        figure.draw(&root).map_err(|e| fail(&svg_path, &e))?;
        root.present().map_err(|e| fail(&svg_path, &e))?;
    }
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        figure.draw(&root).map_err(|e| fail(&png_path, &e))?;
        root.present().map_err(|e| fail(&png_path, &e))?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&rgb, size.0, size.1, image::ExtendedColorType::Rgb8)
        .map_err(|e| fail(&png_path, &e))?;

    for (path, bytes) in [(&svg_path, svg.as_bytes()), (&png_path, png.as_slice())] {
        crate::atomic::write(path, bytes).map_err(|source| PlotError::Write { path: path.to_path_buf(), source })?;
    }
    Ok(vec![svg_path, png_path])
}

/// Where Debian's `fonts-dejavu-core` (installed by `.ci/setup`) puts the font.
const FONT_PATHS: [&str; 2] =
    ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/dejavu/DejaVuSans.ttf"];

/// Registers DejaVu Sans as plotters' `sans-serif`; a readable error if it is missing.
pub fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let path = FONT_PATHS.iter().find(|p| std::path::Path::new(p).exists()).ok_or_else(|| {
            format!(
                "no DejaVu Sans font at {}: install it with `apt-get install fonts-dejavu-core` (or run .ci/setup)",
                FONT_PATHS[0]
            )
        })?;
        let bytes = std::fs::read(path).map_err(|e| format!("cannot read {path}: {e}"))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, bytes)
            .map_err(|_| format!("{path} is not a usable TrueType font"))
    })
    .clone()
    .map_err(PlotError::Font)
}

/// The legend every chart draws: labelled series on a translucent white box with a black border.
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(position)
        .draw()
}

/// Series `i`'s colour: [`PALETTE`], repeating after its last.
pub fn palette_colour(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

/// Distinct colours for series (Tableau 10).
pub const PALETTE: [(u8, u8, u8); 8] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// A white square with one red dot.
    struct Dot;

    impl Figure for Dot {
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
            root.fill(&WHITE)?;
            root.draw(&Circle::new((20, 20), 5, RED.filled()))
        }
    }

    #[test]
    fn a_figure_is_written_as_svg_and_png_and_a_missing_folder_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let paths = write_figure_as(dir.path(), "dot", (40, 40), &Dot).unwrap();
        assert_eq!(paths, [dir.path().join("dot.svg"), dir.path().join("dot.png")]);
        assert!(std::fs::read_to_string(&paths[0]).unwrap().contains("<circle"));
        let png = image::open(&paths[1]).unwrap().to_rgb8();
        assert_eq!(
            (png.dimensions(), png.get_pixel(20, 20).0, png.get_pixel(2, 2).0),
            ((40, 40), [255, 0, 0], [255; 3])
        );
        let gone = dir.path().join("gone");
        let err = write_figure_as(&gone, "dot", (40, 40), &Dot).unwrap_err();
        assert!(matches!(err, PlotError::Write { .. }) && err.to_string().contains("gone/dot.svg"), "{err}");
    }
}
