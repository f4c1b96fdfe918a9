//! One draw of a junction from the parameter space: its arms (angle, length, lanes, width, speed
//! limit, role), its right-of-way rule, the ego's task and the traffic. Pure: the same RNG state
//! gives the same draw. Every value is rounded when it is drawn (angles to 0.1°, lengths to 0.1 m,
//! widths to 1 cm, speeds to 1 km/h, demand to 1 veh/h), so what the files say is what was used.

use super::config::{Count, Demand, GeneratorConfig, Span};
use super::Family;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Who has the right of way at the junction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RightOfWay {
    /// A straight major road; the other arms yield.
    Priority,
    /// A major road that bends through two arms that are not opposite; the other arms yield.
    PriorityBent,
    /// Equal roads: yield to the right.
    RightBeforeLeft,
    /// Every approach stops; first come, first served.
    AllwayStop,
    /// Entering vehicles yield to the ring.
    Roundabout,
}

impl RightOfWay {
    /// SUMO's node type for the junction.
    pub fn node_type(self) -> &'static str {
        match self {
            RightOfWay::Priority | RightOfWay::PriorityBent | RightOfWay::Roundabout => "priority",
            RightOfWay::RightBeforeLeft => "right_before_left",
            RightOfWay::AllwayStop => "allway_stop",
        }
    }
}

/// What the ego does at the junction, from its turn angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Movement {
    /// Turns left (or leaves a roundabout by an exit to its left).
    Left,
    /// Goes straight across.
    Straight,
    /// Turns right.
    Right,
    /// Joins a major road from a ramp.
    Merge,
}

/// A turn of at most this many degrees either way counts as straight.
const STRAIGHT_DEG: f64 = 35.0;

/// One arm of the junction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmDraw {
    /// Direction from the junction centre to the arm's far end, degrees counter-clockwise from east.
    pub angle_deg: f64,
    /// From the far end to the junction centre (to the ring, at a roundabout), m.
    pub length_m: f64,
    /// Lanes per direction.
    pub lanes: u32,
    /// Lane width, m.
    pub lane_width_m: f64,
    /// Speed limit, km/h.
    pub speed_kmh: f64,
    /// Part of the major road (has the right of way).
    pub major: bool,
    /// Traffic enters the junction from this arm.
    pub inbound: bool,
    /// Traffic leaves the junction by this arm.
    pub outbound: bool,
    /// Demand of the approach (all its lanes), regular traffic, veh/h (0 for an arm with no
    /// inbound traffic).
    pub vph_regular: f64,
    /// Demand of the approach, dense traffic, veh/h.
    pub vph_dense: f64,
}

/// The ring of a roundabout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingDraw {
    /// Centre-line radius, m.
    pub radius_m: f64,
    /// Lanes.
    pub lanes: u32,
    /// Lane width, m.
    pub lane_width_m: f64,
    /// Speed limit, km/h.
    pub speed_kmh: f64,
}

/// The ego's task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EgoDraw {
    /// The arm it approaches on.
    pub arm: usize,
    /// The arm it leaves by.
    pub exit: usize,
    /// Its movement.
    pub movement: Movement,
    /// Its turn, degrees (positive: left).
    pub turn_deg: f64,
}

/// One background vehicle type as drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VTypeDraw {
    /// The type's id (as in routes/vtypes.add.xml).
    pub id: String,
    /// Its share of background vehicles (the shares sum to 1).
    pub share: f64,
    /// Krauss driver imperfection.
    pub sigma: f64,
    /// Mean of its speed-factor distribution.
    pub speed_factor: f64,
}

/// Everything drawn for one junction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JunctionDraw {
    /// The family it was drawn from (a `mixed` draw names the family the mix picked).
    pub family: Family,
    /// Its right-of-way rule.
    pub right_of_way: RightOfWay,
    /// The ring, for a roundabout.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ring: Option<RingDraw>,
    /// The ego's task.
    pub ego: EgoDraw,
    /// Its arms, counter-clockwise from east (a merge's: the major road's exit, its entry, the ramp).
    pub arm: Vec<ArmDraw>,
    /// The background vehicle types.
    pub vtype: Vec<VTypeDraw>,
}

