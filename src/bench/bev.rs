//! `dqgat bench bev`: frames/s of the BEV rasterizer and the vehicle graph on one core, on a
//! scenario's real static map with a seeded synthetic crowd of vehicles in view.

use crate::obs::{static_map, Bev, BevConfig, BevRenderer, GraphBuilder, GraphConfig, Scene, VehicleState};
use crate::scenario::catalog::point_along;
use crate::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Instant;

/// Timed rounds per figure (after one warm-up round); the best is reported.
const ROUNDS: usize = 5;

/// `dqgat bench bev`'s settings.
#[derive(Debug, Clone)]
pub struct BevBench {
    /// Frames per figure, split over the timed rounds.
    pub frames: usize,
    /// Vehicles placed in view around the ego.
    pub vehicles: usize,
    /// Seed of the synthetic crowd's placement.
    pub seed: u64,
}

impl Default for BevBench {
    fn default() -> Self {
        Self { frames: 20_000, vehicles: 40, seed: 1 }
    }
}

/// Frames/s of the BEV and the graph, and the static map's size and build time.
#[derive(Debug, Clone, Serialize)]
pub struct BevReport {
    /// The scenario whose static map was used.
    pub scenario: String,
    /// Frames per figure.
    pub frames: usize,
    /// Vehicles in view.
    pub vehicles: usize,
    /// Time to build the static map once, ms.
    pub map_build_ms: f64,
    /// Pixels of the static map.
    pub map_pixels: usize,
    /// Full BEV (3 channels) into a reused buffer.
    pub bev_frames_per_s: f64,
    /// Vehicle graphs (32 nodes) per second.
    pub graph_frames_per_s: f64,
    /// Vehicle graphs with the map-relative features (23 columns) per second.
    pub map_graph_frames_per_s: f64,
    /// BEV plus graph per second.
    pub both_frames_per_s: f64,
    /// The two static channels alone (the affine warp).
    pub static_frames_per_s: f64,
    /// The vehicle channel alone.
    pub vehicles_frames_per_s: f64,
    /// Share of vehicle pixels in the last frame (a sanity check that the crowd is in view).
    pub vehicle_pixel_share: f64,
}

impl BevReport {
    /// The report as a Markdown table (docs/BENCHMARKS.md's form).
    pub fn markdown(&self) -> String {
        let us = |fps: f64| 1e6 / fps;
        format!(
            "| work (one core, {} vehicles in view, `{}` map) | frames/s | µs/frame |\n|---|---:|---:|\n\
             | BEV 200×280×3 (static warp + vehicles) | {:.0} | {:.1} |\n| vehicle graph (32 nodes) | {:.0} | {:.1} |\n\
             | vehicle graph with map features (`features = \"map\"`) | {:.0} | {:.1} |\n\
             | both | {:.0} | {:.1} |\n| of the BEV: the two static channels alone | {:.0} | {:.1} |\n\
             | of the BEV: the vehicle channel alone | {:.0} | {:.1} |\n\nStatic map: {} pixels at 0.125 m/px, built once in {:.1} ms. Best of 5 rounds of {} frames each.\n",
            self.vehicles,
            self.scenario,
            self.bev_frames_per_s,
            us(self.bev_frames_per_s),
            self.graph_frames_per_s,
            us(self.graph_frames_per_s),
            self.map_graph_frames_per_s,
            us(self.map_graph_frames_per_s),
            self.both_frames_per_s,
            us(self.both_frames_per_s),
            self.static_frames_per_s,
            us(self.static_frames_per_s),
            self.vehicles_frames_per_s,
            us(self.vehicles_frames_per_s),
            self.map_pixels,
            self.map_build_ms,
            self.frames / ROUNDS
        )
    }
}

