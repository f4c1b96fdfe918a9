//! One simulation interface, two backends: SUMO as a child process over TraCI ([`crate::traci`]),
//! or SUMO inside this process through libsumo ([`libsumo`]). The env, the scenario's ego
//! insertion and the demo drive SUMO only through [`Simulation`], so either backend runs them.
//!
//! libsumo holds one simulation per process (a second start closes the first), so an env on
//! libsumo that runs beside others lives in a worker process of its own (`crate::env::worker`).

pub mod libsumo;
mod traci_backend;

use crate::traci::simulation::Collision;
use crate::traci::vehicle::Departure;
use crate::traci::{SubscriptionResponse, TraciError};
use serde::{Deserialize, Serialize};
use std::future::Future;

/// Which SUMO an env drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// A `sumo` child process per env over TraCI (TCP on loopback).
    #[default]
    Traci,
    /// SUMO's C++ library (Debian's `libsumocpp`) inside a worker process per env.
    Libsumo,
}

impl Backend {
    /// Whether this backend can run here (for libsumo: its shim and SUMO's library are on disk),
    /// as one line naming the fix; checked when a command's arguments are resolved.
    pub fn check(self) -> Result<(), String> {
        match self {
            Backend::Traci => Ok(()),
            Backend::Libsumo => libsumo::check(),
        }
    }

    /// The backend's name as `--backend` and configs spell it: `traci` or `libsumo`.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Traci => "traci",
            Backend::Libsumo => "libsumo",
        }
    }
}

/// What scenario, obs and env ask of SUMO. Every call is one exchange with the simulation; the
/// errors keep TraCI's two tiers ([`TraciError::is_fatal`]): a refused command leaves the
/// simulation usable, a fatal error means it is gone.
///
/// `args` are SUMO's command line without the binary (`-n net.xml -r routes.xml --seed 7 …`).
pub trait Simulation: Send {
    /// Replaces the running simulation with a new one (TraCI `load`); subscriptions end with the
    /// old one.
    fn load(&mut self, args: &[String]) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// One 0.1 s step; the subscription results that came with it.
    fn step(&mut self) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send;
    /// Simulates up to `time` s (no-op when it is not ahead of now).
    fn step_to(&mut self, time: f64) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send;
    /// Sets `vehicle`'s speed (m/s) and steps, in one exchange. As in TraCI's pipelined message, a
    /// refused speed (the vehicle has left) does not stop the step.
    fn set_speed_and_step(
        &mut self,
        vehicle: &str,
        speed: f64,
    ) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send;
    /// Simulation time, s.
    fn time(&mut self) -> impl Future<Output = Result<f64, TraciError>> + Send;
    /// Variable subscription of object `id` in `domain` (a `CMD_GET_*_VARIABLE` code; `""` for
    /// the simulation).
    fn subscribe(&mut self, domain: u8, id: &str, vars: &[u8]) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// Context subscription: every object of `context_domain` within `radius` m of `id`.
    fn subscribe_context(
        &mut self,
        domain: u8,
        id: &str,
        context_domain: u8,
        radius: f64,
        vars: &[u8],
    ) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// Adds a route `id` through these edges (TraCI `route.add`), for vehicles added after it.
    fn add_route(&mut self, id: &str, edges: &[String]) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// Inserts vehicle `id` as `departure` says (TraCI `vehicle.add`); it enters at its depart time.
    fn add_vehicle(&mut self, id: &str, departure: &Departure) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// Vehicles in the network now.
    fn vehicle_ids(&mut self) -> impl Future<Output = Result<Vec<String>, TraciError>> + Send;
    /// m/s.
    fn set_speed(&mut self, vehicle: &str, speed: f64) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// SUMO's speed-mode bit set.
    fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// SUMO's lane-change-mode bit set (0: the vehicle keeps its lane).
    fn set_lane_change_mode(&mut self, vehicle: &str, mode: i32)
        -> impl Future<Output = Result<(), TraciError>> + Send;
    /// m/s.
    fn set_max_speed(&mut self, vehicle: &str, speed: f64) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// This step's collisions.
    fn collisions(&mut self) -> impl Future<Output = Result<Vec<Collision>, TraciError>> + Send;
    /// Vehicles that arrived in this step.
    fn arrived_ids(&mut self) -> impl Future<Output = Result<Vec<String>, TraciError>> + Send;
    /// Ends the simulation (and the SUMO process, if one was started).
    fn close(self) -> impl Future<Output = Result<(), TraciError>> + Send;
    /// `SUMO 1.15.0` and which backend.
    fn describe(&self) -> String;
    /// The SUMO child's process id (TraCI); None when SUMO runs in this process (libsumo).
    fn pid(&self) -> Option<u32>;
}

pub use libsumo::LibSumo;

