//! The edge domain. TraCI 1.15 has no edge-shape getter: an edge's geometry is its lanes' shapes,
//! `lane::shape(edge::lane_id(edge, i))` for `i < lane_number`.

use super::{getters, setters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_EDGE_VARIABLE as GET, CMD_SET_EDGE_VARIABLE as SET};

getters! { "edge", GET;
    /// IDs of all edges (pass any id, e.g. "").
    ids: TRACI_ID_LIST => Vec<String>;
    /// Number of lanes.
    lane_number: VAR_LANE_INDEX => i32;
    /// Street name.
    street_name: VAR_NAME => String;
    /// Vehicles on the edge in the last step.
    vehicle_ids: LAST_STEP_VEHICLE_ID_LIST => Vec<String>;
    /// Number of vehicles on the edge in the last step.
    vehicle_number: LAST_STEP_VEHICLE_NUMBER => i32;
    /// Mean speed of those vehicles, m/s.
    mean_speed: LAST_STEP_MEAN_SPEED => f64;
    /// Vehicles slower than 0.1 m/s in the last step.
    halting_number: LAST_STEP_VEHICLE_HALTING_NUMBER => i32;
}

setters! { "edge", SET;
    /// Speed limit of all its lanes, m/s.
    set_max_speed: VAR_MAXSPEED => Double(f64);
}

subscriptions!("edge", c::CMD_SUBSCRIBE_EDGE_VARIABLE, c::CMD_SUBSCRIBE_EDGE_CONTEXT);

/// SUMO's lane naming: lane `index` of `edge` is `edge_index`.
pub fn lane_id(edge: &str, index: usize) -> String {
    format!("{edge}_{index}")
}
