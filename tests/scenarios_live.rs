//! The six scenarios on live SUMO: each loads, the ego's route is drivable to its goal, a forced
//! conflict at each junction is reported as a collision, and dense traffic runs ten simulated
//! minutes without jams or collisions.

use dqgat::scenario::conflict::foe_for_ego;
use dqgat::scenario::measure::{measure, TrafficRun};
use dqgat::scenario::{Catalog, Density, EpisodeFiles, Scenario, SumoOptions, EGO_ID};
use dqgat::traci::constants as c;
use dqgat::traci::{route, simulation, vehicle, Client, SumoConfig};
use std::path::PathBuf;
use std::time::Duration;

fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).expect("the bundled catalog loads")
}

async fn start(s: &Scenario, files: &EpisodeFiles, seed: u64) -> Client {
    let args = s.sumo_args(files, seed, &SumoOptions::default());
    let cfg = SumoConfig { command_timeout: Duration::from_secs(20), ..SumoConfig::new(args) };
    Client::start(&cfg).await.expect("SUMO must start (run .ci/setup to install it)")
}

/// Steps until the ego is in the network (insertion waits for a gap).
async fn wait_for_departure(client: &mut Client, id: &str) {
    for _ in 0..100 {
        client.step().await.unwrap();
        if client.exec(vehicle::ids()).await.unwrap().iter().any(|v| v == id) {
            return;
        }
    }
    panic!("{id} was never inserted");
}

#[tokio::test(flavor = "current_thread")]
async fn ego_alone_reaches_its_goal_in_every_scenario() {
    for s in &catalog().scenarios {
        let files = EpisodeFiles::write(s, None).unwrap();
        let mut client = start(s, &files, 1).await;
        client.exec(vehicle::add(EGO_ID, &s.ego_departure())).await.unwrap();
        wait_for_departure(&mut client, EGO_ID).await;
        let first_pos = client.exec(vehicle::lane_position(EGO_ID)).await.unwrap();
        assert!((first_pos - s.ego.start_pos_m).abs() < 1.0, "{}: starts at {first_pos}", s.name);
        client.exec(vehicle::subscribe(EGO_ID, &[c::VAR_ROAD_ID, c::VAR_LANEPOSITION, c::VAR_DISTANCE])).await.unwrap();
        let (mut reached, mut steps, mut edges) = (false, 0, Vec::<String>::new());
        let mut driven = 0.0;
        while !reached && (steps as f64) * 0.1 < s.time_limit_s {
            let subs = client.step().await.unwrap();
            steps += 1;
            let Some(vars) = subs.iter().find(|r| r.object_id == EGO_ID).and_then(|r| r.variables()) else {
                panic!("{}: the ego left the network before its goal (edges so far {edges:?})", s.name);
            };
            let edge: String = vars.get(c::VAR_ROAD_ID).unwrap().unwrap();
            let pos: f64 = vars.get(c::VAR_LANEPOSITION).unwrap().unwrap();
            driven = vars.get::<f64>(c::VAR_DISTANCE).unwrap().unwrap();
            if !edge.starts_with(':') && edges.last() != Some(&edge) {
                edges.push(edge.clone());
            }
            reached = s.ego.reached_goal(&edge, pos);
        }
        assert!(reached, "{}: goal not reached within {} s", s.name, s.time_limit_s);
        assert_eq!(edges, s.ego.route, "{}: the ego drove its route", s.name);
        let xy = client.exec(vehicle::position(EGO_ID)).await.unwrap();
        let miss = (xy.x - s.ego.goal_xy[0]).hypot(xy.y - s.ego.goal_xy[1]);
        assert!(miss < 4.0, "{}: at the goal the ego is {miss:.1} m from the stated goal point", s.name);
        assert!(
            (driven - s.ego.route_length_m).abs() < 0.05 * s.ego.route_length_m + 2.0,
            "{}: drove {driven:.1} m, catalog says the route is {:.1} m",
            s.name,
            s.ego.route_length_m
        );
        client.close().await.unwrap();
    }
}

