//! What one step of SUMO shows around the ego, read from a single context subscription, and the
//! ego frame (x forward, y left, origin at the ego's centre) everything is observed in.

use crate::traci::constants as c;
use crate::traci::{Position2D, SubscriptionResponse};
use nalgebra::{Isometry2, Point2, Vector2};
use serde::{Deserialize, Serialize};

/// The variables the observation's context subscription asks SUMO for, per vehicle.
pub const CONTEXT_VARS: [u8; 6] =
    [c::VAR_POSITION, c::VAR_ANGLE, c::VAR_SPEED, c::VAR_ACCELERATION, c::VAR_LENGTH, c::VAR_WIDTH];

/// One vehicle as SUMO reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// SUMO's vehicle ID.
    pub id: String,
    /// Front bumper centre (SUMO's position), m.
    pub front: [f64; 2],
    /// SUMO's heading: degrees clockwise from north.
    pub angle_deg: f64,
    /// m/s along the heading.
    pub speed: f64,
    /// Longitudinal acceleration, m/s².
    pub accel: f64,
    /// Length, m.
    pub length: f64,
    /// Width, m.
    pub width: f64,
}

impl VehicleState {
    /// Heading as a mathematical angle: radians counter-clockwise from east.
    pub fn yaw(&self) -> f64 {
        (90.0 - self.angle_deg).to_radians()
    }

    /// The centre of the vehicle: half a length behind the front bumper.
    pub fn centre(&self) -> [f64; 2] {
        let (s, c) = self.yaw().sin_cos();
        [self.front[0] - c * self.length / 2.0, self.front[1] - s * self.length / 2.0]
    }

    /// Ground velocity, m/s (world frame).
    pub fn velocity(&self) -> Vector2<f64> {
        let (s, c) = self.yaw().sin_cos();
        Vector2::new(c * self.speed, s * self.speed)
    }

    /// The four corners of its footprint in world coordinates (front-left, front-right, rear-right,
    /// rear-left).
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.yaw().sin_cos();
        let (f, l) = ([c, s], [-s, c]);
        let (hw, fr) = (self.width / 2.0, self.front);
        let back = [fr[0] - f[0] * self.length, fr[1] - f[1] * self.length];
        [
            [fr[0] + l[0] * hw, fr[1] + l[1] * hw],
            [fr[0] - l[0] * hw, fr[1] - l[1] * hw],
            [back[0] - l[0] * hw, back[1] - l[1] * hw],
            [back[0] + l[0] * hw, back[1] + l[1] * hw],
        ]
    }

    /// Reads a vehicle from the variables of a context subscription ([`CONTEXT_VARS`]).
    pub fn from_vars(id: &str, vars: &crate::traci::VarResults) -> Option<VehicleState> {
        let pos: Position2D = vars.get(c::VAR_POSITION)?.ok()?;
        Some(VehicleState {
            id: id.to_string(),
            front: [pos.x, pos.y],
            angle_deg: vars.get(c::VAR_ANGLE)?.ok()?,
            speed: vars.get(c::VAR_SPEED)?.ok()?,
            accel: vars.get(c::VAR_ACCELERATION)?.ok()?,
            length: vars.get(c::VAR_LENGTH)?.ok()?,
            width: vars.get(c::VAR_WIDTH)?.ok()?,
        })
    }
}

/// The ego and the vehicles around it at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Simulation time, s.
    pub time: f64,
    /// The ego vehicle.
    pub ego: VehicleState,
    /// Every other vehicle within the context subscription's radius, in SUMO's order.
    pub others: Vec<VehicleState>,
}

impl Scene {
    /// The scene from the step's subscription results: the context subscription centred on
    /// `ego_id` (it includes the ego itself). `None` if the ego is not in it (not inserted yet, or gone).
    pub fn from_context(time: f64, ego_id: &str, subs: &[SubscriptionResponse]) -> Option<Scene> {
        let objects = subs.iter().filter(|s| s.object_id == ego_id).find_map(|s| s.context_objects())?;
        let mut ego = None;
        let mut others = Vec::with_capacity(objects.len());
        for (id, vars) in objects {
            let v = VehicleState::from_vars(id, vars)?;
            if id == ego_id {
                ego = Some(v);
            } else {
                others.push(v);
            }
        }
        Some(Scene { time, ego: ego?, others })
    }

