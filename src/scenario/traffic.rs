//! Background traffic as data: a TOML file per net (in `routes/`) lists every approach with its
//! demand in vehicles/hour per approach lane for each density and the routes its vehicles take
//! (relative weights). [`TrafficSpec::routes_xml`] turns it into a SUMO route file for one episode:
//! departure times drawn from the episode seed here, and which route, vehicle type and speed factor
//! drawn by SUMO from the same seed (`--seed`), so one seed gives one realisation.

use super::net::Net;
use super::ScenarioError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Traffic density level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Density {
    /// Regular traffic: the lower demand of each approach in the traffic file.
    Regular,
    /// Dense traffic: the higher demand (about 1.9 times regular in the bundled traffic files).
    Dense,
}

impl Density {
    /// Both densities, regular first.
    pub const ALL: [Density; 2] = [Density::Regular, Density::Dense];

    /// `regular` or `dense`, as in files, CLI arguments and result tables.
    pub fn name(self) -> &'static str {
        match self {
            Density::Regular => "regular",
            Density::Dense => "dense",
        }
    }
}

impl std::fmt::Display for Density {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One route an approach's vehicles may take, with its relative weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteChoice {
    /// Edge IDs from the approach edge to the exit.
    pub edges: Vec<String>,
    /// Relative weight among the approach's routes (need not sum to 1).
    pub weight: f64,
}

/// One arm of the junction where background vehicles enter, with its demand and routes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Approach {
    /// Short name (`[a-z0-9-]`): vehicle ids start with it.
    pub name: String,
    /// Demand per lane of the approach edge, vehicles/hour, per density.
    pub vph_per_lane: BTreeMap<Density, f64>,
    /// The routes its vehicles take; all start on the same approach edge.
    pub routes: Vec<RouteChoice>,
}

