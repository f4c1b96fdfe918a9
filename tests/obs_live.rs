//! Observations on live SUMO: the ego's own pixels lie on the drivable area and on its route
//! along the whole route in every scenario, and the graph holds exactly the vehicles SUMO reports
//! in range.

use dqgat::obs::{BevConfig, BevRenderer, GraphConfig, Layer, Observer, Scene, VehicleState};
use dqgat::scenario::{Catalog, Density, EpisodeFiles, Scenario, SumoOptions, TrafficDraw, EGO_ID};
use dqgat::traci::{simulation, vehicle, Client, SumoConfig};
use std::path::PathBuf;
use std::time::Duration;

fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
}

async fn start_with_ego(s: &Scenario, files: &EpisodeFiles, seed: u64, warmup: f64) -> Client {
    let args = s.sumo_args(files, seed, &SumoOptions::default());
    let mut client = Client::start(&SumoConfig { command_timeout: Duration::from_secs(20), ..SumoConfig::new(args) })
        .await
        .expect("SUMO must start (run .ci/setup to install it)");
    client.step_to(warmup).await.unwrap();
    s.insert_ego(&mut client, 600).await.unwrap().unwrap_or_else(|| panic!("{}: the ego was never inserted", s.name));
    client
}

#[tokio::test(flavor = "current_thread")]
async fn ego_pixels_lie_on_drivable_area_and_route_along_every_route() {
    for s in &catalog().scenarios {
        let cfg = BevConfig { channels: vec![Layer::Ego, Layer::Drivable, Layer::Route], ..BevConfig::default() };
        let observer = Observer::new(s, cfg.clone(), GraphConfig::default());
        let renderer = BevRenderer::new(cfg, observer.bev.map().clone());
        let files = EpisodeFiles::write(s, None).unwrap();
        let mut client = start_with_ego(s, &files, 1, 0.0).await;
        client.exec(observer.subscription(EGO_ID)).await.unwrap();
        let (mut frames, mut worst_drivable, mut worst_route, mut edges) = (0, 1.0f64, 1.0f64, Vec::<String>::new());
        loop {
            let subs = client.step().await.unwrap();
            let Some(scene) = Scene::from_context(frames as f64 * 0.1, EGO_ID, &subs) else { break };
            let bev = renderer.render(&scene);
            let ego: Vec<usize> = (0..bev.height * bev.width).filter(|i| bev.plane(0)[*i] != 0).collect();
            let expected = (scene.ego.length / 0.25) * (scene.ego.width / 0.25);
            assert!((ego.len() as f64 - expected).abs() <= 0.15 * expected, "{}: ego covers {} px", s.name, ego.len());
            let on = |ch: usize| ego.iter().filter(|i| bev.plane(ch)[**i] != 0).count() as f64 / ego.len() as f64;
            worst_drivable = worst_drivable.min(on(1));
            worst_route = worst_route.min(on(2));
            frames += 1;
            let edge = client.exec(vehicle::road_id(EGO_ID)).await.unwrap();
            if !edge.starts_with(':') && edges.last() != Some(&edge) {
                edges.push(edge.clone());
            }
            // The episode ends at the goal.
            if s.ego.reached_goal(&edge, client.exec(vehicle::lane_position(EGO_ID)).await.unwrap()) {
                break;
            }
        }
        client.close().await.unwrap();
        println!(
            "{}: {frames} frames, worst share of ego pixels on drivable {worst_drivable:.3}, on route {worst_route:.3}",
            s.name
        );
        assert_eq!(edges, s.ego.route, "{}: drove the whole route", s.name);
        assert!(frames > 50, "{}: {frames} frames", s.name);
        assert_eq!(worst_drivable, 1.0, "{}: ego pixels off the drivable area", s.name);
        assert_eq!(worst_route, 1.0, "{}: ego pixels off its route", s.name);
    }
}

#[tokio::test(flavor = "current_thread")]
async fn graph_nodes_are_the_vehicles_sumo_reports_in_range() {
    let cat = catalog();
    for name in ["int-left", "roundabout"] {
        let s = cat.get(name).unwrap();
        let mut observer = Observer::new(s, BevConfig::default(), GraphConfig::default());
        let draw = TrafficDraw { density: Density::Dense, seed: 4, horizon_s: 200.0 };
        let files = EpisodeFiles::write(s, Some(draw)).unwrap();
        let mut client = start_with_ego(s, &files, 4, s.warmup_s).await;
        client.exec(observer.subscription(EGO_ID)).await.unwrap();
        let mut checked_nodes = 0;
        for step in 0..200 {
            let subs = client.step().await.unwrap();
            let time = client.exec(simulation::time()).await.unwrap();
            let Some(scene) = Scene::from_context(time, EGO_ID, &subs) else { break };
            let obs = observer.observe(scene);
            if step % 10 != 0 {
                continue;
            }
            // Ask SUMO vehicle by vehicle (the slow way) and select with the same rule.
            let frame = obs.scene.ego_frame();
            let region = BevConfig::default();
            let mut expected: Vec<(f64, String, [f64; 2])> = Vec::new();
            for id in client.exec(vehicle::ids()).await.unwrap() {
                if id == EGO_ID {
                    continue;
                }
                let pos = client.exec(vehicle::position(&id)).await.unwrap();
                let v = VehicleState {
                    id: id.clone(),
                    front: [pos.x, pos.y],
                    angle_deg: client.exec(vehicle::angle(&id)).await.unwrap(),
                    speed: 0.0,
                    accel: 0.0,
                    length: client.exec(vehicle::length(&id)).await.unwrap(),
                    width: client.exec(vehicle::width(&id)).await.unwrap(),
                };
                let p = frame.point(v.centre());
                if region.contains(p) {
                    expected.push((p[0].hypot(p[1]), id, p));
                }
            }
            expected.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.cmp(&b.1)));
            expected.truncate(31);
            let got: Vec<&String> = obs.graph.ids[1..].iter().collect();
            let want: Vec<&String> = expected.iter().map(|e| &e.1).collect();
            assert_eq!(got, want, "{name} step {step}");
            for (raw, e) in obs.graph.raw[1..].iter().zip(&expected) {
                assert!(
                    (raw[0] - e.2[0]).abs() < 1e-6 && (raw[1] - e.2[1]).abs() < 1e-6,
                    "{name}: {} at {:?} vs {:?}",
                    e.1,
                    &raw[..2],
                    e.2
                );
            }
            checked_nodes += got.len();
        }
        client.close().await.unwrap();
        assert!(checked_nodes > 20, "{name}: only {checked_nodes} nodes compared");
    }
}
