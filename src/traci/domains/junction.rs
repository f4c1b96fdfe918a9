//! The junction domain.

use super::{getters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_JUNCTION_VARIABLE as GET};
use crate::traci::value::Position2D;

getters! { "junction", GET;
    /// IDs of all junctions (pass any id, e.g. "").
    ids: TRACI_ID_LIST => Vec<String>;
    /// Centre, m.
    position: VAR_POSITION => Position2D;
    /// Outline polygon, m.
    shape: VAR_SHAPE => Vec<Position2D>;
}

subscriptions!("junction", c::CMD_SUBSCRIBE_JUNCTION_VARIABLE, c::CMD_SUBSCRIBE_JUNCTION_CONTEXT);
