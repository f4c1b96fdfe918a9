//! The TraCI client against a real `sumo` process on the small junction in tests/nets/cross.

#[path = "common/mod.rs"] // a path, so that tests/sumo_1_28.rs can include this file as a module
mod common;

use common::{start, sumo_args};
use dqgat::traci::constants as c;
use dqgat::traci::vehicle::Departure;
use dqgat::traci::{
    edge, junction, lane, route, simulation, vehicle, vehicletype, Client, Color, Pipeline, TraciError,
};

async fn add_vehicle(client: &mut Client, id: &str, edges: &[&str], depart_pos: &str, speed: &str) {
    let route_id = format!("r_{id}");
    client.exec(route::add(&route_id, edges.iter().map(|e| e.to_string()).collect())).await.unwrap();
    let d = Departure { depart_pos: depart_pos.into(), depart_speed: speed.into(), ..Departure::on_route(route_id) };
    client.exec(vehicle::add(id, &d)).await.unwrap();
}

#[tokio::test]
async fn version_step_and_time() {
    let mut client = start(1, false).await;
    let (api, identifier) = client.version();
    let binary = dqgat::traci::find_sumo_tool("sumo").unwrap();
    assert_eq!(identifier, format!("SUMO {}", dqgat::traci::sumo_version(&binary).unwrap()), "the SUMO we started");
    assert_eq!(api, common::expected_api(identifier));
    assert!(dqgat::traci::install::SUPPORTED_API.contains(&api));
    assert_eq!(client.exec(simulation::delta_t()).await.unwrap(), 0.1);
    for _ in 0..10 {
        client.step().await.unwrap();
    }
    assert!((client.exec(simulation::time()).await.unwrap() - 1.0).abs() < 1e-9);
    client.step_to(5.0).await.unwrap();
    assert!((client.exec(simulation::time()).await.unwrap() - 5.0).abs() < 1e-9);
    client.close().await.unwrap();
}

#[tokio::test]
async fn added_vehicle_reads_back() {
    let mut client = start(1, false).await;
    add_vehicle(&mut client, "probe", &["S2C", "C2N"], "10", "5").await;
    client.step().await.unwrap();
    assert_eq!(client.exec(simulation::departed_ids()).await.unwrap(), vec!["probe"]);
    assert_eq!(client.exec(vehicle::ids()).await.unwrap(), vec!["probe"]);
    assert_eq!(client.exec(vehicle::road_id("probe")).await.unwrap(), "S2C");
    assert_eq!(client.exec(vehicle::lane_id("probe")).await.unwrap(), "S2C_0");
    assert_eq!(client.exec(vehicle::lane_index("probe")).await.unwrap(), 0);
    assert_eq!(client.exec(vehicle::route("probe")).await.unwrap(), vec!["S2C", "C2N"]);
    assert_eq!(client.exec(vehicle::route_index("probe")).await.unwrap(), 0);
    assert_eq!(client.exec(vehicle::type_id("probe")).await.unwrap(), "DEFAULT_VEHTYPE");
    assert_eq!(client.exec(vehicle::length("probe")).await.unwrap(), 5.0);
    assert_eq!(client.exec(vehicle::width("probe")).await.unwrap(), 1.8);
    // Northbound on the minor road: heading 0° (north), x on the right-hand lane centre.
    assert!(client.exec(vehicle::angle("probe")).await.unwrap().abs() < 1e-6);
    let p = client.exec(vehicle::position("probe")).await.unwrap();
    assert!((p.x - 1.75).abs() < 0.01, "{p:?}");
    let lane_pos = client.exec(vehicle::lane_position("probe")).await.unwrap();
    let speed = client.exec(vehicle::speed("probe")).await.unwrap();
    assert!(speed > 4.0 && speed < 8.0, "{speed}");
    assert!(lane_pos >= 10.0, "{lane_pos}");

    // Setters take effect and read back.
    client.exec(vehicle::set_speed_mode("probe", 0)).await.unwrap();
    assert_eq!(client.exec(vehicle::speed_mode("probe")).await.unwrap(), 0);
    let red = Color { r: 255, g: 0, b: 0, a: 255 };
    client.exec(vehicle::set_color("probe", red)).await.unwrap();
    assert_eq!(client.exec(vehicle::color("probe")).await.unwrap(), red);
    client.exec(vehicle::set_speed("probe", 3.0)).await.unwrap();
    client.step().await.unwrap();
    assert!((client.exec(vehicle::speed("probe")).await.unwrap() - 3.0).abs() < 1e-9);
    client.exec(vehicle::set_speed("probe", -1.0)).await.unwrap();
    client.exec(vehicle::set_acceleration("probe", 1.0, 1.0)).await.unwrap();
    client.step().await.unwrap();
    // SUMO blends the commanded acceleration into the step's speed update: close to, not exactly, 1.
    let accel = client.exec(vehicle::acceleration("probe")).await.unwrap();
    assert!(accel > 0.5 && accel <= 1.0 + 1e-9, "{accel}");
    client.exec(vehicle::slow_down("probe", 1.0, 0.5)).await.unwrap();
    let d0 = client.exec(vehicle::distance("probe")).await.unwrap();
    client.step().await.unwrap();
    assert!(client.exec(vehicle::distance("probe")).await.unwrap() > d0);
    client.exec(vehicle::change_target("probe", "C2E")).await.unwrap();
    assert_eq!(client.exec(vehicle::route("probe")).await.unwrap(), vec!["S2C", "C2E"]);
    client.exec(vehicle::set_route("probe", vec!["S2C".into(), "C2W".into()])).await.unwrap();
    assert_eq!(client.exec(vehicle::route("probe")).await.unwrap(), vec!["S2C", "C2W"]);
    client.exec(vehicle::set_type("probe", "DEFAULT_VEHTYPE")).await.unwrap();
    client.exec(vehicle::remove("probe", c::REMOVE_VAPORIZED as i8)).await.unwrap();
    client.step().await.unwrap();
    assert_eq!(client.exec(vehicle::count()).await.unwrap(), 0);
    client.close().await.unwrap();
}

