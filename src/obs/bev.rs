//! The semantic bird's-eye view: ego-centred and heading-up, 35 m ahead, 15 m behind and 35 m to
//! each side at 0.25 m/px (200 rows × 280 columns), one binary plane per channel. Row 0 is the far
//! front edge, column 0 the far left; the ego's centre sits at row 140, column 140.
//!
//! Static channels are sampled from the scenario's [`StaticMap`] (rendered once at 0.125 m/px) by
//! an affine warp in fixed point; vehicles are filled as rotated rectangles of their true length
//! and width each step.

use super::map::{StaticMap, DRIVABLE, MARKING, ROUTE};
use super::raster::{fill_polygon_spans, Px};
use super::scene::{EgoFrame, Scene, VehicleState};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What a BEV channel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layer {
    /// Drivable area with lane markings carved out as thin zero lines (the paper's road channel).
    DrivableMarked,
    /// Drivable area without markings.
    Drivable,
    /// Lane markings only (lane boundaries and road edges).
    Markings,
    /// The lanes of the ego's route, junction interiors included.
    Route,
    /// Every vehicle's footprint, the ego's included.
    Vehicles,
    /// The ego's footprint only.
    Ego,
    /// Every other vehicle's footprint.
    Others,
    /// DenseBEV: other vehicles' forward speed in the ego frame, 128 + 127·v/15 m/s (clipped; 0 off vehicles).
    OthersSpeedX,
    /// DenseBEV: other vehicles' leftward speed in the ego frame, coded like [`Layer::OthersSpeedX`].
    OthersSpeedY,
}

impl Layer {
    fn is_static(self) -> bool {
        matches!(self, Layer::DrivableMarked | Layer::Drivable | Layer::Markings | Layer::Route)
    }
}

/// Speed coding of the DenseBEV speed layers, m/s at full scale.
pub const SPEED_SCALE_MPS: f64 = 15.0;

/// The BEV's extent around the ego, resolution and channels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BevConfig {
    /// Extent ahead of the ego's centre, m.
    pub ahead_m: f64,
    /// Extent behind the ego's centre, m.
    pub behind_m: f64,
    /// To each side, m.
    pub half_width_m: f64,
    /// m per pixel.
    pub resolution_m: f64,
    /// One layer per channel, in order.
    pub channels: Vec<Layer>,
}

impl Default for BevConfig {
    /// The paper's BEV: 200 × 280 × 3 (road with markings, route, vehicles).
    fn default() -> Self {
        Self {
            ahead_m: 35.0,
            behind_m: 15.0,
            half_width_m: 35.0,
            resolution_m: 0.25,
            channels: vec![Layer::DrivableMarked, Layer::Route, Layer::Vehicles],
        }
    }
}

impl BevConfig {
    /// The DenseBEV baseline's input: road, route, vehicles and the two speed layers.
    pub fn dense_bev() -> Self {
        let channels =
            vec![Layer::DrivableMarked, Layer::Route, Layer::Vehicles, Layer::OthersSpeedX, Layer::OthersSpeedY];
        Self { channels, ..Self::default() }
    }

    /// Rows: (ahead + behind) / resolution (200 for the paper's BEV).
    pub fn height(&self) -> usize {
        ((self.ahead_m + self.behind_m) / self.resolution_m).round() as usize
    }

    /// Columns: 2 × half width / resolution (280 for the paper's BEV).
    pub fn width(&self) -> usize {
        (2.0 * self.half_width_m / self.resolution_m).round() as usize
    }

    /// Ego-frame point (x forward, y left) → continuous pixel coordinates (column, row).
    pub fn px(&self, p: [f64; 2]) -> Px {
        [(self.half_width_m - p[1]) / self.resolution_m, (self.ahead_m - p[0]) / self.resolution_m]
    }

    /// Whether an ego-frame point is inside the BEV.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] <= self.ahead_m && p[0] >= -self.behind_m && p[1].abs() <= self.half_width_m
    }
}

/// One BEV frame: `channels × height × width` bytes, row-major per channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bev {
    /// Number of channels (one [`Layer`] each).
    pub channels: usize,
    /// Rows per channel.
    pub height: usize,
    /// Columns per row.
    pub width: usize,
    /// The pixels: 0/1 for binary layers, a speed code for the speed layers.
    pub data: Vec<u8>,
}

impl Bev {
    /// Channel `ch`'s `height × width` pixels.
    pub fn plane(&self, ch: usize) -> &[u8] {
        &self.data[ch * self.height * self.width..(ch + 1) * self.height * self.width]
    }

    /// One pixel of channel `ch`.
    pub fn at(&self, ch: usize, row: usize, col: usize) -> u8 {
        self.data[(ch * self.height + row) * self.width + col]
    }
}

/// Renders BEVs of one scenario; shares its static map.
#[derive(Debug, Clone)]
pub struct BevRenderer {
    /// What it renders.
    pub config: BevConfig,
    map: Arc<StaticMap>,
    /// The static channels: (index, layer).
    static_channels: Vec<(usize, Layer)>,
}

impl BevRenderer {
    /// A renderer for `config` sampling the static channels from `map` (see [`super::static_map`]).
    pub fn new(config: BevConfig, map: Arc<StaticMap>) -> Self {
        let static_channels = config.channels.iter().copied().enumerate().filter(|(_, l)| l.is_static()).collect();
        Self { config, map, static_channels }
    }

    /// The scenario's static map it samples.
    pub fn map(&self) -> &Arc<StaticMap> {
        &self.map
    }

    /// A new frame of `scene`.
    pub fn render(&self, scene: &Scene) -> Bev {
        let (h, w) = (self.config.height(), self.config.width());
        let mut bev = Bev {
            channels: self.config.channels.len(),
            height: h,
            width: w,
            data: vec![0; self.config.channels.len() * h * w],
        };
        self.render_into(scene, &mut bev.data);
        bev
    }

