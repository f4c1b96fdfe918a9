//! A plain top-down drawing of a scenario's net (PNG): lanes and junction areas in grey with lane
//! boundaries, the ego route in blue, its start (green) and goal (red). For the docs and for users
//! checking a new scenario; the observation rasterizer is separate.

use super::net::{offset_polyline, Point};
use super::{Scenario, ScenarioError};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Longest side of the picture, px.
const MAX_SIDE_PX: f64 = 900.0;
const MARGIN_M: f64 = 8.0;
/// The ground around the roads.
pub(crate) const BACKGROUND: RGBColor = RGBColor(235, 238, 230);

/// What a drawing shows, in network coordinates: the whole net, or the square of half-size
/// `window` around the scenario's junction; with a margin either way.
fn frame(scenario: &Scenario, window: Option<f64>) -> (Point, Point) {
    let net = &scenario.net;
    let center = net.junctions.get(&scenario.junction).map_or([0.0, 0.0], |j| j.center);
    let (lo, hi) = match window {
        Some(w) => ([center[0] - w, center[1] - w], [center[0] + w, center[1] + w]),
        None => net.bounds(),
    };
    ([lo[0] - MARGIN_M, lo[1] - MARGIN_M], [hi[0] + MARGIN_M, hi[1] + MARGIN_M])
}

struct View {
    lo: Point,
    hi: Point,
    scale: f64,
    height: u32,
}

impl View {
    /// The frame `lo..hi` scaled to fit `room` px; the picture's size, at most `room`.
    fn fit(lo: Point, hi: Point, room: (u32, u32)) -> (View, (u32, u32)) {
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        let scale = (f64::from(room.0) / w).min(f64::from(room.1) / h);
        let size = (((w * scale).ceil() as u32).min(room.0), ((h * scale).ceil() as u32).min(room.1));
        (View { lo, hi, scale, height: size.1 }, size)
    }

    /// Whether any corner of `q` is in the picture (or just outside it).
    fn visible(&self, q: &[Point]) -> bool {
        q.iter().any(|p| (0..2).all(|k| p[k] >= self.lo[k] - PIECE_M && p[k] <= self.hi[k] + PIECE_M))
    }

    /// Network coordinates (y up) → pixels (y down).
    fn px(&self, p: Point) -> (i32, i32) {
        let x = (p[0] - self.lo[0]) * self.scale;
        let y = self.height as f64 - (p[1] - self.lo[1]) * self.scale;
        (x.round() as i32, y.round() as i32)
    }
}

/// Longest piece a lane is cut into before drawing, m: plotters clamps vertices outside the picture
/// one by one, which would skew a polygon reaching far beyond it.
const PIECE_M: f64 = 4.0;

/// `shape` with extra vertices so that no segment is longer than [`PIECE_M`].
fn subdivide(shape: &[Point]) -> Vec<Point> {
    let mut out: Vec<Point> = shape.first().copied().into_iter().collect();
    for w in shape.windows(2) {
        let n = ((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / PIECE_M).ceil().max(1.0) as usize;
        for k in 1..=n {
            let t = k as f64 / n as f64;
            out.push([w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1])]);
        }
    }
    out
}

/// The quadrilaterals covering a lane of `width` around its centre line.
fn lane_quads(shape: &[Point], width: f64) -> Vec<[Point; 4]> {
    subdivide(shape)
        .windows(2)
        .filter_map(|w| {
            let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
            let len = dx.hypot(dy);
            (len > 1e-9).then(|| {
                let (nx, ny) = (-dy / len * width / 2.0, dx / len * width / 2.0);
                [
                    [w[0][0] + nx, w[0][1] + ny],
                    [w[1][0] + nx, w[1][1] + ny],
                    [w[1][0] - nx, w[1][1] - ny],
                    [w[0][0] - nx, w[0][1] - ny],
                ]
            })
        })
        .collect()
}

/// Draws `scenario`'s net to a PNG at `out` (written atomically, [`crate::atomic`]): the whole
/// net, or with `window` the square of that half-size (m) around the scenario's junction.
pub fn draw_scenario(scenario: &Scenario, out: &Path, window: Option<f64>) -> Result<(), ScenarioError> {
    crate::atomic::write_via(out, |tmp| draw(scenario, tmp, window)).map_err(|e| match e {
        crate::atomic::ViaError::Fill(m) => {
            ScenarioError::Invalid { path: out.to_path_buf(), message: format!("cannot draw: {m}") }
        }
        crate::atomic::ViaError::Io(e) => ScenarioError::io(out, e),
    })
}

