//! `dqgat traffic`: run a scenario's background traffic with no ego and measure what SUMO produced —
//! flow per approach, speeds, vehicle types, teleports (jams) and collisions. Everything is read
//! from two subscriptions per step (simulation counters and a context around the junction).

use super::{Density, EpisodeFiles, Scenario, ScenarioError, SumoOptions, TrafficDraw};
use crate::traci::constants as c;
use crate::traci::{junction, simulation, Client, SumoConfig};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// One measurement: a scenario's traffic at a density and seed.
#[derive(Debug, Clone)]
pub struct TrafficRun {
    /// Regular or dense traffic.
    pub density: Density,
    /// The seed of the traffic's realisation.
    pub seed: u64,
    /// Measured time after the warm-up, s.
    pub duration_s: f64,
    /// Warm-up before measuring (default: the scenario's), s.
    pub warmup_s: Option<f64>,
    /// Step length, collision and teleport settings.
    pub options: SumoOptions,
}

/// Demand and flow measured on one approach.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ApproachFlow {
    /// The approach's name in the traffic file.
    pub name: String,
    /// The edge its vehicles depart on.
    pub edge: String,
    /// Lanes of that edge.
    pub lanes: u32,
    /// Demand stated in the traffic file, vehicles/hour (all lanes).
    pub stated_vph: f64,
    /// Vehicles that entered the network on this approach during the measurement, per hour.
    pub measured_vph: f64,
    /// Vehicles still waiting to be inserted at the end (a queue reaching back to the network edge:
    /// the approach is at capacity).
    pub waiting_at_end: usize,
}

/// What `dqgat traffic` measured in one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrafficReport {
    /// The scenario's name.
    pub scenario: String,
    /// Regular or dense traffic.
    pub density: Density,
    /// The seed of the traffic's realisation.
    pub seed: u64,
    /// Warm-up before measuring, s.
    pub warmup_s: f64,
    /// Measured time after the warm-up, s.
    pub measured_s: f64,
    /// Stated and measured flow per approach.
    pub approaches: Vec<ApproachFlow>,
    /// Mean over vehicle-steps within 400 m of the junction, km/h.
    pub mean_speed_kmh: f64,
    /// Vehicle types of the vehicles seen during the measurement.
    pub vehicle_types: BTreeMap<String, usize>,
    /// Distinct vehicles within 400 m of the junction during the measurement.
    pub vehicles_seen: usize,
    /// Teleports (SUMO's jam resolution) over warm-up and measurement.
    pub teleports: usize,
    /// Vehicles involved in collisions (two per collision) over warm-up and measurement.
    pub colliding_vehicles: usize,
    /// Most vehicles within 400 m of the junction at one step (warm-up included).
    pub max_vehicles: usize,
    /// Wall-clock time of the run, s.
    pub wall_s: f64,
}

/// How long vehicles keep departing in a measurement of `duration_s` after `warmup_s`, s.
pub fn traffic_horizon_s(warmup_s: f64, duration_s: f64) -> f64 {
    warmup_s + duration_s + 1.0
}

/// Radius of the context subscription around the junction: covers every arm of the bundled nets.
const CONTEXT_RADIUS_M: f64 = 400.0;

/// Runs the scenario's background traffic with no ego for the warm-up, then `run.duration_s`, and
/// reports flow, speeds, types, teleports and collisions.
pub async fn measure(scenario: &Scenario, run: &TrafficRun) -> Result<TrafficReport, ScenarioError> {
    let warmup_s = run.warmup_s.unwrap_or(scenario.warmup_s);
    let horizon_s = traffic_horizon_s(warmup_s, run.duration_s);
    let files = EpisodeFiles::write(scenario, Some(TrafficDraw { density: run.density, seed: run.seed, horizon_s }))?;
    let mut client = Client::start(&SumoConfig::new(scenario.sumo_args(&files, run.seed, &run.options))).await?;
    let sim_vars =
        [c::VAR_DEPARTED_VEHICLES_IDS, c::VAR_TELEPORT_STARTING_VEHICLES_NUMBER, c::VAR_COLLIDING_VEHICLES_NUMBER];
    client.exec(simulation::subscribe("", &sim_vars)).await?;
    let ctx = [c::VAR_SPEED, c::VAR_TYPE];
    client
        .exec(junction::subscribe_context(&scenario.junction, c::CMD_GET_VEHICLE_VARIABLE, CONTEXT_RADIUS_M, &ctx))
        .await?;
    let started = Instant::now();
    let steps_warmup = (warmup_s / run.options.step_length).round() as usize;
    let steps_total = steps_warmup + (run.duration_s / run.options.step_length).round() as usize;
    let mut acc = Accumulator::new(scenario.traffic.approaches.len());
    for step in 0..steps_total {
        let measuring = step >= steps_warmup;
        for sub in client.step().await? {
            acc.add(scenario, &sub, measuring);
        }
    }
    let pending = client.exec(simulation::pending_ids()).await?;
    client.close().await?;
    Ok(acc.report(scenario, run, warmup_s, &pending, started.elapsed().as_secs_f64()))
}

