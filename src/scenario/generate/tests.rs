use super::config::{Count, Span};
use super::draw::{min_separation, turn_deg, Movement, RightOfWay};
use super::*;
use proptest::prelude::*;

fn meta(draw: JunctionDraw, seed: u64) -> GeneratedMeta {
    GeneratedMeta {
        generator: "dqgat test".into(),
        requested: draw.family,
        seed,
        split: Split::Train,
        draw_index: 0,
        rejected: vec![],
        checks: None,
        draw,
    }
}

fn within(x: f64, s: Span) -> bool {
    x >= s[0] - 1e-9 && x <= s[1] + 1e-9
}

fn within_count(x: u32, c: Count) -> bool {
    x >= c[0] && x <= c[1]
}

#[test]
fn the_same_seed_draws_the_same_files_and_another_seed_other_ones() {
    let cfg = GeneratorConfig::default();
    for family in Family::DRAWN {
        let files = |seed| {
            let d = draw_one(family, seed, 0, &cfg).or_else(|_| draw_one(family, seed, 1, &cfg)).unwrap();
            write::files(&d, &meta(d.clone(), seed), &cfg.task).unwrap_or_default()
        };
        assert_eq!(files(7), files(7), "{family}");
        assert_ne!(files(7), files(8), "{family}");
    }
}

#[test]
fn a_mixed_seed_keeps_its_family_whatever_draw_passes() {
    let cfg = GeneratorConfig::default();
    for seed in 0..50 {
        let families: std::collections::BTreeSet<Family> =
            (0..6).filter_map(|i| draw_one(Family::Mixed, seed, i, &cfg).ok()).map(|d| d.family).collect();
        assert!(families.len() <= 1, "seed {seed}: {families:?}");
    }
}

#[test]
fn the_mixed_family_draws_every_family_of_its_mix() {
    let cfg = GeneratorConfig::default();
    let drawn: std::collections::BTreeSet<Family> =
        (0..200).filter_map(|s| draw_one(Family::Mixed, s, 0, &cfg).ok()).map(|d| d.family).collect();
    assert_eq!(drawn.len(), Family::DRAWN.len(), "{drawn:?}");
}

#[test]
fn a_request_across_the_split_or_beyond_the_test_seeds_is_refused() {
    let req = |seed, count| Request {
        family: Family::T,
        seed,
        count,
        out: std::env::temp_dir().join("dqgat-never-written"),
        config: GeneratorConfig::default(),
        jobs: 1,
    };
    assert_eq!(check_request(&req(0, 10)).unwrap(), Split::Train);
    assert_eq!(check_request(&req(1_000_000_000, 10)).unwrap(), Split::Test);
    assert!(check_request(&req(999_999_995, 10)).unwrap_err().to_string().contains("generate each split separately"));
    assert!(check_request(&req(1_999_999_999, 2)).unwrap_err().to_string().contains("beyond the test seeds"));
    assert!(check_request(&req(5, 0)).is_err());
}

#[test]
fn turns_are_signed_left_positive() {
    let cfg = GeneratorConfig::default();
    let mut d = draw_one(Family::Cross, 3, 0, &cfg).unwrap();
    for (a, deg) in d.arm.iter_mut().zip([0.0, 90.0, 180.0, 270.0]) {
        a.angle_deg = deg;
    }
    // From the south arm (270°, heading north): east is a right turn, west a left, north straight.
    assert_eq!(turn_deg(&d.arm, 3, 0), -90.0);
    assert_eq!(turn_deg(&d.arm, 3, 2), 90.0);
    assert_eq!(turn_deg(&d.arm, 3, 1), 0.0);
}

