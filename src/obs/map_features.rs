//! Map-relative graph features (`[observation.graph] features = "map"`): per vehicle, the facts
//! FSM-TTC decides from — whether it is in the ego's way or leads it, where it stands relative to
//! its conflict area with the ego's route, who has the right of way — computed from the scenario's
//! [`ConflictMap`] and the step's [`Scene`] exactly as FSM-TTC computes them (the same projections,
//! thresholds and matching), so a network sees what the rule that carries over to unseen junctions
//! sees. Both backends deliver the same `Scene`, so both give the same features.
//!
//! The 13 columns appended to the paper's 10, in order ([`MAP_NAMES`]); a vehicle that is on no
//! path the ego meets has zeros:
//! - `on_path`: its footprint reaches into the ego's swept path within [`LOOK_AHEAD_M`] ahead;
//! - `leader`: the nearest `on_path` vehicle;
//! - `gap`: when `on_path`, the distance along the ego's path from the ego's front to it, m;
//! - `matched`: it drives on a foe movement whose conflict area with the ego is still ahead of both;
//! - `foe_d_conflict`, `foe_t_conflict`: its front's distance to that area's entry (less the
//!   clearance), m, and the time to get there at its speed (at least [`MIN_FOE_SPEED`]), s;
//! - `ego_d_conflict`: the ego front's distance to the same area, m;
//! - `ego_yields`, `foe_yields`: the net's right of way at that conflict;
//! - `speed_limit`: its lane's limit (on the path it was matched to), m/s;
//! - the ego's row only: `ego_d_stop` (to its stop line; negative past it), `ego_d_first_conflict`
//!   (to the next conflict area it has not left; [`FAR_M`] when none is left), `ego_inside` (between
//!   its stop line and the junction's exit). The ego's `speed_limit` is its own lane's.

use super::conflicts::{limit_at, Conflict, ConflictMap};
use super::scene::{Scene, VehicleState};
use std::sync::Arc;

/// Map features per node (appended to the paper's 10).
pub const MAP_FEATURES: usize = 13;

/// Column names, in order.
pub const MAP_NAMES: [&str; MAP_FEATURES] = [
    "on_path",
    "leader",
    "gap",
    "matched",
    "foe_d_conflict",
    "foe_t_conflict",
    "ego_d_conflict",
    "ego_yields",
    "foe_yields",
    "speed_limit",
    "ego_d_stop",
    "ego_d_first_conflict",
    "ego_inside",
];

/// Divisors to roughly [−1, 1]: distances by 50 m, times by 10 s, speed limits by 20 m/s; the
/// normalised values are clipped to [−2, 2].
pub const MAP_NORMALISATION: [f64; MAP_FEATURES] =
    [1.0, 1.0, 50.0, 1.0, 50.0, 10.0, 50.0, 1.0, 1.0, 20.0, 50.0, 50.0, 1.0];

/// How far ahead along its path the ego looks for vehicles in its way, m (FSM-TTC's too).
pub const LOOK_AHEAD_M: f64 = 80.0;
/// A vehicle is on a path within this distance of it, m (FSM-TTC's default `match_offset_m`).
pub const MATCH_OFFSET_M: f64 = 1.8;
/// ... and heading along it within this angle, degrees (FSM-TTC's default `match_heading_deg`).
pub const MATCH_HEADING_DEG: f64 = 40.0;
/// Extra length at each end of a conflict area, m (FSM-TTC's default `clearance_m`).
pub const CLEARANCE_M: f64 = 0.5;
/// Anything within the ego's half width plus this of its path is in its way, m (FSM-TTC's default).
pub const SIDE_MARGIN_M: f64 = 0.3;
/// Foes are timed as if moving at least this fast, m/s (FSM-TTC's default `min_foe_speed`).
pub const MIN_FOE_SPEED: f64 = 1.0;
/// `ego_d_first_conflict` when no conflict area is left ahead, m (clips to the normalised maximum).
pub const FAR_M: f64 = 100.0;

/// Computes the map features step after step, following the ego along its path.
#[derive(Debug, Clone)]
pub struct MapFeatures {
    map: Arc<ConflictMap>,
    /// The ego's arc length at the last step (projections search near it).
    s: Option<f64>,
}

/// One vehicle's match to a foe movement.
struct Match<'m> {
    conflict: &'m Conflict,
    s: f64,
    d_in: f64,
    t_in: f64,
}

impl MapFeatures {
    /// Features against one scenario's conflict map.
    pub fn new(map: Arc<ConflictMap>) -> Self {
        Self { map, s: None }
    }

    /// Forgets where the ego was (call at an episode's start).
    pub fn reset(&mut self) {
        self.s = None;
    }