struct Accumulator {
    departed: Vec<usize>,
    speed_sum: f64,
    vehicle_steps: usize,
    seen: BTreeSet<String>,
    types: BTreeMap<String, usize>,
    teleports: usize,
    collisions: usize,
    max_vehicles: usize,
}

impl Accumulator {
    fn new(approaches: usize) -> Self {
        Self {
            departed: vec![0; approaches],
            speed_sum: 0.0,
            vehicle_steps: 0,
            seen: BTreeSet::new(),
            types: BTreeMap::new(),
            teleports: 0,
            collisions: 0,
            max_vehicles: 0,
        }
    }

    fn add(&mut self, scenario: &Scenario, sub: &crate::traci::SubscriptionResponse, measuring: bool) {
        if let Some(vars) = sub.variables() {
            self.teleports +=
                vars.get::<i32>(c::VAR_TELEPORT_STARTING_VEHICLES_NUMBER).and_then(Result::ok).unwrap_or(0) as usize;
            self.collisions +=
                vars.get::<i32>(c::VAR_COLLIDING_VEHICLES_NUMBER).and_then(Result::ok).unwrap_or(0) as usize;
            if measuring {
                let ids: Vec<String> = vars.get(c::VAR_DEPARTED_VEHICLES_IDS).and_then(Result::ok).unwrap_or_default();
                for a in ids.iter().filter_map(|id| scenario.traffic.approach_of(id)) {
                    self.departed[a] += 1;
                }
            }
        }
        if let Some(objects) = sub.context_objects() {
            self.max_vehicles = self.max_vehicles.max(objects.len());
            if !measuring {
                return;
            }
            for (id, vars) in objects {
                self.speed_sum += vars.get::<f64>(c::VAR_SPEED).and_then(Result::ok).unwrap_or(0.0);
                self.vehicle_steps += 1;
                if self.seen.insert(id.clone()) {
                    let t: String = vars.get(c::VAR_TYPE).and_then(Result::ok).unwrap_or_default();
                    *self.types.entry(t).or_default() += 1;
                }
            }
        }
    }

    fn report(
        self,
        scenario: &Scenario,
        run: &TrafficRun,
        warmup_s: f64,
        pending: &[String],
        wall_s: f64,
    ) -> TrafficReport {
        let spec = &scenario.traffic;
        let hours = run.duration_s / 3600.0;
        let approaches = spec
            .approaches
            .iter()
            .enumerate()
            .map(|(i, a)| ApproachFlow {
                name: a.name.clone(),
                edge: a.edge().to_string(),
                lanes: spec.lanes[i],
                stated_vph: spec.approach_vph(i, run.density),
                measured_vph: self.departed[i] as f64 / hours,
                waiting_at_end: pending.iter().filter(|id| spec.approach_of(id) == Some(i)).count(),
            })
            .collect();
        TrafficReport {
            scenario: scenario.name.clone(),
            density: run.density,
            seed: run.seed,
            warmup_s,
            measured_s: run.duration_s,
            approaches,
            mean_speed_kmh: self.speed_sum / self.vehicle_steps.max(1) as f64 * 3.6,
            vehicle_types: self.types,
            vehicles_seen: self.seen.len(),
            teleports: self.teleports,
            colliding_vehicles: self.collisions,
            max_vehicles: self.max_vehicles,
            wall_s,
        }
    }
}