#[tokio::test]
async fn network_getters() {
    let mut client = start(1, false).await;
    assert_eq!(client.exec(lane::width("S2C_0")).await.unwrap(), 3.5);
    let length = client.exec(lane::length("S2C_0")).await.unwrap();
    assert!(length > 180.0 && length < 200.0, "{length}");
    let shape = client.exec(lane::shape("S2C_0")).await.unwrap();
    assert_eq!(shape.len(), 2);
    assert!((shape[0].x - 1.75).abs() < 0.01 && shape[0].y < -190.0, "{shape:?}");
    assert_eq!(client.exec(lane::edge_id("W2C_1")).await.unwrap(), "W2C");
    // Every class is allowed: SUMO 1.15 says so with an empty list, 1.28 lists them all.
    let allowed = client.exec(lane::allowed("S2C_0")).await.unwrap();
    match client.version().0 {
        20 => assert!(allowed.is_empty(), "{allowed:?}"),
        _ => assert!(
            allowed.len() > 25 && ["passenger", "truck", "bicycle"].iter().all(|c| allowed.iter().any(|a| a == c))
        ),
    }
    // The minor approach yields: none of its links has priority; the major approach's do.
    let minor = client.exec(lane::links("S2C_0")).await.unwrap();
    assert_eq!(minor.len(), 3, "{minor:?}");
    assert!(minor.iter().all(|l| !l.has_priority && l.via_lane.starts_with(":C_")), "{minor:?}");
    let major = client.exec(lane::links("W2C_0")).await.unwrap();
    assert!(major.iter().any(|l| l.has_priority && l.direction == "s"), "{major:?}");
    assert_eq!(client.exec(edge::lane_number("W2C")).await.unwrap(), 2);
    let edge_lane = client.exec(lane::shape(edge::lane_id("W2C", 1))).await.unwrap();
    assert_eq!(edge_lane.len(), 2);
    let jshape = client.exec(junction::shape("C")).await.unwrap();
    assert!(jshape.len() >= 4, "{jshape:?}");
    let centre = client.exec(junction::position("C")).await.unwrap();
    assert!(centre.x.abs() < 1e-6 && centre.y.abs() < 1e-6, "{centre:?}");
    assert!(client.exec(junction::ids("")).await.unwrap().contains(&"C".to_string()));
    assert_eq!(client.exec(vehicletype::length("DEFAULT_VEHTYPE")).await.unwrap(), 5.0);
    assert_eq!(client.exec(vehicletype::vehicle_class("DEFAULT_VEHTYPE")).await.unwrap(), "passenger");
    let bbox = client.exec(simulation::net_boundary()).await.unwrap();
    assert_eq!(bbox.len(), 2);
    client.close().await.unwrap();
}

#[tokio::test]
async fn refused_command_keeps_connection_usable() {
    let mut client = start(1, false).await;
    let err = client.exec(vehicle::speed("nobody")).await.unwrap_err();
    assert!(!err.is_fatal(), "{err}");
    let text = err.to_string();
    assert!(text.contains("vehicle.speed(\"nobody\")") && text.contains("nobody"), "{text}");
    assert!(matches!(err, TraciError::Command { .. }));
    client.step().await.unwrap();
    assert!(client.exec(simulation::time()).await.unwrap() > 0.0);
    client.close().await.unwrap();
}

