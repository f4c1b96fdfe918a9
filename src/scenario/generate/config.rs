//! The generator's parameter space (`configs/generator.toml`): every range a draw takes its values
//! from, with defaults, and the checks that refuse a config before anything is drawn. A range is
//! written `[min, max]` (both inclusive); weights are relative.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// `[min, max]`, both inclusive.
pub type Span = [f64; 2];
/// `[min, max]` of a count, both inclusive.
pub type Count = [u32; 2];

/// The most arms a junction may have (the 3–6).
pub const MAX_ARMS: u32 = 6;
/// The fewest arms a junction may have.
pub const MIN_ARMS: u32 = 3;
/// The most lanes per direction a road may have.
pub const MAX_LANES: u32 = 3;

/// Everything a draw depends on. Same config and seed: the same files, byte for byte.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    /// Arms of a plain junction (not a roundabout).
    pub arms: ArmsConfig,
    /// Lanes, widths and speed limits of every road.
    pub roads: RoadsConfig,
    /// How often each right-of-way rule is drawn at a plain junction (relative weights).
    pub right_of_way: RightOfWayWeights,
    /// Roundabouts.
    pub roundabout: RoundaboutConfig,
    /// The ego's task.
    pub task: TaskConfig,
    /// Background traffic per density.
    pub traffic: TrafficRanges,
    /// The `mixed` family: how often each family is drawn (relative weights).
    pub mix: BTreeMap<String, f64>,
    /// The checks every draw passes before it is written.
    pub validation: ValidationConfig,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        let mix = [("t", 1.0), ("y", 1.0), ("cross", 1.0), ("multi", 1.0), ("merge", 1.0), ("roundabout", 1.0)];
        GeneratorConfig {
            arms: ArmsConfig::default(),
            roads: RoadsConfig::default(),
            right_of_way: RightOfWayWeights::default(),
            roundabout: RoundaboutConfig::default(),
            task: TaskConfig::default(),
            traffic: TrafficRanges::default(),
            mix: mix.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
            validation: ValidationConfig::default(),
        }
    }
}

/// Arms of a plain junction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmsConfig {
    /// Arms of the `multi` family (the others have their own: t, y, merge 3; cross 4).
    pub multi: Count,
    /// The smallest angle between neighbouring arms, degrees.
    pub min_angle_deg: f64,
    /// Each arm's angle is its family's nominal one plus a uniform jitter of at most this, degrees.
    pub jitter_deg: f64,
    /// The angle between the stem of a `y` junction and the major road, degrees (90 is a T).
    pub y_stem_deg: Span,
    /// The angle at which a `merge` ramp joins the major road, degrees.
    pub merge_angle_deg: Span,
    /// Length of each approach, from its far end to the junction centre, m.
    pub length_m: Span,
}

impl Default for ArmsConfig {
    fn default() -> Self {
        ArmsConfig {
            multi: [5, 6],
            min_angle_deg: 35.0,
            jitter_deg: 12.0,
            y_stem_deg: [35.0, 65.0],
            merge_angle_deg: [35.0, 55.0],
            length_m: [80.0, 200.0],
        }
    }
}

/// Lanes, widths and speed limits, drawn per road (both directions of an arm share them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadsConfig {
    /// Lanes per direction of a major road (or of every road where no road has priority).
    pub major_lanes: Count,
    /// Lanes per direction of a minor road.
    pub minor_lanes: Count,
    /// Lane width, m.
    pub lane_width_m: Span,
    /// Speed limit, km/h.
    pub speed_kmh: Span,
}

impl Default for RoadsConfig {
    fn default() -> Self {
        RoadsConfig { major_lanes: [1, 3], minor_lanes: [1, 2], lane_width_m: [2.8, 3.75], speed_kmh: [30.0, 70.0] }
    }
}

/// Relative weights of the right-of-way rules at a plain junction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RightOfWayWeights {
    /// A straight major road through two opposite arms; the others yield.
    pub priority: f64,
    /// A major road that bends through two arms that are not opposite; the others yield.
    pub priority_bent: f64,
    /// No road has priority: yield to the vehicle from the right.
    pub right_before_left: f64,
    /// Every approach stops; first come, first served.
    pub allway_stop: f64,
}

impl Default for RightOfWayWeights {
    fn default() -> Self {
        RightOfWayWeights { priority: 0.55, priority_bent: 0.15, right_before_left: 0.15, allway_stop: 0.15 }
    }
}