/// Why a draw could not be made (the next sub-seed is tried).
pub type DrawReject = String;

/// Draws a junction of `family` (not `mixed`: the caller resolves it).
pub fn draw(family: Family, cfg: &GeneratorConfig, rng: &mut ChaCha8Rng) -> Result<JunctionDraw, DrawReject> {
    let angles = arm_angles(family, cfg, rng)?;
    let right_of_way = match family {
        Family::Roundabout => RightOfWay::Roundabout,
        Family::Merge => RightOfWay::Priority,
        _ => pick_right_of_way(cfg, rng),
    };
    let mut arms: Vec<ArmDraw> = angles
        .iter()
        .map(|&angle_deg| ArmDraw {
            angle_deg,
            length_m: 0.0,
            lanes: 1,
            lane_width_m: 0.0,
            speed_kmh: 0.0,
            major: false,
            inbound: true,
            outbound: true,
            vph_regular: 0.0,
            vph_dense: 0.0,
        })
        .collect();
    let right_of_way = assign_major(family, right_of_way, &mut arms, rng);
    let ring = (family == Family::Roundabout).then(|| RingDraw {
        radius_m: drawn(rng, cfg.roundabout.radius_m, 0.1),
        lanes: uniform_count(rng, cfg.roundabout.ring_lanes),
        lane_width_m: drawn(rng, cfg.roads.lane_width_m, 0.01),
        speed_kmh: drawn(rng, cfg.roundabout.ring_speed_kmh, 1.0),
    });
    if family == Family::Merge {
        // Arm 0 (east) only leaves, the major road's entry (west) and the ramp only enter.
        arms[0].inbound = false;
        for a in &mut arms[1..] {
            a.outbound = false;
        }
    }
    for a in &mut arms {
        let lanes = match (&ring, a.major) {
            (Some(r), _) => [1, r.lanes],
            (None, true) => cfg.roads.major_lanes,
            (None, false) => cfg.roads.minor_lanes,
        };
        a.lanes = uniform_count(rng, lanes);
        a.lane_width_m = drawn(rng, cfg.roads.lane_width_m, 0.01);
        a.speed_kmh = drawn(rng, cfg.roads.speed_kmh, 1.0);
        a.length_m = drawn(rng, cfg.arms.length_m, 0.1);
    }
    // A major road keeps its lanes through the junction (a merge's ramp then must merge into them).
    let major: Vec<usize> = (0..arms.len()).filter(|&i| arms[i].major).collect();
    if let [a, b] = major[..] {
        arms[b].lanes = arms[a].lanes;
    }
    let ego = pick_ego(family, right_of_way, &arms, cfg, rng)?;
    draw_demand(right_of_way, &mut arms, cfg, rng);
    let vtype = draw_vtypes(cfg, rng);
    Ok(JunctionDraw { family, right_of_way, ring, ego, arm: arms, vtype })
}

