//! SUMO inside this process: Debian's `libsumocpp` (or `$SUMO_HOME`'s) through a small C shim
//! (`shim.cpp`, built by build.rs into `libdqgat_libsumo.so` and loaded with `dlopen` on first
//! use). No socket, no second process: each call is a function call.
//!
//! libsumo holds one simulation per process; [`LibSumo::start`] refuses a second one while the
//! first lives (libsumo would silently close it). Results come from the shim in TraCI's binary
//! layout and are decoded by the TraCI codec, so both backends yield the same values.
//!
//! SUMO writes its error messages to stderr (an `--error-log` file misses those about options and
//! input files, which SUMO reports before it opens the log), and libsumo's exception then says
//! only "Process Error". So each start and load runs with stderr captured, and a failure is
//! reported with SUMO's own `Error:` lines; after a success the captured text goes on to stderr.

// Every call into the shim says why it is sound (issue 39 found 17 that did not).
#![deny(clippy::undocumented_unsafe_blocks)]

mod ffi;
mod stderr;

use super::Simulation;
use crate::traci::codec::Reader;
use crate::traci::response::decode_step_results;
use crate::traci::simulation::Collision;
use crate::traci::value::{FromValue, Value};
use crate::traci::vehicle::Departure;
use crate::traci::{Fatal, SubscriptionResponse, TraciError};
pub use ffi::check;
use ffi::{Api, Status};
use std::ffi::{c_char, c_int, CString};
use std::future::{ready, Future};
use std::sync::atomic::{AtomicBool, Ordering};

/// Whether this process holds a libsumo simulation.
static RUNNING: AtomicBool = AtomicBool::new(false);

/// The one libsumo simulation of this process; dropping it closes the simulation, and another may start.
pub struct LibSumo {
    api: &'static Api,
    version: String,
    /// Set by the first fatal error: the simulation is gone.
    broken: Option<String>,
}

impl LibSumo {
    /// Starts a simulation with SUMO's options `args` (no binary).
    pub fn start(args: &[String]) -> Result<LibSumo, TraciError> {
        let api = ffi::api().map_err(TraciError::Start)?;
        if RUNNING.swap(true, Ordering::SeqCst) {
            return Err(TraciError::Start(
                "libsumo runs one simulation per process and this process has one: run each env on libsumo in a \
                 worker process (envs with `backend = libsumo` do)"
                    .into(),
            ));
        }
        let mut sim = LibSumo { api, version: String::new(), broken: None };
        // SAFETY: `p` holds `n` NUL-terminated strings that `with_cstrings` keeps alive through the
        // call, which copies them; RUNNING above guarantees no other simulation in this process.
        let (status, said) = stderr::captured(|| ffi::with_cstrings(args, |p, n| unsafe { (api.start)(p, n) }));
        if Status::from(status) != Status::Ok {
            // `sim` drops here and frees the slot; nothing runs.
            return Err(TraciError::Start(sim.load_failure("start", &said)));
        }
        stderr::forward(&said);
        sim.version = sim.read_version()?;
        Ok(sim)
    }

    /// SUMO's own `Error:` lines, or libsumo's message when it printed none.
    fn load_failure(&self, what: &str, said: &str) -> String {
        let errors: Vec<&str> = said.lines().map(str::trim).filter(|l| l.starts_with("Error")).collect();
        let message = if errors.is_empty() { self.api.error() } else { errors.join(" | ") };
        format!("SUMO (libsumo) could not {what} the simulation: {message}")
    }

    fn read_version(&mut self) -> Result<String, TraciError> {
        let mut api_level = 0;
        // SAFETY: the shim writes one c_int through a pointer to a live local.
        self.call("simulation.getVersion", |a| unsafe { (a.version)(&mut api_level) })?;
        Ok(String::from_utf8_lossy(self.api.buffer()).into_owned())
    }

    /// Runs one shim call and maps its status onto TraCI's two error tiers.
    fn call(&mut self, command: &str, f: impl FnOnce(&Api) -> c_int) -> Result<(), TraciError> {
        if let Some(why) = &self.broken {
            return Err(TraciError::fatal(command, Fatal::Broken(why.clone())));
        }
        match Status::from(f(self.api)) {
            Status::Ok => Ok(()),
            Status::Command => {
                Err(TraciError::Command { command: command.into(), message: self.api.error(), not_implemented: false })
            }
            Status::Fatal => {
                let message = self.api.error();
                self.broken = Some(message.clone());
                Err(TraciError::fatal(command, Fatal::Sumo(message)))
            }
        }
    }