#[test]
fn a_ring_too_small_for_its_arms_is_rejected_before_netconvert() {
    let cfg = GeneratorConfig::default();
    let mut d = (0..50).find_map(|s| draw_one(Family::Roundabout, s, 0, &cfg).ok()).unwrap();
    d.ring.as_mut().unwrap().radius_m = 3.0;
    let err = write::files(&d, &meta(d.clone(), 1), &cfg.task).unwrap_err();
    assert!(err.contains("the ring is too small for its arms' roads"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 240, ..ProptestConfig::default() })]

    /// Every drawn value lies in its configured range and neighbouring arms keep the minimum angle.
    #[test]
    fn every_drawn_value_lies_in_its_configured_range(seed in 0u64..1_000_000_000, family in 0usize..7) {
        let cfg = GeneratorConfig::default();
        let requested = if family == 6 { Family::Mixed } else { Family::DRAWN[family] };
        let Ok(d) = draw_one(requested, seed, 0, &cfg) else { return Ok(()) };
        let angles: Vec<f64> = d.arm.iter().map(|a| a.angle_deg).collect();
        prop_assert!(min_separation(&angles) >= cfg.arms.min_angle_deg, "{angles:?}");
        if d.family == Family::Merge {
            // Role order: the exit east, the entry west, the ramp from the south-west.
            let dist = |x: f64, to: f64| { let d = (x - to).rem_euclid(360.0); d.min(360.0 - d) };
            prop_assert!(dist(angles[0], 0.0) <= cfg.arms.jitter_deg + 1e-9 && dist(angles[1], 180.0) <= cfg.arms.jitter_deg + 1e-9);
            prop_assert!(within(angles[2], [180.0 + cfg.arms.merge_angle_deg[0], 180.0 + cfg.arms.merge_angle_deg[1]]));
            prop_assert!(!d.arm[0].inbound && d.arm[0].outbound && d.arm[2].inbound && !d.arm[2].outbound);
        } else {
            prop_assert!(angles.windows(2).all(|w| w[0] <= w[1]));
        }
        let n = d.arm.len() as u32;
        match d.family {
            Family::T | Family::Y | Family::Merge => prop_assert_eq!(n, 3),
            Family::Cross => prop_assert_eq!(n, 4),
            Family::Multi => prop_assert!(within_count(n, cfg.arms.multi)),
            Family::Roundabout => prop_assert!(within_count(n, cfg.roundabout.arms)),
            Family::Mixed => prop_assert!(false, "a draw names the family it drew"),
        }
        for (i, a) in d.arm.iter().enumerate() {
            prop_assert!(within(a.length_m, cfg.arms.length_m));
            prop_assert!(within(a.lane_width_m, cfg.roads.lane_width_m));
            prop_assert!(within(a.speed_kmh, cfg.roads.speed_kmh));
            let lanes = match (&d.ring, a.major) {
                (Some(r), _) => [1, r.lanes],
                (None, true) => cfg.roads.major_lanes,
                (None, false) => cfg.roads.minor_lanes,
            };
            prop_assert!(within_count(a.lanes, lanes));
            let (regular, dense) = match d.right_of_way {
                RightOfWay::Roundabout => (cfg.traffic.roundabout.regular, cfg.traffic.roundabout.dense),
                RightOfWay::RightBeforeLeft => (cfg.traffic.right_before_left.regular, cfg.traffic.right_before_left.dense),
                RightOfWay::AllwayStop => (cfg.traffic.allway_stop.regular, cfg.traffic.allway_stop.dense),
                _ if a.major => (cfg.traffic.major.regular, cfg.traffic.major.dense),
                _ => (cfg.traffic.minor.regular, cfg.traffic.minor.dense),
            };
            if a.inbound {
                // Approaches sharing a junction's capacity are scaled down (never up).
                let scale = super::draw::demand_scale(&d, i);
                prop_assert!(scale > 0.0 && scale <= 1.0);
                prop_assert!(within(a.vph_regular, [regular[0] * scale - 0.5, regular[1] * scale + 0.5]));
                prop_assert!(a.vph_dense >= a.vph_regular);
                prop_assert!(a.vph_dense <= dense[1] * scale + 0.5);
            } else {
                prop_assert_eq!(a.vph_regular, 0.0);
            }
        }
        if let Some(r) = &d.ring {
            prop_assert!(within(r.radius_m, cfg.roundabout.radius_m));
            prop_assert!(within_count(r.lanes, cfg.roundabout.ring_lanes));
            prop_assert!(within(r.speed_kmh, cfg.roundabout.ring_speed_kmh));
        }
        let major: Vec<&super::draw::ArmDraw> = d.arm.iter().filter(|a| a.major).collect();
        if let [a, b] = major[..] {
            prop_assert_eq!(a.lanes, b.lanes, "a major road keeps its lanes");
        }
        let ego = &d.ego;
        prop_assert!(ego.arm != ego.exit && d.arm[ego.arm].inbound && d.arm[ego.exit].outbound);
        prop_assert!(!d.arm[ego.arm].major || d.family == Family::Merge || d.ring.is_some(), "the ego yields");
        prop_assert_eq!(ego.movement == Movement::Merge, d.family == Family::Merge);
        let shares: f64 = d.vtype.iter().map(|t| t.share).sum();
        prop_assert!((shares - 1.0).abs() < 0.01);
        for t in &d.vtype {
            prop_assert!(within(t.sigma, cfg.traffic.sigma));
        }
    }
}