/// The arms' angles, counter-clockwise from east, sorted (a merge's in role order), each neighbour pair at least
/// `arms.min_angle_deg` apart (a draw that breaks it is redrawn, up to 50 times).
fn arm_angles(family: Family, cfg: &GeneratorConfig, rng: &mut ChaCha8Rng) -> Result<Vec<f64>, DrawReject> {
    let a = &cfg.arms;
    for _ in 0..50 {
        let jitter =
            |rng: &mut ChaCha8Rng| if a.jitter_deg > 0.0 { rng.gen_range(-a.jitter_deg..=a.jitter_deg) } else { 0.0 };
        let nominal: Vec<f64> = match family {
            Family::T => vec![0.0, 180.0, 270.0],
            Family::Y => {
                let stem = uniform(rng, a.y_stem_deg);
                vec![0.0, 180.0, if rng.gen_bool(0.5) { 180.0 + stem } else { 360.0 - stem }]
            }
            Family::Cross => vec![0.0, 90.0, 180.0, 270.0],
            Family::Multi => {
                let n = uniform_count(rng, a.multi);
                (0..n).map(|i| 360.0 * i as f64 / n as f64).collect()
            }
            // The ramp comes in from the south-west and joins the eastbound major road at this angle.
            Family::Merge => vec![0.0, 180.0, 180.0 + uniform(rng, a.merge_angle_deg)],
            Family::Roundabout => {
                let n = uniform_count(rng, cfg.roundabout.arms);
                (0..n).map(|i| 360.0 * i as f64 / n as f64).collect()
            }
            Family::Mixed => unreachable!("mixed is resolved to a family before drawing"),
        };
        // A merge's ramp angle is drawn exactly; jitter moves the other arms only.
        let mut angles: Vec<f64> = nominal
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                let j = if family == Family::Merge && i == 2 { 0.0 } else { jitter(rng) };
                round((n + j).rem_euclid(360.0), 0.1)
            })
            .collect();
        // A merge keeps its arms in role order (east exit, west entry, ramp), which the rest of
        // the draw relies on; every other junction lists them counter-clockwise from east.
        let mut sorted = angles.clone();
        sorted.sort_by(f64::total_cmp);
        if family != Family::Merge {
            angles = sorted.clone();
        }
        if min_separation(&sorted) >= a.min_angle_deg {
            return Ok(angles);
        }
    }
    Err(format!("no arm layout with neighbours {}° apart in 50 tries", a.min_angle_deg))
}

/// The smallest angle between neighbouring arms, degrees.
pub fn min_separation(angles: &[f64]) -> f64 {
    let mut angles = angles.to_vec();
    angles.sort_by(f64::total_cmp);
    let n = angles.len();
    (0..n).map(|i| (angles[(i + 1) % n] - angles[i]).rem_euclid(360.0)).fold(360.0, f64::min)
}

fn pick_right_of_way(cfg: &GeneratorConfig, rng: &mut ChaCha8Rng) -> RightOfWay {
    let w = &cfg.right_of_way;
    let rules = [
        (RightOfWay::Priority, w.priority),
        (RightOfWay::PriorityBent, w.priority_bent),
        (RightOfWay::RightBeforeLeft, w.right_before_left),
        (RightOfWay::AllwayStop, w.allway_stop),
    ];
    weighted(rng, &rules)
}

