//! The static geometry a junction policy needs, from the scenario's net (no SUMO): the ego's path
//! along its route lanes with its stop line, and every other movement at the junctions on that path
//! that the net's right-of-way matrix marks as a foe, with the point where the two paths meet.

use super::path::Polyline;
use super::VehicleState;
use crate::scenario::net::{Connection, Lane, Net};
use crate::scenario::Scenario;

/// How far back a foe's path is followed before its junction (through upstream lanes), m: about
/// 7 s at 50 km/h, more than any gap decision looks ahead.
const FOE_LOOKBACK_M: f64 = 100.0;

/// The ego's path through its route.
#[derive(Debug, Clone)]
pub struct EgoPath {
    /// The centre line of the ego's route lanes and the junction interiors between them.
    pub line: Polyline,
    /// Arc length where the ego's lane enters the scenario's junction (its stop line), m.
    pub stop_s: f64,
    /// Arc length where it leaves that junction, m.
    pub exit_s: f64,
    /// The speed limit along the path: (arc length where a lane ends, its limit in m/s), in order.
    pub limits: Vec<(f64, f64)>,
}

/// A vehicle whose footprint reaches into the ego's swept path ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrusion {
    /// Its index in the slice searched.
    pub index: usize,
    /// Arc length of its nearest point on the ego's path, m.
    pub s: f64,
    /// Its speed along the path there (0 if it drives against it), m/s.
    pub speed_along: f64,
}

impl EgoPath {
    /// The ego's arc length, its front projected near `previous` (−5 m .. +20 m, so a path that
    /// passes near itself, as round a roundabout, is not confused) or anywhere on the first step.
    pub fn track(&self, front: [f64; 2], previous: Option<f64>) -> f64 {
        let pr = match previous {
            Some(s) => self.line.project_within(front, s - 5.0, s + 20.0),
            None => self.line.project(front),
        };
        pr.map_or(previous.unwrap_or(0.0), |p| p.s)
    }

    /// The vehicles of `others` whose footprint reaches within `half_width` m of the path between
    /// the ego's arc length `s_e` and `look_ahead` m beyond (what FSM-TTC treats as obstacles).
    pub fn intrusions(&self, others: &[&VehicleState], s_e: f64, half_width: f64, look_ahead: f64) -> Vec<Intrusion> {
        let mut out = Vec::new();
        for (index, v) in others.iter().enumerate() {
            // The footprint's corners and its centre line (front, middle, rear) stand in for the
            // whole body: a leader in the ego's lane reaches into its path with its rear centre.
            let c = v.corners();
            let rear = [2.0 * v.centre()[0] - v.front[0], 2.0 * v.centre()[1] - v.front[1]];
            let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            let points = c.into_iter().chain([v.front, v.centre(), rear, mid(c[0], c[3]), mid(c[1], c[2])]);
            let mut nearest: Option<(f64, f64)> = None;
            for p in points {
                let Some(pr) = self.line.project_within(p, s_e, s_e + look_ahead) else { continue };
                if pr.offset < half_width && pr.s > s_e + 1e-3 && nearest.is_none_or(|(s, _)| pr.s < s) {
                    nearest = Some((pr.s, pr.heading));
                }
            }
            if let Some((s, heading)) = nearest {
                out.push(Intrusion { index, s, speed_along: (v.speed * (v.yaw() - heading).cos()).max(0.0) });
            }
        }
        out
    }
}

/// The speed limit at arc length `s` of a path whose lanes end at `limits`' arc lengths, m/s (the
/// last lane's past the end; 0 for a path without lanes).
pub fn limit_at(limits: &[(f64, f64)], s: f64) -> f64 {
    limits.iter().find(|(end, _)| s <= *end).or(limits.last()).map_or(0.0, |(_, v)| *v)
}

/// Each lane's end along a path drawn through `lanes` and its speed limit, the lanes' lengths
/// rescaled to the drawn length `drawn` (lane lengths and shapes differ slightly).
fn limits_of(lanes: &[&Lane], drawn: f64) -> Vec<(f64, f64)> {
    let total: f64 = lanes.iter().map(|l| l.length).sum();
    let k = if total > 0.0 { drawn / total } else { 1.0 };
    let mut at = 0.0;
    lanes
        .iter()
        .map(|l| {
            at += l.length;
            (at * k, l.speed)
        })
        .collect()
}

/// Two vehicles' centres closer than this overlap (half the ego's width, half a wide foe's, and
/// a margin), m: the width of a conflict area.
const CONFLICT_DISTANCE_M: f64 = 0.95 + 1.25 + 0.3;

