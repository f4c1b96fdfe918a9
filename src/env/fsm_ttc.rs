//! FSM-TTC, the paper's rule-based baseline (after Cosgun et al. 2017, with Minderhoud & Bovy's
//! time-to-collision idea): a finite-state machine — approach, wait at the stop line, creep to the
//! edge of the conflict area, go — that accepts a gap when every vehicle on a conflicting path
//! reaches the meeting point `accept_gap_s` after the ego has cleared it, or leaves it that long
//! before the ego gets there.
//!
//! What it sees: the observation's scene (positions, headings, speeds and sizes of the vehicles
//! around the ego) and, from the scenario, the lane geometry and the net's right-of-way matrix
//! ([`ConflictMap`]), as a driver knows the road. Nothing else of SUMO.

use super::Policy;
use crate::obs::conflicts::{Conflict, ConflictMap};
use crate::obs::{map_features, Observation, VehicleState};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

/// Slower than this, a vehicle stands, m/s.
const STANDING_MPS: f64 = 0.5;

/// How far ahead along its path the ego looks for vehicles in its way, m.
const LOOK_AHEAD_M: f64 = map_features::LOOK_AHEAD_M;

/// Thresholds of FSM-TTC. `accept_gap_s` and `creep` were chosen by a grid on training seeds only
/// (docs/RESULTS.md has the grid); the rest are physical or geometric settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FsmTtcConfig {
    /// Speed on free road, km/h (the largest action).
    pub cruise_kmh: f64,
    /// Speed while creeping to the edge of the conflict area, km/h.
    pub creep_kmh: f64,
    /// Creep forward from the stop line to the edge of the first conflict area while waiting for
    /// a gap. Off by default: on training seeds it raised timeouts (SUMO's drivers stop for an
    /// ego standing in the junction, and queues lock) without saving time (docs/RESULTS.md).
    pub creep: bool,
    /// A gap is accepted when each foe is this far in time from the ego at the meeting point, s.
    pub accept_gap_s: f64,
    /// Once going, the ego brakes only if a foe comes closer in time than this, s.
    pub abort_gap_s: f64,
    /// Acceleration the ego's timing assumes when it goes, m/s².
    pub go_accel: f64,
    /// Reaction time added to the ego's timing (the speed controller's lag), s.
    pub reaction_s: f64,
    /// Comfortable deceleration to stop at a line, m/s².
    pub stop_decel: f64,
    /// Deceleration the ego may use to abort a crossing, m/s².
    pub abort_decel: f64,
    /// The ego decides whether to go only this close to its stop line, m (it approaches at a speed
    /// from which it can stop there).
    pub decide_within_m: f64,
    /// Anything within the ego's half width plus this of its path is in the way, m.
    pub side_margin_m: f64,
    /// Car following: time headway, s, and standstill gap, m, to the vehicle ahead.
    pub headway_s: f64,
    /// Car following: standstill gap to the vehicle ahead, m.
    pub min_gap_m: f64,
    /// Extra length added to each end of a conflict area (where the bodies could touch), m.
    pub clearance_m: f64,
    /// Foes slower than this are timed as if moving at it (a standing car may start), m/s.
    pub min_foe_speed: f64,
    /// A vehicle is on a path when within this distance of it, m, and heading along it, degrees.
    pub match_offset_m: f64,
    /// A vehicle is on a path when heading along it within this angle, degrees (see `match_offset_m`).
    pub match_heading_deg: f64,
}

impl Default for FsmTtcConfig {
    /// The geometric thresholds are the map features' (`obs::map_features`): the network with map
    /// features sees a vehicle as FSM-TTC does.
    fn default() -> Self {
        Self {
            cruise_kmh: 40.0,
            creep_kmh: 10.0,
            creep: false,
            accept_gap_s: 1.5,
            abort_gap_s: 0.3,
            go_accel: 2.5,
            reaction_s: 0.3,
            stop_decel: 2.0,
            abort_decel: 4.0,
            decide_within_m: 12.0,
            side_margin_m: map_features::SIDE_MARGIN_M,
            headway_s: 0.8,
            min_gap_m: 2.0,
            clearance_m: map_features::CLEARANCE_M,
            min_foe_speed: map_features::MIN_FOE_SPEED,
            match_offset_m: map_features::MATCH_OFFSET_M,
            match_heading_deg: map_features::MATCH_HEADING_DEG,
        }
    }
}