impl Approach {
    /// The edge where this approach's vehicles depart.
    pub fn edge(&self) -> &str {
        &self.routes[0].edges[0]
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrafficFile {
    description: String,
    /// SUMO additional file with the vehicle types, relative to the traffic file.
    vtypes: PathBuf,
    /// The `vTypeDistribution` in `vtypes` that background vehicles draw their type from.
    vtype_distribution: String,
    #[serde(rename = "approach")]
    approaches: Vec<Approach>,
}

/// A validated traffic description for one net.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrafficSpec {
    /// The traffic file (`routes/*.toml`).
    pub file: PathBuf,
    /// One line on the traffic, e.g. "two-way major road west-east with a minor stem from the south".
    pub description: String,
    /// Absolute path of the vehicle-type file.
    pub vtypes: PathBuf,
    /// The `vTypeDistribution` in `vtypes` that background vehicles draw their type from.
    pub vtype_distribution: String,
    /// Every approach with its demand and routes.
    pub approaches: Vec<Approach>,
    /// Lanes of each approach edge, from the net (same order as `approaches`).
    pub lanes: Vec<u32>,
}

impl TrafficSpec {
    /// Reads and checks a traffic file against the net it drives on.
    pub fn load(path: &Path, net: &Net) -> Result<TrafficSpec, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::io(path, e))?;
        let raw: TrafficFile = toml::from_str(&text).map_err(|e| ScenarioError::toml(path, e))?;
        let vtypes = path.parent().unwrap_or(Path::new(".")).join(&raw.vtypes);
        let invalid = |m: String| ScenarioError::Invalid { path: path.to_path_buf(), message: m };
        let vtypes_text = std::fs::read_to_string(&vtypes).map_err(|e| ScenarioError::io(&vtypes, e))?;
        if !vtypes_text.contains(&format!("<vTypeDistribution id=\"{}\"", raw.vtype_distribution)) {
            return Err(invalid(format!(
                "vtype_distribution `{}` is not defined in {}",
                raw.vtype_distribution,
                vtypes.display()
            )));
        }
        let lanes = check_approaches(&raw.approaches, net).map_err(invalid)?;
        Ok(TrafficSpec {
            file: path.to_path_buf(),
            description: raw.description,
            vtypes,
            vtype_distribution: raw.vtype_distribution,
            approaches: raw.approaches,
            lanes,
        })
    }

    /// Stated demand of approach `i` at `density`, vehicles/hour (all its lanes).
    pub fn approach_vph(&self, i: usize, density: Density) -> f64 {
        self.approaches[i].vph_per_lane[&density] * f64::from(self.lanes[i])
    }

    /// The approach a background vehicle id belongs to (ids are `<approach>.<n>`).
    pub fn approach_of(&self, vehicle_id: &str) -> Option<usize> {
        let name = vehicle_id.split('.').next()?;
        self.approaches.iter().position(|a| a.name == name)
    }

    /// Departure times of approach `i` over `[0, horizon_s)`, s, sorted. Within each window of
    /// [`ARRIVAL_WINDOW_S`] the number of arrivals follows the stated rate exactly (its fractional
    /// part carried over, from a random phase) and their times are uniform: Poisson-like gaps and
    /// platoons without the ±30 % count noise of a pure Poisson stream at minor-road rates.
    pub fn departures(&self, i: usize, density: Density, horizon_s: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let per_s = self.approach_vph(i, density) / 3600.0;
        let phase: f64 = rng.gen();
        let mut times = Vec::new();
        let mut start = 0.0;
        while start < horizon_s {
            let end = (start + ARRIVAL_WINDOW_S).min(horizon_s);
            let n = (per_s * end + phase).floor() - (per_s * start + phase).floor();
            for _ in 0..n as usize {
                times.push(start + rng.gen::<f64>() * (end - start));
            }
            start = end;
        }
        times.sort_by(f64::total_cmp);
        times
    }

    /// SUMO route file for one episode: per approach a route distribution (SUMO picks each
    /// vehicle's route by weight, and its type from the vType distribution, from its `--seed`) and
    /// the vehicles with their departure times drawn from `seed`; `extra` is inserted first (the
    /// ego's vType and route).
    pub fn routes_xml(&self, density: Density, seed: u64, horizon_s: f64, extra: &str) -> String {
        let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(x, "<!-- generated by dqgat from {} ({density}, seed {seed}) -->", self.file.display());
        x.push_str("<routes>\n");
        x.push_str(extra);
        for a in &self.approaches {
            let total: f64 = a.routes.iter().map(|r| r.weight).sum();
            let _ = writeln!(x, "    <routeDistribution id=\"{}\">", a.name);
            for (k, r) in a.routes.iter().enumerate() {
                let p = r.weight / total;
                let _ = writeln!(
                    x,
                    "        <route id=\"{}_{k}\" edges=\"{}\" probability=\"{p:.6}\"/>",
                    a.name,
                    r.edges.join(" ")
                );
            }
            x.push_str("    </routeDistribution>\n");
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut all: Vec<(f64, usize, usize)> = Vec::new();
        for i in 0..self.approaches.len() {
            let times = self.departures(i, density, horizon_s, &mut rng);
            all.extend(times.into_iter().enumerate().map(|(n, t)| (t, i, n)));
        }
        // SUMO reads route files in order of departure.
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (t, i, n) in all {
            let name = &self.approaches[i].name;
            let _ = writeln!(
                x,
                "    <vehicle id=\"{name}.{n}\" depart=\"{t:.2}\" route=\"{name}\" type=\"{}\" departLane=\"best\" \
                 departSpeed=\"max\"/>",
                self.vtype_distribution
            );
        }
        x.push_str("</routes>\n");
        x
    }
}

/// A traffic level between and beyond the two named densities, for training on a continuum of
/// demand: 1 is regular and 2 is dense, linear between them per approach; below 1 it scales
/// regular (0.5: half of it) and above 2 it scales dense (2.3: 1.3 times it).
pub fn level_vph(regular: f64, dense: f64, level: f64) -> f64 {
    if level <= 1.0 {
        regular * level.max(0.0)
    } else if level <= 2.0 {
        regular + (level - 1.0) * (dense - regular)
    } else {
        dense * (level - 1.0)
    }
}

impl TrafficSpec {
    /// This traffic with every approach's demand at `level` ([`level_vph`]) under both density
    /// names, so an episode drawn at either density drives that demand.
    pub fn at_level(&self, level: f64) -> TrafficSpec {
        let mut spec = self.clone();
        for a in &mut spec.approaches {
            let vph = level_vph(a.vph_per_lane[&Density::Regular], a.vph_per_lane[&Density::Dense], level);
            for d in Density::ALL {
                a.vph_per_lane.insert(d, vph.min(3600.0));
            }
        }
        spec
    }
}

