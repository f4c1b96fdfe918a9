//! The shim's C functions (`shim.cpp`), looked up once in `libdqgat_libsumo.so`.
//!
//! Where the shim is: `$DQGAT_LIBSUMO_SHIM`, else where build.rs built it for the libsumo that
//! SUMO_HOME selects, else beside the running binary (an installed copy).

use libloading::Library;
use std::ffi::{c_char, c_int, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A shim call's outcome (`shim.cpp`: 0, 1, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    /// libsumo refused the command; the simulation goes on.
    Command,
    /// The simulation is gone.
    Fatal,
}

impl From<c_int> for Status {
    fn from(v: c_int) -> Self {
        match v {
            0 => Status::Ok,
            1 => Status::Command,
            _ => Status::Fatal,
        }
    }
}

type Args = *const *const c_char;
type Id = *const c_char;

/// The shim's functions. Each returns a [`Status`] as a C int.
pub struct Api {
    error: unsafe extern "C" fn() -> *const c_char,
    buffer_fn: unsafe extern "C" fn(*mut usize) -> *const u8,
    pub start: unsafe extern "C" fn(Args, c_int) -> c_int,
    pub load: unsafe extern "C" fn(Args, c_int) -> c_int,
    pub step: unsafe extern "C" fn(f64) -> c_int,
    pub set_speed_and_step: unsafe extern "C" fn(Id, f64) -> c_int,
    pub time: unsafe extern "C" fn(*mut f64) -> c_int,
    pub version: unsafe extern "C" fn(*mut c_int) -> c_int,
    pub subscribe: unsafe extern "C" fn(c_int, Id, *const u8, c_int) -> c_int,
    pub subscribe_context: unsafe extern "C" fn(c_int, Id, c_int, f64, *const u8, c_int) -> c_int,
    pub add_route: unsafe extern "C" fn(Id, Args, c_int) -> c_int,
    pub add_vehicle: unsafe extern "C" fn(Id, Args) -> c_int,
    pub vehicle_ids: unsafe extern "C" fn() -> c_int,
    pub arrived_ids: unsafe extern "C" fn() -> c_int,
    pub set_speed: unsafe extern "C" fn(Id, f64) -> c_int,
    pub set_speed_mode: unsafe extern "C" fn(Id, c_int) -> c_int,
    pub set_lane_change_mode: unsafe extern "C" fn(Id, c_int) -> c_int,
    pub set_max_speed: unsafe extern "C" fn(Id, f64) -> c_int,
    pub collisions: unsafe extern "C" fn() -> c_int,
    pub close: unsafe extern "C" fn() -> c_int,
}

impl Api {
    /// The last error's message.
    pub fn error(&self) -> String {
        // SAFETY: the shim returns a NUL-terminated string it owns until the next call.
        unsafe { CStr::from_ptr((self.error)()) }.to_string_lossy().into_owned()
    }

    /// The last call's result bytes, valid until the next call.
    pub fn buffer(&self) -> &[u8] {
        let mut len = 0usize;
        // SAFETY: the shim returns a pointer to `len` bytes it owns until the next call.
        unsafe {
            let p = (self.buffer_fn)(&mut len);
            if len == 0 {
                &[]
            } else {
                std::slice::from_raw_parts(p, len)
            }
        }
    }
}

/// Where to load the shim from: `$DQGAT_LIBSUMO_SHIM`; else the shim build.rs built for the libsumo
/// that SUMO_HOME selects (`traci::install::libsumo_dir`); else one beside the running binary (an
/// installed copy).
fn shim_path() -> Result<PathBuf, String> {
    const NAME: &str = "libdqgat_libsumo.so";
    if let Some(p) = std::env::var_os("DQGAT_LIBSUMO_SHIM") {
        return Ok(PathBuf::from(p));
    }
    let libdir = crate::traci::install::libsumo_dir();
    if let Some(built) = libdir.as_deref().and_then(built_shim_for) {
        return Ok(built);
    }
    let beside = std::env::current_exe().ok().and_then(|e| e.parent().map(|d| d.join(NAME)));
    if let Some(p) = beside.filter(|p| p.is_file()) {
        return Ok(p);
    }
    Err(match libdir {
        None => "libsumo not found (include/libsumo/libsumo.h and libsumocpp.so in $SUMO_HOME or /usr): install SUMO \
                 (`sudo apt-get install sumo`, or run .ci/setup) and rebuild dqgat, or use --backend traci"
            .into(),
        Some(dir) => format!(
            "this dqgat has no libsumo shim for {}/libsumocpp.so (SUMO_HOME={}): rebuild dqgat with that \
             SUMO_HOME set (`cargo build --release`), or use --backend traci",
            dir.display(),
            std::env::var("SUMO_HOME").unwrap_or_default()
        ),
    })
}

