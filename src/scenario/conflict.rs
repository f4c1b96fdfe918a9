//! Where the ego's path through its junction meets another movement's: used to stage conflicts on
//! purpose (tests, tools) with vehicles timed to arrive together.

use super::net::Point;
use super::Scenario;

/// The centre line driven inside the junction from `from` to `to`, split interiors followed.
pub fn interior(s: &Scenario, from: &str, to: &str) -> Vec<Point> {
    let net = &s.net;
    let Some(c) = net.connections.iter().find(|c| c.from == from && c.to == to && !c.via.is_empty()) else {
        return Vec::new();
    };
    net.via_chain(&c.via).iter().flat_map(|l| l.shape.iter().copied()).collect()
}

/// Arc lengths along `a` and `b` of their first crossing (or shared point), if any.
pub fn crossing(a: &[Point], b: &[Point]) -> Option<(f64, f64)> {
    let len = |p: Point, q: Point| (q[0] - p[0]).hypot(q[1] - p[1]);
    let mut sa = 0.0;
    for wa in a.windows(2) {
        let mut sb = 0.0;
        for wb in b.windows(2) {
            let (r, q) = ([wa[1][0] - wa[0][0], wa[1][1] - wa[0][1]], [wb[1][0] - wb[0][0], wb[1][1] - wb[0][1]]);
            let den = r[0] * q[1] - r[1] * q[0];
            if den.abs() > 1e-12 {
                let d = [wb[0][0] - wa[0][0], wb[0][1] - wa[0][1]];
                let (t, u) = ((d[0] * q[1] - d[1] * q[0]) / den, (d[0] * r[1] - d[1] * r[0]) / den);
                if (-1e-6..=1.0 + 1e-6).contains(&t) && (-1e-6..=1.0 + 1e-6).contains(&u) {
                    return Some((sa + t * len(wa[0], wa[1]), sb + u * len(wb[0], wb[1])));
                }
            }
            sb += len(wb[0], wb[1]);
        }
        sa += len(wa[0], wa[1]);
    }
    None
}

/// A foe for the ego at the scenario's junction: a traffic route from another approach (major
/// roads first) whose movement there conflicts with the ego's in the net's right-of-way matrix and
/// whose path inside the junction crosses the ego's. Returns the route cut to start on the edge
/// entering the junction, and the arc lengths of the crossing along the ego's and the foe's
/// interiors.
pub fn foe_for_ego(s: &Scenario) -> Option<(Vec<String>, f64, f64)> {
    let ego_move = (s.ego.route[0].as_str(), s.ego.route[1].as_str());
    let ego_path = interior(s, ego_move.0, ego_move.1);
    let mut approaches: Vec<_> = s.traffic.approaches.iter().filter(|a| a.edge() != ego_move.0).collect();
    approaches.sort_by_key(|a| std::cmp::Reverse(s.net.edges[a.edge()].priority));
    for a in approaches {
        for r in &a.routes {
            let Some(k) = r.edges.windows(2).position(|w| s.net.edges[&w[0]].to == s.junction) else { continue };
            let m = (r.edges[k].as_str(), r.edges[k + 1].as_str());
            if m.0 == ego_move.0 || !s.net.movements_conflict(&s.junction, ego_move, m) {
                continue;
            }
            if let Some((se, sf)) = crossing(&ego_path, &interior(s, m.0, m.1)) {
                return Some((r.edges[k..].to_vec(), se, sf));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_of_two_segments_and_of_a_shared_end() {
        let a = [[0.0, 0.0], [10.0, 0.0]];
        let b = [[5.0, -5.0], [5.0, 5.0]];
        assert_eq!(crossing(&a, &b), Some((5.0, 5.0)));
        let c = [[10.0, 0.0], [10.0, 10.0]];
        assert_eq!(crossing(&a, &c), Some((10.0, 0.0)));
        assert_eq!(crossing(&a, &[[0.0, 1.0], [10.0, 1.0]]), None, "parallel");
    }
}
