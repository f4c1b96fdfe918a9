//! What an environment observes, declared by the environment: the BEV it renders (region,
//! resolution, one rasterizer layer per channel) and the vehicle graph it builds (sight, node
//! slots). A network is built *from* a spec (`agent::nets::QNetConfig::with_observation`), a
//! checkpoint's manifest records the spec its network was trained on, and evaluation configures the
//! env with that spec and checks it, as EnvPool and CleanRL have the env declare its spaces.

use super::graph::GraphFeatures;
use super::{BevConfig, GraphConfig, Layer};
use serde::{Deserialize, Serialize};

/// The observation an env produces each step: a BEV of `bev` and a graph of `graph`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationSpec {
    /// The bird's-eye view: region around the ego (m), resolution (m/px), channels.
    pub bev: BevConfig,
    /// The vehicle graph: node slots (ego included) and the radius its vehicles come from.
    pub graph: GraphConfig,
}

impl ObservationSpec {
    /// The paper's observation: 3 × 200 × 280 at 0.25 m/px (35 m ahead, 15 m behind, ±35 m), graph
    /// of 32 slots inside the BEV box.
    pub fn paper() -> ObservationSpec {
        ObservationSpec::default()
    }

    /// The paper's region at 0.5 m/px (3 × 100 × 140), for the CPU-sized network.
    pub fn cpu() -> ObservationSpec {
        ObservationSpec { bev: BevConfig { resolution_m: 0.5, ..BevConfig::default() }, graph: GraphConfig::default() }
    }

    /// The same spec with these BEV channels (e.g. DenseBEV's occupancy and velocity layers).
    pub fn with_channels(mut self, channels: Vec<Layer>) -> ObservationSpec {
        self.bev.channels = channels;
        self
    }

    /// The BEV's shape: channels, rows (along the ego's heading), columns.
    pub fn bev_shape(&self) -> [usize; 3] {
        [self.bev.channels.len(), self.bev.height(), self.bev.width()]
    }

    /// Features per graph node: the paper's 10, or 23 with the map's.
    pub fn node_features(&self) -> usize {
        self.graph.features.count()
    }

    /// Checks that the spec can be rendered and built; the error names the key and its range.
    pub fn validate(&self) -> Result<(), String> {
        let b = &self.bev;
        let finite_pos = |v: f64| v.is_finite() && v > 0.0;
        if !finite_pos(b.resolution_m) {
            return Err(format!("bev.resolution_m must be a positive distance (m/px), got {}", b.resolution_m));
        }
        if !(finite_pos(b.ahead_m + b.behind_m) && finite_pos(b.half_width_m) && b.ahead_m >= 0.0 && b.behind_m >= 0.0)
        {
            return Err(format!(
                "bev.ahead_m, behind_m ≥ 0 with a positive sum and half_width_m > 0 (m), got {}, {}, {}",
                b.ahead_m, b.behind_m, b.half_width_m
            ));
        }
        if b.height() < 1 || b.width() < 1 {
            return Err(format!("the BEV region is less than one pixel at {} m/px", b.resolution_m));
        }
        if b.channels.is_empty() {
            return Err("bev.channels must list at least one layer".into());
        }
        let g = &self.graph;
        if !(1..=64).contains(&g.max_nodes) {
            return Err(format!("graph.max_nodes must be 1 to 64 (the ego included), got {}", g.max_nodes));
        }
        if g.radius_m.is_some_and(|r| !finite_pos(r)) {
            return Err(format!("graph.radius_m must be a positive distance (m), got {:?}", g.radius_m));
        }
        Ok(())
    }

    /// One line: "3×100×140 BEV [drivable-marked, route, vehicles] at 0.5 m/px (35 m ahead, 15 m
    /// behind, ±35 m), graph of 48 slots within 100 m".
    pub fn describe(&self) -> String {
        let b = &self.bev;
        let [c, h, w] = self.bev_shape();
        let layers: Vec<String> = b.channels.iter().map(|l| layer_name(*l)).collect();
        let mut sight = match self.graph.radius_m {
            Some(r) => format!("within {r} m"),
            None => "inside the BEV box".into(),
        };
        if self.graph.features == GraphFeatures::Map {
            sight.push_str(" with map features");
        }
        format!(
            "{c}×{h}×{w} BEV [{}] at {} m/px ({} m ahead, {} m behind, ±{} m), graph of {} slots {sight}",
            layers.join(", "),
            b.resolution_m,
            b.ahead_m,
            b.behind_m,
            b.half_width_m,
            self.graph.max_nodes
        )
    }

