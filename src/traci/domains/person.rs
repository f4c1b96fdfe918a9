//! The person domain (pedestrians); read-only here.

use super::{getters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_PERSON_VARIABLE as GET};
use crate::traci::value::Position2D;

getters! { "person", GET;
    /// IDs of all persons (pass any id, e.g. "").
    ids: TRACI_ID_LIST => Vec<String>;
    /// Position, m.
    position: VAR_POSITION => Position2D;
    /// Heading, degrees clockwise from north.
    angle: VAR_ANGLE => f64;
    /// Speed, m/s.
    speed: VAR_SPEED => f64;
    /// Edge the person is on.
    road_id: VAR_ROAD_ID => String;
}

subscriptions!("person", c::CMD_SUBSCRIBE_PERSON_VARIABLE, c::CMD_SUBSCRIBE_PERSON_CONTEXT);
