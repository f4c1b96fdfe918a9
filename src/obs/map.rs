//! The static part of the BEV, rasterised once per scenario at twice the BEV's resolution: the
//! drivable area (every lane and junction area), lane markings (lane boundaries and road edges of
//! normal edges) and the ego's route area (the lanes of its route edges and the junction interiors
//! between them). The BEV samples it with an affine warp every step.

use super::raster::{BitGrid, Px};
use crate::scenario::catalog::point_along;
use crate::scenario::net::{offset_polyline, Net, Point};
use crate::scenario::Scenario;

/// Map bit: a lane or junction area.
pub const DRIVABLE: u8 = 1;
/// Map bit: a lane marking (lane boundary or road edge).
pub const MARKING: u8 = 2;
/// Map bit: a lane of the ego's route (junction interiors included).
pub const ROUTE: u8 = 4;

/// Width of a painted lane marking, m (one BEV pixel at 0.25 m/px).
pub const MARKING_WIDTH_M: f64 = 0.25;

/// The static layers of one scenario around the ego's route.
#[derive(Debug, Clone)]
pub struct StaticMap {
    /// World coordinates of the grid's (0, 0) corner, m.
    pub origin: Point,
    /// m per map pixel.
    pub resolution: f64,
    /// Bits [`DRIVABLE`], [`MARKING`], [`ROUTE`]; row = (y − origin.y) / resolution (y up).
    pub grid: BitGrid,
}

impl StaticMap {
    /// The layers within `margin_m` of the ego's start, goal and the junctions on its route, at
    /// `resolution` m per pixel.
    pub fn build(scenario: &Scenario, resolution: f64, margin_m: f64) -> StaticMap {
        let net = &scenario.net;
        let (lo, hi) = route_bounds(scenario);
        let origin = [lo[0] - margin_m, lo[1] - margin_m];
        let width = ((hi[0] - lo[0] + 2.0 * margin_m) / resolution).ceil() as usize;
        let height = ((hi[1] - lo[1] + 2.0 * margin_m) / resolution).ceil() as usize;
        let mut map = StaticMap::from_grid(origin, resolution, BitGrid::new(width, height));
        map.paint_drivable(net);
        map.paint_markings(net);
        map.paint_route(scenario);
        map
    }

    /// A map of a grid painted elsewhere (tests, tools).
    pub fn from_grid(origin: Point, resolution: f64, grid: BitGrid) -> StaticMap {
        StaticMap { origin, resolution, grid }
    }

    /// World → map pixel coordinates.
    pub fn px(&self, p: Point) -> Px {
        [(p[0] - self.origin[0]) / self.resolution, (p[1] - self.origin[1]) / self.resolution]
    }

    /// The bits at a world point (0 outside the map).
    pub fn at(&self, p: Point) -> u8 {
        let q = self.px(p);
        if q[0] < 0.0 || q[1] < 0.0 {
            return 0;
        }
        let (c, r) = (q[0] as usize, q[1] as usize);
        if c >= self.grid.width || r >= self.grid.height {
            return 0;
        }
        self.grid.get(c, r)
    }

    fn fill_lane(&mut self, shape: &[Point], width: f64, bits: u8) {
        let line: Vec<Px> = shape.iter().map(|p| self.px(*p)).collect();
        self.grid.stroke_polyline(&line, width / self.resolution, bits);
    }

    fn paint_drivable(&mut self, net: &Net) {
        for j in net.junctions.values().filter(|j| j.shape.len() >= 3) {
            let poly: Vec<Px> = j.shape.iter().map(|p| self.px(*p)).collect();
            self.grid.fill_polygon(&poly, DRIVABLE);
        }
        for lane in net.edges.values().flat_map(|e| e.lanes.iter()) {
            self.fill_lane(&lane.shape, lane.width, DRIVABLE);
        }
    }

    /// Both boundaries of every lane of a normal edge: between neighbouring lanes and the road
    /// edges. Junction interiors carry no markings.
    fn paint_markings(&mut self, net: &Net) {
        for lane in net.normal_edges().flat_map(|e| e.lanes.iter()) {
            for side in [-0.5, 0.5] {
                let line: Vec<Px> =
                    offset_polyline(&lane.shape, side * lane.width).iter().map(|p| self.px(*p)).collect();
                self.grid.stroke_polyline(&line, MARKING_WIDTH_M / self.resolution, MARKING);
            }
        }
    }

    fn paint_route(&mut self, scenario: &Scenario) {
        let lanes: Vec<(Vec<Point>, f64)> = scenario.route_lanes().iter().map(|l| (l.shape.clone(), l.width)).collect();
        for (shape, width) in lanes {
            self.fill_lane(&shape, width, ROUTE);
        }
    }
}

/// Bounds of the ego's start, goal and every junction its route passes.
fn route_bounds(s: &Scenario) -> (Point, Point) {
    let net = &s.net;
    let start = point_along(&net.edges[&s.ego.route[0]].lanes[0].shape, s.ego.start_pos_m);
    let mut pts = vec![start, s.ego.goal_xy];
    for e in &s.ego.route[..s.ego.route.len() - 1] {
        if let Some(j) = net.junctions.get(&net.edges[e].to) {
            pts.push(j.center);
            pts.extend(j.shape.iter().copied());
        }
    }
    let lo = pts.iter().fold([f64::INFINITY; 2], |a, p| [a[0].min(p[0]), a[1].min(p[1])]);
    let hi = pts.iter().fold([f64::NEG_INFINITY; 2], |a, p| [a[0].max(p[0]), a[1].max(p[1])]);
    (lo, hi)
}