/// The machine's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum State {
    /// Driving towards the stop line at a speed from which it can stop there.
    Approach,
    /// Standing (or stopping) at the stop line until a gap is accepted.
    Wait,
    /// Creeping from the stop line to the edge of the first conflict area (`creep` only).
    Creep,
    /// Crossing the junction; brakes only for a foe closer than `abort_gap_s`.
    Go,
}

/// The FSM-TTC policy: its thresholds, the conflict map of each scenario seen and the machine's state.
pub struct FsmTtc {
    /// Thresholds and physical settings.
    pub config: FsmTtcConfig,
    actions_kmh: Vec<f64>,
    maps: HashMap<String, Arc<ConflictMap>>,
    map: Option<Arc<ConflictMap>>,
    state: State,
    /// The ego's arc length along its path at the last step (projections search near it).
    s: Option<f64>,
    /// What keeps the ego from going (for traces).
    why: std::cell::RefCell<String>,
}

/// One foe's timing at one conflict.
struct FoeTiming {
    t_in: f64,
    t_out: f64,
    occupied: bool,
}

impl FsmTtc {
    /// A policy choosing among `actions_kmh` (target speeds, km/h), in state `Approach`.
    pub fn new(config: FsmTtcConfig, actions_kmh: &[f64]) -> Self {
        Self {
            config,
            actions_kmh: actions_kmh.to_vec(),
            maps: HashMap::new(),
            map: None,
            state: State::Approach,
            s: None,
            why: Default::default(),
        }
    }

    /// The machine's state after the last step.
    pub fn state(&self) -> State {
        self.state
    }

    /// Why the ego last did not go (empty when nothing held it).
    pub fn reason(&self) -> String {
        self.why.borrow().clone()
    }

    /// The largest action at or below `v` m/s (the smallest if none is).
    fn action_below(&self, v: f64) -> usize {
        let kmh = v * 3.6 + 1e-6;
        let mut best = (0, f64::NEG_INFINITY);
        let mut lowest = (0, f64::INFINITY);
        for (i, a) in self.actions_kmh.iter().copied().enumerate() {
            if a <= kmh && a > best.1 {
                best = (i, a);
            }
            if a < lowest.1 {
                lowest = (i, a);
            }
        }
        if best.1.is_finite() {
            best.0
        } else {
            lowest.0
        }
    }

    /// Time for the ego to cover `d` m from speed `v0`, accelerating to the cruise speed.
    fn ego_time(&self, d: f64, v0: f64) -> f64 {
        if d <= 0.0 {
            return 0.0;
        }
        let (a, vmax) = (self.config.go_accel, self.config.cruise_kmh / 3.6);
        let v0 = v0.min(vmax);
        let t_acc = (vmax - v0) / a;
        let d_acc = (v0 + vmax) / 2.0 * t_acc;
        let t = if d <= d_acc { (-v0 + (v0 * v0 + 2.0 * a * d).sqrt()) / a } else { t_acc + (d - d_acc) / vmax };
        t + self.config.reaction_s
    }

