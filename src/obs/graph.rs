//! The vehicle graph: the ego first, then the other vehicles inside the BEV region (or a radius),
//! nearest first, up to a maximum, each with the paper's 10 features in the ego frame (x forward,
//! y left): `x, y, d, ψ, vx, vy, ax, ay, w, l`.
//!
//! - `x, y`: the vehicle's centre (not SUMO's front bumper); `d = |(x, y)|`; `ψ`: its heading
//!   relative to the ego's, in (−π, π].
//! - `vx, vy`: its ground velocity (speed along its heading) expressed in the ego frame.
//! - `ax, ay`: its ground acceleration in the ego frame: SUMO's longitudinal acceleration along
//!   its heading plus the centripetal part `v·ω` sideways, with the yaw rate `ω` from its heading
//!   change since the previous step this builder saw it (0 on first sight).
//! - `w, l`: width and length, m.
//!
//! With `features = "map"` each row goes on with the 13 map-relative columns of
//! [`super::map_features`] (on the ego's path, its leader, timing to the conflict area, right of way).

use super::bev::BevConfig;
use super::conflicts::ConflictMap;
use super::map_features::{self, MapFeatures, MAP_FEATURES, MAP_NAMES};
use super::scene::{Scene, VehicleState};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

/// Features per node: `x, y, d, ψ, vx, vy, ax, ay, w, l` (see the module docs).
pub const FEATURES: usize = 10;

/// Divisors that bring each raw feature to roughly [−1, 1]: positions by the BEV half-width (35 m),
/// distance by 50 m, heading by π, velocities by 15 m/s, accelerations by 5 m/s², width by 3 m,
/// length by 15 m.
pub const NORMALISATION: [f64; FEATURES] = [35.0, 35.0, 50.0, std::f64::consts::PI, 15.0, 15.0, 5.0, 5.0, 3.0, 15.0];

/// The paper's column names.
pub const NAMES: [&str; FEATURES] = ["x", "y", "d", "psi", "vx", "vy", "ax", "ay", "w", "l"];

/// Which columns each node carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GraphFeatures {
    /// The paper's 10 kinematic features.
    #[default]
    Paper,
    /// The paper's 10 and the 13 map-relative ones ([`super::map_features`]).
    Map,
}

impl GraphFeatures {
    /// Columns per node.
    pub fn count(self) -> usize {
        match self {
            GraphFeatures::Paper => FEATURES,
            GraphFeatures::Map => FEATURES + MAP_FEATURES,
        }
    }

    /// Column names, in order.
    pub fn names(self) -> Vec<&'static str> {
        let map: &[&str] = if self == GraphFeatures::Map { &MAP_NAMES } else { &[] };
        NAMES.iter().chain(map).copied().collect()
    }

    /// As configs spell it.
    pub fn label(self) -> &'static str {
        match self {
            GraphFeatures::Paper => "paper",
            GraphFeatures::Map => "map",
        }
    }
}

/// Which vehicles become nodes, and how many.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraphConfig {
    /// Nodes kept, the ego included.
    pub max_nodes: usize,
    /// Keep vehicles within this distance of the ego's centre, m; `None`: inside the BEV region.
    pub radius_m: Option<f64>,
    /// The paper's kinematic features, or those and the map-relative ones.
    pub features: GraphFeatures,
}

impl Default for GraphConfig {
    fn default() -> Self {
        Self { max_nodes: 32, radius_m: None, features: GraphFeatures::Paper }
    }
}

/// One step's graph: `max_nodes` rows (padded with zeros), a mask of the valid ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleGraph {
    /// Vehicle ids of the valid nodes, the ego first.
    pub ids: Vec<String>,
    /// Raw features of the valid nodes: the paper's 10, then the map's 13 if `features` is `Map`.
    pub raw: Vec<Vec<f64>>,
    /// Which columns the rows hold.
    pub features: GraphFeatures,
    /// Rows of the graph, valid or padding (the config's `max_nodes`).
    pub max_nodes: usize,
}

impl VehicleGraph {
    /// Normalised features, `max_nodes` rows of `features.count()`, zero rows for padding.
    pub fn normalised(&self) -> Vec<Vec<f32>> {
        let width = self.features.count();
        let mut out = vec![vec![0.0f32; width]; self.max_nodes];
        for (row, raw) in out.iter_mut().zip(&self.raw) {
            for k in 0..FEATURES {
                row[k] = (raw[k] / NORMALISATION[k]) as f32;
            }
            if let Ok(map) = <&[f64; MAP_FEATURES]>::try_from(&raw[FEATURES..]) {
                row[FEATURES..].copy_from_slice(&map_features::normalise(map));
            }
        }
        out
    }

