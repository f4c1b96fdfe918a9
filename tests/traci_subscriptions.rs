//! Variable and context subscriptions against live SUMO: results equal the plain getters.

#[path = "common/mod.rs"] // a path, so that tests/sumo_1_28.rs can include this file as a module
mod common;

use common::{start, start_dense};
use dqgat::traci::constants as c;
use dqgat::traci::filter::{add_filter, Filter};
use dqgat::traci::vehicle::Departure;
use dqgat::traci::{route, simulation, vehicle, Client, Position2D, SubscriptionResponse};
use std::collections::BTreeSet;

const VARS: [u8; 6] = [c::VAR_POSITION, c::VAR_ANGLE, c::VAR_SPEED, c::VAR_ACCELERATION, c::VAR_LENGTH, c::VAR_WIDTH];
const RADIUS: f64 = 50.0;

async fn spawn_ego(client: &mut Client, depart_pos: f64) {
    client.exec(route::add("ego_route", vec!["S2C".into(), "C2N".into()])).await.unwrap();
    let d = Departure { depart_pos: depart_pos.to_string(), ..Departure::on_route("ego_route") };
    client.exec(vehicle::add("ego", &d)).await.unwrap();
    // Insertion waits for a gap; subscribe only once the ego is on the road.
    for _ in 0..600 {
        client.step().await.unwrap();
        if client.exec(vehicle::ids()).await.unwrap().iter().any(|id| id == "ego") {
            return;
        }
    }
    panic!("the ego never departed");
}

fn context_ids(subs: &[SubscriptionResponse]) -> BTreeSet<String> {
    let ego = subs.iter().find(|s| s.object_id == "ego" && s.context_objects().is_some()).expect("context result");
    ego.context_objects().unwrap().iter().map(|(id, _)| id.clone()).collect()
}

#[tokio::test]
async fn context_subscription_returns_exactly_the_vehicles_within_the_radius() {
    let mut client = start_dense(7).await;
    client.step_to(60.0).await.unwrap();
    spawn_ego(&mut client, 100.0).await;
    client.exec(vehicle::set_speed("ego", 2.0)).await.unwrap();
    let first =
        client.exec(vehicle::subscribe_context("ego", c::CMD_GET_VEHICLE_VARIABLE, RADIUS, &VARS)).await.unwrap();
    assert!(first.is_some(), "subscribing returns the current results");
    let mut checked_objects = 0;
    for _ in 0..100 {
        let subs = client.step().await.unwrap();
        assert_eq!(subs.len(), 1);
        let objects = subs[0].context_objects().unwrap();
        // Exactly the vehicles within the radius (front bumpers, as SUMO measures), ego included.
        assert_eq!(context_ids(&subs), within_radius(&mut client).await);
        // Every value equals the plain getter's.
        for (id, vars) in objects {
            assert_eq!(
                vars.get::<Position2D>(c::VAR_POSITION),
                Some(Ok(client.exec(vehicle::position(id)).await.unwrap()))
            );
            assert_eq!(vars.get::<f64>(c::VAR_ANGLE), Some(Ok(client.exec(vehicle::angle(id)).await.unwrap())));
            assert_eq!(vars.get::<f64>(c::VAR_SPEED), Some(Ok(client.exec(vehicle::speed(id)).await.unwrap())));
            assert_eq!(
                vars.get::<f64>(c::VAR_ACCELERATION),
                Some(Ok(client.exec(vehicle::acceleration(id)).await.unwrap()))
            );
            assert_eq!(vars.get::<f64>(c::VAR_LENGTH), Some(Ok(client.exec(vehicle::length(id)).await.unwrap())));
            assert_eq!(vars.get::<f64>(c::VAR_WIDTH), Some(Ok(client.exec(vehicle::width(id)).await.unwrap())));
            checked_objects += 1;
        }
    }
    assert!(checked_objects > 300, "the scene had traffic around the ego: {checked_objects}");
    client.close().await.unwrap();
}

