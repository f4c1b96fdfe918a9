//! `dqgat demo`: the built-in default run until training and evaluation exist. Starts SUMO on the
//! bundled junction with seeded traffic, drives an ego from the minor road across the major road at
//! a target speed (SUMO's junction model decides when it may go), and reports what it measured.

use crate::bundled::BundledNet;
use crate::sim::{Backend, Sim, Simulation};
use crate::traci::constants as c;
use crate::traci::vehicle::Departure;
use crate::traci::{Position2D, SubscriptionResponse, TraciError};
use serde::Serialize;
use std::time::Instant;

/// `dqgat demo`'s settings.
#[derive(Debug, Clone)]
pub struct Demo {
    /// SUMO's `--seed` for the bundled junction's traffic.
    pub seed: u64,
    /// Simulated seconds of traffic before the ego departs.
    pub warmup_s: f64,
    /// Target speed of the ego, m/s.
    pub target_speed: f64,
    /// Give up after this many 0.1 s steps.
    pub max_steps: usize,
    /// Which SUMO runs the demo.
    pub backend: Backend,
}

impl Default for Demo {
    fn default() -> Self {
        Self { seed: 1, warmup_s: 60.0, target_speed: 10.0, max_steps: 3000, backend: Backend::Traci }
    }
}

/// What the demo measured.
#[derive(Debug, Clone, Serialize)]
pub struct DemoReport {
    /// The SUMO that ran and its backend.
    pub sumo_version: String,
    /// The traffic seed.
    pub seed: u64,
    /// Steps simulated after the warm-up (0.1 s each).
    pub steps: usize,
    /// Simulated seconds from departure to arrival (or to giving up).
    pub ego_time_s: f64,
    /// Distance the ego drove, m.
    pub ego_distance_m: f64,
    /// The ego's mean speed while on the road, km/h.
    pub ego_mean_speed_kmh: f64,
    /// Time the ego stood (below 0.1 m/s), s.
    pub ego_waited_s: f64,
    /// Whether the ego reached the end of its route.
    pub arrived: bool,
    /// Collisions the ego was in.
    pub collisions: usize,
    /// Mean number of other vehicles within 50 m of the ego per step.
    pub mean_in_view: f64,
    /// Most other vehicles within 50 m of the ego at one step.
    pub max_in_view: usize,
    /// Closest front-bumper distance to another vehicle, m (infinite if none came within 50 m).
    pub nearest_vehicle_m: f64,
    /// Wall-clock time of the drive, s.
    pub wall_s: f64,
    /// Simulation steps per wall-clock second.
    pub steps_per_s: f64,
}

/// Arrivals and colliding vehicles arrive with every step; the collisions themselves are read
/// only in a step where the ego collides.
const SIM_VARS: [u8; 2] = [c::VAR_ARRIVED_VEHICLES_IDS, c::VAR_COLLIDING_VEHICLES_IDS];

/// The ids of `var` in the simulation's subscription results.
fn sim_ids(subs: &[SubscriptionResponse], var: u8) -> impl Iterator<Item = String> + '_ {
    let sim = subs.iter().find(|r| r.object_id.is_empty()).and_then(|r| r.variables());
    sim.and_then(|v| v.get::<Vec<String>>(var)).and_then(Result::ok).unwrap_or_default().into_iter()
}

impl Demo {
    /// Starts SUMO on the bundled junction, runs the warm-up, inserts the ego on the minor road and
    /// drives it across at the target speed.
    pub async fn run(&self) -> Result<DemoReport, TraciError> {
        let net = BundledNet::write().map_err(|e| TraciError::Start(format!("cannot write the bundled net: {e}")))?;
        let args = [
            "-n",
            &net.path("cross.net.xml"),
            "-r",
            &net.path("cross.rou.xml"),
            "--step-length",
            "0.1",
            "--no-step-log",
            "--collision.check-junctions",
            "true",
            "--collision.action",
            "warn",
        ];
        let mut args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        args.extend(["--seed".into(), self.seed.to_string()]);
        let mut sim = Sim::start(self.backend, &args).await?;
        sim.step_to(self.warmup_s).await?;
        sim.add_route("ego_route", &["S2C".into(), "C2N".into()]).await?;
        sim.add_vehicle("ego", &Departure { depart_pos: "20".into(), ..Departure::on_route("ego_route") }).await?;
        sim.subscribe(c::CMD_GET_SIM_VARIABLE, "", &SIM_VARS).await?;
        let report = self.drive(&mut sim).await?;
        sim.close().await?;
        Ok(report)
    }

    async fn drive(&self, client: &mut Sim) -> Result<DemoReport, TraciError> {
        let vars = [c::VAR_POSITION, c::VAR_SPEED, c::VAR_DISTANCE];
        let started = Instant::now();
        let (mut steps, mut on_road, mut waited, mut distance) = (0usize, 0usize, 0usize, 0.0);
        let (mut in_view_sum, mut max_in_view, mut nearest, mut collisions, mut arrived) =
            (0, 0, f64::INFINITY, 0, false);
        let mut subscribed = false;
        while steps < self.max_steps && !arrived {
            let subs = client.step().await?;
            arrived = sim_ids(&subs, c::VAR_ARRIVED_VEHICLES_IDS).any(|id| id == "ego");
            if sim_ids(&subs, c::VAR_COLLIDING_VEHICLES_IDS).any(|id| id == "ego") {
                let all = client.collisions().await?;
                collisions += all.iter().filter(|col| col.collider == "ego" || col.victim == "ego").count();
            }
            steps += 1;
            if !subscribed {
                if client.vehicle_ids().await?.iter().any(|id| id == "ego") {
                    client.set_speed("ego", self.target_speed).await?;
                    let vehicles = c::CMD_GET_VEHICLE_VARIABLE;
                    client.subscribe_context(vehicles, "ego", vehicles, 50.0, &vars).await?;
                    subscribed = true;
                }
                continue;
            }
            let Some(objects) = subs.iter().find_map(|s| s.context_objects()) else {
                continue;
            };
            let Some(ego) = objects.iter().find(|(id, _)| id == "ego").map(|(_, v)| v) else {
                continue;
            };
            let ego_pos: Position2D = ego.get(c::VAR_POSITION).and_then(Result::ok).unwrap_or_default();
            distance = ego.get(c::VAR_DISTANCE).and_then(Result::ok).unwrap_or(distance);
            waited += usize::from(ego.get::<f64>(c::VAR_SPEED).and_then(Result::ok).unwrap_or(0.0) < 0.1);
            on_road += 1;
            in_view_sum += objects.len() - 1;
            max_in_view = max_in_view.max(objects.len() - 1);
            for (_, v) in objects.iter().filter(|(id, _)| id != "ego") {
                if let Some(Ok(p)) = v.get::<Position2D>(c::VAR_POSITION) {
                    nearest = nearest.min((p.x - ego_pos.x).hypot(p.y - ego_pos.y));
                }
            }
        }
        let wall_s = started.elapsed().as_secs_f64();
        let ego_time_s = on_road as f64 * 0.1;
        Ok(DemoReport {
            sumo_version: client.describe(),
            seed: self.seed,
            steps,
            ego_time_s,
            ego_distance_m: distance,
            ego_mean_speed_kmh: if ego_time_s > 0.0 { distance / ego_time_s * 3.6 } else { 0.0 },
            ego_waited_s: waited as f64 * 0.1,
            arrived,
            collisions,
            mean_in_view: in_view_sum as f64 / on_road.max(1) as f64,
            max_in_view,
            nearest_vehicle_m: nearest,
            wall_s,
            steps_per_s: steps as f64 / wall_s,
        })
    }
}