    /// A foe's timing at conflict `c`; `ego_inside`: the ego has crept past its stop line.
    fn timing(&self, c: &Conflict, v: &VehicleState, ego_inside: bool) -> Option<FoeTiming> {
        let cfg = &self.config;
        if v.speed < STANDING_MPS && ego_inside {
            // A foe standing still once the ego is in the junction waits for it: SUMO's drivers
            // do not enter an area the ego occupies. (One that stands in the ego's way is an
            // obstacle, not a foe.)
            return None;
        }
        let on = c.foe_on_path(v, cfg.match_offset_m, cfg.match_heading_deg.to_radians(), cfg.clearance_m)?;
        let (d_in, d_out) = (on.d_in, on.d_out);
        if !c.ego_yields {
            // The foe gives way: it matters only once it can no longer stop before the junction.
            let stop = v.speed * v.speed / (2.0 * 3.5);
            if on.s + stop < c.entry_s {
                return None;
            }
        }
        let speed = v.speed.max(cfg.min_foe_speed);
        Some(FoeTiming { t_in: d_in.max(0.0) / speed, t_out: d_out / speed, occupied: d_in <= 0.0 })
    }

    /// The distance along the ego's path to the entry of the first conflict it cannot take now
    /// with time gap `gap_s` (None: every remaining conflict is clear).
    fn first_unsafe(
        &self,
        map: &ConflictMap,
        obs: &Observation,
        s_e: f64,
        gap_s: f64,
        obstacles: &[(f64, f64)],
    ) -> Option<f64> {
        let (ego, cfg) = (&obs.scene.ego, &self.config);
        // Something standing in the junction or on the exit within a car length: no room to go.
        let room_end = map.ego.exit_s + ego.length + cfg.min_gap_m;
        let mut first: Option<f64> = obstacles
            .iter()
            .filter(|(s, v)| *v < cfg.min_foe_speed && *s > map.ego.stop_s - 1.0 && *s < room_end)
            .map(|(s, _)| s - s_e - cfg.min_gap_m)
            .reduce(f64::min);
        *self.why.borrow_mut() = match first {
            Some(d) => format!("a standing vehicle {d:.0} m ahead, in the junction or its exit"),
            None => String::new(),
        };
        for c in &map.conflicts {
            let d_in = c.ego_in - cfg.clearance_m - s_e;
            let d_out = c.ego_out + cfg.clearance_m + ego.length - s_e;
            if d_out < 0.0 || first.is_some_and(|f| f <= d_in) {
                continue;
            }
            let (t_in, t_out) = (self.ego_time(d_in, ego.speed), self.ego_time(d_out, ego.speed));
            let inside = s_e > map.ego.stop_s + 0.5;
            let clash = obs.scene.others.iter().find(|v| {
                self.timing(c, v, inside)
                    .is_some_and(|f| f.occupied || !(f.t_in >= t_out + gap_s || f.t_out + gap_s <= t_in))
            });
            if let Some(v) = clash {
                *self.why.borrow_mut() = format!("{} at the conflict area {:.0}-{:.0} m", v.id, c.ego_in, c.ego_out);
                first = Some(d_in);
            }
        }
        first
    }

    /// Vehicles whose footprint reaches into the ego's swept path ahead: the arc length of the
    /// nearest intrusion and the vehicle's speed along the path there.
    pub fn obstacles(&self, map: &ConflictMap, obs: &Observation, s_e: f64) -> Vec<(f64, f64)> {
        let ego = &obs.scene.ego;
        let half = ego.width / 2.0 + self.config.side_margin_m;
        let others: Vec<&VehicleState> = obs.scene.others.iter().collect();
        map.ego.intrusions(&others, s_e, half, LOOK_AHEAD_M).iter().map(|i| (i.s, i.speed_along)).collect()
    }