#[tokio::test]
async fn variable_subscription_delivers_with_each_step() {
    let mut client = start(7, true).await;
    client.step_to(30.0).await.unwrap();
    spawn_ego(&mut client, 100.0).await;
    client.step().await.unwrap();
    client.exec(vehicle::subscribe("ego", &[c::VAR_SPEED, c::VAR_ROAD_ID])).await.unwrap();
    client.exec(simulation::subscribe("", &[c::VAR_TIME, c::VAR_DEPARTED_VEHICLES_IDS])).await.unwrap();
    for _ in 0..20 {
        let subs = client.step().await.unwrap();
        assert_eq!(subs.len(), 2);
        let ego = subs.iter().find(|s| s.object_id == "ego").unwrap().variables().unwrap();
        assert_eq!(ego.get::<f64>(c::VAR_SPEED), Some(Ok(client.exec(vehicle::speed("ego")).await.unwrap())));
        assert_eq!(ego.get::<String>(c::VAR_ROAD_ID), Some(Ok(client.exec(vehicle::road_id("ego")).await.unwrap())));
        let sim = subs.iter().find(|s| s.object_id.is_empty()).unwrap().variables().unwrap();
        assert_eq!(sim.get::<f64>(c::VAR_TIME), Some(Ok(client.exec(simulation::time()).await.unwrap())));
    }
    // Unsubscribing (no variables) stops the deliveries.
    assert!(client.exec(vehicle::subscribe("ego", &[])).await.unwrap().is_none());
    assert_eq!(client.step().await.unwrap().len(), 1);
    client.close().await.unwrap();
}

/// IDs of the vehicles within `RADIUS` of the ego's front bumper, from plain getters.
async fn within_radius(client: &mut Client) -> BTreeSet<String> {
    let ego = client.exec(vehicle::position("ego")).await.unwrap();
    let mut out = BTreeSet::new();
    for id in client.exec(vehicle::ids()).await.unwrap() {
        let p = client.exec(vehicle::position(&id)).await.unwrap();
        if (p.x - ego.x).hypot(p.y - ego.y) <= RADIUS {
            out.insert(id);
        }
    }
    out
}

#[tokio::test]
async fn every_context_filter_of_sumo_1_15_is_accepted_and_narrows_the_result() {
    let filters = [
        Filter::Lanes(vec![0, 1, -1]),
        Filter::NoOpposite,
        Filter::DownstreamDistance(30.0),
        Filter::UpstreamDistance(10.0),
        Filter::LeadFollow(vec![0, 1]),
        Filter::Turn(20.0),
        Filter::VClass(vec!["passenger".into()]),
        Filter::VType(vec!["no-such-type".into()]),
        Filter::FieldOfVision(90.0),
        Filter::LateralDistance(5.0),
    ];
    let mut client = start_dense(7).await;
    // Waiting 15 m before the junction, where the major road's traffic is in range, while traffic builds up.
    let stop = client.exec(dqgat::traci::lane::length("S2C_0")).await.unwrap() - 15.0;
    spawn_ego(&mut client, stop).await;
    client.exec(vehicle::set_speed("ego", 0.0)).await.unwrap();
    client.step_to(60.0).await.unwrap();
    for filter in filters {
        client
            .exec(vehicle::subscribe_context("ego", c::CMD_GET_VEHICLE_VARIABLE, RADIUS, &[c::VAR_SPEED]))
            .await
            .unwrap();
        for command in add_filter(filter.clone()) {
            client.exec(command).await.unwrap_or_else(|e| panic!("{filter:?}: {e}"));
        }
        let in_range = within_radius(&mut client).await;
        assert!(in_range.len() > 5, "traffic around the ego: {in_range:?}");
        let filtered = context_ids(&client.step().await.unwrap());
        let in_range_after = within_radius(&mut client).await;
        let all: BTreeSet<String> = client.exec(vehicle::ids()).await.unwrap().into_iter().collect();
        assert!(filtered.is_subset(&all), "{filter:?}: {filtered:?}");
        // Road-network filters measure the range along the lanes; the others keep the circle.
        match filter {
            Filter::VType(_) => assert!(filtered.iter().all(|id| id == "ego"), "unknown type: {filtered:?}"),
            Filter::VClass(_) => assert_eq!(filtered, in_range_after, "all traffic is passenger"),
            // SUMO 1.15 ignores no-opposite on a geographic range (it warns: combine it with lanes).
            Filter::NoOpposite => assert_eq!(filtered, in_range_after),
            Filter::FieldOfVision(_) => {
                assert!(filtered.is_subset(&in_range_after) && filtered.len() < in_range_after.len(), "{filtered:?}")
            }
            Filter::LeadFollow(_) => assert!(filtered.len() <= 5, "leader and follower on two lanes: {filtered:?}"),
            _ => assert!(filtered != in_range_after, "{filter:?} changes the selection: {filtered:?}"),
        }
        // Filters accumulate on a subscription: end it so the next filter starts from a fresh one.
        client.exec(vehicle::subscribe_context("ego", c::CMD_GET_VEHICLE_VARIABLE, RADIUS, &[])).await.unwrap();
    }
    client.close().await.unwrap();
}