/// Roundabouts: a ring of yielding entries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoundaboutConfig {
    /// Ring centre-line radius, m.
    pub radius_m: Span,
    /// Ring lanes.
    pub ring_lanes: Count,
    /// Arms.
    pub arms: Count,
    /// Ring speed limit, km/h.
    pub ring_speed_kmh: Span,
}

impl Default for RoundaboutConfig {
    fn default() -> Self {
        RoundaboutConfig { radius_m: [10.0, 40.0], ring_lanes: [1, 2], arms: [3, 6], ring_speed_kmh: [20.0, 40.0] }
    }
}

/// The ego's task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Relative weights of the ego's movement from its yielding approach (a `merge` junction's
    /// ego always merges).
    pub left: f64,
    /// Weight of going straight across.
    pub straight: f64,
    /// Weight of turning right.
    pub right: f64,
    /// The ego starts this far before its stop line, m.
    pub start_before_stop_line_m: f64,
    /// Its goal is this far along its exit road, m.
    pub goal_after_exit_m: f64,
    /// Background traffic runs this long before the ego appears, s.
    pub warmup_s: f64,
    /// The episode's time limit, s, or the route's length at this mean speed if that takes longer.
    pub time_limit_s: f64,
    /// The mean speed a time limit allows for (see `time_limit_s`), m/s.
    pub min_mean_speed_mps: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            left: 1.0,
            straight: 1.0,
            right: 1.0,
            start_before_stop_line_m: 60.0,
            goal_after_exit_m: 30.0,
            warmup_s: 60.0,
            time_limit_s: 60.0,
            min_mean_speed_mps: 3.5,
        }
    }
}

/// Demand of an approach (all its lanes), vehicles/hour, per density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Demand {
    /// Regular traffic: gaps are common.
    pub regular: Span,
    /// Dense traffic: waiting is needed.
    pub dense: Span,
}

/// Background traffic: demand per kind of approach, and the drivers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrafficRanges {
    /// Arms of a major road.
    pub major: Demand,
    /// Minor (yielding) arms, the ego's own included (scaled by 2 / minor arms above two).
    pub minor: Demand,
    /// Arms of a right-before-left junction with four arms (scaled by 4 / arms above that).
    pub right_before_left: Demand,
    /// Arms of an all-way stop with four arms (scaled by 4 / arms above that).
    pub allway_stop: Demand,
    /// Arms of a roundabout with four arms (scaled by 4 / arms above that).
    pub roundabout: Demand,
    /// Each vehicle type's share of the standard mix is multiplied by a factor from this range.
    pub type_share_factor: Span,
    /// Krauss driver imperfection `sigma` of each vehicle type.
    pub sigma: Span,
    /// Each vehicle type's mean speed factor is multiplied by a factor from this range.
    pub speed_factor_scale: Span,
}

impl Default for TrafficRanges {
    fn default() -> Self {
        let d = |r: Span, dense: Span| Demand { regular: r, dense };
        TrafficRanges {
            major: d([200.0, 330.0], [420.0, 560.0]),
            minor: d([40.0, 110.0], [90.0, 200.0]),
            right_before_left: d([70.0, 150.0], [140.0, 240.0]),
            allway_stop: d([50.0, 110.0], [100.0, 170.0]),
            roundabout: d([200.0, 330.0], [400.0, 540.0]),
            type_share_factor: [0.5, 1.5],
            sigma: [0.2, 0.6],
            speed_factor_scale: [0.92, 1.08],
        }
    }
}

/// The checks of every draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValidationConfig {
    /// Dense background traffic runs this long with no teleport and no collision, s.
    pub dense_traffic_s: f64,
    /// FSM-TTC and SUMO's driver each get this many regular-traffic episodes to succeed once.
    pub policy_tries: u32,
    /// A scenario gives up after this many rejected draws (the command fails, naming the reasons).
    pub max_draws: u32,
}

impl Default for ValidationConfig {
    fn default() -> Self {
        ValidationConfig { dense_traffic_s: 300.0, policy_tries: 3, max_draws: 40 }
    }
}

/// A generator config that cannot be used: one line naming the key and what it must be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ConfigError {
    /// The config file (or `the default config`).
    pub file: String,
    /// The key and the rule it breaks.
    pub message: String,
}

