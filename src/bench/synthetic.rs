//! Synthetic driving scenes for the agent benchmarks: a stand-in for the observation issue's
//! rasterizer with the same statistics that matter for speed and compression — a binary
//! 3 × 200 × 280 BEV at 0.25 m/px (junction map with lane-marking cut-outs, a route band, up to 31
//! rotated vehicle boxes) and 32 node slots of 10 features. Consecutive steps of an episode move
//! the vehicles a little, as real frames do.

use crate::agent::batch::HostInput;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// BEV rows of a synthetic frame (35 m ahead + 15 m behind at 0.25 m/px).
pub const HEIGHT: usize = 200;
/// BEV columns of a synthetic frame (35 m to each side at 0.25 m/px).
pub const WIDTH: usize = 280;
/// Node slots of a synthetic vehicle graph, the ego included.
pub const NODES: usize = 32;
/// Features per node, as in [`crate::obs::graph::FEATURES`].
pub const FEATURES: usize = 10;
const PLANE: usize = HEIGHT * WIDTH;

#[derive(Debug, Clone, Copy)]
struct Vehicle {
    /// Centre, px (row, column), heading rad, speed px/step.
    row: f64,
    col: f64,
    heading: f64,
    speed: f64,
}

/// One synthetic episode: a junction seen from the ego, vehicles driving through it.
pub struct Episode {
    rng: ChaCha8Rng,
    /// Offsets of the junction centre from the image centre, px.
    offset: (i64, i64),
    route_turns_left: bool,
    vehicles: Vec<Vehicle>,
}

impl Episode {
    /// A seeded episode: where the junction is, which way the route turns, 8 to 31 vehicles.
    pub fn new(seed: u64) -> Episode {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let offset = (rng.gen_range(-40..40), rng.gen_range(-30..30));
        let count = rng.gen_range(8..NODES);
        let vehicles = (0..count)
            .map(|_| Vehicle {
                row: rng.gen_range(0.0..HEIGHT as f64),
                col: rng.gen_range(0.0..WIDTH as f64),
                heading: rng.gen_range(0.0..std::f64::consts::TAU),
                speed: rng.gen_range(0.0..3.0),
            })
            .collect();
        Episode { route_turns_left: rng.gen(), rng, offset, vehicles }
    }

    /// The current frame, then one simulation step (0.1 s) forward.
    pub fn next_frame(&mut self) -> HostInput {
        let mut bev = vec![0u8; 3 * PLANE];
        self.draw_map(&mut bev[..PLANE]);
        self.draw_route(&mut bev[PLANE..2 * PLANE]);
        for v in &self.vehicles {
            draw_box(&mut bev[2 * PLANE..], v.row, v.col, v.heading, 18.0, 7.0);
        }
        let obs = HostInput { bev, nodes: self.node_features(), mask: self.mask() };
        for v in &mut self.vehicles {
            v.row += v.speed * v.heading.sin();
            v.col += v.speed * v.heading.cos();
            v.heading += self.rng.gen_range(-0.02..0.02);
        }
        obs
    }

    /// Two 14 m roads crossing; dashed centre lines cut out of the drivable area.
    fn draw_map(&self, plane: &mut [u8]) {
        let (r0, c0) = (HEIGHT as i64 / 2 + self.offset.0, WIDTH as i64 / 2 + self.offset.1);
        for r in 0..HEIGHT as i64 {
            for c in 0..WIDTH as i64 {
                let (dr, dc) = (r - r0, c - c0);
                let on_road = dr.abs() < 28 || dc.abs() < 28;
                let marking = (dc == 0 && dr.abs() >= 28 && (r / 12) % 2 == 0)
                    || (dr == 0 && dc.abs() >= 28 && (c / 12) % 2 == 0);
                plane[(r as usize) * WIDTH + c as usize] = (on_road && !marking) as u8;
            }
        }
    }

    /// A 2 m band from the ego (bottom centre) up to the junction, then left or right.
    fn draw_route(&self, plane: &mut [u8]) {
        let (r0, c0) = (HEIGHT as i64 / 2 + self.offset.0, WIDTH as i64 / 2 + self.offset.1);
        let ego_col = WIDTH as i64 / 2 + 14;
        for r in 0..HEIGHT as i64 {
            for c in 0..WIDTH as i64 {
                let up = r >= r0 && (c - ego_col).abs() <= 4;
                let across = (r - (r0 - 14)).abs() <= 4
                    && if self.route_turns_left { c <= ego_col && c >= 0 } else { c >= ego_col };
                let turn = r < r0 && r >= r0 - 14 && (c - ego_col).abs() <= 4;
                plane[(r as usize) * WIDTH + c as usize] = (up || across || turn) as u8;
                let _ = c0;
            }
        }
    }

    fn node_features(&self) -> Vec<f32> {
        let mut nodes = vec![0f32; NODES * FEATURES];
        let ego = [0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 1.8, 4.5];
        nodes[..FEATURES].copy_from_slice(&ego);
        for (k, v) in self.vehicles.iter().take(NODES - 1).enumerate() {
            let (x, y) = ((HEIGHT as f64 - v.row) * 0.25 - 15.0, (v.col - WIDTH as f64 / 2.0) * 0.25);
            let speed = v.speed * 2.5; // px/step → m/s
            let f = [x, y, x.hypot(y), v.heading, speed * v.heading.cos(), speed * v.heading.sin(), 0.0, 0.0, 1.8, 4.5];
            for (slot, value) in nodes[(k + 1) * FEATURES..][..FEATURES].iter_mut().zip(f) {
                *slot = value as f32;
            }
        }
        nodes
    }