/// Another movement whose path meets the ego's, and the conflict area where their bodies could
/// touch: the span of each path whose centre line comes within `CONFLICT_DISTANCE_M` (2.5 m) of the other.
#[derive(Debug, Clone)]
pub struct Conflict {
    /// ID of the junction where the two paths meet.
    pub junction: String,
    /// The foe's lanes before, through and just after the junction (upstream lanes first).
    pub path: Polyline,
    /// Arc length along `path` where the foe enters the junction, m.
    pub entry_s: f64,
    /// The conflict area along the foe's path, m.
    pub foe_in: f64,
    /// End of the conflict area along the foe's path, m (it starts at `foe_in`).
    pub foe_out: f64,
    /// The conflict area along the ego's path, m.
    pub ego_in: f64,
    /// End of the conflict area along the ego's path, m (it starts at `ego_in`).
    pub ego_out: f64,
    /// The ego must give way (the net's `response` bit); otherwise the foe must.
    pub ego_yields: bool,
    /// The paths join (merge into one lane) rather than cross.
    pub merge: bool,
    /// The speed limit along `path` (see [`limit_at`]).
    pub limits: Vec<(f64, f64)>,
}

/// Where a vehicle drives on a foe movement's path, relative to the conflict area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoeOnPath {
    /// Its front's arc length along the foe path, m.
    pub s: f64,
    /// Its front to the conflict area's entry (less the clearance), m; ≤ 0 once inside.
    pub d_in: f64,
    /// Its rear to the area's end (plus the clearance), m.
    pub d_out: f64,
}

impl Conflict {
    /// `v` on this foe path (within `max_offset` m and `max_angle` rad of it) and not yet past the
    /// conflict area widened by `clearance` m at each end; `None` otherwise. FSM-TTC's timing and
    /// the map features both read foes through this.
    pub fn foe_on_path(&self, v: &VehicleState, max_offset: f64, max_angle: f64, clearance: f64) -> Option<FoeOnPath> {
        let pr = self.path.locate(v.front, v.yaw(), max_offset, max_angle)?;
        let d_out = self.foe_out + clearance + v.length - pr.s;
        (d_out >= 0.0).then_some(FoeOnPath { s: pr.s, d_in: self.foe_in - clearance - pr.s, d_out })
    }
}

/// A scenario's ego path and every movement that conflicts with it.
#[derive(Debug, Clone)]
pub struct ConflictMap {
    /// The ego's path through its route.
    pub ego: EgoPath,
    /// Every foe movement at the junctions on that path, with its conflict area.
    pub conflicts: Vec<Conflict>,
}

/// `:J_<edge index>_<lane>` → (`J`, link index = edge index + lane): SUMO numbers links per lane
/// and names an internal edge after its first link.
fn via_link(via: &str) -> Option<(&str, usize)> {
    let (rest, lane) = via.rsplit_once('_')?;
    let (junction, first) = rest.rsplit_once('_')?;
    Some((junction.strip_prefix(':')?, first.parse::<usize>().ok()? + lane.parse::<usize>().ok()?))
}

fn lane_of<'n>(net: &'n Net, edge: &str, index: u32) -> Option<&'n Lane> {
    net.edges.get(edge)?.lanes.iter().find(|l| l.index == index)
}

impl ConflictMap {
    /// Builds the map from the scenario's net and ego route.
    pub fn new(s: &Scenario) -> ConflictMap {
        let net = &s.net;
        let route = &s.ego.route;
        // The connection the ego takes out of each route edge, lane by lane.
        let mut moves: Vec<&Connection> = Vec::new();
        let mut lane = Some(s.ego.start_lane);
        for w in route.windows(2) {
            let options: Vec<&Connection> = net.driven_connections(&w[0], &w[1]).collect();
            let Some(c) = options.iter().find(|c| Some(c.from_lane) == lane).or(options.first()) else { break };
            moves.push(c);
            lane = Some(c.to_lane);
        }
        let mut shapes: Vec<&[[f64; 2]]> = Vec::new();
        let mut lanes: Vec<&Lane> = Vec::new();
        let mut interiors = Vec::new(); // (connection, arc start, arc end) of each junction interior
        let mut s_at = 0.0;
        let first_lane = moves.first().map_or(s.ego.start_lane, |c| c.from_lane);
        if let Some(l) = lane_of(net, &route[0], first_lane) {
            shapes.push(&l.shape);
            lanes.push(l);
            s_at += l.length;
        }
        for c in &moves {
            let start = s_at;
            for l in net.via_chain(&c.via) {
                shapes.push(&l.shape);
                lanes.push(l);
                s_at += l.length;
            }
            interiors.push((*c, start, s_at));
            if let Some(l) = lane_of(net, &c.to, c.to_lane) {
                shapes.push(&l.shape);
                lanes.push(l);
                s_at += l.length;
            }
        }
        let line = Polyline::new(&shapes);
        // Lane lengths and shapes differ slightly; rescale arc lengths to the drawn line.
        let k = if s_at > 0.0 { line.length() / s_at } else { 1.0 };
        let (stop_s, exit_s) = interiors
            .iter()
            .find(|(c, ..)| via_link(&c.via).is_some_and(|(j, _)| j == s.junction))
            .map_or((0.0, 0.0), |(_, a, b)| (a * k, b * k));
        let mut conflicts = Vec::new();
        for (c, a, b) in &interiors {
            conflicts.extend(foes_of(net, c, &line, (a * k, b * k)));
        }
        let limits = limits_of(&lanes, line.length());
        ConflictMap { ego: EgoPath { line, stop_s, exit_s, limits }, conflicts }
    }
}

