//! The lane domain. A lane's shape is its centreline; its width is measured across it.

use super::{getters, setters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_LANE_VARIABLE as GET, CMD_SET_LANE_VARIABLE as SET};
use crate::traci::value::{CompoundReader, FromValue, Position2D, TypeMismatch, Value};
use serde::{Deserialize, Serialize};

getters! { "lane", GET;
    /// IDs of all lanes, internal junction lanes included (pass any id, e.g. "").
    ids: TRACI_ID_LIST => Vec<String>;
    /// Length, m.
    length: VAR_LENGTH => f64;
    /// Width, m.
    width: VAR_WIDTH => f64;
    /// Speed limit, m/s.
    max_speed: VAR_MAXSPEED => f64;
    /// Centreline polygon, m.
    shape: VAR_SHAPE => Vec<Position2D>;
    /// Edge the lane belongs to.
    edge_id: LANE_EDGE_ID => String;
    /// Outgoing connections with their right of way.
    links: LANE_LINKS => Vec<LaneLink>;
    /// Vehicle classes allowed on the lane. Where every class is allowed, SUMO 1.15 returns an
    /// empty list and SUMO 1.28 lists every class it knows.
    allowed: LANE_ALLOWED => Vec<String>;
    /// Vehicles on the lane in the last step.
    vehicle_ids: LAST_STEP_VEHICLE_ID_LIST => Vec<String>;
}

setters! { "lane", SET;
    /// Speed limit, m/s.
    set_max_speed: VAR_MAXSPEED => Double(f64);
}

subscriptions!("lane", c::CMD_SUBSCRIBE_LANE_VARIABLE, c::CMD_SUBSCRIBE_LANE_CONTEXT);

/// One outgoing connection of a lane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneLink {
    /// The lane this connection leads to.
    pub to_lane: String,
    /// The internal junction lane it drives through ("" without internal lanes).
    pub via_lane: String,
    /// Whether it has priority over its foes.
    pub has_priority: bool,
    /// Whether the connection is open now: the vehicle about to use it may pass.
    pub is_open: bool,
    /// Whether foe vehicles are approaching its junction on conflicting connections.
    pub has_foe: bool,
    /// Link state: `M` major, `m` minor, `s` stop, `w` allway-stop, `=` equal, ...
    pub state: String,
    /// `s` straight, `l` left, `r` right, `t` turn-around, ...
    pub direction: String,
    /// Length of the connection, m.
    pub length: f64,
}

/// Compound `[n:int, then 8 fields per link]`.
impl FromValue for Vec<LaneLink> {
    const EXPECTED: &'static str = "lane link list";
    fn from_value(v: Value) -> Result<Self, TypeMismatch> {
        let mut r = CompoundReader::new(v)?;
        let n = r.next::<i32>()?.max(0) as usize;
        let mut out = Vec::with_capacity(n.min(1024));
        for _ in 0..n {
            out.push(LaneLink {
                to_lane: r.next()?,
                via_lane: r.next()?,
                has_priority: r.next_bool()?,
                is_open: r.next_bool()?,
                has_foe: r.next_bool()?,
                state: r.next()?,
                direction: r.next()?,
                length: r.next()?,
            });
        }
        Ok(out)
    }
}