    /// World → ego frame (x forward, y left, origin at the ego's centre).
    pub fn ego_frame(&self) -> EgoFrame {
        EgoFrame::of(&self.ego)
    }
}

/// The rigid transform into a vehicle's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoFrame {
    /// Ego pose in the world (its inverse maps world points into the ego frame).
    pub pose: Isometry2<f64>,
}

impl EgoFrame {
    /// The frame of `ego`: origin at its centre, x along its heading, y to its left.
    pub fn of(ego: &VehicleState) -> Self {
        let c = ego.centre();
        Self { pose: Isometry2::new(Vector2::new(c[0], c[1]), ego.yaw()) }
    }

    /// A world point in the ego frame.
    pub fn point(&self, p: [f64; 2]) -> [f64; 2] {
        let q = self.pose.inverse_transform_point(&Point2::new(p[0], p[1]));
        [q.x, q.y]
    }

    /// A world vector (velocity, acceleration) in the ego frame.
    pub fn vector(&self, v: Vector2<f64>) -> Vector2<f64> {
        self.pose.inverse_transform_vector(&v)
    }

    /// An ego-frame point in the world.
    pub fn to_world(&self, p: [f64; 2]) -> [f64; 2] {
        let q = self.pose.transform_point(&Point2::new(p[0], p[1]));
        [q.x, q.y]
    }

    /// A world heading (radians) relative to the ego's, wrapped to (-π, π].
    pub fn relative_yaw(&self, yaw: f64) -> f64 {
        let d = yaw - self.pose.rotation.angle();
        d.sin().atan2(d.cos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub fn car(id: &str, front: [f64; 2], angle_deg: f64) -> VehicleState {
        VehicleState { id: id.into(), front, angle_deg, speed: 10.0, accel: 0.0, length: 4.0, width: 2.0 }
    }

    #[test]
    fn centre_is_half_a_length_behind_the_front_bumper() {
        let north = car("a", [0.0, 10.0], 0.0);
        let c = north.centre();
        assert!((c[0] - 0.0).abs() < 1e-9 && (c[1] - 8.0).abs() < 1e-9, "{c:?}");
        let east = car("b", [10.0, 0.0], 90.0);
        let c = east.centre();
        assert!((c[0] - 8.0).abs() < 1e-9 && c[1].abs() < 1e-9, "{c:?}");
    }

    #[test]
    fn ego_frame_is_x_forward_y_left() {
        let ego = car("ego", [0.0, 2.0], 0.0); // facing north, centre at the origin
        let f = EgoFrame::of(&ego);
        let ahead = f.point([0.0, 10.0]);
        assert!((ahead[0] - 10.0).abs() < 1e-9 && ahead[1].abs() < 1e-9, "north is ahead: {ahead:?}");
        let west = f.point([-5.0, 0.0]);
        assert!(west[0].abs() < 1e-9 && (west[1] - 5.0).abs() < 1e-9, "west is left: {west:?}");
        let v = f.vector(car("x", [0.0, 0.0], 90.0).velocity());
        assert!(v.x.abs() < 1e-9 && (v.y + 10.0).abs() < 1e-9, "eastward is rightward: {v:?}");
        assert!((f.relative_yaw(car("y", [0.0, 0.0], 270.0).yaw()) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        let back = f.to_world(f.point([3.0, 4.0]));
        assert!((back[0] - 3.0).abs() < 1e-9 && (back[1] - 4.0).abs() < 1e-9);
    }

    #[test]
    fn corners_span_length_and_width() {
        let v = car("a", [0.0, 4.0], 0.0);
        let k = v.corners();
        assert_eq!(k[0], [-1.0, 4.0]);
        assert_eq!(k[1], [1.0, 4.0]);
        assert!((k[2][0] - 1.0).abs() < 1e-12 && k[2][1].abs() < 1e-12);
    }
}
