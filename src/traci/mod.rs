//! A TraCI client for SUMO, in layers:
//!
//! - [`codec`], [`value`], [`response`]: the pure protocol over byte buffers (no I/O);
//! - [`connection`]: one TCP connection, framing and a deadline on every exchange (tokio);
//! - [`request`], [`pipeline`], [`client`]: typed commands, sent alone or many per round trip;
//! - [`domains`]: one nearly declarative module per TraCI domain;
//! - [`process`]: starting, watching and reaping `sumo`.
//!
//! Errors come in two tiers ([`TraciError::is_fatal`], see [`error`]): SUMO refusing a command, a
//! reply of the wrong type and the caller's own misuse leave the connection usable; a lost, hung
//! or garbled connection, or a SUMO that never started, is fatal.

pub mod client;
pub mod codec;
pub mod connection;
pub mod constants;
pub mod domains;
pub mod error;
pub mod install;
mod libsumo_dir;
pub mod pipeline;
pub mod process;
pub mod request;
pub mod response;
pub mod value;

pub use client::Client;
pub use domains::{edge, filter, junction, lane, person, route, simulation, vehicle, vehicletype};
pub use error::{Fatal, TraciError};
pub use install::{default_sumo_home, describe_sumo, find_sumo_tool, sumo_version};
pub use pipeline::{Pipeline, Replies, Slot};
pub use process::{SumoConfig, SumoProcess};
pub use response::{SubscriptionData, SubscriptionResponse, VarResults};
pub use value::{Color, Position2D, Position3D, RoadPosition, Value};
