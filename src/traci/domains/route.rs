//! The route domain.

use super::{getters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_ROUTE_VARIABLE as GET, CMD_SET_ROUTE_VARIABLE as SET};
use crate::traci::request::Set;
use crate::traci::value::Value;

getters! { "route", GET;
    /// IDs of all routes (pass any id, e.g. "").
    ids: TRACI_ID_LIST => Vec<String>;
    /// Edges of the route, in driving order.
    edges: VAR_EDGES => Vec<String>;
}

subscriptions!("route", c::CMD_SUBSCRIBE_ROUTE_VARIABLE, c::CMD_SUBSCRIBE_ROUTE_CONTEXT);

/// Define a new route through `edges`.
pub fn add(id: impl Into<String>, edges: Vec<String>) -> Set {
    Set::new("route.add", SET, c::ADD, id, Value::StringList(edges))
}
