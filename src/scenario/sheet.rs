//! A contact sheet of a catalog (`dqgat nets draw --sheet`): every scenario as a thumbnail, drawn as
//! [`super::draw::draw_scenario`] draws it ([`super::draw::draw_in`]), in a grid on one PNG, each
//! labelled with its name, set and description. From the parsed nets alone (no SUMO runs), and at
//! most [`MAX_SIDE_PX`] on a side however large the catalog: tiles shrink to fit, down to
//! [`MIN_TILE_PX`], and what still does not fit is left out (the report says how many).

use super::draw::draw_in;
use super::{Scenario, ScenarioError};
use image::ImageEncoder;
use plotters::prelude::*;
use std::path::Path;

/// The longest side a sheet may have, px.
pub const MAX_SIDE_PX: u32 = 8000;
/// The smallest tile (`--tile`), px: smaller, the labels are unreadable.
pub const MIN_TILE_PX: u32 = 64;
/// Default tile width, px.
pub const DEFAULT_TILE_PX: u32 = 320;
/// Default columns at most (`ceil(sqrt(n))` below that).
pub const DEFAULT_MAX_COLUMNS: usize = 8;
/// Space between tiles and around the sheet, px.
const GAP_PX: u32 = 4;
const LABEL_BG: RGBColor = RGBColor(250, 250, 248);
const DESCRIPTION_LINES: usize = 2;

/// How the sheet is laid out: its grid, its tiles and its size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Tiles per row.
    pub columns: usize,
    /// Rows of tiles.
    pub rows: usize,
    /// Scenarios on the sheet (the first ones of the catalog): all of them unless they did not fit.
    pub tiles: usize,
    /// Width of a tile and height of its picture (square), px.
    pub tile_px: u32,
    /// Height of the label strip under each picture, px.
    pub label_px: u32,
    /// The whole sheet, px.
    pub size: (u32, u32),
}

/// The label's font sizes for a tile of `tile` px: the name's and the description's, px.
fn font_px(tile: u32) -> (u32, u32) {
    ((tile / 16).clamp(10, 22), (tile / 24).clamp(9, 15))
}

/// The label strip's height for a tile of `tile` px: the name, then the description's lines.
fn label_px(tile: u32) -> u32 {
    let (name, description) = font_px(tile);
    4 + name + 4 + DESCRIPTION_LINES as u32 * (description + 3) + 2
}

/// Why `--columns` or `--tile` cannot be used, in one line.
pub fn check_options(columns: Option<usize>, tile_px: u32) -> Result<(), String> {
    if columns == Some(0) {
        return Err("--columns must be at least 1".into());
    }
    if tile_px < MIN_TILE_PX {
        return Err(format!("--tile must be at least {MIN_TILE_PX} px (got {tile_px})"));
    }
    Ok(())
}

impl Layout {
    /// The layout of `n` scenarios in `columns` (default `ceil(sqrt(n))`, at most
    /// [`DEFAULT_MAX_COLUMNS`]) of `tile_px` tiles, which shrink until the sheet is within
    /// [`MAX_SIDE_PX`] a side; at [`MIN_TILE_PX`] columns and then rows beyond that are dropped.
    pub fn new(n: usize, columns: Option<usize>, tile_px: u32) -> Result<Layout, String> {
        check_options(columns, tile_px)?;
        if n == 0 {
            return Err("no scenarios to draw".into());
        }
        let fit_columns = ((MAX_SIDE_PX - GAP_PX) / (MIN_TILE_PX + GAP_PX)) as usize;
        let default = ((n as f64).sqrt().ceil() as usize).min(DEFAULT_MAX_COLUMNS);
        let columns = columns.unwrap_or(default).min(n).min(fit_columns);
        let rows = n.div_ceil(columns);
        let side = |count: usize, cell: u32| count as u32 * (cell + GAP_PX) + GAP_PX;
        let mut tile = tile_px.min((MAX_SIDE_PX - GAP_PX) / columns as u32 - GAP_PX);
        while tile > MIN_TILE_PX && side(rows, tile + label_px(tile)) > MAX_SIDE_PX {
            tile -= 1;
        }
        let cell_h = tile + label_px(tile);
        let rows = rows.min(((MAX_SIDE_PX - GAP_PX) / (cell_h + GAP_PX)) as usize);
        Ok(Layout {
            columns,
            rows,
            tiles: n.min(rows * columns),
            tile_px: tile,
            label_px: label_px(tile),
            size: (side(columns, tile), side(rows, cell_h)),
        })
    }

