//! BEV and vehicle graph on synthetic scenes with known answers (no SUMO): where a vehicle lands,
//! that nothing is mirrored, that the front bumper becomes the centre, and that the observation
//! does not depend on how the world is rotated.

use dqgat::obs::graph::{FEATURES, NORMALISATION};
use dqgat::obs::map::{StaticMap, DRIVABLE, ROUTE};
use dqgat::obs::raster::BitGrid;
use dqgat::obs::{BevConfig, BevRenderer, GraphBuilder, GraphConfig, Layer, Scene, VehicleState};
use std::sync::Arc;

fn car(id: &str, centre: [f64; 2], angle_deg: f64, length: f64, width: f64) -> VehicleState {
    // SUMO reports the front bumper: half a length ahead of the centre along the heading.
    let yaw = (90.0 - angle_deg).to_radians();
    let front = [centre[0] + yaw.cos() * length / 2.0, centre[1] + yaw.sin() * length / 2.0];
    VehicleState { id: id.into(), front, angle_deg, speed: 5.0, accel: 1.0, length, width }
}

fn empty_map() -> Arc<StaticMap> {
    Arc::new(StaticMap::from_grid([-200.0, -200.0], 0.125, BitGrid::new(3200, 3200)))
}

/// Occupied pixels of a channel as (row, col).
fn pixels(bev: &dqgat::obs::Bev, ch: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for r in 0..bev.height {
        for c in 0..bev.width {
            if bev.at(ch, r, c) != 0 {
                out.push((r, c));
            }
        }
    }
    out
}

fn mean(px: &[(usize, usize)]) -> (f64, f64) {
    let n = px.len() as f64;
    (px.iter().map(|p| p.0 as f64).sum::<f64>() / n, px.iter().map(|p| p.1 as f64).sum::<f64>() / n)
}

#[test]
fn default_bev_is_200_by_280_by_3() {
    let cfg = BevConfig::default();
    assert_eq!((cfg.channels.len(), cfg.height(), cfg.width()), (3, 200, 280));
    let map = empty_map();
    let scene = Scene { time: 0.0, ego: car("ego", [0.0, 0.0], 0.0, 4.6, 1.9), others: vec![] };
    let bev = BevRenderer::new(cfg, map.clone()).render(&scene);
    assert_eq!(bev.data.len(), 3 * 200 * 280);
    assert!(bev.data.iter().all(|v| *v <= 1), "binary");
}

#[test]
fn vehicle_ten_metres_ahead_of_a_north_facing_ego_lands_at_the_expected_pixels() {
    let map = empty_map();
    let cfg = BevConfig { channels: vec![Layer::Ego, Layer::Others], ..BevConfig::default() };
    let ego = car("ego", [3.3, -7.1], 0.0, 4.6, 1.9);
    let other = car("a", [3.3, 2.9], 0.0, 4.0, 2.0);
    let scene = Scene { time: 0.0, ego, others: vec![other] };
    let bev = BevRenderer::new(cfg, map.clone()).render(&scene);
    // The ego's centre is 35 m from the top and 35 m from the left: rows 130.8..149.2, columns 136.2..143.8.
    let ego_px = pixels(&bev, 0);
    assert_eq!(ego_px.len(), 18 * 8, "4.6 x 1.9 m at 0.25 m/px");
    assert_eq!(mean(&ego_px), (139.5, 139.5));
    // 10 m ahead = 40 rows up; 4 x 2 m = 16 x 8 pixels.
    let other_px = pixels(&bev, 1);
    assert_eq!(other_px.len(), 16 * 8);
    assert_eq!(mean(&other_px), (99.5, 139.5));
    assert_eq!(other_px.iter().map(|p| p.0).min(), Some(92));
    assert_eq!(other_px.iter().map(|p| p.0).max(), Some(107));
    // The graph: x forward 10 m, y 0, same heading, same velocity.
    let mut g = GraphBuilder::new(GraphConfig::default(), BevConfig::default());
    let graph = g.build(&scene);
    assert_eq!(graph.ids, ["ego", "a"]);
    let f = &graph.raw[1];
    let expect = [10.0, 0.0, 10.0, 0.0, 5.0, 0.0, 1.0, 0.0, 2.0, 4.0];
    for k in 0..FEATURES {
        assert!((f[k] - expect[k]).abs() < 1e-9, "feature {k}: {} vs {}", f[k], expect[k]);
    }
    let ego_f = &graph.raw[0];
    assert!(ego_f[0].abs() < 1e-9 && ego_f[1].abs() < 1e-9 && (ego_f[4] - 5.0).abs() < 1e-9, "{ego_f:?}");
    let n = graph.normalised();
    assert_eq!(n.len(), 32);
    assert!((n[1][0] as f64 - 10.0 / NORMALISATION[0]).abs() < 1e-6);
    assert_eq!(&graph.mask()[..3], &[1.0, 1.0, 0.0]);
}

