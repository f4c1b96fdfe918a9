//! Whether a generated junction reproduces a canonical one: a layout signature — the arms in
//! order round the junction, each by its angle from the ego's arm, its lanes per direction and its
//! speed limit — read from a draw or from any scenario's net, and a comparison with tolerances
//! well inside what the canonical nets' own drawing would distinguish. The generalist's training
//! pool must not contain the six canonical junctions it is tested on zero-shot (issue 38).

use super::draw::JunctionDraw;
use crate::scenario::catalog::point_along;
use crate::scenario::Scenario;

/// Angles closer than this are the same, degrees.
pub const SAME_ANGLE_DEG: f64 = 5.0;
/// Speed limits closer than this are the same, km/h.
pub const SAME_SPEED_KMH: f64 = 5.0;

/// The six canonical junctions' layouts (`sumo-nets/`), as (angle from the ego's arm, lanes per
/// direction, km/h) per arm; a unit test reads them from the nets, so they cannot drift.
pub const CANONICAL: [(&str, &[ArmRow]); 6] = [
    ("five-way", &[(0.0, 1, 50.0), (90.0, 2, 50.0), (140.0, 1, 50.0), (220.0, 1, 50.0), (270.0, 2, 50.0)]),
    ("int-cross", &[(0.0, 2, 50.0), (90.0, 2, 50.0), (180.0, 2, 50.0), (270.0, 2, 50.0)]),
    ("int-left", &[(0.0, 2, 50.0), (90.0, 2, 50.0), (180.0, 2, 50.0), (270.0, 2, 50.0)]),
    ("roundabout", &[(0.0, 1, 50.0), (90.0, 1, 50.0), (180.0, 1, 50.0), (270.0, 1, 50.0)]),
    ("t-left", &[(0.0, 1, 50.0), (90.0, 1, 50.0), (270.0, 1, 50.0)]),
    ("t-merge", &[(0.0, 1, 50.0), (90.0, 1, 50.0), (270.0, 1, 50.0)]),
];

/// One arm as [`CANONICAL`] writes it: angle from the ego's arm (degrees), lanes, km/h.
pub type ArmRow = (f64, u32, f64);

/// The canonical junction a draw reproduces, if any (the generator redraws it).
pub fn reproduces(d: &JunctionDraw) -> Option<&'static str> {
    let layout = Layout::of_draw(d);
    CANONICAL.iter().find(|(_, arms)| layout.same_as(&canonical_layout(arms))).map(|(name, _)| *name)
}

fn canonical_layout(arms: &[ArmRow]) -> Layout {
    Layout {
        arms: arms.iter().map(|&(angle_deg, lanes, speed_kmh)| ArmSignature { angle_deg, lanes, speed_kmh }).collect(),
    }
}

/// One arm of a layout.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSignature {
    /// Counter-clockwise from the ego's arm, degrees in [0, 360).
    pub angle_deg: f64,
    /// Lanes per direction (the more of the two directions).
    pub lanes: u32,
    /// Speed limit, km/h.
    pub speed_kmh: f64,
}

/// A junction's arms, the ego's first, then counter-clockwise.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The arms.
    pub arms: Vec<ArmSignature>,
}

impl Layout {
    /// The layout a draw describes.
    pub fn of_draw(d: &JunctionDraw) -> Layout {
        let ego = d.arm.get(d.ego.arm).map_or(0.0, |a| a.angle_deg);
        let arms = d
            .arm
            .iter()
            .map(|a| ArmSignature { angle_deg: relative(a.angle_deg, ego), lanes: a.lanes, speed_kmh: a.speed_kmh })
            .collect();
        Layout::sorted(arms)
    }

    /// The layout of a scenario's net: each dead end is an arm's far end; its angle is taken from
    /// the centroid of the other junctions (the junction, or a roundabout's ring), its lanes and
    /// speed from the roads that touch it, and the ego's arm is the one nearest the ego's start.
    pub fn of_scenario(s: &Scenario) -> Layout {
        let net = &s.net;
        let is_end = |id: &str| net.junctions.get(id).is_some_and(|j| j.kind == "dead_end");
        let inner: Vec<[f64; 2]> = net
            .junctions
            .values()
            .filter(|j| j.kind != "dead_end" && j.kind != "internal" && !j.id.starts_with(':'))
            .map(|j| j.center)
            .collect();
        let n = inner.len().max(1) as f64;
        let centre = inner.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        let angle_of = |p: [f64; 2]| (p[1] - centre[1]).atan2(p[0] - centre[0]).to_degrees();
        let start = net.edges.get(&s.ego.route[0]).map(|e| point_along(&e.lanes[0].shape, s.ego.start_pos_m));
        let mut arms = Vec::new();
        for j in net.junctions.values().filter(|j| is_end(&j.id)) {
            let roads: Vec<_> = net.normal_edges().filter(|e| e.from == j.id || e.to == j.id).collect();
            let Some(lanes) = roads.iter().map(|e| e.lanes.len() as u32).max() else { continue };
            let speed = roads.iter().flat_map(|e| e.lanes.iter()).map(|l| l.speed).fold(0.0, f64::max) * 3.6;
            arms.push(ArmSignature { angle_deg: angle_of(j.center), lanes, speed_kmh: speed });
        }
        // The ego starts on its arm's lane, beside the arm's axis: the arm nearest its start.
        let start = start.map_or(0.0, angle_of);
        let ego = arms
            .iter()
            .map(|a| a.angle_deg)
            .min_by(|a, b| degrees_apart(*a, start).total_cmp(&degrees_apart(*b, start)))
            .unwrap_or(start);
        for a in &mut arms {
            a.angle_deg = relative(a.angle_deg, ego);
        }
        Layout::sorted(arms)
    }