    /// The top-left corner of tile `i`'s cell, px.
    pub fn origin(&self, i: usize) -> (u32, u32) {
        let (col, row) = ((i % self.columns) as u32, (i / self.columns) as u32);
        (GAP_PX + col * (self.tile_px + GAP_PX), GAP_PX + row * (self.tile_px + self.label_px + GAP_PX))
    }
}

/// Draws `scenarios` (in order) as a contact sheet to `out`, a PNG written atomically
/// ([`crate::atomic`]), each tile framed as `window` frames [`super::draw::draw_scenario`]'s
/// pictures; returns the layout, which says how many fitted.
pub fn draw_sheet(
    scenarios: &[Scenario],
    out: &Path,
    window: Option<f64>,
    columns: Option<usize>,
    tile_px: u32,
) -> Result<Layout, ScenarioError> {
    let invalid = |message: String| ScenarioError::Invalid { path: out.to_path_buf(), message };
    let layout = Layout::new(scenarios.len(), columns, tile_px).map_err(invalid)?;
    crate::plot::ensure_font().map_err(|e| invalid(e.to_string()))?;
    let rgb = render(&scenarios[..layout.tiles], window, &layout).map_err(|m| invalid(format!("cannot draw: {m}")))?;
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&rgb, layout.size.0, layout.size.1, image::ExtendedColorType::Rgb8)
        .map_err(|e| invalid(format!("cannot encode: {e}")))?;
    crate::atomic::write(out, &png).map_err(|e| ScenarioError::io(out, e))?;
    Ok(layout)
}

/// The sheet's RGB pixels: the rows of tiles drawn on all cores, each band of the sheet by one thread.
fn render(scenarios: &[Scenario], window: Option<f64>, layout: &Layout) -> Result<Vec<u8>, String> {
    let (width, height) = (layout.size.0 as usize, layout.size.1 as usize);
    let mut rgb = vec![255u8; width * height * 3]; // white between the tiles
    let band = (layout.tile_px + layout.label_px + GAP_PX) as usize * width * 3;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(layout.rows);
    let mut work: Vec<Vec<(usize, &mut [u8])>> = (0..threads).map(|_| Vec::new()).collect();
    // The sheet's top gap, then one band (a row of cells and the gap below it) per row.
    for (row, rows) in rgb[GAP_PX as usize * width * 3..].chunks_mut(band).take(layout.rows).enumerate() {
        work[row % threads].push((row, rows));
    }
    std::thread::scope(|scope| {
        let handles: Vec<_> = work
            .into_iter()
            .map(|bands| {
                scope.spawn(move || -> Result<(), String> {
                    let mut tile = Tile::new(layout);
                    for (row, pixels) in bands {
                        let first = row * layout.columns;
                        for (i, s) in scenarios.iter().enumerate().skip(first).take(layout.columns) {
                            tile.draw(s, window)?;
                            tile.copy_into(pixels, width, layout.origin(i).0 as usize);
                        }
                    }
                    Ok(())
                })
            })
            .collect();
        handles.into_iter().try_for_each(|h| h.join().map_err(|_| "a drawing thread panicked".to_string())?)
    })?;
    Ok(rgb)
}

/// One tile's pixels, reused for every tile a thread draws.
struct Tile {
    size: (u32, u32),
    tile_px: u32,
    rgb: Vec<u8>,
}