fn draw(scenario: &Scenario, path: &Path, window: Option<f64>) -> Result<(), String> {
    let (lo, hi) = frame(scenario, window);
    let scale = MAX_SIDE_PX / (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let size = (((hi[0] - lo[0]) * scale).ceil() as u32, ((hi[1] - lo[1]) * scale).ceil() as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| e.to_string();
    draw_in(scenario, window, &root).map_err(err)?;
    root.present().map_err(err)
}

/// Draws `scenario` into `area` as [`draw_scenario`] draws it into a file (the same frame, scaled
/// to fit the area and centred on it, on the ground colour): the one drawing of a scenario that
/// the single pictures and the tiles of a contact sheet ([`super::sheet`]) share. Roads near the
/// frame's edge may reach a few pixels beyond it (the area does not clip).
pub fn draw_in<DB: DrawingBackend>(
    scenario: &Scenario,
    window: Option<f64>,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (lo, hi) = frame(scenario, window);
    let room = area.dim_in_pixel();
    let (view, size) = View::fit(lo, hi, room);
    area.fill(&BACKGROUND)?;
    let root = area.clone().shrink(((room.0 - size.0) / 2, (room.1 - size.1) / 2), size);
    let net = &scenario.net;
    let road = RGBColor(90, 90, 95).filled();
    for j in net.junctions.values().filter(|j| j.shape.len() >= 3) {
        root.draw(&Polygon::new(j.shape.iter().map(|p| view.px(*p)).collect::<Vec<_>>(), road))?;
    }
    for lane in net.edges.values().flat_map(|e| e.lanes.iter()) {
        for q in lane_quads(&lane.shape, lane.width).iter().filter(|q| view.visible(&q[..])) {
            root.draw(&Polygon::new(q.iter().map(|p| view.px(*p)).collect::<Vec<_>>(), road))?;
        }
    }
    let marking = WHITE.stroke_width(1);
    // Lane markings between neighbouring lanes of an edge (lanes are numbered from the right).
    for edge in net.normal_edges() {
        for lane in edge.lanes.iter().take(edge.lanes.len().saturating_sub(1)) {
            let line: Vec<_> = offset_polyline(&lane.shape, 0.5 * lane.width).iter().map(|p| view.px(*p)).collect();
            root.draw(&PathElement::new(line, marking))?;
        }
    }
    draw_ego(scenario, &view, &root)
}

fn draw_ego<DB: DrawingBackend>(
    scenario: &Scenario,
    view: &View,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let net = &scenario.net;
    let route_style = RGBColor(40, 110, 230).mix(0.55).filled();
    let ego = &scenario.ego;
    for lane in scenario.route_lanes() {
        for q in lane_quads(&lane.shape, lane.width * 0.5).iter().filter(|q| view.visible(&q[..])) {
            root.draw(&Polygon::new(q.iter().map(|p| view.px(*p)).collect::<Vec<_>>(), route_style))?;
        }
    }
    let first = &net.edges[&ego.route[0]].lanes[0].shape;
    let start = super::catalog::point_along(first, ego.start_pos_m);
    let radius = (2.5 * view.scale).max(4.0) as i32;
    root.draw(&Circle::new(view.px(start), radius, RGBColor(30, 170, 60).filled()))?;
    root.draw(&Circle::new(view.px(ego.goal_xy), radius, RGBColor(220, 40, 40).filled()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_quads_span_the_lane_width() {
        let q = lane_quads(&[[0.0, 0.0], [8.0, 0.0]], 3.5);
        assert_eq!(q.len(), 2, "cut into {PIECE_M} m pieces");
        assert_eq!(q[1], [[4.0, 1.75], [8.0, 1.75], [8.0, -1.75], [4.0, -1.75]]);
        assert!(lane_quads(&[[1.0, 1.0], [1.0, 1.0]], 3.0).is_empty(), "degenerate segments are skipped");
    }

    #[test]
    fn offset_moves_left_for_positive_distance() {
        let o = super::offset_polyline(&[[0.0, 0.0], [0.0, 10.0]], 2.0);
        assert_eq!(o, vec![[-2.0, 0.0], [-2.0, 10.0]]);
    }
}
