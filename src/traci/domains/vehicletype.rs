//! The vehicle type domain.

use super::{getters, setters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_VEHICLETYPE_VARIABLE as GET, CMD_SET_VEHICLETYPE_VARIABLE as SET};
use crate::traci::value::Color;

getters! { "vehicletype", GET;
    /// IDs of all vehicle types (pass any id, e.g. "").
    ids: TRACI_ID_LIST => Vec<String>;
    /// Length, m.
    length: VAR_LENGTH => f64;
    /// Width, m.
    width: VAR_WIDTH => f64;
    /// Standstill gap to the leader, m.
    min_gap: VAR_MINGAP => f64;
    /// Maximum speed, m/s.
    max_speed: VAR_MAXSPEED => f64;
    /// Maximum acceleration, m/s².
    accel: VAR_ACCEL => f64;
    /// Comfortable deceleration, m/s².
    decel: VAR_DECEL => f64;
    /// Maximum physically possible deceleration, m/s².
    emergency_decel: VAR_EMERGENCY_DECEL => f64;
    /// Desired time headway of the car-following model, s.
    tau: VAR_TAU => f64;
    /// Vehicle class (`passenger`, `truck`, `bus`, `emergency`, ...).
    vehicle_class: VAR_VEHICLECLASS => String;
    /// Mean of the speed factor (multiplier on lane speed limits).
    speed_factor: VAR_SPEED_FACTOR => f64;
    /// Colour.
    color: VAR_COLOR => Color;
}

setters! { "vehicletype", SET;
    /// Length, m.
    set_length: VAR_LENGTH => Double(f64);
    /// Width, m.
    set_width: VAR_WIDTH => Double(f64);
    /// Maximum speed, m/s.
    set_max_speed: VAR_MAXSPEED => Double(f64);
    /// Maximum acceleration, m/s².
    set_accel: VAR_ACCEL => Double(f64);
    /// Comfortable deceleration, m/s².
    set_decel: VAR_DECEL => Double(f64);
    /// Colour.
    set_color: VAR_COLOR => Color(Color);
}

subscriptions!("vehicletype", c::CMD_SUBSCRIBE_VEHICLETYPE_VARIABLE, c::CMD_SUBSCRIBE_VEHICLETYPE_CONTEXT);