    /// Decodes what the shim left in its buffer.
    fn decode<T>(
        &self,
        command: &str,
        f: impl FnOnce(&mut Reader<'_>) -> Result<T, crate::traci::codec::DecodeError>,
    ) -> Result<T, TraciError> {
        let mut r = Reader::new(self.api.buffer());
        f(&mut r).map_err(|e| TraciError::fatal(command, Fatal::Protocol(e)))
    }

    fn step_results(&self, command: &str) -> Result<Vec<SubscriptionResponse>, TraciError> {
        self.decode(command, decode_step_results)
    }

    fn step_now(&mut self, time: f64) -> Result<Vec<SubscriptionResponse>, TraciError> {
        // SAFETY: a plain value argument; the results go to the shim's own buffer.
        self.call("simulation.step", |a| unsafe { (a.step)(time) })?;
        self.step_results("simulation.step")
    }

    fn load_now(&mut self, args: &[String]) -> Result<(), TraciError> {
        if let Some(why) = &self.broken {
            return Err(TraciError::fatal("simulation.load", Fatal::Broken(why.clone())));
        }
        let api = self.api;
        // SAFETY: as in `start`: `n` live NUL-terminated strings, copied by the call.
        let (status, said) = stderr::captured(|| ffi::with_cstrings(args, |p, n| unsafe { (api.load)(p, n) }));
        match Status::from(status) {
            Status::Ok => {
                stderr::forward(&said);
                Ok(())
            }
            _ => {
                // A failed load leaves no simulation behind: the next load may succeed, nothing else.
                let message = self.load_failure("load", &said);
                Err(TraciError::Command { command: "simulation.load".into(), message, not_implemented: false })
            }
        }
    }

    fn with_id(
        &mut self,
        command: &str,
        id: &str,
        f: impl FnOnce(&Api, *const c_char) -> c_int,
    ) -> Result<(), TraciError> {
        let id = cstring(command, id)?;
        self.call(command, |a| f(a, id.as_ptr()))
    }

    fn string_list(&mut self, command: &str, f: impl FnOnce(&Api) -> c_int) -> Result<Vec<String>, TraciError> {
        self.call(command, f)?;
        self.decode(command, |r| r.string_list())
    }

    fn collisions_now(&mut self) -> Result<Vec<Collision>, TraciError> {
        const COMMAND: &str = "simulation.collisions";
        // SAFETY: no arguments; the results go to the shim's own buffer.
        self.call(COMMAND, |a| unsafe { (a.collisions)() })?;
        let value = self.decode(COMMAND, Value::decode)?;
        Vec::<Collision>::from_value(value).map_err(|mismatch| TraciError::Type { command: COMMAND.into(), mismatch })
    }

    fn add_vehicle_now(&mut self, id: &str, d: &Departure) -> Result<(), TraciError> {
        let id = cstring("vehicle.add", id)?;
        let c_fields = d.fields().iter().map(|s| cstring("vehicle.add", s)).collect::<Result<Vec<_>, _>>()?;
        let ptrs: Vec<*const c_char> = c_fields.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: `id` and the `Departure::fields` strings behind `ptrs` (as many as the shim
        // reads) are NUL-terminated and outlive the call, which copies them.
        self.call("vehicle.add", |a| unsafe { (a.add_vehicle)(id.as_ptr(), ptrs.as_ptr()) })
    }

    fn close_now(&mut self) -> Result<(), TraciError> {
        if self.broken.is_some() {
            return Ok(());
        }
        // SAFETY: no arguments; `broken` below keeps every later call from reaching the shim.
        let result = self.call("simulation.close", |a| unsafe { (a.close)() });
        self.broken = Some("closed".into());
        result
    }
}

impl Drop for LibSumo {
    fn drop(&mut self) {
        if self.broken.is_none() {
            let _ = self.close_now();
        }
        RUNNING.store(false, Ordering::SeqCst);
    }
}

fn cstring(command: &str, s: &str) -> Result<CString, TraciError> {
    CString::new(s).map_err(|_| TraciError::Command {
        command: command.into(),
        message: format!("{s:?} contains a NUL byte"),
        not_implemented: false,
    })
}

impl Simulation for LibSumo {
    fn load(&mut self, args: &[String]) -> impl Future<Output = Result<(), TraciError>> + Send {
        ready(self.load_now(args))
    }

    fn step(&mut self) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send {
        ready(self.step_now(0.0))
    }

    fn step_to(&mut self, time: f64) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send {
        ready(self.step_now(time))
    }

    fn set_speed_and_step(
        &mut self,
        vehicle: &str,
        speed: f64,
    ) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send {
        let result = self
            // SAFETY: `with_id` passes a NUL-terminated id that lives through the call.
            .with_id("vehicle.setSpeed+simulation.step", vehicle, |a, id| unsafe { (a.set_speed_and_step)(id, speed) })
            .and_then(|()| self.step_results("simulation.step"));
        ready(result)
    }

    fn time(&mut self) -> impl Future<Output = Result<f64, TraciError>> + Send {
        let mut t = 0.0;
        // SAFETY: the shim writes one f64 through a pointer to a live local.
        ready(self.call("simulation.getTime", |a| unsafe { (a.time)(&mut t) }).map(|()| t))
    }

    fn subscribe(&mut self, domain: u8, id: &str, vars: &[u8]) -> impl Future<Output = Result<(), TraciError>> + Send {
        let n = vars.len() as i32;
        // SAFETY: a live NUL-terminated id (`with_id`) and `vars`, `n` bytes long, borrowed through the call.
        ready(self.with_id("subscribe", id, |a, id| unsafe { (a.subscribe)(domain.into(), id, vars.as_ptr(), n) }))
    }

    fn subscribe_context(
        &mut self,
        domain: u8,
        id: &str,
        context_domain: u8,
        radius: f64,
        vars: &[u8],
    ) -> impl Future<Output = Result<(), TraciError>> + Send {
        let n = vars.len() as i32;
        // SAFETY: as in `subscribe`: a live id and `n` bytes of `vars`.
        ready(self.with_id("subscribe_context", id, |a, id| unsafe {
            (a.subscribe_context)(domain.into(), id, context_domain.into(), radius, vars.as_ptr(), n)
        }))
    }

    fn add_route(&mut self, id: &str, edges: &[String]) -> impl Future<Output = Result<(), TraciError>> + Send {
        let result = (|| {
            let edges = edges.iter().map(|e| cstring("route.add", e)).collect::<Result<Vec<_>, _>>()?;
            let ptrs: Vec<*const c_char> = edges.iter().map(|s| s.as_ptr()).collect();
            let n = ptrs.len() as i32;
            // SAFETY: a live id and `n` pointers to the NUL-terminated `edges`, alive through the call.
            self.with_id("route.add", id, |a, id| unsafe { (a.add_route)(id, ptrs.as_ptr(), n) })
        })();
        ready(result)
    }

    fn add_vehicle(&mut self, id: &str, departure: &Departure) -> impl Future<Output = Result<(), TraciError>> + Send {
        ready(self.add_vehicle_now(id, departure))
    }

    fn vehicle_ids(&mut self) -> impl Future<Output = Result<Vec<String>, TraciError>> + Send {
        // SAFETY: no arguments; the list goes to the shim's own buffer.
        ready(self.string_list("vehicle.getIDList", |a| unsafe { (a.vehicle_ids)() }))
    }

    fn set_speed(&mut self, vehicle: &str, speed: f64) -> impl Future<Output = Result<(), TraciError>> + Send {
        // SAFETY: `with_id` passes a NUL-terminated id that lives through the call.
        ready(self.with_id("vehicle.setSpeed", vehicle, |a, id| unsafe { (a.set_speed)(id, speed) }))
    }

    fn set_speed_mode(&mut self, vehicle: &str, mode: i32) -> impl Future<Output = Result<(), TraciError>> + Send {
        // SAFETY: `with_id` passes a NUL-terminated id that lives through the call.
        ready(self.with_id("vehicle.setSpeedMode", vehicle, |a, id| unsafe { (a.set_speed_mode)(id, mode) }))
    }

    fn set_lane_change_mode(
        &mut self,
        vehicle: &str,
        mode: i32,
    ) -> impl Future<Output = Result<(), TraciError>> + Send {
        // SAFETY: `with_id` passes a NUL-terminated id that lives through the call.
        ready(self.with_id("vehicle.setLaneChangeMode", vehicle, |a, id| unsafe { (a.set_lane_change_mode)(id, mode) }))
    }

    fn set_max_speed(&mut self, vehicle: &str, speed: f64) -> impl Future<Output = Result<(), TraciError>> + Send {
        // SAFETY: `with_id` passes a NUL-terminated id that lives through the call.
        ready(self.with_id("vehicle.setMaxSpeed", vehicle, |a, id| unsafe { (a.set_max_speed)(id, speed) }))
    }

    fn collisions(&mut self) -> impl Future<Output = Result<Vec<Collision>, TraciError>> + Send {
        ready(self.collisions_now())
    }

    fn arrived_ids(&mut self) -> impl Future<Output = Result<Vec<String>, TraciError>> + Send {
        // SAFETY: no arguments; the list goes to the shim's own buffer.
        ready(self.string_list("simulation.getArrivedIDList", |a| unsafe { (a.arrived_ids)() }))
    }

    fn close(mut self) -> impl Future<Output = Result<(), TraciError>> + Send {
        ready(self.close_now())
    }

    fn describe(&self) -> String {
        format!("{} (libsumo)", self.version)
    }

    /// None: SUMO runs inside this process.
    fn pid(&self) -> Option<u32> {
        None
    }
}