    /// 1 for valid nodes, 0 for padding.
    pub fn mask(&self) -> Vec<f32> {
        (0..self.max_nodes).map(|i| f32::from(u8::from(i < self.raw.len()))).collect()
    }
}

/// Builds graphs step after step, remembering headings for the yaw rates.
#[derive(Debug, Clone)]
pub struct GraphBuilder {
    /// Which vehicles it keeps.
    pub config: GraphConfig,
    region: BevConfig,
    /// Vehicle id → (time, yaw) when last seen.
    last_yaw: HashMap<String, (f64, f64)>,
    /// The map-relative columns (map features only).
    map: Option<MapFeatures>,
}

impl GraphBuilder {
    /// `region` bounds the nodes when `config.radius_m` is `None`. Map features need the
    /// scenario's geometry: build those graphs with [`GraphBuilder::with_map`] (without it the
    /// graphs hold the paper's columns, and a network expecting the map's refuses them).
    pub fn new(config: GraphConfig, region: BevConfig) -> Self {
        Self { config, region, last_yaw: HashMap::new(), map: None }
    }

    /// Adds the map-relative columns against `map` (the scenario's conflict map).
    pub fn with_map(mut self, map: Arc<ConflictMap>) -> Self {
        self.map = Some(MapFeatures::new(map));
        self
    }

    /// Forgets every vehicle (call at an episode's start).
    pub fn reset(&mut self) {
        self.last_yaw.clear();
        if let Some(m) = &mut self.map {
            m.reset();
        }
    }

    /// The graph of `scene`: the ego, then the others in the region nearest first, up to `max_nodes`;
    /// updates the headings remembered for the yaw rates.
    pub fn build(&mut self, scene: &Scene) -> VehicleGraph {
        let frame = scene.ego_frame();
        let mut candidates: Vec<(f64, &VehicleState, [f64; 2])> = scene
            .others
            .iter()
            .map(|v| {
                let p = frame.point(v.centre());
                (p[0].hypot(p[1]), v, p)
            })
            .filter(|(d, _, p)| match self.config.radius_m {
                Some(r) => *d <= r,
                None => self.region.contains(*p),
            })
            .collect();
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.id.cmp(&b.1.id)));
        candidates.truncate(self.config.max_nodes.saturating_sub(1));
        let mut ids = vec![scene.ego.id.clone()];
        let mut raw = vec![self.features(scene, &scene.ego, [0.0, 0.0]).to_vec()];
        for (_, v, p) in &candidates {
            raw.push(self.features(scene, v, *p).to_vec());
            ids.push(v.id.clone());
        }
        let mut features = GraphFeatures::Paper;
        if let Some(map) = self.map.as_mut().filter(|_| self.config.features == GraphFeatures::Map) {
            let others: Vec<&VehicleState> = candidates.iter().map(|(_, v, _)| *v).collect();
            for (row, extra) in raw.iter_mut().zip(map.rows(scene, &others)) {
                row.extend_from_slice(&extra);
            }
            features = GraphFeatures::Map;
        }
        let seen: Vec<(String, f64)> =
            std::iter::once(&scene.ego).chain(&scene.others).map(|v| (v.id.clone(), v.yaw())).collect();
        self.last_yaw.retain(|id, _| seen.iter().any(|(s, _)| s == id));
        for (id, yaw) in seen {
            self.last_yaw.insert(id, (scene.time, yaw));
        }
        VehicleGraph { ids, raw, features, max_nodes: self.config.max_nodes }
    }

    fn features(&self, scene: &Scene, v: &VehicleState, p: [f64; 2]) -> [f64; FEATURES] {
        let frame = scene.ego_frame();
        let yaw = v.yaw();
        let omega = match self.last_yaw.get(&v.id) {
            Some((t, y)) if scene.time > *t => {
                let d = yaw - y;
                d.sin().atan2(d.cos()) / (scene.time - t)
            }
            _ => 0.0,
        };
        let (s, c) = yaw.sin_cos();
        let heading = nalgebra::Vector2::new(c, s);
        let left = nalgebra::Vector2::new(-s, c);
        let vel = frame.vector(v.velocity());
        let acc = frame.vector(heading * v.accel + left * (v.speed * omega));
        [p[0], p[1], p[0].hypot(p[1]), frame.relative_yaw(yaw), vel.x, vel.y, acc.x, acc.y, v.width, v.length]
    }
}
