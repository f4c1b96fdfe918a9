//! The scenario catalog: every folder of the catalog directory with a `scenario.toml` is a scenario
//! named after the folder. A scenario file names its net and traffic file and describes the ego's
//! task; everything is checked against the net when the catalog loads, so later layers never see an
//! inconsistent scenario.

use super::net::{Net, Point};
use super::traffic::{check_route, Density, TrafficSpec};
use super::ScenarioError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Which evaluation set a scenario belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScenarioSet {
    /// Scenarios the agent trains on (and is evaluated on).
    Train,
    /// Scenarios kept out of training, to measure generalization.
    Unseen,
}

impl std::fmt::Display for ScenarioSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ScenarioSet::Train => "train",
            ScenarioSet::Unseen => "unseen",
        })
    }
}

/// The ego's vehicle type (a SUMO vType with id `ego`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EgoVehicle {
    /// Length, m.
    pub length_m: f64,
    /// Width, m.
    pub width_m: f64,
    /// Gap kept to the leader when stopped, m.
    pub min_gap_m: f64,
    /// Maximum acceleration, m/s².
    pub accel: f64,
    /// Comfortable deceleration, m/s².
    pub decel: f64,
    /// Physical braking limit, m/s².
    pub emergency_decel: f64,
    /// Maximum speed, m/s.
    pub max_speed: f64,
}

impl Default for EgoVehicle {
    /// A mid-size passenger car, 4.6 × 1.9 m.
    fn default() -> Self {
        Self {
            length_m: 4.6,
            width_m: 1.9,
            min_gap_m: 2.0,
            accel: 3.0,
            decel: 5.0,
            emergency_decel: 9.0,
            max_speed: 16.7,
        }
    }
}

impl EgoVehicle {
    /// The SUMO vType element for the ego (driven by the controller, so no imperfection).
    pub fn vtype_xml(&self) -> String {
        format!(
            "    <vType id=\"ego\" vClass=\"passenger\" length=\"{}\" width=\"{}\" minGap=\"{}\" accel=\"{}\" \
             decel=\"{}\" emergencyDecel=\"{}\" maxSpeed=\"{}\" sigma=\"0\" speedFactor=\"1\" color=\"1,0,0\"/>\n",
            self.length_m, self.width_m, self.min_gap_m, self.accel, self.decel, self.emergency_decel, self.max_speed
        )
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EgoFile {
    route: Vec<String>,
    /// Where the ego appears: this far before the end of the first route edge (the stop line), m.
    start_before_stop_line_m: f64,
    /// Lane index on the first edge; default: SUMO's best lane for the route.
    #[serde(default)]
    start_lane: Option<u32>,
    /// The goal: this far along the last route edge (past the last junction's exit), m.
    goal_after_exit_m: f64,
    #[serde(default)]
    vehicle: EgoVehicle,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    display: String,
    set: ScenarioSet,
    description: String,
    /// Net file, relative to the scenario file.
    net: PathBuf,
    /// Traffic file (routes/), relative to the scenario file.
    traffic: PathBuf,
    /// The junction the ego must negotiate (where it yields).
    junction: String,
    time_limit_s: f64,
    warmup_s: f64,
    ego: EgoFile,
    /// What `dqgat nets generate` drew (generated scenarios only).
    #[serde(default)]
    generated: Option<super::generate::GeneratedMeta>,
}

/// Where a generated scenario came from: its `[generated]` table's family, seed and split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Origin {
    /// The family drawn.
    pub family: super::generate::Family,
    /// The generation seed.
    pub seed: u64,
    /// Training or test junction.
    pub split: super::generate::Split,
}

/// The ego's task in a scenario, resolved against the net.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EgoTask {
    /// Edge IDs of the ego's route, from the approach to the exit.
    pub route: Vec<String>,
    /// Lane index on the first edge (0 = rightmost): the scenario's `start_lane`, else the first
    /// lane that connects to the route's second edge. The ego is inserted on it and keeps it, and
    /// the map (`obs::conflicts`) follows it: with SUMO's `best` lane, a two-lane approach put the
    /// ego on a lane the map did not follow, and the car ahead went unseen.
    pub start_lane: u32,
    /// Departure position on the first edge, m from its start.
    pub start_pos_m: f64,
    /// Where the ego appears, this far before the end of the first edge (the stop line), m.
    pub start_before_stop_line_m: f64,
    /// Goal position on the last edge, m from its start.
    pub goal_pos_m: f64,
    /// Where the goal is, this far along the last edge (past the junction's exit), m.
    pub goal_after_exit_m: f64,
    /// The goal point in network coordinates (on the last edge's first lane), m.
    pub goal_xy: Point,
    /// Distance from start to goal along the route, junction interiors included, m.
    pub route_length_m: f64,
    /// The ego's vehicle type.
    pub vehicle: EgoVehicle,
}

