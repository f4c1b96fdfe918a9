//! The live SUMO tests a second time, against the newest SUMO: PyPI's eclipse-sumo 1.28, which
//! .ci/setup unpacks into `.deps/eclipse-sumo-1.28.0` (Debian 12's 1.15 runs every other test).
//!
//! A constructor points SUMO_HOME at it before `main` and before any test thread exists (setting
//! the environment later would race with the threads that read it). dqgat looks in `$SUMO_HOME`
//! first for `sumo`, `netconvert` and libsumo, and child processes (`dqgat eval`, `dqgat train`,
//! env workers, SUMO) inherit it, so every SUMO these tests start, in process or not, is 1.28;
//! `this_suite_runs_sumo_1_28` fails loudly when it is not.
//!
//! Left out: worker_orphans (it makes this process a child subreaper, which would change the
//! process tree of every other test here), scenarios_live (108 s of traffic measurement; the
//! nets' equality and loading under 1.28 are in scenarios_catalog), and the suites whose subject
//! does not depend on the SUMO version: objective_audit_live (the audit's arithmetic; every
//! policy's returns under 1.28 come from eval_live's runs) and train_config_live (config options
//! and errors; training, resume, restarts and signals under 1.28 are train_live's).

// Deliberate: each suite included below must also build as a test crate of its own, so the suites
// that use a helper module of tests/common declare it themselves (`#[path = "common/mod.rs"] mod
// common;`, `common/eval_plan.rs`, `common/train_cli.rs`), and this crate holds one copy of those
// few helpers per suite, each private to it.
#![allow(clippy::duplicate_mod)]

use std::path::PathBuf;

/// Where .ci/setup unpacks eclipse-sumo 1.28's `sumo/` folder.
fn sumo_1_28_home() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".deps/eclipse-sumo-1.28.0/sumo")
}

#[ctor::ctor(unsafe)]
fn point_sumo_home_at_1_28() {
    // SAFETY: runs before main, while this process has a single thread.
    unsafe { std::env::set_var("SUMO_HOME", sumo_1_28_home()) };
}

#[test]
fn this_suite_runs_sumo_1_28() {
    let home = sumo_1_28_home();
    assert!(home.join("bin/sumo").is_file(), "{} is missing: run .ci/setup", home.display());
    let sumo = dqgat::traci::find_sumo_tool("sumo").unwrap();
    assert_eq!(sumo, home.join("bin/sumo"), "SUMO_HOME takes precedence over PATH");
    assert_eq!(dqgat::traci::install::current_sumo_version().unwrap(), "1.28.0");
    let netconvert = dqgat::traci::find_sumo_tool("netconvert").unwrap();
    assert_eq!(netconvert, home.join("bin/netconvert"));
    let libsumo = dqgat::traci::install::libsumo_dir().expect("eclipse-sumo ships libsumo");
    assert_eq!(libsumo, std::fs::canonicalize(home.join("lib64")).unwrap());
    dqgat::sim::Backend::Libsumo.check().expect("build.rs built a libsumo shim for .deps' SUMO");
}

#[path = "env_live.rs"]
mod env_live;
#[path = "eval_live.rs"]
mod eval_live;
#[path = "obs_live.rs"]
mod obs_live;
#[path = "python_crosscheck.rs"]
mod python_crosscheck;
#[path = "scenarios_catalog.rs"]
mod scenarios_catalog;
#[path = "sim_live.rs"]
mod sim_live;
#[path = "traci_faults.rs"]
mod traci_faults;
#[path = "traci_live.rs"]
mod traci_live;
#[path = "traci_subscriptions.rs"]
mod traci_subscriptions;
#[path = "train_live.rs"]
mod train_live;
#[path = "worker_faults.rs"]
mod worker_faults;
#[path = "worker_live.rs"]
mod worker_live;
