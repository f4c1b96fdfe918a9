//! The vehicle domain. Positions are network coordinates in metres; SUMO's vehicle position is the
//! middle of the *front bumper*; angles are degrees clockwise from north (0 = +y, 90 = +x).

use super::{getters, global_getters, setters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_VEHICLE_VARIABLE as GET, CMD_SET_VEHICLE_VARIABLE as SET};
use crate::traci::request::Set;
use crate::traci::value::{Color, Position2D, Position3D, Value};

global_getters! { "vehicle", GET;
    /// IDs of all vehicles in the network.
    ids: TRACI_ID_LIST => Vec<String>;
    /// Number of vehicles in the network.
    count: ID_COUNT => i32;
}

getters! { "vehicle", GET;
    /// Speed, m/s.
    speed: VAR_SPEED => f64;
    /// Lateral speed (sublane model), m/s.
    lateral_speed: VAR_SPEED_LAT => f64;
    /// Longitudinal acceleration of the last step, m/s².
    acceleration: VAR_ACCELERATION => f64;
    /// Front-bumper position, m.
    position: VAR_POSITION => Position2D;
    /// Front-bumper position with height, m.
    position3d: VAR_POSITION3D => Position3D;
    /// Heading, degrees clockwise from north.
    angle: VAR_ANGLE => f64;
    /// Edge the vehicle is on (an internal `:junction_n` edge inside junctions).
    road_id: VAR_ROAD_ID => String;
    /// Lane the vehicle is on.
    lane_id: VAR_LANE_ID => String;
    /// Index of that lane on its edge (0 = rightmost).
    lane_index: VAR_LANE_INDEX => i32;
    /// Distance of the front bumper from the lane's start, m.
    lane_position: VAR_LANEPOSITION => f64;
    /// Vehicle type ID.
    type_id: VAR_TYPE => String;
    /// Route ID.
    route_id: VAR_ROUTE_ID => String;
    /// Edges of the current route.
    route: VAR_EDGES => Vec<String>;
    /// Index of the current edge within the route.
    route_index: VAR_ROUTE_INDEX => i32;
    /// Distance driven since departure, m.
    distance: VAR_DISTANCE => f64;
    /// Length, m.
    length: VAR_LENGTH => f64;
    /// Width, m.
    width: VAR_WIDTH => f64;
    /// Gap kept to the leader when standing, m.
    min_gap: VAR_MINGAP => f64;
    /// Maximum speed, m/s.
    max_speed: VAR_MAXSPEED => f64;
    /// Maximum acceleration, m/s².
    accel: VAR_ACCEL => f64;
    /// Comfortable deceleration, m/s².
    decel: VAR_DECEL => f64;
    /// Speed allowed on the current lane for this vehicle (limit × speed factor), m/s.
    allowed_speed: VAR_ALLOWED_SPEED => f64;
    /// Speed mode bit set (see `set_speed_mode`).
    speed_mode: VAR_SPEEDSETMODE => i32;
    /// Colour.
    color: VAR_COLOR => Color;
    /// Time spent below 0.1 m/s since the last time it was faster, s.
    waiting_time: VAR_WAITING_TIME => f64;
    /// Signal lamps bit set (blinkers, brake light, ...).
    signals: VAR_SIGNALS => i32;
}

setters! { "vehicle", SET;
    /// Drive at this speed (m/s) from the next step on; -1 hands speed control back to SUMO.
    set_speed: VAR_SPEED => Double(f64);
    /// Which safety checks constrain `set_speed`: bit 0 safe speed, 1 max accel, 2 max decel,
    /// 3 right of way at junctions, 4 red lights, 5 *disregard* right of way inside junctions.
    /// 31 is SUMO's default; 32 disables every check.
    set_speed_mode: VAR_SPEEDSETMODE => Int(i32);
    /// Lane-change mode bit set.
    set_lane_change_mode: VAR_LANECHANGE_MODE => Int(i32);
    /// Maximum speed, m/s.
    set_max_speed: VAR_MAXSPEED => Double(f64);
    /// Colour.
    set_color: VAR_COLOR => Color(Color);
    /// Change the vehicle type.
    set_type: VAR_TYPE => String(String);
    /// Replace the route by a named one.
    set_route_id: VAR_ROUTE_ID => String(String);
    /// Replace the route by these edges (the first must be the current edge).
    set_route: VAR_ROUTE => StringList(Vec<String>);
    /// Route to this edge instead of the current destination.
    change_target: CMD_CHANGETARGET => String(String);
}

