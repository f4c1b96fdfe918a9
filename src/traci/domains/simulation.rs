//! The simulation domain: time, vehicle bookkeeping, collisions; stepping and loading.

use super::{global_getters, subscriptions};
use crate::traci::constants::{self as c, CMD_GET_SIM_VARIABLE as GET};
use crate::traci::request::Step;
use crate::traci::value::{CompoundReader, FromValue, Position2D, TypeMismatch, Value};
use serde::{Deserialize, Serialize};

global_getters! { "simulation", GET;
    /// Current simulation time, s.
    time: VAR_TIME => f64;
    /// Length of one step, s.
    delta_t: VAR_DELTA_T => f64;
    /// Vehicles that entered the network in the last step.
    departed_ids: VAR_DEPARTED_VEHICLES_IDS => Vec<String>;
    /// Number of vehicles that entered the network in the last step.
    departed_number: VAR_DEPARTED_VEHICLES_NUMBER => i32;
    /// Vehicles that reached their destination (and were removed) in the last step.
    arrived_ids: VAR_ARRIVED_VEHICLES_IDS => Vec<String>;
    /// Number of vehicles that arrived in the last step.
    arrived_number: VAR_ARRIVED_VEHICLES_NUMBER => i32;
    /// Vehicles whose departure was loaded in the last step.
    loaded_ids: VAR_LOADED_VEHICLES_IDS => Vec<String>;
    /// Vehicles that started teleporting (jammed or collided with `collision.action teleport`) in the last step.
    teleport_starting_ids: VAR_TELEPORT_STARTING_VEHICLES_IDS => Vec<String>;
    /// Number of vehicles that started teleporting in the last step.
    teleport_starting_number: VAR_TELEPORT_STARTING_VEHICLES_NUMBER => i32;
    /// Vehicles that ended a teleport in the last step.
    teleport_ending_ids: VAR_TELEPORT_ENDING_VEHICLES_IDS => Vec<String>;
    /// Vehicles loaded but not yet inserted (waiting for a gap at their departure lane).
    pending_ids: VAR_PENDING_VEHICLES => Vec<String>;
    /// Vehicles in the network plus those still waiting to depart.
    min_expected_number: VAR_MIN_EXPECTED_VEHICLES => i32;
    /// Vehicles involved in a collision in the last step (collider and victim).
    colliding_ids: VAR_COLLIDING_VEHICLES_IDS => Vec<String>;
    /// Number of vehicles involved in a collision in the last step.
    colliding_number: VAR_COLLIDING_VEHICLES_NUMBER => i32;
    /// Every collision of the last step, with both parties, type and place.
    collisions: VAR_COLLISIONS => Vec<Collision>;
    /// Vehicles that braked harder than their emergency deceleration in the last step.
    emergency_stopping_ids: VAR_EMERGENCYSTOPPING_VEHICLES_IDS => Vec<String>;
    /// The network's bounding box: lower-left and upper-right corners, m.
    net_boundary: VAR_NET_BOUNDING_BOX => Vec<Position2D>;
}

subscriptions!("simulation", c::CMD_SUBSCRIBE_SIM_VARIABLE, c::CMD_SUBSCRIBE_SIM_CONTEXT);

/// Advances one step (`--step-length` seconds).
pub fn step() -> Step {
    Step { target: 0.0 }
}

/// Advances up to `time` seconds in a single command.
pub fn step_to(time: f64) -> Step {
    Step { target: time }
}

/// One collision as SUMO reports it (`--collision.check-junctions` makes junction interiors count).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// ID of the vehicle that ran into the other.
    pub collider: String,
    /// ID of the vehicle it ran into.
    pub victim: String,
    /// The collider's vehicle type ID.
    pub collider_type: String,
    /// The victim's vehicle type ID.
    pub victim_type: String,
    /// m/s
    pub collider_speed: f64,
    /// m/s
    pub victim_speed: f64,
    /// `collision`, `frontal`, `junction`, `sharedLane`, ...
    pub kind: String,
    /// Lane the collision happened on (an internal `:junction_n_m` lane inside a junction).
    pub lane: String,
    /// Position along `lane`, m.
    pub pos: f64,
}

/// Compound `[n:int, then 9 fields per collision]`.
impl FromValue for Vec<Collision> {
    const EXPECTED: &'static str = "collision list";
    fn from_value(v: Value) -> Result<Self, TypeMismatch> {
        let mut r = CompoundReader::new(v)?;
        let n = r.next::<i32>()?.max(0) as usize;
        let mut out = Vec::with_capacity(n.min(1024));
        for _ in 0..n {
            out.push(Collision {
                collider: r.next()?,
                victim: r.next()?,
                collider_type: r.next()?,
                victim_type: r.next()?,
                collider_speed: r.next()?,
                victim_speed: r.next()?,
                kind: r.next()?,
                lane: r.next()?,
                pos: r.next()?,
            });
        }
        Ok(out)
    }
}