    /// Renders `scene` into `out` (`channels × height × width`, overwritten).
    pub fn render_into(&self, scene: &Scene, out: &mut [u8]) {
        let plane = self.config.height() * self.config.width();
        // Static channels are overwritten pixel by pixel; only the others need clearing.
        for (ch, layer) in self.config.channels.iter().enumerate() {
            if !layer.is_static() {
                out[ch * plane..(ch + 1) * plane].fill(0);
            }
        }
        let frame = scene.ego_frame();
        self.sample_static(&frame, out);
        self.draw_vehicles(scene, &frame, out);
    }

    /// The affine warp: for each output row, step through the map in 16.16 fixed point, gather the
    /// map bytes of the row, then translate them into each static channel.
    fn sample_static(&self, frame: &EgoFrame, out: &mut [u8]) {
        if self.static_channels.is_empty() {
            return;
        }
        let cfg = &self.config;
        let (h, w, res) = (cfg.height(), cfg.width(), cfg.resolution_m);
        let map = &*self.map;
        let (mw, mh) = (map.grid.width as i64, map.grid.height as i64);
        // Map coordinates (in map pixels) of the centre of BEV pixel (row, col) are m0 + row·dr + col·dc.
        let to_map = |p: [f64; 2]| map.px(frame.to_world(p));
        let m0 = to_map([cfg.ahead_m - 0.5 * res, cfg.half_width_m - 0.5 * res]);
        let m_row = to_map([cfg.ahead_m - 1.5 * res, cfg.half_width_m - 0.5 * res]);
        let m_col = to_map([cfg.ahead_m - 0.5 * res, cfg.half_width_m - 1.5 * res]);
        let fix = |v: f64| (v * 65536.0).round() as i64;
        let (dr, dc) = ([fix(m_row[0] - m0[0]), fix(m_row[1] - m0[1])], [fix(m_col[0] - m0[0]), fix(m_col[1] - m0[1])]);
        let start = [fix(m0[0]), fix(m0[1])];
        let plane = h * w;
        let inside = |x: i64, y: i64| (0..mw).contains(&(x >> 16)) && (0..mh).contains(&(y >> 16));
        let mut gathered = vec![0u8; w];
        for row in 0..h {
            let (x0, y0) = (start[0] + row as i64 * dr[0], start[1] + row as i64 * dr[1]);
            let (x1, y1) = (x0 + (w as i64 - 1) * dc[0], y0 + (w as i64 - 1) * dc[1]);
            let (mut x, mut y) = (x0, y0);
            if inside(x0, y0) && inside(x1, y1) {
                // The whole row is on the map (the usual case): no bounds checks.
                for g in gathered.iter_mut() {
                    *g = map.grid.data[(y >> 16) as usize * mw as usize + (x >> 16) as usize];
                    x += dc[0];
                    y += dc[1];
                }
            } else {
                for g in gathered.iter_mut() {
                    *g = if inside(x, y) {
                        map.grid.data[(y >> 16) as usize * mw as usize + (x >> 16) as usize]
                    } else {
                        0
                    };
                    x += dc[0];
                    y += dc[1];
                }
            }
            for &(ch, layer) in &self.static_channels {
                let dst = &mut out[ch * plane + row * w..ch * plane + (row + 1) * w];
                translate_row(layer, &gathered, dst);
            }
        }
    }

    fn draw_vehicles(&self, scene: &Scene, frame: &EgoFrame, out: &mut [u8]) {
        let cfg = &self.config;
        let (h, w) = (cfg.height(), cfg.width());
        let plane = h * w;
        let mut draw = |v: &VehicleState, is_ego: bool| {
            let poly: [Px; 4] = v.corners().map(|c| cfg.px(frame.point(c)));
            let vel = frame.vector(v.velocity());
            for (ch, layer) in cfg.channels.iter().enumerate() {
                let value = match layer {
                    Layer::Vehicles => 1,
                    Layer::Ego if is_ego => 1,
                    Layer::Others if !is_ego => 1,
                    Layer::OthersSpeedX if !is_ego => speed_code(vel.x),
                    Layer::OthersSpeedY if !is_ego => speed_code(vel.y),
                    _ => continue,
                };
                fill_polygon_spans(&poly, w, h, |row, c0, c1| {
                    out[ch * plane + row * w + c0..ch * plane + row * w + c1].fill(value);
                });
            }
        };
        for v in &scene.others {
            draw(v, false);
        }
        draw(&scene.ego, true);
    }
}

/// Map bytes → one static channel's values; plain bit tests, so the loops vectorise.
fn translate_row(layer: Layer, map: &[u8], out: &mut [u8]) {
    let pairs = out.iter_mut().zip(map);
    match layer {
        Layer::DrivableMarked => pairs.for_each(|(d, g)| *d = u8::from(*g & (DRIVABLE | MARKING) == DRIVABLE)),
        Layer::Drivable => pairs.for_each(|(d, g)| *d = u8::from(*g & DRIVABLE != 0)),
        Layer::Markings => pairs.for_each(|(d, g)| *d = u8::from(*g & MARKING != 0)),
        Layer::Route => pairs.for_each(|(d, g)| *d = u8::from(*g & ROUTE != 0)),
        _ => {}
    }
}

/// 128 + 127·v/[`SPEED_SCALE_MPS`], clipped to 1..=255 (0 stays "no vehicle").
pub fn speed_code(v: f64) -> u8 {
    (128.0 + 127.0 * (v / SPEED_SCALE_MPS)).round().clamp(1.0, 255.0) as u8
}
