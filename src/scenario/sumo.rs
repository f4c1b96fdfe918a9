//! The SUMO command line for a scenario episode, and the generated route file it reads.

use super::{Density, Scenario, ScenarioError};
use crate::sim::Simulation;
use crate::traci::vehicle::Departure;
use crate::traci::TraciError;
use std::path::{Path, PathBuf};

/// Simulation settings shared by every scenario run.
#[derive(Debug, Clone, PartialEq)]
pub struct SumoOptions {
    /// s; the paper controls at 10 Hz.
    pub step_length: f64,
    /// What SUMO does with colliding vehicles (`remove`, `warn`, `teleport`, `none`).
    pub collision_action: String,
    /// A vehicle stuck this long is teleported (counted as a jam), s.
    pub time_to_teleport: f64,
    /// More SUMO arguments, appended last.
    pub extra_args: Vec<String>,
}

impl Default for SumoOptions {
    fn default() -> Self {
        Self { step_length: 0.1, collision_action: "remove".into(), time_to_teleport: 300.0, extra_args: Vec::new() }
    }
}

/// What background traffic an episode gets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrafficDraw {
    /// Regular or dense traffic.
    pub density: Density,
    /// The episode seed: it draws the departure times here, and routes, types and speed factors in
    /// SUMO (`--seed`).
    pub seed: u64,
    /// Vehicles depart over `[0, horizon_s)`, s.
    pub horizon_s: f64,
}

/// The generated route file of one episode (background traffic, or none) in a private temporary
/// folder (removed on drop). It holds the ego's vType and route too.
pub struct EpisodeFiles {
    dir: tempfile::TempDir,
    /// The route file (`<scenario>.<density>.seed<N>.rou.xml`, or `<scenario>.empty.rou.xml`).
    pub routes: PathBuf,
}

impl EpisodeFiles {
    /// Writes the route file for `scenario`: the ego's vType and route, plus background traffic when
    /// `traffic` is given.
    pub fn write(scenario: &Scenario, traffic: Option<TrafficDraw>) -> Result<EpisodeFiles, ScenarioError> {
        let tmp = std::env::temp_dir();
        let dir = tempfile::Builder::new()
            .prefix(&format!("dqgat-{}-", scenario.name))
            .tempdir_in(&tmp)
            .map_err(|e| ScenarioError::io(&tmp, e))?;
        let label = traffic.map_or("empty".to_string(), |t| format!("{}.seed{}", t.density, t.seed));
        let routes = dir.path().join(format!("{}.{label}.rou.xml", scenario.name));
        let ego = format!(
            "{}    <route id=\"ego\" edges=\"{}\"/>\n",
            scenario.ego.vehicle.vtype_xml(),
            scenario.ego.route.join(" ")
        );
        let xml = match traffic {
            Some(t) => scenario.traffic.routes_xml(t.density, t.seed, t.horizon_s, &ego),
            None => format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<routes>\n{ego}</routes>\n"),
        };
        std::fs::write(&routes, xml).map_err(|e| ScenarioError::io(&routes, e))?;
        Ok(EpisodeFiles { dir, routes })
    }

    /// The temporary folder holding the route file.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// Copies the route file into `out` and writes a SUMO configuration beside it with the
    /// episode's settings, so the traffic can be watched in `sumo-gui -c <file>`; returns its path.
    pub fn export(
        &self,
        scenario: &Scenario,
        seed: u64,
        opts: &SumoOptions,
        out: &Path,
    ) -> Result<PathBuf, ScenarioError> {
        std::fs::create_dir_all(out).map_err(|e| ScenarioError::io(out, e))?;
        let name = self.routes.file_name().unwrap_or_default().to_string_lossy().into_owned();
        let routes = out.join(&name);
        // Exported for the user to open later: written atomically like every file that outlives a run.
        let xml = std::fs::read(&self.routes).map_err(|e| ScenarioError::io(&self.routes, e))?;
        crate::atomic::write(&routes, &xml).map_err(|e| ScenarioError::io(&routes, e))?;
        let args = scenario.sumo_args_with_routes(&routes, seed, opts);
        let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<configuration>\n");
        for pair in args.chunks(2) {
            if let [k, v] = pair {
                xml.push_str(&format!("    <{} value=\"{}\"/>\n", k.trim_start_matches('-'), v));
            }
        }
        xml.push_str("</configuration>\n");
        let cfg = out.join(name.replace(".rou.xml", ".sumocfg"));
        crate::atomic::write(&cfg, xml.as_bytes()).map_err(|e| ScenarioError::io(&cfg, e))?;
        Ok(cfg)
    }
}

/// The vehicle id of the ego in every episode.
pub const EGO_ID: &str = "ego";

impl Scenario {
    /// How to insert the ego with `vehicle::add(EGO_ID, …)`: on its route and type from the
    /// [`EpisodeFiles`], at its start, standing.
    pub fn ego_departure(&self) -> Departure {
        Departure {
            type_id: "ego".into(),
            depart_lane: self.ego.start_lane.to_string(),
            depart_pos: format!("{:.2}", self.ego.start_pos_m),
            depart_speed: "0".into(),
            ..Departure::on_route("ego")
        }
    }

    /// Adds the ego at its start and steps until SUMO has inserted it (SUMO waits for a gap at the
    /// start); returns the steps waited, or `None` if it was still not in after `max_steps`.
    pub async fn insert_ego<S: Simulation>(&self, sim: &mut S, max_steps: usize) -> Result<Option<usize>, TraciError> {
        sim.add_vehicle(EGO_ID, &self.ego_departure()).await?;
        for waited in 0..=max_steps {
            if sim.vehicle_ids().await?.iter().any(|v| v == EGO_ID) {
                return Ok(Some(waited));
            }
            if waited < max_steps {
                sim.step().await?;
            }
        }
        Ok(None)
    }

    /// SUMO arguments for one episode: the net, vehicle types, generated traffic (or none), the seed.
    /// Collisions count as physical overlap (`mingap-factor 0`) and are checked inside junctions.
    pub fn sumo_args(&self, files: &EpisodeFiles, seed: u64, opts: &SumoOptions) -> Vec<String> {
        self.sumo_args_with_routes(&files.routes, seed, opts)
    }

    /// As [`Scenario::sumo_args`] with a route file of one's own (an exported copy).
    pub fn sumo_args_with_routes(&self, routes: &Path, seed: u64, opts: &SumoOptions) -> Vec<String> {
        let mut args: Vec<String> = vec![
            "--net-file".into(),
            absolute(&self.net_file),
            "--additional-files".into(),
            absolute(&self.traffic.vtypes),
            "--route-files".into(),
            absolute(routes),
        ];
        let settings = [
            ("--step-length", opts.step_length.to_string()),
            ("--seed", seed.to_string()),
            ("--collision.check-junctions", "true".into()),
            ("--collision.mingap-factor", "0".into()),
            ("--collision.action", opts.collision_action.clone()),
            ("--time-to-teleport", opts.time_to_teleport.to_string()),
            ("--no-step-log", "true".into()),
            ("--no-warnings", "true".into()),
        ];
        for (k, v) in settings {
            args.extend([k.to_string(), v]);
        }
        args.extend(opts.extra_args.iter().cloned());
        args
    }
}

/// SUMO may run in another working directory than ours.
fn absolute(p: &Path) -> String {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string()
}