    fn mask(&self) -> Vec<bool> {
        (0..NODES).map(|k| k <= self.vehicles.len().min(NODES - 1)).collect()
    }
}

/// The same scene at `k`× coarser resolution: a pixel is set where any of its k × k fine pixels
/// is (what a rasterizer drawing at the coarse resolution would mark, up to edge effects).
pub fn downsample(obs: &HostInput, k: usize) -> HostInput {
    if k == 1 {
        return obs.clone();
    }
    let (h, w) = (HEIGHT / k, WIDTH / k);
    let mut bev = vec![0u8; 3 * h * w];
    for plane in 0..3 {
        for r in 0..HEIGHT {
            for c in 0..WIDTH {
                let fine = obs.bev[plane * PLANE + r * WIDTH + c];
                bev[plane * h * w + (r / k).min(h - 1) * w + (c / k).min(w - 1)] |= fine;
            }
        }
    }
    HostInput { bev, nodes: obs.nodes.clone(), mask: obs.mask.clone() }
}

/// Fills a `length × width` px box centred at (row, col), rotated by `heading`.
fn draw_box(plane: &mut [u8], row: f64, col: f64, heading: f64, length: f64, width: f64) {
    let reach = (length.hypot(width) / 2.0).ceil() as i64;
    let (s, c) = heading.sin_cos();
    for r in (row as i64 - reach)..=(row as i64 + reach) {
        for k in (col as i64 - reach)..=(col as i64 + reach) {
            if r < 0 || k < 0 || r >= HEIGHT as i64 || k >= WIDTH as i64 {
                continue;
            }
            let (dr, dc) = (r as f64 - row, k as f64 - col);
            let (along, across) = (dc * c + dr * s, -dc * s + dr * c);
            if along.abs() <= length / 2.0 && across.abs() <= width / 2.0 {
                plane[r as usize * WIDTH + k as usize] = 1;
            }
        }
    }
}

/// The bit-plane replay codec for `cfg`'s BEV size (the synthetic scene has 3 binary planes).
pub fn codec_for(
    cfg: &crate::agent::nets::QNetConfig,
) -> Result<crate::agent::replay::BitplaneCodec, crate::agent::AgentError> {
    crate::agent::replay::BitplaneCodec::new(crate::agent::replay::InputShape {
        channels: 3,
        height: cfg.bev_spec.height as usize,
        width: cfg.bev_spec.width as usize,
        nodes: cfg.max_nodes as usize,
        features: cfg.nodes.features as usize,
        speed_planes: 0,
    })
}

/// The episode's next frame at `cfg`'s resolution (200 × 280 or a whole fraction of it), its
/// graph fitted to `cfg`'s node slots and features per node (extra features, such as the map
/// features, are 0: nothing on the ego's path).
pub fn frame_for(cfg: &crate::agent::nets::QNetConfig, episode: &mut Episode) -> HostInput {
    let k = (HEIGHT as i64 / cfg.bev_spec.height.max(1)).max(1) as usize;
    let frame = downsample(&episode.next_frame(), k);
    fit_graph(frame, cfg.max_nodes as usize, cfg.nodes.features as usize)
}

/// `frame` with `nodes` slots of `features` each: slots and features cut or zero-padded.
fn fit_graph(frame: HostInput, nodes: usize, features: usize) -> HostInput {
    if nodes == NODES && features == FEATURES {
        return frame;
    }
    let mut fitted = vec![0f32; nodes * features];
    let keep = features.min(FEATURES);
    for k in 0..nodes.min(NODES) {
        fitted[k * features..][..keep].copy_from_slice(&frame.nodes[k * FEATURES..][..keep]);
    }
    let mask = (0..nodes).map(|k| frame.mask.get(k).copied().unwrap_or(false)).collect();
    HostInput { bev: frame.bev, nodes: fitted, mask }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: `dqgat bench learner --config configs/general.toml` refused its own network
    /// ("nodes [128, 32, 10] … takes nodes [B, N, 23]"): the synthetic graph ignored the config's.
    #[test]
    fn a_synthetic_frame_fits_the_networks_node_slots_and_features() {
        let mut cfg = crate::agent::nets::QNetConfig::cpu(crate::agent::nets::Variant::DqGat);
        (cfg.max_nodes, cfg.nodes.features) = (48, 23);
        let frame = frame_for(&cfg, &mut Episode::new(3));
        assert_eq!((frame.nodes.len(), frame.mask.len()), (48 * 23, 48));
        let plain = downsample(&Episode::new(3).next_frame(), 1);
        assert_eq!(&frame.nodes[23..33], &plain.nodes[10..20], "the first vehicle's 10 kinematic features kept");
        assert!(frame.nodes[33..46].iter().all(|&v| v == 0.0), "its map features are 0");
        assert!(frame.mask[..plain.mask.len()] == plain.mask[..] && !frame.mask[40], "slots past 32 are empty");
        assert!(codec_for(&cfg).is_ok());
    }
}