/// Arrivals are exact per window of this length, random within it, s.
pub const ARRIVAL_WINDOW_S: f64 = 60.0;

/// Checks names, demands, weights and that every route is a connected path in the net; returns the
/// lane count of each approach edge.
fn check_approaches(approaches: &[Approach], net: &Net) -> Result<Vec<u32>, String> {
    if approaches.is_empty() {
        return Err("no [[approach]] tables".into());
    }
    let mut lanes = Vec::new();
    for (i, a) in approaches.iter().enumerate() {
        let valid_name =
            !a.name.is_empty() && a.name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
        if !valid_name {
            return Err(format!("approach name `{}` must be non-empty lowercase letters, digits or '-'", a.name));
        }
        if approaches[..i].iter().any(|b| b.name == a.name) {
            return Err(format!("approach `{}` is listed twice", a.name));
        }
        for d in Density::ALL {
            match a.vph_per_lane.get(&d) {
                Some(v) if v.is_finite() && *v >= 0.0 && *v <= 3600.0 => {}
                Some(v) => return Err(format!("approach `{}`: vph_per_lane.{d} = {v} is outside [0, 3600]", a.name)),
                None => return Err(format!("approach `{}`: vph_per_lane has no `{d}`", a.name)),
            }
        }
        if a.routes.is_empty() {
            return Err(format!("approach `{}` has no routes", a.name));
        }
        for r in &a.routes {
            check_route(&r.edges, net).map_err(|m| format!("approach `{}`: {m}", a.name))?;
            if r.edges[0] != a.routes[0].edges[0] {
                return Err(format!("approach `{}`: every route must start on {}", a.name, a.routes[0].edges[0]));
            }
            if !(r.weight.is_finite() && r.weight > 0.0) {
                return Err(format!("approach `{}`: route weight {} must be positive", a.name, r.weight));
            }
        }
        lanes.push(net.edges[a.edge()].lanes.len() as u32);
    }
    Ok(lanes)
}

/// A route is a non-empty sequence of normal edges of the net, each connected to the next.
pub fn check_route(edges: &[String], net: &Net) -> Result<(), String> {
    if edges.is_empty() {
        return Err("empty route".into());
    }
    for e in edges {
        match net.edge(e) {
            Some(edge) if !edge.is_internal() => {}
            _ => return Err(format!("edge `{e}` is not in {}", net.file.display())),
        }
    }
    for w in edges.windows(2) {
        if !net.connected(&w[0], &w[1]) {
            return Err(format!("no connection from `{}` to `{}` in {}", w[0], w[1], net.file.display()));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Catalog;

    #[test]
    fn traffic_level_meets_the_named_densities_and_goes_beyond_them() {
        let (regular, dense) = (300.0, 570.0);
        assert_eq!(level_vph(regular, dense, 1.0), regular);
        assert_eq!(level_vph(regular, dense, 2.0), dense);
        assert_eq!(level_vph(regular, dense, 0.5), 150.0);
        assert_eq!(level_vph(regular, dense, 1.5), 435.0);
        assert!((level_vph(regular, dense, 2.3) - 1.3 * dense).abs() < 1e-9);
        assert_eq!(level_vph(regular, dense, -1.0), 0.0);
    }

    #[test]
    fn a_traffic_spec_at_a_level_drives_that_demand_at_either_density() {
        let cat = Catalog::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap();
        let spec = &cat.get("int-cross").unwrap().traffic;
        let at = spec.at_level(1.5);
        for i in 0..spec.approaches.len() {
            let want = level_vph(spec.approach_vph(i, Density::Regular), spec.approach_vph(i, Density::Dense), 1.5);
            for d in Density::ALL {
                assert!((at.approach_vph(i, d) - want).abs() < 1e-9, "approach {i} {d}");
            }
        }
        // Level 2 is dense: the same vehicles at the same times (the header comment names the density).
        let body = |x: String| x.lines().filter(|l| !l.starts_with("<!--")).collect::<Vec<_>>().join("\n");
        let (at_two, dense) = (spec.at_level(2.0), spec.routes_xml(Density::Dense, 7, 200.0, ""));
        assert_eq!(body(at_two.routes_xml(Density::Regular, 7, 200.0, "")), body(dense));
    }
}