    /// The speed that keeps a safe distance to whatever is on the ego's path ahead, m/s.
    fn follow_speed(&self, obstacles: &[(f64, f64)], s_e: f64) -> f64 {
        let cfg = &self.config;
        let b = 3.0;
        let t = cfg.headway_s;
        obstacles
            .iter()
            .map(|&(s, v_l)| {
                // Largest v with gap − s0 ≥ v·T + (v² − v_l²) / 2b.
                let room = (s - s_e - cfg.min_gap_m + v_l * v_l / (2.0 * b)).max(0.0);
                b * (-t + (t * t + 2.0 * room / b).sqrt())
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn stop_speed(&self, distance: f64) -> f64 {
        (2.0 * self.config.stop_decel * (distance - 0.5).max(0.0)).sqrt()
    }

    fn decide(&mut self, map: &ConflictMap, obs: &Observation) -> f64 {
        let cfg = self.config.clone();
        let ego = &obs.scene.ego;
        let s_e = map.ego.track(ego.front, self.s);
        self.s = Some(s_e);
        let obstacles = self.obstacles(map, obs, s_e);
        let cruise = (cfg.cruise_kmh / 3.6).min(self.follow_speed(&obstacles, s_e));
        let to_line = map.ego.stop_s - s_e;
        match self.state {
            State::Go => {
                let Some(d) = self.first_unsafe(map, obs, s_e, cfg.abort_gap_s, &obstacles) else { return cruise };
                let braking = ego.speed * ego.speed / (2.0 * cfg.abort_decel);
                if braking < d - 0.5 && !self.inside_a_conflict(map, s_e + braking, ego.length) {
                    self.state = State::Wait;
                    return cruise.min(self.stop_speed(d));
                }
                cruise
            }
            _ => {
                let deciding = to_line <= cfg.decide_within_m;
                let unsafe_at = self.first_unsafe(map, obs, s_e, cfg.accept_gap_s, &obstacles);
                if deciding && unsafe_at.is_none() {
                    self.state = State::Go;
                    return cruise;
                }
                let first_conflict = map
                    .conflicts
                    .iter()
                    .filter(|c| c.ego_out + cfg.clearance_m + ego.length > s_e)
                    .map(|c| c.ego_in - cfg.clearance_m - s_e)
                    .fold(f64::INFINITY, f64::min);
                let waiting = ego.speed < 0.3 && to_line < 3.0;
                if self.state == State::Approach && waiting {
                    self.state = State::Wait;
                }
                let creeping = cfg.creep && self.state != State::Approach;
                if creeping {
                    self.state = State::Creep;
                    let edge = first_conflict.min(unsafe_at.unwrap_or(f64::INFINITY)) - 0.5;
                    return cruise.min(cfg.creep_kmh / 3.6).min(self.stop_speed(edge));
                }
                cruise.min(self.stop_speed(to_line.min(first_conflict)))
            }
        }
    }

    /// Whether a vehicle whose front stands at `s` would stand in some conflict area.
    fn inside_a_conflict(&self, map: &ConflictMap, s: f64, length: f64) -> bool {
        let c = self.config.clearance_m;
        map.conflicts.iter().any(|k| s > k.ego_in - c && s - length < k.ego_out + c)
    }
}

impl Policy for FsmTtc {
    fn name(&self) -> String {
        "fsm-ttc".into()
    }

    fn reset(&mut self, scenario: &Scenario, _seed: u64) {
        let map = self.maps.entry(scenario.name.clone()).or_insert_with(|| Arc::new(ConflictMap::new(scenario)));
        self.map = Some(map.clone());
        self.state = State::Approach;
        self.s = None;
    }

    fn explain(&self) -> String {
        let why = self.reason();
        if why.is_empty() || self.state == State::Go {
            format!("{:?}", self.state).to_lowercase()
        } else {
            format!("{}: waits for {why}", format!("{:?}", self.state).to_lowercase())
        }
    }

    fn act(&mut self, obs: &Observation) -> Result<usize, super::ActError> {
        let Some(map) = self.map.clone() else { return Ok(self.action_below(0.0)) };
        let v = self.decide(&map, obs);
        Ok(self.action_below(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obs::path::car_on as on;
    use crate::obs::{BevConfig, GraphConfig, Observer, Scene};
    use crate::scenario::Catalog;

    fn catalog() -> Catalog {
        Catalog::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
    }

    /// The action FSM-TTC takes at the T-junction's stop line (standing) with `others` around.
    fn decide_at_the_line(others: impl Fn(&ConflictMap) -> Vec<VehicleState>) -> (usize, State) {
        let cat = catalog();
        let s = cat.get("t-left").unwrap();
        let map = ConflictMap::new(s);
        let ego = on(&map.ego.line, "ego", map.ego.stop_s - 1.0, 0.0);
        let scene = Scene { time: 10.0, ego, others: others(&map) };
        let mut observer =
            Observer::new(s, BevConfig { resolution_m: 1.0, ..BevConfig::default() }, GraphConfig::default());
        let mut p = FsmTtc::new(FsmTtcConfig::default(), &[0.0, 10.0, 20.0, 30.0, 40.0]);
        p.reset(s, 1);
        let action = p.act(&observer.observe(scene)).unwrap();
        (action, p.state())
    }

    #[test]
    fn the_t_junction_has_right_of_way_conflicts_after_the_stop_line() {
        let cat = catalog();
        let map = ConflictMap::new(cat.get("t-left").unwrap());
        assert!(map.ego.stop_s > 50.0 && map.ego.exit_s > map.ego.stop_s, "{:?}", (map.ego.stop_s, map.ego.exit_s));
        assert!(map.conflicts.len() >= 3, "both major directions and the major road's left turn");
        for c in &map.conflicts {
            assert!(c.ego_yields, "the ego on the minor road yields to every foe");
            assert!(c.ego_in >= map.ego.stop_s - 2.0 && c.ego_in < c.ego_out, "{c:?}");
            assert!(c.foe_in > c.entry_s - 2.0 && c.foe_in < c.foe_out, "{c:?}");
        }
    }

    #[test]
    fn goes_on_an_empty_road_waits_for_a_near_foe_and_ignores_a_far_one() {
        let (action, state) = decide_at_the_line(|_| Vec::new());
        assert_eq!((action, state), (4, State::Go));
        // A major-road car at 50 km/h, 20 m before the conflict area: wait.
        let near = |m: &ConflictMap| {
            let c = m.conflicts.iter().find(|c| !c.merge).unwrap();
            vec![on(&c.path, "foe", c.foe_in - 20.0, 13.9)]
        };
        let (action, state) = decide_at_the_line(near);
        assert_eq!(action, 0, "{state:?}");
        assert_ne!(state, State::Go);
        // The same car 95 m away (7 s): go.
        let far = |m: &ConflictMap| {
            let c = m.conflicts.iter().find(|c| !c.merge).unwrap();
            vec![on(&c.path, "foe", c.foe_in - 95.0, 13.9)]
        };
        assert_eq!(decide_at_the_line(far), (4, State::Go));
    }

    #[test]
    fn the_shipped_config_file_holds_the_defaults() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/fsm-ttc.toml");
        let text = std::fs::read_to_string(path).unwrap();
        assert_eq!(toml::from_str::<FsmTtcConfig>(&text).unwrap(), FsmTtcConfig::default());
    }

    #[test]
    fn actions_round_down_to_the_target_speeds() {
        let p = FsmTtc::new(FsmTtcConfig::default(), &[0.0, 10.0, 20.0, 30.0, 40.0]);
        assert_eq!(p.action_below(0.0), 0);
        assert_eq!(p.action_below(19.9 / 3.6), 1);
        assert_eq!(p.action_below(20.0 / 3.6), 2);
        assert_eq!(p.action_below(100.0), 4);
        assert_eq!(p.action_below(f64::INFINITY), 4);
    }

    #[test]
    fn ego_time_accelerates_then_cruises() {
        let p = FsmTtc::new(FsmTtcConfig { reaction_s: 0.0, ..FsmTtcConfig::default() }, &[0.0, 40.0]);
        // From rest at 2.5 m/s²: 5 m in 2 s.
        assert!((p.ego_time(5.0, 0.0) - 2.0).abs() < 1e-9);
        // Already at cruise speed (40 km/h): distance / speed.
        assert!((p.ego_time(100.0, 40.0 / 3.6) - 9.0).abs() < 1e-9);
        assert_eq!(p.ego_time(-1.0, 3.0), 0.0);
    }
}