use crate::traci::{Client, SumoConfig};

/// A simulation on either backend.
// One per env, created once and never moved in a loop: boxing the client would buy nothing.
#[allow(clippy::large_enum_variant)]
pub enum Sim {
    /// A `sumo` child process driven over TraCI.
    Traci(Client),
    /// SUMO inside this process through libsumo.
    Libsumo(LibSumo),
}

impl Sim {
    /// Starts SUMO with `args` (its options, no binary) on `backend`.
    pub async fn start(backend: Backend, args: &[String]) -> Result<Sim, TraciError> {
        Ok(match backend {
            Backend::Traci => Sim::Traci(Client::start(&SumoConfig::new(args.iter().cloned())).await?),
            Backend::Libsumo => Sim::Libsumo(LibSumo::start(args)?),
        })
    }

    /// Which backend this simulation runs on.
    pub fn backend(&self) -> Backend {
        match self {
            Sim::Traci(_) => Backend::Traci,
            Sim::Libsumo(_) => Backend::Libsumo,
        }
    }

    /// The TraCI client, for tools that need a TraCI command the trait lacks.
    pub fn traci(&mut self) -> Option<&mut Client> {
        match self {
            Sim::Traci(c) => Some(c),
            Sim::Libsumo(_) => None,
        }
    }
}

/// Forwards a [`Simulation`] method to the backend.
macro_rules! forward {
    ($self:ident, $method:ident ( $($arg:expr),* )) => {
        match $self {
            Sim::Traci(c) => Simulation::$method(c, $($arg),*).await,
            Sim::Libsumo(l) => Simulation::$method(l, $($arg),*).await,
        }
    };
}

impl Simulation for Sim {
    async fn load(&mut self, args: &[String]) -> Result<(), TraciError> {
        forward!(self, load(args))
    }
    async fn step(&mut self) -> Result<Vec<SubscriptionResponse>, TraciError> {
        forward!(self, step())
    }
    async fn step_to(&mut self, time: f64) -> Result<Vec<SubscriptionResponse>, TraciError> {
        forward!(self, step_to(time))
    }
    async fn set_speed_and_step(&mut self, vehicle: &str, speed: f64) -> Result<Vec<SubscriptionResponse>, TraciError> {
        forward!(self, set_speed_and_step(vehicle, speed))
    }
    async fn time(&mut self) -> Result<f64, TraciError> {
        forward!(self, time())
    }
    async fn subscribe(&mut self, domain: u8, id: &str, vars: &[u8]) -> Result<(), TraciError> {
        forward!(self, subscribe(domain, id, vars))
    }
    async fn subscribe_context(
        &mut self,
        domain: u8,
        id: &str,
        context_domain: u8,
        radius: f64,
        vars: &[u8],
    ) -> Result<(), TraciError> {
        forward!(self, subscribe_context(domain, id, context_domain, radius, vars))
    }
    async fn add_route(&mut self, id: &str, edges: &[String]) -> Result<(), TraciError> {
        forward!(self, add_route(id, edges))
    }
    async fn add_vehicle(&mut self, id: &str, departure: &Departure) -> Result<(), TraciError> {
        forward!(self, add_vehicle(id, departure))
    }
    async fn vehicle_ids(&mut self) -> Result<Vec<String>, TraciError> {
        forward!(self, vehicle_ids())
    }
    async fn set_speed(&mut self, vehicle: &str, speed: f64) -> Result<(), TraciError> {
        forward!(self, set_speed(vehicle, speed))
    }
    async fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), TraciError> {
        forward!(self, set_speed_mode(vehicle, mode))
    }
    async fn set_lane_change_mode(&mut self, vehicle: &str, mode: i32) -> Result<(), TraciError> {
        forward!(self, set_lane_change_mode(vehicle, mode))
    }
    async fn set_max_speed(&mut self, vehicle: &str, speed: f64) -> Result<(), TraciError> {
        forward!(self, set_max_speed(vehicle, speed))
    }
    async fn collisions(&mut self) -> Result<Vec<Collision>, TraciError> {
        forward!(self, collisions())
    }
    async fn arrived_ids(&mut self) -> Result<Vec<String>, TraciError> {
        forward!(self, arrived_ids())
    }
    async fn close(self) -> Result<(), TraciError> {
        match self {
            Sim::Traci(c) => Simulation::close(c).await,
            Sim::Libsumo(l) => Simulation::close(l).await,
        }
    }
    fn describe(&self) -> String {
        match self {
            Sim::Traci(c) => c.describe(),
            Sim::Libsumo(l) => l.describe(),
        }
    }
    fn pid(&self) -> Option<u32> {
        match self {
            Sim::Traci(c) => Simulation::pid(c),
            Sim::Libsumo(l) => l.pid(),
        }
    }
}