/// What a traffic run of SUMO alone (no TraCI) counted: [`jam_check`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct JamCheck {
    /// Vehicles SUMO inserted.
    pub inserted: usize,
    /// Vehicles still waiting for insertion at the end (demand above what the arms take in).
    pub waiting: usize,
    /// Teleports: vehicles that stood `time_to_teleport` s (jams) or could not change lanes.
    pub teleports: usize,
    /// Collisions among SUMO's own drivers.
    pub collisions: usize,
}

/// Runs the scenario's background traffic from an empty net for `duration_s` in SUMO alone (no
/// TraCI, so at SUMO's own speed) and reads SUMO's statistics: how `dqgat nets generate` checks
/// that a drawn junction's traffic neither jams nor collides.
pub fn jam_check(scenario: &Scenario, run: &TrafficRun) -> Result<JamCheck, ScenarioError> {
    let horizon_s = traffic_horizon_s(0.0, run.duration_s);
    let files = EpisodeFiles::write(scenario, Some(TrafficDraw { density: run.density, seed: run.seed, horizon_s }))?;
    let stats = files.dir().join("statistics.xml");
    let binary = crate::traci::find_sumo_tool("sumo")?;
    let mut cmd = std::process::Command::new(&binary);
    cmd.args(scenario.sumo_args(&files, run.seed, &run.options))
        .args(["--end", &run.duration_s.to_string(), "--statistic-output"])
        .arg(&stats)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
    crate::traci::install::set_child_sumo_home(&mut cmd, &binary);
    let sumo_failed = |message: String| ScenarioError::Invalid { path: scenario.file.clone(), message };
    let out = cmd.output().map_err(|e| sumo_failed(format!("cannot run {}: {e}", binary.display())))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let line = err.lines().find(|l| l.starts_with("Error")).unwrap_or("SUMO exited with an error");
        return Err(sumo_failed(format!("SUMO failed on its traffic: {line}")));
    }
    let text = std::fs::read_to_string(&stats).map_err(|e| ScenarioError::io(&stats, e))?;
    let attr = statistics(&text);
    let attr = |element: &str, name: &str| attr.get(&(element.to_string(), name.to_string())).copied().unwrap_or(0);
    Ok(JamCheck {
        inserted: attr("vehicles", "inserted"),
        waiting: attr("vehicles", "waiting"),
        teleports: attr("teleports", "total"),
        collisions: attr("safety", "collisions"),
    })
}

/// The numeric attributes of SUMO's `--statistic-output` (`<vehicles inserted="…"/>`, …) by
/// (element, attribute).
fn statistics(xml: &str) -> BTreeMap<(String, String), usize> {
    let mut out = BTreeMap::new();
    let mut reader = quick_xml::Reader::from_str(xml);
    while let Ok(event) = reader.read_event() {
        match event {
            quick_xml::events::Event::Empty(e) | quick_xml::events::Event::Start(e) => {
                let element = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                for a in e.attributes().flatten() {
                    let value = String::from_utf8_lossy(&a.value).parse::<usize>();
                    if let Ok(v) = value {
                        out.insert((element.clone(), String::from_utf8_lossy(a.key.as_ref()).into_owned()), v);
                    }
                }
            }
            quick_xml::events::Event::Eof => break,
            _ => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn sumo_statistics_are_read_by_element_and_attribute() {
        let xml =
            "<?xml version=\"1.0\"?>\n<!-- generated -->\n<statistics>\n    <vehicles loaded=\"119\" inserted=\"87\" \
                   running=\"9\" waiting=\"0\"/>\n    <teleports total=\"2\" jam=\"1\"/>\n    <safety collisions=\"3\" \
                   emergencyStops=\"0\"/>\n</statistics>\n";
        let s = super::statistics(xml);
        assert_eq!(s[&("vehicles".into(), "inserted".into())], 87);
        assert_eq!(s[&("teleports".into(), "total".into())], 2);
        assert_eq!(s[&("safety".into(), "collisions".into())], 3);
    }
}