subscriptions!("vehicle", c::CMD_SUBSCRIBE_VEHICLE_VARIABLE, c::CMD_SUBSCRIBE_VEHICLE_CONTEXT);

fn compound(name: &'static str, var: u8, id: impl Into<String>, items: Vec<Value>) -> Set {
    Set::new(name, SET, var, id, Value::Compound(items))
}

/// Change speed linearly to `speed` (m/s) over `duration` (s).
pub fn slow_down(id: impl Into<String>, speed: f64, duration: f64) -> Set {
    compound("vehicle.slow_down", c::CMD_SLOWDOWN, id, vec![Value::Double(speed), Value::Double(duration)])
}

/// Apply `accel` (m/s², negative brakes) for `duration` (s).
pub fn set_acceleration(id: impl Into<String>, accel: f64, duration: f64) -> Set {
    compound("vehicle.set_acceleration", c::VAR_ACCELERATION, id, vec![Value::Double(accel), Value::Double(duration)])
}

/// Change to lane `index` of the current edge and stay there for `duration` (s).
pub fn change_lane(id: impl Into<String>, index: i8, duration: f64) -> Set {
    compound("vehicle.change_lane", c::CMD_CHANGELANE, id, vec![Value::Byte(index), Value::Double(duration)])
}

/// Remove the vehicle (`reason` is one of `REMOVE_*`, usually `REMOVE_VAPORIZED`).
pub fn remove(id: impl Into<String>, reason: i8) -> Set {
    Set::new("vehicle.remove", SET, c::REMOVE, id, Value::Byte(reason))
}

/// How a vehicle added over TraCI departs and arrives; strings as in SUMO's route files.
#[derive(Debug, Clone, PartialEq)]
pub struct Departure {
    /// ID of a route already known to SUMO, which the vehicle drives.
    pub route_id: String,
    /// Vehicle type ID (`DEFAULT_VEHTYPE` when none is set).
    pub type_id: String,
    /// `now` or a time in s.
    pub depart: String,
    /// `departLane`: a lane index or `first`, `random`, `free`, `allowed`, `best`.
    pub depart_lane: String,
    /// `departPos`: metres from the lane's start, or `base`, `random`, `free`, `last`, ...
    pub depart_pos: String,
    /// `departSpeed`: m/s, or `max`, `random`, `desired`, ...
    pub depart_speed: String,
    /// `arrivalLane`: a lane index or `current`, `random`, `first`.
    pub arrival_lane: String,
    /// `arrivalPos`: metres from the last lane's start, or `max`, `random`.
    pub arrival_pos: String,
    /// `arrivalSpeed`: m/s, or `current`.
    pub arrival_speed: String,
}

impl Departure {
    /// The nine strings of `vehicle.add`, in SUMO's order: route, type, depart, depart lane, pos
    /// and speed, arrival lane, pos and speed.
    pub fn fields(&self) -> [&str; 9] {
        [
            &self.route_id,
            &self.type_id,
            &self.depart,
            &self.depart_lane,
            &self.depart_pos,
            &self.depart_speed,
            &self.arrival_lane,
            &self.arrival_pos,
            &self.arrival_speed,
        ]
    }

    /// SUMO's Python-client defaults for `vehicle.add`.
    pub fn on_route(route_id: impl Into<String>) -> Self {
        Self {
            route_id: route_id.into(),
            type_id: "DEFAULT_VEHTYPE".into(),
            depart: "now".into(),
            depart_lane: "first".into(),
            depart_pos: "base".into(),
            depart_speed: "0".into(),
            arrival_lane: "current".into(),
            arrival_pos: "max".into(),
            arrival_speed: "current".into(),
        }
    }
}

/// Insert a vehicle (`ADD_FULL`).
pub fn add(id: impl Into<String>, d: &Departure) -> Set {
    let mut items: Vec<Value> = d.fields().iter().map(|s| Value::String(s.to_string())).collect();
    // fromTaz, toTaz, line; person capacity and number.
    items.extend([Value::String(String::new()), Value::String(String::new()), Value::String(String::new())]);
    items.extend([Value::Int(0), Value::Int(0)]);
    compound("vehicle.add", c::ADD_FULL, id, items)
}