/// The shim build.rs compiled against the libsumocpp in `libdir` (canonical).
fn built_shim_for(libdir: &Path) -> Option<PathBuf> {
    env!("DQGAT_LIBSUMO_SHIMS")
        .split(';')
        .filter_map(|pair| pair.split_once('='))
        .find(|(lib, _)| Path::new(lib) == libdir)
        .map(|(_, shim)| PathBuf::from(shim))
}

/// Whether the shim for the selected libsumo is on disk, without loading it (loading libsumocpp
/// pulls in ~220 libraries; the workers do that): a check for plan time.
pub fn check() -> Result<(), String> {
    let path = shim_path()?;
    if !path.is_file() {
        let fix = match std::env::var_os("DQGAT_LIBSUMO_SHIM") {
            Some(_) => "point DQGAT_LIBSUMO_SHIM at dqgat's libdqgat_libsumo.so or unset it",
            None => "rebuild dqgat (`cargo build --release`)",
        };
        return Err(format!("the libsumo backend {} is missing: {fix}, or use --backend traci", path.display()));
    }
    Ok(())
}

fn load() -> Result<Api, String> {
    let path = shim_path()?;
    // SAFETY: loading our own shim, whose initialisers only set up libsumo's statics.
    let lib = unsafe { Library::new(&path) }.map_err(|e| {
        format!(
            "cannot load the libsumo backend {}: {e}: install SUMO (`sudo apt-get install sumo`, or run .ci/setup), \
             or use --backend traci",
            path.display()
        )
    })?;
    // The library stays loaded for the life of the process: the functions below point into it.
    let lib: &'static Library = Box::leak(Box::new(lib));
    macro_rules! get {
        ($name:literal) => {
            // SAFETY: the shim's extern "C" function of that name, with the type of the field.
            *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                .map_err(|e| format!("{} lacks {}: {e}: rebuild dqgat", path.display(), $name))?
        };
    }
    Ok(Api {
        error: get!("dq_error"),
        buffer_fn: get!("dq_buffer"),
        start: get!("dq_start"),
        load: get!("dq_load"),
        step: get!("dq_step"),
        set_speed_and_step: get!("dq_set_speed_and_step"),
        time: get!("dq_time"),
        version: get!("dq_version"),
        subscribe: get!("dq_subscribe"),
        subscribe_context: get!("dq_subscribe_context"),
        add_route: get!("dq_add_route"),
        add_vehicle: get!("dq_add_vehicle"),
        vehicle_ids: get!("dq_vehicle_ids"),
        arrived_ids: get!("dq_arrived_ids"),
        set_speed: get!("dq_set_speed"),
        set_speed_mode: get!("dq_set_speed_mode"),
        set_lane_change_mode: get!("dq_set_lane_change_mode"),
        set_max_speed: get!("dq_set_max_speed"),
        collisions: get!("dq_collisions"),
        close: get!("dq_close"),
    })
}

/// The shim, loaded on first use.
pub fn api() -> Result<&'static Api, String> {
    static API: OnceLock<Result<Api, String>> = OnceLock::new();
    API.get_or_init(load).as_ref().map_err(Clone::clone)
}

/// Calls `f` with `args` as a C `char**` and its length.
pub fn with_cstrings<R>(args: &[String], f: impl FnOnce(Args, c_int) -> R) -> R {
    let owned: Vec<CString> =
        args.iter().map(|a| CString::new(a.replace('\0', "")).expect("NUL bytes removed above")).collect();
    let ptrs: Vec<*const c_char> = owned.iter().map(|s| s.as_ptr()).collect();
    f(ptrs.as_ptr(), ptrs.len() as c_int)
}