    /// The rows of the ego (first) and of `others`, in their order; moves the ego along its path.
    pub fn rows(&mut self, scene: &Scene, others: &[&VehicleState]) -> Vec<[f64; MAP_FEATURES]> {
        let map = Arc::clone(&self.map);
        let ego = &scene.ego;
        let s_e = map.ego.track(ego.front, self.s);
        self.s = Some(s_e);
        let half = ego.width / 2.0 + SIDE_MARGIN_M;
        let intrusions = map.ego.intrusions(others, s_e, half, LOOK_AHEAD_M);
        let leader = intrusions.iter().min_by(|a, b| a.s.total_cmp(&b.s)).map(|i| i.index);
        let ahead: Vec<&Conflict> =
            map.conflicts.iter().filter(|c| c.ego_out + CLEARANCE_M + ego.length > s_e).collect();
        let mut rows = vec![self.ego_row(s_e, ego, &ahead)];
        for (k, v) in others.iter().enumerate() {
            let mut row = [0.0; MAP_FEATURES];
            if let Some(i) = intrusions.iter().find(|i| i.index == k) {
                row[0] = 1.0;
                row[1] = f64::from(u8::from(leader == Some(k)));
                row[2] = i.s - s_e;
                row[9] = limit_at(&map.ego.limits, i.s);
            }
            if let Some(m) = best_match(&ahead, v) {
                row[3] = 1.0;
                row[4] = m.d_in;
                row[5] = m.t_in;
                row[6] = m.conflict.ego_in - CLEARANCE_M - s_e;
                row[7] = f64::from(u8::from(m.conflict.ego_yields));
                row[8] = f64::from(u8::from(!m.conflict.ego_yields));
                row[9] = limit_at(&m.conflict.limits, m.s);
            }
            rows.push(row);
        }
        rows
    }

    fn ego_row(&self, s_e: f64, ego: &VehicleState, ahead: &[&Conflict]) -> [f64; MAP_FEATURES] {
        let path = &self.map.ego;
        let mut row = [0.0; MAP_FEATURES];
        row[9] = limit_at(&path.limits, s_e);
        row[10] = path.stop_s - s_e;
        row[11] = ahead.iter().map(|c| (c.ego_in - CLEARANCE_M - s_e).max(0.0)).fold(FAR_M, f64::min);
        row[12] = f64::from(u8::from(s_e > path.stop_s && s_e - ego.length < path.exit_s));
        row
    }
}

/// The foe movement `v` drives on whose conflict area it reaches first (it has not left it yet).
fn best_match<'m>(ahead: &[&'m Conflict], v: &VehicleState) -> Option<Match<'m>> {
    let mut best: Option<Match<'m>> = None;
    for c in ahead {
        let Some(on) = c.foe_on_path(v, MATCH_OFFSET_M, MATCH_HEADING_DEG.to_radians(), CLEARANCE_M) else {
            continue;
        };
        let d_in = on.d_in.max(0.0);
        let t_in = d_in / v.speed.max(MIN_FOE_SPEED);
        if best.as_ref().is_none_or(|b| (t_in, d_in) < (b.t_in, b.d_in)) {
            best = Some(Match { conflict: c, s: on.s, d_in, t_in });
        }
    }
    best
}