impl GeneratorConfig {
    /// Reads and checks a generator config; keys left out take their defaults.
    pub fn load(path: &Path) -> Result<GeneratorConfig, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError { file: file.clone(), message: format!("cannot read it: {e}") })?;
        let cfg: GeneratorConfig = toml::from_str(&text)
            .map_err(|e| ConfigError { file: file.clone(), message: crate::scenario::toml_message(&text, &e) })?;
        cfg.validate().map_err(|message| ConfigError { file, message })?;
        Ok(cfg)
    }

    /// Every rule a config must keep, checked before anything is drawn.
    pub fn validate(&self) -> Result<(), String> {
        let a = &self.arms;
        count("arms.multi", a.multi, MIN_ARMS, MAX_ARMS)?;
        if a.multi[0] < 5 {
            return Err(format!("key `arms.multi` = {:?}: a multi junction has 5 or 6 arms", a.multi));
        }
        span("arms.min_angle_deg", [a.min_angle_deg; 2], 10.0, 110.0)?;
        span("arms.jitter_deg", [a.jitter_deg; 2], 0.0, 45.0)?;
        span("arms.y_stem_deg", a.y_stem_deg, 20.0, 90.0)?;
        span("arms.merge_angle_deg", a.merge_angle_deg, 15.0, 80.0)?;
        span("arms.length_m", a.length_m, 80.0, 1000.0)?;
        if a.multi[1] as f64 * a.min_angle_deg > 360.0 {
            return Err(format!(
                "keys `arms.multi` and `arms.min_angle_deg`: {} arms cannot be {}° apart",
                a.multi[1], a.min_angle_deg
            ));
        }
        let r = &self.roads;
        count("roads.major_lanes", r.major_lanes, 1, MAX_LANES)?;
        count("roads.minor_lanes", r.minor_lanes, 1, MAX_LANES)?;
        span("roads.lane_width_m", r.lane_width_m, 2.5, 4.5)?;
        span("roads.speed_kmh", r.speed_kmh, 10.0, 130.0)?;
        let w = &self.right_of_way;
        weights("right_of_way", &[w.priority, w.priority_bent, w.right_before_left, w.allway_stop])?;
        let ro = &self.roundabout;
        span("roundabout.radius_m", ro.radius_m, 8.0, 100.0)?;
        count("roundabout.ring_lanes", ro.ring_lanes, 1, 2)?;
        count("roundabout.arms", ro.arms, MIN_ARMS, MAX_ARMS)?;
        span("roundabout.ring_speed_kmh", ro.ring_speed_kmh, 10.0, 60.0)?;
        let t = &self.task;
        weights("task", &[t.left, t.straight, t.right])?;
        span("task.start_before_stop_line_m", [t.start_before_stop_line_m; 2], 40.0, 150.0)?;
        span("task.goal_after_exit_m", [t.goal_after_exit_m; 2], 20.0, 60.0)?;
        span("task.warmup_s", [t.warmup_s; 2], 0.0, 600.0)?;
        span("task.time_limit_s", [t.time_limit_s; 2], 10.0, 600.0)?;
        span("task.min_mean_speed_mps", [t.min_mean_speed_mps; 2], 0.5, 20.0)?;
        if a.length_m[0] < t.start_before_stop_line_m + 20.0 {
            return Err(format!(
                "key `arms.length_m` = {:?}: the shortest approach must leave room for the ego's start {} m before \
                 its stop line (at least {} m)",
                a.length_m,
                t.start_before_stop_line_m,
                t.start_before_stop_line_m + 20.0
            ));
        }
        let tr = &self.traffic;
        for (key, d) in [
            ("major", &tr.major),
            ("minor", &tr.minor),
            ("right_before_left", &tr.right_before_left),
            ("allway_stop", &tr.allway_stop),
            ("roundabout", &tr.roundabout),
        ] {
            span(&format!("traffic.{key}.regular"), d.regular, 0.0, 2000.0)?;
            span(&format!("traffic.{key}.dense"), d.dense, 0.0, 2000.0)?;
        }
        span("traffic.type_share_factor", tr.type_share_factor, 0.0, 10.0)?;
        span("traffic.sigma", tr.sigma, 0.0, 1.0)?;
        span("traffic.speed_factor_scale", tr.speed_factor_scale, 0.5, 1.5)?;
        for (family, w) in &self.mix {
            if super::Family::parse(family).is_none_or(|f| f == super::Family::Mixed) {
                return Err(format!(
                    "key `mix.{family}`: not a family; the mix takes {}",
                    super::Family::DRAWN.map(|f| f.name()).join(", ")
                ));
            }
            if !(w.is_finite() && *w >= 0.0) {
                return Err(format!("key `mix.{family}` = {w}: a weight is a number >= 0"));
            }
        }
        if self.mix.values().sum::<f64>() <= 0.0 {
            return Err("key `mix`: at least one family needs a weight above 0".into());
        }
        let v = &self.validation;
        span("validation.dense_traffic_s", [v.dense_traffic_s; 2], 0.0, 3600.0)?;
        if v.policy_tries == 0 || v.max_draws == 0 {
            return Err("keys `validation.policy_tries` and `validation.max_draws` must be at least 1".into());
        }
        Ok(())
    }
}