#[test]
fn vehicles_behind_left_and_right_land_on_their_own_side() {
    let map = empty_map();
    let cfg = BevConfig { channels: vec![Layer::Others], ..BevConfig::default() };
    // Ego faces east: ahead is +x, left is +y.
    let ego = car("ego", [50.0, 20.0], 90.0, 4.6, 1.9);
    let cases = [
        ("behind", [42.0, 20.0], (171.5, 139.5), [-8.0, 0.0]),
        ("left", [50.0, 30.0], (139.5, 99.5), [0.0, 10.0]),
        ("right", [50.0, 10.0], (139.5, 179.5), [0.0, -10.0]),
        ("ahead-left", [60.0, 25.0], (99.5, 119.5), [10.0, 5.0]),
    ];
    for (name, centre, (row, col), xy) in cases {
        let other = car(name, centre, 90.0, 4.0, 2.0);
        let scene = Scene { time: 0.0, ego: ego.clone(), others: vec![other] };
        let bev = BevRenderer::new(cfg.clone(), map.clone()).render(&scene);
        let m = mean(&pixels(&bev, 0));
        assert!((m.0 - row).abs() < 1e-9 && (m.1 - col).abs() < 1e-9, "{name}: at {m:?}, expected ({row}, {col})");
        let graph = GraphBuilder::new(GraphConfig::default(), BevConfig::default()).build(&scene);
        let f = &graph.raw[1];
        assert!((f[0] - xy[0]).abs() < 1e-9 && (f[1] - xy[1]).abs() < 1e-9, "{name}: graph x, y = {:?}", &f[..2]);
    }
}

/// Rotates a world point about `pivot` by `a` radians counter-clockwise.
fn rotate(p: [f64; 2], pivot: [f64; 2], a: f64) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    let (x, y) = (p[0] - pivot[0], p[1] - pivot[1]);
    [pivot[0] + c * x - s * y, pivot[1] + s * x + c * y]
}

fn rotated(v: &VehicleState, pivot: [f64; 2], deg: f64) -> VehicleState {
    VehicleState {
        front: rotate(v.front, pivot, deg.to_radians()),
        angle_deg: (v.angle_deg - deg).rem_euclid(360.0),
        ..v.clone()
    }
}

#[test]
fn the_same_scene_rotated_by_any_angle_gives_the_same_observation() {
    let map = empty_map();
    let cfg = BevConfig {
        channels: vec![Layer::Vehicles, Layer::Ego, Layer::Others, Layer::OthersSpeedX],
        ..BevConfig::default()
    };
    let renderer = BevRenderer::new(cfg, map.clone());
    let ego = car("ego", [1.37, -2.11], 17.0, 4.6, 1.9);
    let others = vec![
        car("a", [6.13, 13.71], 100.0, 4.5, 1.8),
        car("b", [-12.4, 3.3], 200.0, 12.5, 2.5),
        car("c", [20.2, -8.9], 300.0, 3.7, 1.65),
    ];
    let base_scene = Scene { time: 1.0, ego: ego.clone(), others: others.clone() };
    let base = renderer.render(&base_scene);
    let base_graph = GraphBuilder::new(GraphConfig::default(), BevConfig::default()).build(&base_scene);
    for deg in [13.0, 90.0, 137.5, 180.0, 271.0, 333.3] {
        let pivot = [5.5, -3.25];
        let scene = Scene {
            time: 1.0,
            ego: rotated(&ego, pivot, deg),
            others: others.iter().map(|v| rotated(v, pivot, deg)).collect(),
        };
        let bev = renderer.render(&scene);
        let differing = base.data.iter().zip(&bev.data).filter(|(a, b)| a != b).count();
        let occupied = base.data.iter().filter(|v| **v != 0).count();
        // Floating-point rounding may move a pixel whose centre lies on an edge; nothing more.
        assert!(differing * 200 <= occupied, "{deg}°: {differing} of {occupied} pixels differ");
        let graph = GraphBuilder::new(GraphConfig::default(), BevConfig::default()).build(&scene);
        assert_eq!(graph.ids, base_graph.ids);
        for (a, b) in graph.raw.iter().zip(&base_graph.raw) {
            for k in 0..FEATURES {
                assert!((a[k] - b[k]).abs() < 1e-9, "{deg}°: feature {k} {} vs {}", a[k], b[k]);
            }
        }
    }
}