    /// The same junction up to [`SAME_ANGLE_DEG`] and [`SAME_SPEED_KMH`]: as many arms, each with
    /// the same lanes.
    pub fn same_as(&self, other: &Layout) -> bool {
        self.arms.len() == other.arms.len()
            && self.arms.iter().zip(&other.arms).all(|(a, b)| {
                degrees_apart(a.angle_deg, b.angle_deg) < SAME_ANGLE_DEG
                    && a.lanes == b.lanes
                    && (a.speed_kmh - b.speed_kmh).abs() < SAME_SPEED_KMH
            })
    }

    fn sorted(mut arms: Vec<ArmSignature>) -> Layout {
        // The ego's arm is at 0; one within rounding of 360 is it too.
        for a in &mut arms {
            if a.angle_deg > 360.0 - 1e-6 {
                a.angle_deg = 0.0;
            }
        }
        arms.sort_by(|a, b| a.angle_deg.total_cmp(&b.angle_deg));
        Layout { arms }
    }
}

/// The smaller angle between two directions, degrees in [0, 180].
fn degrees_apart(a: f64, b: f64) -> f64 {
    let turn = relative(a, b);
    turn.min(360.0 - turn)
}

/// `angle` counter-clockwise from `from`, degrees in [0, 360).
fn relative(angle: f64, from: f64) -> f64 {
    (angle - from).rem_euclid(360.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::generate::{draw::draw, Family, GeneratorConfig};
    use crate::scenario::Catalog;
    use rand::SeedableRng;

    fn canonical() -> Vec<(String, Layout)> {
        let cat = Catalog::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap();
        cat.scenarios.iter().map(|s| (s.name.clone(), Layout::of_scenario(s))).collect()
    }

    #[test]
    fn the_canonical_layouts_are_read_from_their_nets() {
        let layouts = canonical();
        let arms = |name: &str| layouts.iter().find(|(n, _)| n == name).unwrap().1.arms.len();
        assert_eq!((arms("int-cross"), arms("t-left"), arms("five-way")), (4, 3, 5), "{layouts:?}");
        assert_eq!(layouts.len(), CANONICAL.len());
        for (name, arms) in CANONICAL {
            let read = &layouts.iter().find(|(n, _)| n == name).unwrap().1;
            assert!(read.same_as(&canonical_layout(arms)), "{name}: CANONICAL says {arms:?}, the net {read:?}");
        }
        for (name, l) in &layouts {
            assert_eq!(l.arms[0].angle_deg, 0.0, "{name}: the ego's arm first");
            assert!(l.arms.iter().all(|a| a.lanes >= 1 && a.speed_kmh > 10.0), "{name}: {l:?}");
            assert!(l.same_as(l));
        }
    }

    #[test]
    fn draws_near_a_canonical_junction_are_rare_and_recognised() {
        let layouts = canonical();
        let cfg = GeneratorConfig::default();
        for family in Family::DRAWN {
            let (mut drawn, mut reproduced) = (0, 0);
            for seed in 0..1000u64 {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let Ok(d) = draw(family, &cfg, &mut rng) else { continue };
                drawn += 1;
                let l = Layout::of_draw(&d);
                let near = layouts.iter().find(|(_, c)| l.same_as(c));
                assert_eq!(near.map(|n| n.0.as_str()), reproduces(&d), "{family} seed {seed}");
                reproduced += usize::from(near.is_some());
            }
            assert!(drawn > 500, "{family}: {drawn} of 1,000 draws passed");
            // Raw draws can come near a canonical layout by chance; the generator redraws those
            // (`draw_one`), and the sampled catalogs in tests/generate_live.rs are checked too.
            assert!(reproduced <= 2, "{family}: {reproduced} of {drawn} draws come near a canonical junction");
        }
    }

    #[test]
    fn layouts_differ_by_an_arms_angle_lanes_or_speed() {
        let arm = |angle_deg, lanes, speed_kmh| ArmSignature { angle_deg, lanes, speed_kmh };
        let base = Layout { arms: vec![arm(0.0, 1, 50.0), arm(90.0, 2, 50.0), arm(180.0, 1, 50.0)] };
        let mut near = base.clone();
        near.arms[1].angle_deg = 93.0;
        near.arms[2].speed_kmh = 53.0;
        assert!(base.same_as(&near));
        let changes: [fn(&mut Layout); 3] =
            [|l| l.arms[1].angle_deg = 100.0, |l| l.arms[1].lanes = 1, |l| l.arms[2].speed_kmh = 60.0];
        for change in changes {
            let mut other = base.clone();
            change(&mut other);
            assert!(!base.same_as(&other), "{other:?}");
        }
        assert!(!base.same_as(&Layout { arms: base.arms[..2].to_vec() }));
        assert!(Layout { arms: vec![arm(359.9, 1, 50.0)] }.same_as(&Layout { arms: vec![arm(0.1, 1, 50.0)] }));
    }
}