#[tokio::test]
async fn pipeline_is_one_round_trip_in_order() {
    let mut client = start(1, false).await;
    add_vehicle(&mut client, "probe", &["S2C", "C2N"], "10", "5").await;
    client.step().await.unwrap();
    let mut p = Pipeline::new();
    let _ = p.push(vehicle::set_speed_mode("probe", 0));
    let set = p.push(vehicle::set_speed("probe", 2.0));
    let step = p.push(simulation::step());
    let speed = p.push(vehicle::speed("probe"));
    let time = p.push(simulation::time());
    let before = client.exec(vehicle::speed("probe")).await.unwrap();
    let mut replies = client.run(&mut p).await.unwrap();
    replies.take(set).unwrap();
    assert!(replies.take(step).unwrap().is_empty(), "no subscriptions yet");
    // SUMO runs a message's other commands first and its step last, whatever the order sent.
    assert_eq!(replies.take(speed).unwrap(), before);
    assert!((replies.take(time).unwrap() - 0.1).abs() < 1e-9);
    assert!((client.exec(simulation::time()).await.unwrap() - 0.2).abs() < 1e-9);
    assert!((client.exec(vehicle::speed("probe")).await.unwrap() - 2.0).abs() < 1e-9, "the setter acted on the step");
    // Two steps in one message are refused before anything is sent (SUMO would answer only one):
    // the caller's mistake, not SUMO refusing, and the connection stays usable.
    p.clear();
    let _ = p.push(simulation::step());
    let _ = p.push(simulation::step());
    let misuse = client.run(&mut p).await.err().expect("two steps are refused");
    assert!(matches!(misuse, TraciError::Misuse { .. }) && misuse.is_misuse() && !misuse.is_fatal(), "{misuse}");
    assert!(misuse.to_string().contains("at most one simulation step"), "{misuse}");

    // A refused command in the middle: SUMO reports it; what follows is reported too.
    p.clear();
    let bad = p.push(vehicle::speed("nobody"));
    let after = p.push(simulation::time());
    let mut replies = client.run(&mut p).await.unwrap();
    assert!(matches!(replies.take(bad), Err(TraciError::Command { .. })));
    // SUMO answers every command of a message, each with its own status: the refusal does not
    // swallow the commands after it (the same on 1.15 and 1.28).
    let time = replies.take(after).expect("the command after a refused one is answered");
    assert!((time - 0.2).abs() < 1e-9, "{time}");
    assert!(client.exec(simulation::time()).await.is_ok());
    client.close().await.unwrap();
}

#[tokio::test]
async fn load_restarts_with_a_new_seed() {
    async fn record(client: &mut Client) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        for _ in 0..300 {
            client.step().await.unwrap();
            for id in client.exec(simulation::departed_ids()).await.unwrap() {
                let max = client.exec(vehicle::allowed_speed(&id)).await.unwrap();
                out.push((id, max));
            }
        }
        out
    }
    let mut client = start(1, true).await;
    let first = record(&mut client).await;
    assert!(first.len() > 10, "traffic departs: {}", first.len());
    client.load(&sumo_args(2, true)).await.unwrap();
    assert_eq!(client.exec(simulation::time()).await.unwrap(), 0.0);
    let second = record(&mut client).await;
    assert_ne!(first, second, "another seed gives other traffic");
    client.load(&sumo_args(1, true)).await.unwrap();
    assert_eq!(record(&mut client).await, first, "the same seed gives the same traffic");
    client.close().await.unwrap();
}

#[tokio::test]
async fn forced_collision_at_priority_junction_is_reported() {
    let mut client = start(1, false).await;
    // Both 30 m before the junction at 10 m/s with every safety check off (speed mode 32): they meet inside it.
    let major_len = client.exec(lane::length("W2C_0")).await.unwrap();
    let minor_len = client.exec(lane::length("S2C_0")).await.unwrap();
    add_vehicle(&mut client, "major", &["W2C", "C2E"], &format!("{}", major_len - 30.0), "10").await;
    add_vehicle(&mut client, "minor", &["S2C", "C2N"], &format!("{}", minor_len - 30.0), "10").await;
    client.step().await.unwrap();
    for id in ["major", "minor"] {
        client.exec(vehicle::set_speed_mode(id, 32)).await.unwrap();
        client.exec(vehicle::set_speed(id, 10.0)).await.unwrap();
    }
    let mut found = Vec::new();
    for _ in 0..100 {
        client.step().await.unwrap();
        let collisions = client.exec(simulation::collisions()).await.unwrap();
        if !collisions.is_empty() {
            let ids = client.exec(simulation::colliding_ids()).await.unwrap();
            assert_eq!(client.exec(simulation::colliding_number()).await.unwrap() as usize, ids.len());
            found = collisions;
            break;
        }
    }
    assert_eq!(found.len(), 1, "exactly one collision: {found:?}");
    let col = &found[0];
    let mut pair = [col.collider.as_str(), col.victim.as_str()];
    pair.sort();
    assert_eq!(pair, ["major", "minor"]);
    assert!(col.lane.starts_with(":C_"), "inside the junction: {col:?}");
    assert_eq!(col.kind, "junction");
    client.close().await.unwrap();
}