impl EgoTask {
    /// Whether a front bumper at `pos` m along `edge` is at or past the goal.
    pub fn reached_goal(&self, edge: &str, pos: f64) -> bool {
        self.route.last().is_some_and(|last| last == edge) && pos >= self.goal_pos_m
    }
}

/// A scenario: net, traffic and ego task, all checked. Serializable whole (an env worker gets
/// the scenario of each reset, a training run's shortened time limit included).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Scenario {
    /// The catalog name: the scenario's folder name, e.g. `t-left`.
    pub name: String,
    /// The name in tables and plots, e.g. `T-Left`.
    pub display: String,
    /// Training or unseen evaluation set.
    pub set: ScenarioSet,
    /// One line on the ego's task, e.g. "unprotected left turn from the stem of a T-junction ...".
    pub description: String,
    /// The scenario's `scenario.toml`.
    pub file: PathBuf,
    /// The SUMO net file (`*.net.xml`).
    pub net_file: PathBuf,
    /// The parsed net (shared by the scenarios on the same net).
    pub net: Arc<Net>,
    /// The background traffic per density (shared by the scenarios with the same traffic file).
    pub traffic: Arc<TrafficSpec>,
    /// ID of the junction the ego must negotiate (where it yields).
    pub junction: String,
    /// Episode time limit from the ego's appearance, s.
    pub time_limit_s: f64,
    /// How long background traffic runs before the ego appears, s.
    pub warmup_s: f64,
    /// The ego's route, start, goal and vehicle.
    pub ego: EgoTask,
    /// For a generated scenario, where it came from (`None`: written by hand).
    pub generated: Option<Origin>,
}

impl Scenario {
    /// The traffic densities the scenario runs in: regular and dense.
    pub fn densities(&self) -> &'static [Density] {
        &Density::ALL
    }

    /// The lanes of the ego's route: every lane of its edges and the junction interiors between them.
    pub fn route_lanes(&self) -> Vec<&super::net::Lane> {
        let net = &self.net;
        let route = &self.ego.route;
        let mut lanes: Vec<&super::net::Lane> = route.iter().flat_map(|e| net.edges[e].lanes.iter()).collect();
        for w in route.windows(2) {
            lanes.extend(net.interior_lanes(&w[0], &w[1]));
        }
        lanes
    }
}

/// All scenarios of a catalog directory, sorted: training set first, then by name.
#[derive(Debug, Clone)]
pub struct Catalog {
    /// The catalog directory (e.g. `sumo-nets/`).
    pub dir: PathBuf,
    /// Its scenarios: training set first, then by name.
    pub scenarios: Vec<Scenario>,
}

impl Catalog {
    /// Loads and checks every scenario folder of `dir` (one with a `scenario.toml`), with its net and traffic.
    pub fn load(dir: &Path) -> Result<Catalog, ScenarioError> {
        let entries = std::fs::read_dir(dir).map_err(|e| ScenarioError::io(dir, e))?;
        let mut folders: Vec<PathBuf> =
            entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.join("scenario.toml").is_file()).collect();
        folders.sort();
        if folders.is_empty() {
            return Err(ScenarioError::Invalid {
                path: dir.to_path_buf(),
                message: "no scenario folders (a folder with a scenario.toml) here; pass --catalog <sumo-nets dir>"
                    .into(),
            });
        }
        let mut nets: BTreeMap<PathBuf, Arc<Net>> = BTreeMap::new();
        let mut traffic: BTreeMap<PathBuf, Arc<TrafficSpec>> = BTreeMap::new();
        let mut scenarios = Vec::new();
        for folder in folders {
            scenarios.push(load_scenario(&folder, &mut nets, &mut traffic)?);
        }
        scenarios.sort_by_key(|s| (s.set != ScenarioSet::Train, s.name.clone()));
        Ok(Catalog { dir: dir.to_path_buf(), scenarios })
    }

    /// The scenario named `name`; the error lists the known names.
    pub fn get(&self, name: &str) -> Result<&Scenario, ScenarioError> {
        self.scenarios.iter().find(|s| s.name == name).ok_or_else(|| ScenarioError::Unknown {
            name: name.to_string(),
            known: self.names().join(", "),
            dir: self.dir.clone(),
        })
    }

    /// Every scenario's name, in catalog order.
    pub fn names(&self) -> Vec<&str> {
        self.scenarios.iter().map(|s| s.name.as_str()).collect()
    }
}