fn span(key: &str, s: Span, lo: f64, hi: f64) -> Result<(), String> {
    if !(s[0].is_finite() && s[1].is_finite()) {
        return Err(format!("key `{key}` = {s:?}: not a number"));
    }
    if s[0] > s[1] {
        return Err(format!("key `{key}` = {s:?}: min {} is above max {}", s[0], s[1]));
    }
    if s[0] < lo || s[1] > hi {
        return Err(format!("key `{key}` = {s:?}: must lie within [{lo}, {hi}]"));
    }
    Ok(())
}

fn count(key: &str, c: Count, lo: u32, hi: u32) -> Result<(), String> {
    if c[0] > c[1] {
        return Err(format!("key `{key}` = {c:?}: min {} is above max {}", c[0], c[1]));
    }
    if c[0] < lo || c[1] > hi {
        return Err(format!("key `{key}` = {c:?}: must lie within [{lo}, {hi}]"));
    }
    Ok(())
}

fn weights(key: &str, w: &[f64]) -> Result<(), String> {
    if w.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(format!("key `{key}`: every weight is a number >= 0"));
    }
    if w.iter().sum::<f64>() <= 0.0 {
        return Err(format!("key `{key}`: at least one weight must be above 0"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(toml_text: &str) -> String {
        let cfg: Result<GeneratorConfig, _> = toml::from_str(toml_text);
        match cfg {
            Err(e) => e.message().to_string(),
            Ok(c) => c.validate().expect_err("the config should be refused"),
        }
    }

    #[test]
    fn the_default_config_is_valid() {
        GeneratorConfig::default().validate().unwrap();
    }

    #[test]
    fn configs_generator_toml_is_the_default_config_written_out() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/generator.toml");
        assert_eq!(GeneratorConfig::load(&path).unwrap(), GeneratorConfig::default());
    }

    #[test]
    fn the_long_box_config_changes_only_the_mix_and_the_movements() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/generator-long-box.toml");
        let long = GeneratorConfig::load(&path).unwrap();
        long.validate().unwrap();
        let (mix, task) = (long.mix.clone(), long.task.clone());
        assert_ne!(mix, GeneratorConfig::default().mix);
        assert!(task.left > task.straight && task.straight > task.right, "{task:?}");
        let defaults_elsewhere =
            GeneratorConfig { mix: GeneratorConfig::default().mix, task: GeneratorConfig::default().task, ..long };
        assert_eq!(defaults_elsewhere, GeneratorConfig::default());
    }

    #[test]
    fn bad_configs_are_refused_naming_the_key() {
        assert!(refused("[arms]\nbogus = 1\n").contains("unknown field `bogus`"));
        assert!(refused("[roads]\nspeed_kmh = [70, 30]\n").contains("roads.speed_kmh"));
        assert!(refused("[arms]\nmulti = [5, 7]\n").contains("arms.multi"));
        assert!(refused("[roundabout]\narms = [3, 7]\n").contains("roundabout.arms"));
        assert!(refused("[roundabout]\nradius_m = [-5, 20]\n").contains("roundabout.radius_m"));
        assert!(refused("[mix]\nhexagon = 1\n").contains("mix.hexagon"));
        assert!(refused("[right_of_way]\npriority = 0\npriority_bent = 0\nright_before_left = 0\nallway_stop = 0\n")
            .contains("right_of_way"));
    }
}
