//! A polyline with arc lengths: where a vehicle is along a lane path, and how far off it.

use crate::scenario::net::Point;

/// A vehicle projected onto a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the nearest point, m.
    pub s: f64,
    /// Distance from the path, m.
    pub offset: f64,
    /// Heading of the path there: radians counter-clockwise from east.
    pub heading: f64,
}

/// A path through points in network coordinates, with the arc length at each point.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Polyline {
    points: Vec<Point>,
    /// `cum[i]`: arc length at `points[i]`.
    cum: Vec<f64>,
}

impl Polyline {
    /// Joins shapes end to end (a point repeated where two shapes meet is dropped).
    pub fn new(shapes: &[&[Point]]) -> Polyline {
        let mut line = Polyline::default();
        for p in shapes.iter().flat_map(|s| s.iter()) {
            line.push(*p);
        }
        line
    }

    fn push(&mut self, p: Point) {
        match self.points.last() {
            Some(q) => {
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                if d < 1e-6 {
                    return;
                }
                self.cum.push(self.cum.last().copied().unwrap_or(0.0) + d);
            }
            None => self.cum.push(0.0),
        }
        self.points.push(p);
    }

    /// Arc length from the first point to the last, m.
    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// The points, repeated ones dropped.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// The point at arc length `s` (clamped to the path).
    pub fn point_at(&self, s: f64) -> Point {
        let Some(last) = self.points.last() else { return [0.0, 0.0] };
        let i = self.cum.partition_point(|c| *c <= s);
        if i == 0 {
            return self.points[0];
        }
        if i >= self.points.len() {
            return *last;
        }
        let (a, b, s0, s1) = (self.points[i - 1], self.points[i], self.cum[i - 1], self.cum[i]);
        let t = (s - s0) / (s1 - s0);
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }

    /// The arc-length span of the part of this path (within `[from, to]`) that comes within
    /// `distance` of `other`'s part within `[other_from, other_to]`, sampled every `step` m.
    pub fn span_near(
        &self,
        from: f64,
        to: f64,
        other: &Polyline,
        other_range: (f64, f64),
        distance: f64,
        step: f64,
    ) -> Option<(f64, f64)> {
        let mut span: Option<(f64, f64)> = None;
        let (from, to) = (from.max(0.0), to.min(self.length()));
        let mut s = from;
        while s <= to {
            let near = other
                .project_within(self.point_at(s), other_range.0, other_range.1)
                .is_some_and(|p| p.offset < distance);
            if near {
                span = Some(span.map_or((s, s), |(a, _)| (a, s)));
            }
            s += step;
        }
        span
    }

    /// The nearest point of the path to `p` whose arc length lies in `[from, to]`.
    pub fn project_within(&self, p: Point, from: f64, to: f64) -> Option<Projection> {
        let mut best: Option<Projection> = None;
        for (i, w) in self.points.windows(2).enumerate() {
            let (s0, s1) = (self.cum[i], self.cum[i + 1]);
            if s1 < from || s0 > to {
                continue;
            }
            let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
            let len = s1 - s0;
            let t = (((p[0] - w[0][0]) * dx + (p[1] - w[0][1]) * dy) / (len * len)).clamp(0.0, 1.0);
            let s = (s0 + t * len).clamp(from, to);
            let t = (s - s0) / len;
            let q = [w[0][0] + t * dx, w[0][1] + t * dy];
            let offset = (p[0] - q[0]).hypot(p[1] - q[1]);
            if best.is_none_or(|b| offset < b.offset) {
                best = Some(Projection { s, offset, heading: dy.atan2(dx) });
            }
        }
        best
    }

    /// The nearest point of the whole path.
    pub fn project(&self, p: Point) -> Option<Projection> {
        self.project_within(p, 0.0, f64::INFINITY)
    }

    /// Arc length of the path's point nearest to `p` among its vertices' segments, restricted to
    /// vehicles heading along it: within `max_offset` m and `max_angle` radians of its direction.
    pub fn locate(&self, p: Point, yaw: f64, max_offset: f64, max_angle: f64) -> Option<Projection> {
        let pr = self.project(p)?;
        (pr.offset <= max_offset && angle_between(yaw, pr.heading) <= max_angle).then_some(pr)
    }
}

/// The absolute difference of two angles, in `[0, π]`.
pub fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// A 4.6 m × 1.9 m car with its front at arc length `s` of `line`, heading along it (the staged
/// scenes of FSM-TTC's and the map features' tests).
#[cfg(test)]
pub(crate) fn car_on(line: &Polyline, id: &str, s: f64, speed: f64) -> super::VehicleState {
    let (p, q) = (line.point_at(s), line.point_at(s + 0.5));
    let yaw = (q[1] - p[1]).atan2(q[0] - p[0]);
    super::VehicleState {
        id: id.into(),
        front: p,
        angle_deg: 90.0 - yaw.to_degrees(),
        speed,
        accel: 0.0,
        length: 4.6,
        width: 1.9,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_along_an_l_shaped_path() {
        let a: &[Point] = &[[0.0, 0.0], [10.0, 0.0]];
        let b: &[Point] = &[[10.0, 0.0], [10.0, 10.0]];
        let line = Polyline::new(&[a, b]);
        assert_eq!(line.points().len(), 3, "the shared corner is kept once");
        assert!((line.length() - 20.0).abs() < 1e-9);
        let pr = line.project([4.0, 1.0]).unwrap();
        assert!((pr.s - 4.0).abs() < 1e-9 && (pr.offset - 1.0).abs() < 1e-9 && pr.heading.abs() < 1e-9);
        let pr = line.project([11.0, 6.0]).unwrap();
        assert!((pr.s - 16.0).abs() < 1e-9 && (pr.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(line.locate([4.0, 1.0], std::f64::consts::PI, 2.0, 0.6).is_none(), "driving the other way");
        assert!(line.locate([4.0, 3.0], 0.0, 2.0, 0.6).is_none(), "too far off");
        let pr = line.project_within([4.0, 1.0], 12.0, 20.0).unwrap();
        assert!((pr.s - 12.0).abs() < 1e-9);
        assert_eq!(line.point_at(15.0), [10.0, 5.0]);
        assert_eq!(line.point_at(-1.0), [0.0, 0.0]);
        assert_eq!(line.point_at(99.0), [10.0, 10.0]);
        // A crossing road x = 5: the L path comes within 1 m of it over s in [4, 6].
        let cross = Polyline::new(&[&[[5.0, -10.0], [5.0, 10.0]]]);
        let (a, b) = line.span_near(0.0, 20.0, &cross, (0.0, 20.0), 1.0, 0.25).unwrap();
        assert!((a - 4.25).abs() < 1e-9 && (b - 5.75).abs() < 1e-9, "{a} {b}");
    }

    #[test]
    fn angles_wrap() {
        assert!((angle_between(0.1, std::f64::consts::TAU - 0.1) - 0.2).abs() < 1e-12);
        assert!((angle_between(3.0, -3.0) - (std::f64::consts::TAU - 6.0)).abs() < 1e-12);
    }
}