fn load_scenario(
    folder: &Path,
    nets: &mut BTreeMap<PathBuf, Arc<Net>>,
    traffic: &mut BTreeMap<PathBuf, Arc<TrafficSpec>>,
) -> Result<Scenario, ScenarioError> {
    let file = folder.join("scenario.toml");
    let text = std::fs::read_to_string(&file).map_err(|e| ScenarioError::io(&file, e))?;
    let raw: ScenarioFile = toml::from_str(&text).map_err(|e| ScenarioError::toml(&file, e))?;
    let invalid = |m: String| ScenarioError::Invalid { path: file.clone(), message: m };
    let net_file = normalize(&folder.join(&raw.net));
    let net = match nets.get(&net_file) {
        Some(n) => n.clone(),
        None => {
            let n = Arc::new(Net::load(&net_file)?);
            nets.insert(net_file.clone(), n.clone());
            n
        }
    };
    let traffic_file = normalize(&folder.join(&raw.traffic));
    let spec = match traffic.get(&traffic_file) {
        Some(t) => t.clone(),
        None => {
            let t = Arc::new(TrafficSpec::load(&traffic_file, &net)?);
            traffic.insert(traffic_file.clone(), t.clone());
            t
        }
    };
    match net.junctions.get(&raw.junction) {
        Some(j) if j.kind == "unregulated" => {
            return Err(invalid(format!(
                "junction `{}` is unregulated: SUMO does not detect collisions there",
                raw.junction
            )))
        }
        Some(_) => {}
        None => return Err(invalid(format!("junction `{}` is not in {}", raw.junction, net_file.display()))),
    }
    check_route_junctions(&raw.ego.route, &net).map_err(invalid)?;
    if !(raw.time_limit_s > 0.0 && raw.warmup_s >= 0.0) {
        return Err(invalid("time_limit_s must be positive and warmup_s not negative".into()));
    }
    let ego = resolve_ego(&raw.ego, &net, &raw.junction).map_err(invalid)?;
    let name = folder.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(Scenario {
        name,
        display: raw.display,
        set: raw.set,
        description: raw.description,
        file,
        net_file,
        net,
        traffic: spec,
        junction: raw.junction,
        time_limit_s: raw.time_limit_s,
        warmup_s: raw.warmup_s,
        ego,
        generated: raw.generated.map(|g| Origin { family: g.draw.family, seed: g.seed, split: g.split }),
    })
}

/// Loads one scenario folder on its own (its net and traffic unshared): `dqgat nets generate`
/// checks each draw so before it joins a catalog.
pub fn load_folder(folder: &Path) -> Result<Scenario, ScenarioError> {
    load_scenario(folder, &mut BTreeMap::new(), &mut BTreeMap::new())
}

/// Every junction the ego's route crosses must detect collisions, not only the scenario's own
/// `junction`: SUMO reports none at an unregulated one (a roundabout's ring nodes, say), so an ego
/// could drive through traffic there and the episode would count as a success.
fn check_route_junctions(route: &[String], net: &Net) -> Result<(), String> {
    for pair in route.windows(2) {
        let Some(edge) = net.edges.get(&pair[0]) else { continue }; // check_route names unknown edges
        if net.junctions.get(&edge.to).is_some_and(|j| j.kind == "unregulated") {
            return Err(format!(
                "the ego's route crosses junction `{}` (from `{}` to `{}`), which is unregulated: SUMO does not \
                 detect collisions there; give its node a type such as \"priority\" and run `dqgat nets build`",
                edge.to, pair[0], pair[1]
            ));
        }
    }
    Ok(())
}

/// Minimum distance of the ego's start before the stop line, m (the task definition).
pub const MIN_START_BEFORE_STOP_LINE_M: f64 = 40.0;
/// Minimum distance of the goal past the junction exit, m.
pub const MIN_GOAL_AFTER_EXIT_M: f64 = 20.0;