#[tokio::test(flavor = "current_thread")]
async fn forced_conflict_at_every_scenario_junction_is_a_collision() {
    for s in &catalog().scenarios {
        let (foe_route, ego_s, foe_s) =
            foe_for_ego(s).unwrap_or_else(|| panic!("{}: no movement crosses the ego's at {}", s.name, s.junction));
        let files = EpisodeFiles::write(s, None).unwrap();
        let mut client = start(s, &files, 1).await;
        // Both front bumpers reach the crossing point together at 8 m/s, every safety check off (speed mode 32).
        let ego_edge = s.net.edges[&s.ego.route[0]].length();
        let ego_pos = ego_edge - 25.0;
        let foe_pos = s.net.edges[&foe_route[0]].length() - (25.0 + ego_s - foe_s);
        let ego =
            vehicle::Departure { depart_pos: format!("{ego_pos:.2}"), depart_speed: "8".into(), ..s.ego_departure() };
        client.exec(vehicle::add(EGO_ID, &ego)).await.unwrap();
        client.exec(route::add("foe_route", foe_route.clone())).await.unwrap();
        let foe = vehicle::Departure {
            type_id: "ego".into(),
            depart_pos: format!("{foe_pos:.2}"),
            depart_speed: "8".into(),
            depart_lane: "best".into(),
            ..vehicle::Departure::on_route("foe_route")
        };
        client.exec(vehicle::add("foe", &foe)).await.unwrap();
        client.step().await.unwrap();
        for id in [EGO_ID, "foe"] {
            client.exec(vehicle::set_speed_mode(id, 32)).await.unwrap();
            client.exec(vehicle::set_speed(id, 8.0)).await.unwrap();
        }
        let mut found = None;
        for _ in 0..150 {
            client.step().await.unwrap();
            if let Some(col) = client.exec(simulation::collisions()).await.unwrap().into_iter().next() {
                found = Some(col);
                break;
            }
        }
        let col = found
            .unwrap_or_else(|| panic!("{}: no collision reported at {} (foe on {foe_route:?})", s.name, s.junction));
        let mut pair = [col.collider.as_str(), col.victim.as_str()];
        pair.sort();
        assert_eq!(pair, ["ego", "foe"], "{}: {col:?}", s.name);
        let inside = col.lane.starts_with(&format!(":{}_", s.junction));
        let just_after =
            s.net.edges.get(col.lane.rsplit_once('_').map_or("", |(e, _)| e)).is_some_and(|e| e.from == s.junction);
        assert!(inside || just_after, "{}: collision at the junction, not at {}: {col:?}", s.name, col.lane);
        println!("{}: {} collision ego/foe on {} (foe route {foe_route:?})", s.name, col.kind, col.lane);
        client.close().await.unwrap();
    }
}

#[tokio::test(flavor = "current_thread")]
async fn ten_minutes_of_dense_traffic_have_no_jams_or_collisions() {
    for s in &catalog().scenarios {
        let run = TrafficRun {
            density: Density::Dense,
            seed: 1,
            duration_s: 600.0,
            warmup_s: None,
            options: SumoOptions::default(),
        };
        let r = measure(s, &run).await.unwrap();
        assert_eq!(r.teleports, 0, "{}: vehicles teleported (a jam): {r:?}", s.name);
        assert_eq!(r.colliding_vehicles, 0, "{}: background vehicles collided: {r:?}", s.name);
        assert!(r.vehicles_seen > 100, "{}: only {} vehicles in 10 minutes", s.name, r.vehicles_seen);
        let truck =
            r.vehicle_types.get("truck").copied().unwrap_or(0) + r.vehicle_types.get("bus").copied().unwrap_or(0);
        assert!(truck > 0 && r.vehicle_types.len() >= 6, "{}: type mix {:?}", s.name, r.vehicle_types);
    }
}

#[tokio::test(flavor = "current_thread")]
async fn measured_flows_match_the_stated_demand_over_five_seeds() {
    let cat = catalog();
    // t-merge and int-cross share the traffic of t-left and int-left.
    for name in ["t-left", "int-left", "five-way", "roundabout"] {
        let s = cat.get(name).unwrap();
        for density in Density::ALL {
            let mut measured = vec![0.0; s.traffic.approaches.len()];
            let mut waiting = vec![0usize; s.traffic.approaches.len()];
            for seed in 1..=5 {
                let run =
                    TrafficRun { density, seed, duration_s: 600.0, warmup_s: None, options: SumoOptions::default() };
                let r = measure(s, &run).await.unwrap();
                for (i, a) in r.approaches.iter().enumerate() {
                    measured[i] += a.measured_vph / 5.0;
                    waiting[i] += a.waiting_at_end;
                }
            }
            for (i, a) in s.traffic.approaches.iter().enumerate() {
                let stated = s.traffic.approach_vph(i, density);
                let ratio = measured[i] / stated;
                // A queue reaching back to the network edge means the approach is at capacity.
                let capacity_limited = waiting[i] > 0 && ratio < 1.0;
                assert!(
                    (0.85..=1.15).contains(&ratio) || capacity_limited,
                    "{name} {density} {}: measured {:.0} veh/h vs stated {stated:.0}",
                    a.name,
                    measured[i]
                );
            }
        }
    }
}