/// How far past the junction both paths are followed for conflict areas (merges), m.
const AFTER_JUNCTION_M: f64 = 15.0;

/// The foes of the ego's movement `ego`, whose interior spans `interior` along the ego's `line`.
fn foes_of(net: &Net, ego: &Connection, line: &Polyline, interior: (f64, f64)) -> Vec<Conflict> {
    let Some((junction, link)) = via_link(&ego.via) else { return Vec::new() };
    let Some(j) = net.junctions.get(junction) else { return Vec::new() };
    let ego_range = (interior.0 - 2.0, interior.1 + AFTER_JUNCTION_M);
    let mut out = Vec::new();
    for c in net.connections.iter().filter(|c| !c.via.is_empty()) {
        let Some((jc, k)) = via_link(&c.via) else { continue };
        let is_foe = j.foes.get(link).and_then(|r| r.get(k)).copied().unwrap_or(false);
        if jc != junction || k == link || !is_foe || (c.from == ego.from && c.from_lane == ego.from_lane) {
            continue; // vehicles from the ego's own lane are leaders or followers, not foes
        }
        let (Some(from), to) = (lane_of(net, &c.from, c.from_lane), lane_of(net, &c.to, c.to_lane)) else { continue };
        let interior_lanes: Vec<&Lane> = net.via_chain(&c.via);
        let ego_yields = j.response.get(link).and_then(|r| r.get(k)).copied().unwrap_or(false);
        let merge = c.to == ego.to && c.to_lane == ego.to_lane;
        for upstream in lanes_back(net, from, FOE_LOOKBACK_M) {
            let mut shapes: Vec<&[[f64; 2]]> = upstream.iter().map(|l| l.shape.as_slice()).collect();
            let entry_s = Polyline::new(&shapes).length();
            shapes.extend(interior_lanes.iter().map(|l| l.shape.as_slice()));
            let exit_s = Polyline::new(&shapes).length();
            shapes.extend(to.map(|l| l.shape.as_slice()));
            let path = Polyline::new(&shapes);
            let lanes: Vec<&Lane> = upstream.iter().copied().chain(interior_lanes.iter().copied()).chain(to).collect();
            let limits = limits_of(&lanes, path.length());
            // A merge's area ends where the lanes become one: from there on the vehicle behind
            // follows the one ahead, which car following handles.
            let after = if merge { 0.0 } else { AFTER_JUNCTION_M };
            let foe_range = (entry_s - 2.0, exit_s + after);
            let ego_range = (ego_range.0, if merge { interior.1 } else { ego_range.1 });
            let d = CONFLICT_DISTANCE_M;
            let Some((ego_in, ego_out)) = line.span_near(ego_range.0, ego_range.1, &path, foe_range, d, 0.25) else {
                continue;
            };
            let Some((foe_in, foe_out)) = path.span_near(foe_range.0, foe_range.1, line, ego_range, d, 0.25) else {
                continue;
            };
            out.push(Conflict {
                junction: junction.to_string(),
                path,
                entry_s,
                foe_in,
                foe_out,
                ego_in,
                ego_out,
                ego_yields,
                merge,
                limits,
            });
        }
    }
    out
}

/// Lane sequences ending with `lane` that reach at least `length` m back (or as far as the net
/// goes), upstream lanes first; one sequence per way of arriving.
fn lanes_back<'n>(net: &'n Net, lane: &'n Lane, length: f64) -> Vec<Vec<&'n Lane>> {
    let mut done = Vec::new();
    let mut open = vec![(vec![lane], lane.length)];
    while let Some((seq, len)) = open.pop() {
        let first = seq[0];
        let into: Vec<&Connection> = if len >= length || seq.len() > 8 {
            Vec::new()
        } else {
            net.connections.iter().filter(|c| !c.via.is_empty() && lane_id(&c.to, c.to_lane) == first.id).collect()
        };
        if into.is_empty() {
            done.push(seq);
            continue;
        }
        for c in into {
            let Some(from) = lane_of(net, &c.from, c.from_lane) else { continue };
            let mut next: Vec<&Lane> = vec![from];
            next.extend(net.via_chain(&c.via));
            let add: f64 = next.iter().map(|l| l.length).sum();
            next.extend(seq.iter().copied());
            open.push((next, len + add));
        }
    }
    done
}

fn lane_id(edge: &str, index: u32) -> String {
    format!("{edge}_{index}")
}

#[cfg(test)]
mod tests {
    use super::via_link;

    #[test]
    fn link_index_counts_lanes_of_an_internal_edge() {
        assert_eq!(via_link(":C_4_1"), Some(("C", 5)));
        assert_eq!(via_link(":C_9_0"), Some(("C", 9)));
        assert_eq!(via_link(":RS_0_0"), Some(("RS", 0)));
        assert_eq!(via_link("C2W_0"), None);
    }
}