/// Marks the major road's two arms: the most nearly opposite pair, or for a bent major road a pair
/// 60–150° apart (a junction with none keeps a straight one, and says so in its rule).
fn assign_major(family: Family, rule: RightOfWay, arms: &mut [ArmDraw], rng: &mut ChaCha8Rng) -> RightOfWay {
    let n = arms.len();
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect();
    let gap = |(i, j): (usize, usize)| {
        let d = (arms[j].angle_deg - arms[i].angle_deg).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    let chosen = match (family, rule) {
        (Family::Roundabout, _) | (_, RightOfWay::RightBeforeLeft) | (_, RightOfWay::AllwayStop) => None,
        // The merge's major road runs west (arm 1) to east (arm 0).
        (Family::Merge, _) => Some((0, 1)),
        (_, RightOfWay::PriorityBent) => {
            let bent: Vec<(usize, usize)> =
                pairs.iter().copied().filter(|&p| (60.0..=150.0).contains(&gap(p))).collect();
            if bent.is_empty() {
                None
            } else {
                Some(bent[rng.gen_range(0..bent.len())])
            }
        }
        _ => None,
    };
    let (pair, rule) = match (chosen, rule) {
        (Some(p), r) => (Some(p), r),
        (None, RightOfWay::Priority | RightOfWay::PriorityBent) => {
            // Ties (a cross's two straight roads) are broken by the RNG.
            let best = pairs.iter().map(|&p| gap(p)).fold(0.0, f64::max);
            let straight: Vec<(usize, usize)> = pairs.iter().copied().filter(|&p| gap(p) >= best - 1e-9).collect();
            (Some(straight[rng.gen_range(0..straight.len())]), RightOfWay::Priority)
        }
        (None, r) => (None, r),
    };
    if let Some((i, j)) = pair {
        arms[i].major = true;
        arms[j].major = true;
    }
    rule
}

/// Turn angle from arm `from` to arm `to`, degrees in (-180, 180] (positive: left).
pub fn turn_deg(arms: &[ArmDraw], from: usize, to: usize) -> f64 {
    let heading = arms[from].angle_deg + 180.0;
    let t = (arms[to].angle_deg - heading).rem_euclid(360.0);
    if t > 180.0 {
        t - 360.0
    } else {
        t
    }
}

fn movement_of(turn: f64) -> Movement {
    if turn > STRAIGHT_DEG {
        Movement::Left
    } else if turn < -STRAIGHT_DEG {
        Movement::Right
    } else {
        Movement::Straight
    }
}

/// The ego's approach (a yielding arm) and exit: a movement drawn by the task weights among those
/// the junction offers, then an exit of that movement.
fn pick_ego(
    family: Family,
    rule: RightOfWay,
    arms: &[ArmDraw],
    cfg: &GeneratorConfig,
    rng: &mut ChaCha8Rng,
) -> Result<EgoDraw, DrawReject> {
    if family == Family::Merge {
        return Ok(EgoDraw { arm: 2, exit: 0, movement: Movement::Merge, turn_deg: round(turn_deg(arms, 2, 0), 0.1) });
    }
    let yielding: Vec<usize> =
        (0..arms.len()).filter(|&i| arms[i].inbound && (!arms[i].major || rule == RightOfWay::Roundabout)).collect();
    if yielding.is_empty() {
        return Err("no yielding approach for the ego".into());
    }
    let arm = yielding[rng.gen_range(0..yielding.len())];
    let exits: Vec<(usize, Movement, f64)> = (0..arms.len())
        .filter(|&j| j != arm && arms[j].outbound)
        .map(|j| {
            let t = turn_deg(arms, arm, j);
            (j, movement_of(t), t)
        })
        .collect();
    let t = &cfg.task;
    let offered: Vec<(Movement, f64)> =
        [(Movement::Left, t.left), (Movement::Straight, t.straight), (Movement::Right, t.right)]
            .into_iter()
            .filter(|(m, w)| *w > 0.0 && exits.iter().any(|e| e.1 == *m))
            .collect();
    if offered.is_empty() {
        return Err("the ego's approach offers none of the task's movements".into());
    }
    let movement = weighted(rng, &offered);
    let of_kind: Vec<&(usize, Movement, f64)> = exits.iter().filter(|e| e.1 == movement).collect();
    let &(exit, _, turn) = of_kind[rng.gen_range(0..of_kind.len())];
    Ok(EgoDraw { arm, exit, movement, turn_deg: round(turn, 0.1) })
}

/// Demand per approach (all its lanes), so that a wide road does not multiply the flow a minor
/// arm must cross; approaches that share a junction's capacity (the minor arms of a junction with
/// more than two, every arm of a right-before-left junction, an all-way stop or a roundabout with
/// more than four) get proportionally less.
fn draw_demand(rule: RightOfWay, arms: &mut [ArmDraw], cfg: &GeneratorConfig, rng: &mut ChaCha8Rng) {
    let tr = &cfg.traffic;
    let n = arms.len() as f64;
    let minor_arms = arms.iter().filter(|a| a.inbound && !a.major).count().max(1) as f64;
    for a in arms.iter_mut() {
        let (range, scale): (&Demand, f64) = match rule {
            RightOfWay::Roundabout => (&tr.roundabout, 4.0 / n),
            RightOfWay::RightBeforeLeft => (&tr.right_before_left, 4.0 / n),
            RightOfWay::AllwayStop => (&tr.allway_stop, 4.0 / n),
            _ if a.major => (&tr.major, 1.0),
            _ => (&tr.minor, 2.0 / minor_arms),
        };
        let scale = scale.min(1.0);
        // Drawn for every arm, so an arm's values do not depend on whether another one has traffic.
        let regular = round(uniform(rng, range.regular) * scale, 1.0);
        let dense = round(uniform(rng, range.dense) * scale, 1.0);
        if a.inbound {
            a.vph_regular = regular;
            a.vph_dense = dense.max(regular);
        }
    }
}

/// The scale `draw_demand` applied to an arm's ranges (for checks of a draw).
pub fn demand_scale(draw: &JunctionDraw, arm: usize) -> f64 {
    let n = draw.arm.len() as f64;
    let minor_arms = draw.arm.iter().filter(|a| a.inbound && !a.major).count().max(1) as f64;
    let s = match draw.right_of_way {
        RightOfWay::Roundabout | RightOfWay::RightBeforeLeft | RightOfWay::AllwayStop => 4.0 / n,
        _ if draw.arm[arm].major => 1.0,
        _ => 2.0 / minor_arms,
    };
    s.min(1.0)
}

/// The standard background mix (routes/vtypes.add.xml): id, share, mean speed factor.
pub const BASE_VTYPES: [(&str, f64, f64); 10] = [
    ("car-small", 0.18, 1.0),
    ("car-medium", 0.27, 1.0),
    ("car-large", 0.12, 1.0),
    ("car-aggressive", 0.12, 1.15),
    ("car-cautious", 0.08, 0.88),
    ("van", 0.10, 0.98),
    ("truck", 0.06, 0.92),
    ("bus", 0.04, 0.92),
    ("ambulance", 0.02, 1.2),
    ("fire-engine", 0.01, 1.1),
];

fn draw_vtypes(cfg: &GeneratorConfig, rng: &mut ChaCha8Rng) -> Vec<VTypeDraw> {
    let tr = &cfg.traffic;
    let mut out: Vec<VTypeDraw> = BASE_VTYPES
        .iter()
        .filter(|t| t.1 > 0.0)
        .map(|&(id, share, speed)| VTypeDraw {
            id: id.to_string(),
            share: share * uniform(rng, tr.type_share_factor),
            sigma: drawn(rng, tr.sigma, 0.01),
            speed_factor: round(speed * uniform(rng, tr.speed_factor_scale), 0.01),
        })
        .collect();
    let total: f64 = out.iter().map(|t| t.share).sum();
    for t in &mut out {
        t.share = if total > 0.0 { round(t.share / total, 0.0001) } else { 0.0 };
    }
    out
}

/// A uniform draw from `s` rounded to a multiple of `step`, kept within `s`.
fn drawn(rng: &mut ChaCha8Rng, s: Span, step: f64) -> f64 {
    round(uniform(rng, s), step).clamp(s[0], s[1])
}

/// A uniform draw from `[min, max]`.
pub fn uniform(rng: &mut ChaCha8Rng, s: Span) -> f64 {
    if s[1] > s[0] {
        rng.gen_range(s[0]..=s[1])
    } else {
        s[0]
    }
}

fn uniform_count(rng: &mut ChaCha8Rng, c: Count) -> u32 {
    rng.gen_range(c[0]..=c[1])
}

fn weighted<T: Copy>(rng: &mut ChaCha8Rng, items: &[(T, f64)]) -> T {
    let total: f64 = items.iter().map(|i| i.1).sum();
    let mut x = rng.gen_range(0.0..total);
    for &(item, w) in items {
        if x < w {
            return item;
        }
        x -= w;
    }
    items.iter().rev().find(|i| i.1 > 0.0).map_or(items[0].0, |i| i.0)
}

/// `x` rounded to a multiple of `step`.
pub fn round(x: f64, step: f64) -> f64 {
    let r = (x / step).round() * step;
    // Printed as written: 13.4, not 13.400000000000002.
    (r * 1e6).round() / 1e6
}