fn resolve_ego(raw: &EgoFile, net: &Net, junction: &str) -> Result<EgoTask, String> {
    check_route(&raw.route, net).map_err(|m| format!("ego route: {m}"))?;
    if raw.route.len() < 2 {
        return Err("ego route must cross a junction (at least two edges)".into());
    }
    let first = &net.edges[&raw.route[0]];
    let last = &net.edges[raw.route.last().unwrap()];
    if first.to != junction {
        return Err(format!("ego route starts on `{}`, which does not lead into junction `{junction}`", first.id));
    }
    let start_pos = first.length() - raw.start_before_stop_line_m;
    if raw.start_before_stop_line_m < MIN_START_BEFORE_STOP_LINE_M || start_pos < raw.vehicle.length_m {
        return Err(format!(
            "start_before_stop_line_m = {} must be >= {MIN_START_BEFORE_STOP_LINE_M} and leave the ego on `{}` ({:.1} m long)",
            raw.start_before_stop_line_m,
            first.id,
            first.length()
        ));
    }
    let connecting: Vec<u32> = net.driven_connections(&raw.route[0], &raw.route[1]).map(|c| c.from_lane).collect();
    let start_lane = match raw.start_lane {
        Some(lane) if lane as usize >= first.lanes.len() => {
            return Err(format!("start_lane {lane} does not exist on `{}` ({} lanes)", first.id, first.lanes.len()));
        }
        Some(lane) if !connecting.contains(&lane) => {
            return Err(format!(
                "start_lane {lane} of `{}` does not connect to `{}` (lanes that do: {connecting:?})",
                first.id, raw.route[1]
            ));
        }
        Some(lane) => lane,
        None => {
            *connecting.first().ok_or_else(|| format!("no lane of `{}` connects to `{}`", first.id, raw.route[1]))?
        }
    };
    if raw.goal_after_exit_m < MIN_GOAL_AFTER_EXIT_M || raw.goal_after_exit_m > last.length() {
        return Err(format!(
            "goal_after_exit_m = {} must be >= {MIN_GOAL_AFTER_EXIT_M} and within `{}` ({:.1} m long)",
            raw.goal_after_exit_m,
            last.id,
            last.length()
        ));
    }
    Ok(EgoTask {
        route: raw.route.clone(),
        start_lane,
        start_pos_m: start_pos,
        start_before_stop_line_m: raw.start_before_stop_line_m,
        goal_pos_m: raw.goal_after_exit_m,
        goal_after_exit_m: raw.goal_after_exit_m,
        goal_xy: point_along(&last.lanes[0].shape, raw.goal_after_exit_m),
        route_length_m: route_length(net, &raw.route, raw.start_before_stop_line_m, raw.goal_after_exit_m),
        vehicle: raw.vehicle.clone(),
    })
}

/// Start-to-goal distance: the rest of the first edge, the middle edges, the junction interiors
/// (the internal lanes of the connections used) and the goal offset on the last edge.
fn route_length(net: &Net, route: &[String], before_stop: f64, after_exit: f64) -> f64 {
    let middle: f64 = route[1..route.len() - 1].iter().map(|e| net.edges[e].length()).sum();
    let interiors: f64 = route
        .windows(2)
        .filter_map(|w| net.connections.iter().find(|c| c.from == w[0] && c.to == w[1] && !c.via.is_empty()))
        .map(|c| net.interior_length(&c.via))
        .sum();
    before_stop + middle + interiors + after_exit
}

/// The point `s` metres along a polyline (clamped to its ends).
pub fn point_along(shape: &[Point], s: f64) -> Point {
    let mut left = s.max(0.0);
    for w in shape.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        if left <= d && d > 0.0 {
            let t = left / d;
            return [w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1])];
        }
        left -= d;
    }
    shape.last().copied().unwrap_or([0.0, 0.0])
}

/// `a/b/../c` → `a/c` without touching the file system (paths in errors stay readable).
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::ParentDir if out.file_name().is_some() => {
                out.pop();
            }
            std::path::Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_along_interpolates_and_clamps() {
        let shape = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]];
        assert_eq!(point_along(&shape, 5.0), [5.0, 0.0]);
        assert_eq!(point_along(&shape, 15.0), [10.0, 5.0]);
        assert_eq!(point_along(&shape, 99.0), [10.0, 10.0]);
        assert_eq!(point_along(&shape, -1.0), [0.0, 0.0]);
    }

    #[test]
    fn normalize_removes_parent_components() {
        assert_eq!(normalize(Path::new("/a/b/../../routes/x.toml")), PathBuf::from("/routes/x.toml"));
        assert_eq!(normalize(Path::new("a/./b/../c")), PathBuf::from("a/c"));
    }
}