impl Tile {
    fn new(layout: &Layout) -> Tile {
        let size = (layout.tile_px, layout.tile_px + layout.label_px);
        Tile { size, tile_px: layout.tile_px, rgb: vec![0; size.0 as usize * size.1 as usize * 3] }
    }

    /// `scenario`'s picture on top and its label below.
    fn draw(&mut self, scenario: &Scenario, window: Option<f64>) -> Result<(), String> {
        let tile = self.tile_px;
        let root = BitMapBackend::with_buffer(&mut self.rgb, self.size).into_drawing_area();
        let err = |e: DrawingAreaErrorKind<_>| format!("{}: {e}", scenario.name);
        let (picture, label) = root.split_vertically(tile);
        draw_in(scenario, window, &picture).map_err(err)?;
        // After the picture, so that roads reaching past its lower edge are covered.
        label.fill(&LABEL_BG).map_err(err)?;
        let (name_px, description_px) = font_px(tile);
        let width = tile.saturating_sub(8);
        let name_font = ("sans-serif", name_px as f64).into_font().color(&BLACK);
        let name = format!("{}  ·  {}", scenario.name, scenario.set);
        let name = fit_line(&name, width, |t| label.estimate_text_size(t, &name_font).map_or(0, |s| s.0));
        label.draw_text(&name, &name_font, (4, 4)).map_err(err)?;
        let font = ("sans-serif", description_px as f64).into_font().color(&RGBColor(70, 70, 70));
        let lines = wrap(&scenario.description, DESCRIPTION_LINES, width, |t| {
            label.estimate_text_size(t, &font).map_or(0, |s| s.0)
        });
        for (k, line) in lines.iter().enumerate() {
            let y = 4 + name_px + 4 + k as u32 * (description_px + 3);
            label.draw_text(line, &font, (4, y as i32)).map_err(err)?;
        }
        root.present().map_err(err)
    }

    /// Copies the tile into `band` (rows of the sheet, `sheet_width` px wide) at column `x`.
    fn copy_into(&self, band: &mut [u8], sheet_width: usize, x: usize) {
        let row_bytes = self.size.0 as usize * 3;
        for (y, src) in self.rgb.chunks(row_bytes).enumerate() {
            let at = (y * sheet_width + x) * 3;
            band[at..at + row_bytes].copy_from_slice(src);
        }
    }
}