impl BevBench {
    /// Times each figure on `scenario`'s static map: the best of 5 rounds after a warm-up round.
    pub fn run(&self, scenario: &Scenario) -> BevReport {
        let cfg = BevConfig::default();
        let t = Instant::now();
        let map = static_map(scenario, &cfg);
        let map_build_ms = t.elapsed().as_secs_f64() * 1e3;
        let map_pixels = map.grid.width * map.grid.height;
        let renderer = BevRenderer::new(cfg.clone(), map);
        let scenes = self.scenes(scenario, &cfg, 64);
        let mut bev = Bev {
            channels: 3,
            height: cfg.height(),
            width: cfg.width(),
            data: vec![0; 3 * cfg.height() * cfg.width()],
        };
        // Best of five rounds after a warm-up round: the figure of an undisturbed core.
        let timed = |f: &mut dyn FnMut(&Scene)| {
            let round = (self.frames / ROUNDS).max(1);
            let mut best = f64::INFINITY;
            for r in 0..=ROUNDS {
                let t = Instant::now();
                for i in 0..round {
                    f(&scenes[i % scenes.len()]);
                }
                if r > 0 {
                    best = best.min(t.elapsed().as_secs_f64());
                }
            }
            round as f64 / best
        };
        let bev_fps = timed(&mut |s| renderer.render_into(s, &mut bev.data));
        let mut graph = GraphBuilder::new(GraphConfig::default(), cfg.clone());
        let graph_fps = timed(&mut |s| {
            std::hint::black_box(graph.build(s));
        });
        let with_map = GraphConfig { features: crate::obs::GraphFeatures::Map, ..GraphConfig::default() };
        let conflicts = std::sync::Arc::new(crate::obs::ConflictMap::new(scenario));
        let mut map_graph = GraphBuilder::new(with_map, cfg.clone()).with_map(conflicts);
        let map_graph_fps = timed(&mut |s| {
            std::hint::black_box(map_graph.build(s));
        });
        let both_fps = timed(&mut |s| {
            renderer.render_into(s, &mut bev.data);
            std::hint::black_box(graph.build(s));
        });
        let split = |channels: Vec<crate::obs::Layer>| {
            let r = BevRenderer::new(BevConfig { channels, ..cfg.clone() }, renderer.map().clone());
            let mut buf = vec![0u8; r.config.channels.len() * cfg.height() * cfg.width()];
            timed(&mut |s| r.render_into(s, &mut buf))
        };
        let static_fps = split(vec![crate::obs::Layer::DrivableMarked, crate::obs::Layer::Route]);
        let vehicles_fps = split(vec![crate::obs::Layer::Vehicles]);
        let vehicle_pixel_share = bev.plane(2).iter().filter(|v| **v != 0).count() as f64 / bev.plane(2).len() as f64;
        BevReport {
            scenario: scenario.name.clone(),
            frames: self.frames,
            vehicles: self.vehicles,
            map_build_ms,
            map_pixels,
            bev_frames_per_s: bev_fps,
            graph_frames_per_s: graph_fps,
            map_graph_frames_per_s: map_graph_fps,
            both_frames_per_s: both_fps,
            static_frames_per_s: static_fps,
            vehicles_frames_per_s: vehicles_fps,
            vehicle_pixel_share,
        }
    }

    /// `n` scenes: the ego at its start, `vehicles` others at seeded positions inside the BEV.
    fn scenes(&self, scenario: &Scenario, cfg: &BevConfig, n: usize) -> Vec<Scene> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let first = &scenario.net.edges[&scenario.ego.route[0]].lanes[0].shape;
        let front = point_along(first, scenario.ego.start_pos_m);
        let ego_angle = {
            let ahead = point_along(first, scenario.ego.start_pos_m + 1.0);
            (ahead[0] - front[0]).atan2(ahead[1] - front[1]).to_degrees()
        };
        (0..n)
            .map(|k| {
                let ego = VehicleState {
                    id: "ego".into(),
                    front,
                    angle_deg: ego_angle,
                    speed: 5.0,
                    accel: 0.5,
                    length: 4.6,
                    width: 1.9,
                };
                let frame = crate::obs::EgoFrame::of(&ego);
                let others = (0..self.vehicles)
                    .map(|i| {
                        let p = [
                            rng.gen_range(-cfg.behind_m..cfg.ahead_m),
                            rng.gen_range(-cfg.half_width_m..cfg.half_width_m),
                        ];
                        let long = rng.gen_bool(0.1);
                        VehicleState {
                            id: format!("v{i}"),
                            front: frame.to_world(p),
                            angle_deg: rng.gen_range(0.0..360.0),
                            speed: rng.gen_range(0.0..15.0),
                            accel: rng.gen_range(-3.0..2.0),
                            length: if long { 12.5 } else { 4.5 },
                            width: if long { 2.5 } else { 1.8 },
                        }
                    })
                    .collect();
                Scene { time: k as f64 * 0.1, ego, others }
            })
            .collect()
    }
}