/// A map row normalised and clipped to [−2, 2].
pub fn normalise(row: &[f64; MAP_FEATURES]) -> [f32; MAP_FEATURES] {
    let mut out = [0f32; MAP_FEATURES];
    for k in 0..MAP_FEATURES {
        out[k] = (row[k] / MAP_NORMALISATION[k]).clamp(-2.0, 2.0) as f32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obs::path::car_on as on;
    use crate::obs::{BevConfig, GraphConfig, GraphFeatures, Observer};
    use crate::scenario::Catalog;

    fn catalog() -> Catalog {
        Catalog::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
    }

    /// The map columns of the graph an observer with map features builds of `scene` on `name`,
    /// by vehicle id (the ego's under "ego").
    fn columns(name: &str, scene: impl Fn(&ConflictMap) -> Scene) -> (ConflictMap, Vec<(String, Vec<f64>)>) {
        let cat = catalog();
        let s = cat.get(name).unwrap();
        let map = ConflictMap::new(s);
        let graph = GraphConfig { max_nodes: 16, radius_m: Some(100.0), features: GraphFeatures::Map };
        let mut observer = Observer::new(s, BevConfig { resolution_m: 1.0, ..BevConfig::default() }, graph);
        let g = observer.observe(scene(&map)).graph;
        assert_eq!(g.features, GraphFeatures::Map);
        assert!(g.raw.iter().all(|r| r.len() == 23) && g.normalised().iter().all(|r| r.len() == 23));
        let rows = g.ids.iter().cloned().zip(g.raw.iter().map(|r| r[10..].to_vec())).collect();
        (map, rows)
    }

    fn col(rows: &[(String, Vec<f64>)], id: &str, name: &str) -> f64 {
        let k = MAP_NAMES.iter().position(|n| *n == name).unwrap();
        rows.iter().find(|(i, _)| i == id).unwrap_or_else(|| panic!("{id} is no node")).1[k]
    }

    #[test]
    fn a_leader_on_the_egos_lane_is_on_its_path_and_leads_it() {
        let (map, rows) = columns("t-left", |m| {
            let ego = on(&m.ego.line, "ego", m.ego.stop_s - 40.0, 8.0);
            let near = on(&m.ego.line, "near", m.ego.stop_s - 25.0, 5.0);
            let far = on(&m.ego.line, "far", m.ego.stop_s - 10.0, 0.0);
            Scene { time: 5.0, ego, others: vec![far, near] }
        });
        assert_eq!((col(&rows, "near", "on_path"), col(&rows, "near", "leader")), (1.0, 1.0));
        assert_eq!((col(&rows, "far", "on_path"), col(&rows, "far", "leader")), (1.0, 0.0));
        // The gap runs from the ego's front to the leader's rear: 15 m less its length.
        assert!((col(&rows, "near", "gap") - (15.0 - 4.6)).abs() < 0.3, "{rows:?}");
        assert_eq!(col(&rows, "near", "matched"), 0.0, "a car on the ego's own lane is no foe");
        assert!((col(&rows, "ego", "ego_d_stop") - 40.0).abs() < 0.1);
        let first = map.conflicts.iter().map(|c| c.ego_in).fold(f64::INFINITY, f64::min);
        assert!(
            (col(&rows, "ego", "ego_d_first_conflict") - (first - CLEARANCE_M - (map.ego.stop_s - 40.0))).abs() < 0.1
        );
        assert_eq!(col(&rows, "ego", "ego_inside"), 0.0);
        assert!(col(&rows, "ego", "speed_limit") > 5.0, "the ego's lane has a limit: {rows:?}");
    }

    #[test]
    fn a_major_road_car_the_ego_must_yield_to_is_timed_to_its_conflict_area() {
        let (map, rows) = columns("t-left", |m| {
            let c = m.conflicts.iter().find(|c| !c.merge).unwrap();
            let ego = on(&m.ego.line, "ego", m.ego.stop_s - 1.0, 0.0);
            Scene { time: 5.0, ego, others: vec![on(&c.path, "foe", c.foe_in - 20.0, 10.0)] }
        });
        let c = map.conflicts.iter().find(|c| !c.merge).unwrap();
        assert_eq!(col(&rows, "foe", "matched"), 1.0);
        assert_eq!((col(&rows, "foe", "ego_yields"), col(&rows, "foe", "foe_yields")), (1.0, 0.0));
        // 20 m to the area less the clearance, at 10 m/s.
        assert!((col(&rows, "foe", "foe_d_conflict") - (20.0 - CLEARANCE_M)).abs() < 0.2, "{rows:?}");
        assert!((col(&rows, "foe", "foe_t_conflict") - (20.0 - CLEARANCE_M) / 10.0).abs() < 0.02, "{rows:?}");
        let ego_d = col(&rows, "foe", "ego_d_conflict");
        assert!((0.0..15.0).contains(&ego_d), "the ego stands just before the area: {ego_d}");
        assert!(ego_d <= c.ego_in - map.ego.stop_s + 1.0 + 0.5);
        assert_eq!(col(&rows, "foe", "on_path"), 0.0, "crossing traffic 20 m away is not in the ego's lane");
    }

    #[test]
    fn a_car_that_must_yield_to_the_ego_says_so() {
        // Somewhere among the canonical junctions the ego has the right of way over some movement.
        let cat = catalog();
        let (name, conflict) = cat
            .scenarios
            .iter()
            .find_map(|s| {
                let m = ConflictMap::new(s);
                m.conflicts.iter().position(|c| !c.ego_yields && !c.merge).map(|k| (s.name.clone(), k))
            })
            .expect("a canonical junction where a foe yields to the ego");
        let (_, rows) = columns(&name, |m| {
            let c = &m.conflicts[conflict];
            let ego = on(&m.ego.line, "ego", c.ego_in - 15.0, 8.0);
            // Close enough to its junction that it can no longer stop before it (as FSM-TTC counts it).
            Scene { time: 5.0, ego, others: vec![on(&c.path, "foe", c.foe_in - 6.0, 8.0)] }
        });
        assert_eq!(col(&rows, "foe", "matched"), 1.0, "{name}: {rows:?}");
        assert_eq!((col(&rows, "foe", "ego_yields"), col(&rows, "foe", "foe_yields")), (0.0, 1.0), "{name}");
        assert!((col(&rows, "foe", "ego_d_conflict") - (15.0 - CLEARANCE_M)).abs() < 0.2, "{rows:?}");
    }

    #[test]
    fn paper_features_keep_their_ten_columns() {
        let cat = catalog();
        let s = cat.get("t-left").unwrap();
        let map = ConflictMap::new(s);
        let scene = Scene { time: 1.0, ego: on(&map.ego.line, "ego", 20.0, 5.0), others: Vec::new() };
        let mut observer =
            Observer::new(s, BevConfig { resolution_m: 1.0, ..BevConfig::default() }, GraphConfig::default());
        let g = observer.observe(scene).graph;
        assert_eq!((g.features, g.raw[0].len(), g.normalised()[0].len()), (GraphFeatures::Paper, 10, 10));
    }

    #[test]
    fn normalised_map_columns_are_clipped() {
        let mut row = [0.0; MAP_FEATURES];
        row[2] = 500.0;
        row[10] = -500.0;
        row[5] = 3.0;
        let n = normalise(&row);
        assert_eq!((n[2], n[10], n[5]), (2.0, -2.0, 0.3));
    }
}