    /// `Ok` when `env` produces exactly this spec, else one line naming both (`what` says whose
    /// spec `self` is, e.g. "the model in models/dqgat-cpu").
    pub fn check_env(&self, env: &ObservationSpec, what: &str) -> Result<(), String> {
        if env.same_as(self) {
            return Ok(());
        }
        Err(format!("the environment observes {}, {what} was trained on {}", env.describe(), self.describe()))
    }

    /// Equal up to float rounding in the distances.
    fn same_as(&self, other: &ObservationSpec) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
        let (a, b) = (&self.bev, &other.bev);
        close(a.ahead_m, b.ahead_m)
            && close(a.behind_m, b.behind_m)
            && close(a.half_width_m, b.half_width_m)
            && close(a.resolution_m, b.resolution_m)
            && a.channels == b.channels
            && self.graph.max_nodes == other.graph.max_nodes
            && self.graph.features == other.graph.features
            && match (self.graph.radius_m, other.graph.radius_m) {
                (Some(x), Some(y)) => close(x, y),
                (x, y) => x == y,
            }
    }
}

/// A layer's name as configs spell it (`drivable-marked`).
fn layer_name(layer: Layer) -> String {
    serde_json::to_value(layer).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_else(|| format!("{layer:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_presets_are_the_papers_region_at_two_resolutions() {
        assert_eq!(ObservationSpec::paper().bev_shape(), [3, 200, 280]);
        assert_eq!(ObservationSpec::cpu().bev_shape(), [3, 100, 140]);
        assert_eq!(ObservationSpec::paper().node_features(), 10);
        ObservationSpec::cpu().validate().unwrap();
        let line = ObservationSpec::cpu().describe();
        assert_eq!(
            line,
            "3×100×140 BEV [drivable-marked, route, vehicles] at 0.5 m/px (35 m ahead, 15 m behind, ±35 m), \
             graph of 32 slots inside the BEV box"
        );
    }

    #[test]
    fn a_different_env_is_refused_in_one_line_naming_both() {
        let model = ObservationSpec::cpu();
        model.check_env(&ObservationSpec::cpu(), "the model").unwrap();
        let err = model.check_env(&ObservationSpec::paper(), "the model").unwrap_err();
        assert!(err.contains("0.25 m/px") && err.contains("0.5 m/px") && !err.contains('\n'), "{err}");
        let mut far = ObservationSpec::cpu();
        far.graph.radius_m = Some(100.0);
        assert!(model.check_env(&far, "the model").unwrap_err().contains("within 100 m"));
    }

    #[test]
    fn a_checkpoint_with_map_features_refuses_an_env_with_paper_features_in_one_line() {
        let mut model = ObservationSpec::cpu();
        model.graph.features = GraphFeatures::Map;
        assert_eq!(model.node_features(), 23);
        let err = model.check_env(&ObservationSpec::cpu(), "the model in models/x").unwrap_err();
        assert!(err.contains("with map features") && err.contains("models/x") && !err.contains('\n'), "{err}");
        model.check_env(&model.clone(), "the model").unwrap();
        let parsed: ObservationSpec = toml::from_str("[graph]\nfeatures = \"map\"").unwrap();
        assert_eq!(parsed.graph.features, GraphFeatures::Map);
        assert!(toml::from_str::<ObservationSpec>("[graph]\nfeatures = \"maps\"").is_err());
        let old: ObservationSpec = serde_json::from_str(r#"{"graph": {"max_nodes": 48, "radius_m": 100.0}}"#).unwrap();
        assert_eq!(old.graph.features, GraphFeatures::Paper, "specs written before the key mean the paper's");
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        let bad = |f: fn(&mut ObservationSpec)| {
            let mut s = ObservationSpec::paper();
            f(&mut s);
            s.validate().unwrap_err()
        };
        assert!(bad(|s| s.bev.resolution_m = 0.0).contains("bev.resolution_m"));
        assert!(bad(|s| s.bev.channels.clear()).contains("bev.channels"));
        assert!(bad(|s| s.graph.max_nodes = 65).contains("graph.max_nodes"));
        assert!(bad(|s| s.graph.radius_m = Some(-1.0)).contains("graph.radius_m"));
        assert!(bad(|s| s.bev.half_width_m = f64::NAN).contains("half_width_m"));
    }
}