/// `text` as it fits in `width` px (by `measure`): whole, or cut with an ellipsis.
fn fit_line(text: &str, width: u32, measure: impl Fn(&str) -> u32) -> String {
    if measure(text) <= width {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    // The longest prefix that fits with the ellipsis, by bisection on the character count.
    let (mut lo, mut hi) = (0, chars.len());
    while lo < hi {
        let mid = (lo + hi).div_ceil(2);
        let candidate: String = chars[..mid].iter().collect::<String>().trim_end().to_string() + "…";
        if measure(&candidate) <= width {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    chars[..lo].iter().collect::<String>().trim_end().to_string() + "…"
}

/// `text` broken at spaces into at most `lines` lines of `width` px; the last cut with an ellipsis
/// if the text goes on.
fn wrap(text: &str, lines: usize, width: u32, measure: impl Fn(&str) -> u32) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut words = text.split_whitespace().peekable();
    while out.len() < lines && words.peek().is_some() {
        let mut line = String::new();
        while let Some(word) = words.peek() {
            let longer = if line.is_empty() { word.to_string() } else { format!("{line} {word}") };
            if !line.is_empty() && measure(&longer) > width {
                break;
            }
            line = longer;
            words.next();
        }
        out.push(line);
    }
    let rest: Vec<&str> = words.collect();
    if let Some(last) = out.last_mut().filter(|_| !rest.is_empty()) {
        *last = format!("{last} {}", rest.join(" "));
    }
    // A line may still be too wide: the last with the rest of the text, or a single long word.
    out.into_iter().map(|line| fit_line(&line, width, &measure)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Catalog;

    #[test]
    fn layout_defaults_caps_and_bounds() {
        let l = Layout::new(6, None, 320).unwrap();
        assert_eq!((l.columns, l.rows, l.tiles, l.tile_px), (3, 2, 6, 320), "ceil(sqrt(6)) columns");
        let l = Layout::new(240, None, 320).unwrap();
        assert_eq!((l.columns, l.rows, l.tiles), (8, 30, 240), "at most 8 columns by default");
        assert!(l.tile_px < 320 && l.size.0 <= MAX_SIDE_PX && l.size.1 <= MAX_SIDE_PX, "{l:?}");
        let l = Layout::new(5000, Some(8), 320).unwrap();
        assert_eq!(l.tile_px, MIN_TILE_PX);
        assert!(l.tiles < 5000 && l.tiles == l.rows * 8 && l.size.1 <= MAX_SIDE_PX, "{l:?}");
        let l = Layout::new(1000, Some(1000), 320).unwrap();
        assert!(l.size.0 <= MAX_SIDE_PX && l.columns < 1000, "{l:?}");
        assert_eq!(Layout::new(3, Some(8), 100).unwrap().columns, 3, "no empty columns");
        assert!(Layout::new(6, Some(0), 320).is_err());
        assert!(Layout::new(6, None, 63).is_err());
        assert!(Layout::new(0, None, 320).is_err());
    }

    #[test]
    fn wrap_breaks_at_spaces_and_cuts_the_last_line() {
        let measure = |t: &str| 10 * t.chars().count() as u32;
        assert_eq!(wrap("aa bb cc", 2, 50, measure), ["aa bb", "cc"]);
        assert_eq!(wrap("aa bb cc dd ee", 2, 50, measure), ["aa bb", "cc d…"]);
        assert_eq!(wrap("abcdefgh", 2, 50, measure), ["abcd…"]);
        assert_eq!(fit_line("short", 50, measure), "short");
    }

    #[test]
    fn sheet_of_the_built_in_catalog() {
        let cat = Catalog::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap();
        assert_eq!(cat.scenarios.len(), 6);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("sheet.png");
        let (columns, tile) = (4, 200);
        let layout = draw_sheet(&cat.scenarios, &out, Some(80.0), Some(columns), tile).unwrap();
        let label = label_px(tile);
        let expected = (4 * (tile + GAP_PX) + GAP_PX, 2 * (tile + label + GAP_PX) + GAP_PX);
        assert_eq!((layout.tiles, layout.rows, layout.size), (6, 2, expected));
        let img = image::open(&out).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), expected);
        let RGBColor(r, g, b) = crate::scenario::draw::BACKGROUND;
        let bg = [r, g, b];
        for i in 0..6 {
            let (x0, y0) = layout.origin(i);
            let (mut ground, mut drawn) = (0, 0);
            for y in y0..y0 + tile {
                for x in x0..x0 + tile {
                    match img.get_pixel(x, y).0 == bg {
                        true => ground += 1,
                        false => drawn += 1,
                    }
                }
            }
            assert!(ground > 0 && drawn > (tile * tile / 50) as usize, "tile {i}: {drawn} drawn px, {ground} ground");
            let route = (y0..y0 + tile)
                .flat_map(|y| (x0..x0 + tile).map(move |x| (x, y)))
                .filter(|&(x, y)| matches!(img.get_pixel(x, y).0, [r, g, b] if b > 150 && r < 120 && g < 160))
                .count();
            assert!(route > 20, "tile {i} shows the ego route ({route} blue px)");
            let text = (y0 + tile..y0 + tile + label)
                .flat_map(|y| (x0..x0 + tile).map(move |x| (x, y)))
                .filter(|&(x, y)| img.get_pixel(x, y).0[0] < 128)
                .count();
            assert!(text > 50, "tile {i} is labelled ({text} dark px)");
        }
        // The cells of the second row past the last tile stay empty.
        let (x0, y0) = layout.origin(7);
        assert_eq!(img.get_pixel(x0 + tile / 2, y0 + tile / 2).0, [255, 255, 255]);
    }
}