#[test]
fn static_layers_follow_the_map_and_markings_are_carved() {
    // A 7 m wide road going north through the origin, its centre line marked, route on its right half.
    let mut map = StaticMap::from_grid([-200.0, -200.0], 0.125, BitGrid::new(3200, 3200));
    let px = |x: f64, y: f64| [(x + 200.0) / 0.125, (y + 200.0) / 0.125];
    map.grid.fill_polygon(&[px(-3.5, -100.0), px(3.5, -100.0), px(3.5, 100.0), px(-3.5, 100.0)], DRIVABLE);
    map.grid.fill_polygon(&[px(0.0, -100.0), px(3.5, -100.0), px(3.5, 100.0), px(0.0, 100.0)], ROUTE);
    map.grid.stroke_polyline(&[px(0.0, -100.0), px(0.0, 100.0)], 2.0, dqgat::obs::map::MARKING);
    let renderer = BevRenderer::new(BevConfig::default(), Arc::new(map));
    // Ego facing north on the right half.
    let scene = Scene { time: 0.0, ego: car("ego", [1.8, 0.0], 0.0, 4.6, 1.9), others: vec![] };
    let bev = renderer.render(&scene);
    let row = 20; // far ahead, no vehicle
    let road: Vec<usize> = (0..280).filter(|c| bev.at(0, row, *c) == 1).collect();
    let route: Vec<usize> = (0..280).filter(|c| bev.at(1, row, *c) == 1).collect();
    // The road spans x in [-3.5, 3.5] = left 5.25 .. -1.75 m of the ego: columns 119..147, minus the marking.
    assert_eq!(route.first(), Some(&133));
    assert_eq!(route.last(), Some(&146));
    assert_eq!(road.first(), Some(&119));
    assert_eq!(road.last(), Some(&146));
    assert!(road.len() < 28, "the marking is carved out of the road: {road:?}");
    assert_eq!(bev.at(0, row, 132), 0, "marking at the centre line (column 132)");
    // Facing south instead: the road is mirrored about the ego, as seen from the other direction.
    let south = Scene { time: 0.0, ego: car("ego", [-1.8, 0.0], 180.0, 4.6, 1.9), others: vec![] };
    let bev = renderer.render(&south);
    let route_s: Vec<usize> = (0..280).filter(|c| bev.at(1, row, *c) == 1).collect();
    assert_eq!(route_s.first(), Some(&119), "the route is now on the left");
}

#[test]
fn graph_keeps_the_nearest_within_the_region_up_to_the_maximum() {
    let ego = car("ego", [0.0, 0.0], 0.0, 4.6, 1.9);
    let mut others: Vec<VehicleState> = (0..40)
        .map(|i| car(&format!("v{i}"), [(i as f64) * 1.3 - 20.0, 5.0 + i as f64 * 0.7], 0.0, 4.0, 2.0))
        .collect();
    others.push(car("far-behind", [0.0, -20.0], 0.0, 4.0, 2.0)); // 20 m behind: outside (15 m)
    others.push(car("far-left", [-40.0, 0.0], 0.0, 4.0, 2.0)); // 40 m left: outside (35 m)
    let scene = Scene { time: 0.0, ego, others };
    let g = GraphBuilder::new(GraphConfig::default(), BevConfig::default()).build(&scene);
    assert_eq!(g.raw.len(), 32);
    assert_eq!(g.ids[0], "ego");
    assert!(!g.ids.iter().any(|id| id.starts_with("far")));
    let d: Vec<f64> = g.raw[1..].iter().map(|f| f[2]).collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1]), "nearest first");
    let r = GraphBuilder::new(
        GraphConfig { max_nodes: 8, radius_m: Some(100.0), ..Default::default() },
        BevConfig::default(),
    )
    .build(&scene);
    assert_eq!(r.raw.len(), 8);
    assert!(r.mask().iter().all(|m| *m == 1.0));
}

#[test]
fn acceleration_includes_the_turn_from_the_yaw_rate() {
    let mut g = GraphBuilder::new(GraphConfig::default(), BevConfig::default());
    let ego = car("ego", [0.0, 0.0], 0.0, 4.6, 1.9);
    let mut turning = car("t", [0.0, 10.0], 0.0, 4.0, 2.0);
    turning.accel = 0.0;
    g.build(&Scene { time: 0.0, ego: ego.clone(), others: vec![turning.clone()] });
    // 0.1 s later it heads 5.73° (0.1 rad) to the left: yaw rate 1 rad/s at 5 m/s = 5 m/s² to the left.
    turning.angle_deg = -0.1f64.to_degrees();
    let graph = g.build(&Scene { time: 0.1, ego, others: vec![turning] });
    let f = &graph.raw[1];
    let (ax, ay) = (f[6], f[7]);
    let expect = [-5.0 * 0.1f64.sin(), 5.0 * 0.1f64.cos()];
    assert!((ax - expect[0]).abs() < 1e-9 && (ay - expect[1]).abs() < 1e-9, "a = ({ax}, {ay})");
}
