//! Both simulation backends on live SUMO: TraCI (a `sumo` child) and libsumo (SUMO in this process)
//! drive identical simulations, an env on either gives identical episodes, and libsumo's failures
//! are one-line errors in SUMO's words, of the same tier as TraCI's.
//!
//! libsumo holds one simulation per process, so the tests here that use it in process take `LIBSUMO`
//! first and hold it to the end (each test has its own runtime and thread: blocking is the point).
#![allow(clippy::await_holding_lock)]

use dqgat::env::{Env, EnvConfig, FsmTtc, FsmTtcConfig, Outcome, Policy};
use dqgat::scenario::{Catalog, Density, EpisodeFiles, Scenario, SumoOptions, TrafficDraw};
use dqgat::sim::{Backend, LibSumo, Sim, Simulation};
use dqgat::traci::constants as c;
use dqgat::traci::{Client, SumoConfig};
use std::path::PathBuf;
use std::sync::Mutex;

static LIBSUMO: Mutex<()> = Mutex::new(());

fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
}

/// Each step's vehicles: `(id, x, y, speed, angle)`, sorted by id.
type Frame = Vec<(String, f64, f64, f64, f64)>;

const VARS: [u8; 3] = [c::VAR_POSITION, c::VAR_SPEED, c::VAR_ANGLE];

fn frames(subs: &[dqgat::traci::SubscriptionResponse]) -> Vec<Frame> {
    subs.iter()
        .filter_map(|r| r.context_objects())
        .map(|objects| {
            let mut frame: Frame = objects
                .iter()
                .map(|(id, v)| {
                    let p: dqgat::traci::Position2D = v.get(c::VAR_POSITION).unwrap().unwrap();
                    let speed: f64 = v.get(c::VAR_SPEED).unwrap().unwrap();
                    let angle: f64 = v.get(c::VAR_ANGLE).unwrap().unwrap();
                    (id.clone(), p.x, p.y, speed, angle)
                })
                .collect();
            frame.sort_by(|a, b| a.0.cmp(&b.0));
            frame
        })
        .collect()
}

/// `steps` steps of a scenario's dense traffic with the ego inserted and driven by a speed
/// pattern: every vehicle within 150 m of the junction and within 60 m of the ego, per step.
async fn trace<S: Simulation>(sim: &mut S, s: &Scenario, steps: usize) -> Vec<Vec<Frame>> {
    sim.step_to(s.warmup_s).await.unwrap();
    s.insert_ego(sim, 600).await.unwrap().expect("the ego is inserted");
    // The env's speed mode (no right-of-way checks): the ego crosses, and later leaves.
    sim.set_speed_mode("ego", EnvConfig::default().speed_mode).await.unwrap();
    let vehicles = c::CMD_GET_VEHICLE_VARIABLE;
    sim.subscribe_context(c::CMD_GET_JUNCTION_VARIABLE, &s.junction, vehicles, 150.0, &VARS).await.unwrap();
    sim.subscribe_context(vehicles, "ego", vehicles, 60.0, &VARS).await.unwrap();
    let mut out = Vec::with_capacity(steps);
    for step in 0..steps {
        // Once the ego has left at its route's end, the speed is refused and the step runs anyway.
        let speed = [8.0, 0.0, 13.0][(step / 60) % 3];
        let subs = sim.set_speed_and_step("ego", speed).await.unwrap_or_else(|e| panic!("step {step}: {e}"));
        out.push(frames(&subs));
    }
    out
}

fn episode_args(s: &Scenario, seed: u64) -> (EpisodeFiles, Vec<String>) {
    let draw = TrafficDraw { density: Density::Dense, seed, horizon_s: s.warmup_s + 200.0 };
    let files = EpisodeFiles::write(s, Some(draw)).unwrap();
    let opts = SumoOptions { collision_action: "warn".into(), time_to_teleport: -1.0, ..SumoOptions::default() };
    let args = s.sumo_args(&files, seed, &opts);
    (files, args)
}

#[tokio::test(flavor = "current_thread")]
async fn traci_and_libsumo_drive_identical_simulations() {
    let _one = LIBSUMO.lock().unwrap_or_else(|e| e.into_inner());
    let cat = catalog();
    let mut ego_left = Vec::new();
    for (name, seed) in [("int-cross", 11), ("t-merge", 4)] {
        let s = cat.get(name).unwrap();
        let (_files, args) = episode_args(s, seed);
        let mut traci = Client::start(&SumoConfig::new(args.clone())).await.unwrap();
        let over_traci = trace(&mut traci, s, 600).await;
        traci.close().await.unwrap();
        let mut libsumo = LibSumo::start(&args).unwrap();
        let over_libsumo = trace(&mut libsumo, s, 600).await;
        Simulation::close(libsumo).await.unwrap();

        let seen: std::collections::BTreeSet<&str> =
            over_traci.iter().flatten().flatten().map(|v| v.0.as_str()).collect();
        assert!(seen.len() > 20, "{name}: only {} vehicles in 600 steps of dense traffic", seen.len());
        // Whether the ego reached its route's end (its context ends, the steps go on without it).
        ego_left.push(over_traci.last().is_some_and(|f| f.len() == 1));
        assert_eq!(over_traci.len(), over_libsumo.len());
        for (step, (a, b)) in over_traci.iter().zip(&over_libsumo).enumerate() {
            assert_eq!(a, b, "{name} seed {seed}: the backends differ at step {step}");
        }
    }
    assert!(ego_left.contains(&true), "in one scenario at least the ego leaves and the steps go on: {ego_left:?}");
}

/// An episode's rewards, outcome and every observation's scene, driven by FSM-TTC.
async fn episode(env: &mut Env, s: &Scenario, seed: u64) -> (Vec<f64>, Outcome, Vec<String>) {
    let mut obs = env.reset(s, Some(Density::Dense), seed).await.unwrap();
    let mut policy = FsmTtc::new(FsmTtcConfig::default(), &env.config.actions_kmh);
    policy.reset(s, seed);
    let (mut rewards, mut scenes) = (Vec::new(), Vec::new());
    let mut met = std::collections::BTreeMap::<&str, f64>::new();
    loop {
        let step = env.step(policy.act(&obs).unwrap()).await.unwrap();
        rewards.push(step.reward);
        let graph = &step.observation.graph;
        assert_eq!(graph.raw[0].len(), 23, "the paper's 10 features and the map's 13");
        // Columns 10 (on the ego's path) and 13 (matched to a foe movement) of the other vehicles.
        for row in &graph.raw[1..] {
            *met.entry("on_path").or_default() += row[10];
            *met.entry("matched").or_default() += row[13];
        }
        scenes.push(format!("{:?} {:?}", step.observation.scene, graph.raw));
        obs = step.observation;
        if let Some(outcome) = step.outcome {
            assert!(met.values().all(|&n| n > 0.0), "{}: a leader and a foe were seen: {met:?}", s.name);
            return (rewards, outcome, scenes);
        }
    }
}

#[tokio::test(flavor = "current_thread")]
async fn an_env_on_libsumo_gives_the_same_episodes_as_on_traci() {
    let _one = LIBSUMO.lock().unwrap_or_else(|e| e.into_inner());
    let cat = catalog();
    let episodes = [("int-left", 3), ("t-left", 8), ("roundabout", 5)];
    let mut results = Vec::new();
    for backend in [Backend::Traci, Backend::Libsumo] {
        // One env per backend for all episodes: later episodes reuse the simulation (load).
        // With the map features, so that they too are checked the same on both backends.
        let mut observation = dqgat::obs::ObservationSpec::default();
        observation.graph.features = dqgat::obs::GraphFeatures::Map;
        let mut env = Env::new(EnvConfig { backend, observation, ..EnvConfig::default() });
        let mut runs = Vec::new();
        for (name, seed) in episodes {
            runs.push(episode(&mut env, cat.get(name).unwrap(), seed).await);
        }
        assert_eq!(env.sumo().map(|s| s.backend()), Some(backend));
        env.close().await.unwrap();
        results.push(runs);
    }
    for (i, (name, seed)) in episodes.iter().enumerate() {
        let (traci, libsumo) = (&results[0][i], &results[1][i]);
        assert!(traci.0.len() > 20, "{name}: a {}-step episode", traci.0.len());
        assert_eq!(traci.1, libsumo.1, "{name} seed {seed}: outcomes");
        assert_eq!(traci.0, libsumo.0, "{name} seed {seed}: rewards");
        assert_eq!(traci.2, libsumo.2, "{name} seed {seed}: observations");
    }
}

#[tokio::test(flavor = "current_thread")]
async fn libsumo_reports_a_bad_net_or_option_in_sumos_words_on_one_line_as_traci_does() {
    let _one = LIBSUMO.lock().unwrap_or_else(|e| e.into_inner());
    let args: Vec<String> = ["--net-file", "/nonexistent/missing.net.xml"].map(String::from).to_vec();
    let libsumo = match LibSumo::start(&args) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("libsumo started on a missing net"),
    };
    let traci = match Client::start(&SumoConfig::new(args.clone())).await {
        Err(e) => e.to_string(),
        Ok(_) => panic!("sumo started on a missing net"),
    };
    for message in [&libsumo, &traci] {
        assert!(!message.contains('\n'), "one line: {message:?}");
        assert!(message.contains("/nonexistent/missing.net.xml"), "SUMO's words name the file: {message}");
    }
    assert!(!libsumo.contains("Process Error") || libsumo.contains("missing.net.xml"), "{libsumo}");
    // An option SUMO does not know, likewise.
    let s = catalog().get("int-cross").unwrap().clone();
    let (_files, mut args) = episode_args(&s, 1);
    args.push("--no-such-option".into());
    let libsumo = LibSumo::start(&args).err().map(|e| e.to_string()).expect("libsumo refuses the option");
    let traci = Client::start(&SumoConfig::new(args.clone())).await.err().map(|e| e.to_string()).expect("so does sumo");
    for message in [&libsumo, &traci] {
        assert!(!message.contains('\n') && message.contains("no-such-option"), "{message}");
    }
    // A failed start leaves the process free for the next simulation.
    let (_files, good) = episode_args(&s, 1);
    let mut sim = LibSumo::start(&good).unwrap();
    Simulation::step(&mut sim).await.unwrap();
    Simulation::close(sim).await.unwrap();
}

#[tokio::test(flavor = "current_thread")]
async fn a_refused_libsumo_command_leaves_the_simulation_running_and_a_bad_load_is_recoverable() {
    let _one = LIBSUMO.lock().unwrap_or_else(|e| e.into_inner());
    let s = catalog().get("t-merge").unwrap().clone();
    let (_files, args) = episode_args(&s, 2);
    let mut sim = Sim::start(Backend::Libsumo, &args).await.unwrap();
    assert!(sim.describe().contains("SUMO") && sim.describe().contains("libsumo"), "{}", sim.describe());
    let refused = sim.set_speed("no-such-vehicle", 3.0).await.unwrap_err();
    assert!(!refused.is_fatal(), "a refused command is not fatal: {refused}");
    assert!(refused.to_string().contains("no-such-vehicle"), "{refused}");
    let t0 = sim.time().await.unwrap();
    sim.step().await.unwrap();
    assert!((sim.time().await.unwrap() - t0 - 0.1).abs() < 1e-9, "the simulation goes on");

    let second = LibSumo::start(&args).err().expect("one libsumo simulation per process");
    assert!(second.to_string().contains("worker"), "{second}");

    let bad: Vec<String> = ["--net-file", "/nonexistent/other.net.xml"].map(String::from).to_vec();
    let failed = sim.load(&bad).await.unwrap_err();
    assert!(failed.to_string().contains("other.net.xml") && !failed.to_string().contains('\n'), "{failed}");
    sim.load(&args).await.unwrap();
    sim.step_to(5.0).await.unwrap();
    assert!((sim.time().await.unwrap() - 5.0).abs() < 1e-9);
    sim.close().await.unwrap();
}

/// A scenario whose vehicle types SUMO rejects: a copy of `t-left` with `accel="fast"`.
fn broken_vtypes_catalog(dir: &std::path::Path) -> Catalog {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let (nets, routes) = (dir.join("sumo-nets/t-left"), dir.join("routes"));
    std::fs::create_dir_all(&nets).unwrap();
    std::fs::create_dir_all(&routes).unwrap();
    for f in ["scenario.toml", "t-junction.net.xml"] {
        std::fs::copy(root.join("sumo-nets/t-left").join(f), nets.join(f)).unwrap();
    }
    std::fs::copy(root.join("routes/t-junction.toml"), routes.join("t-junction.toml")).unwrap();
    let vtypes = std::fs::read_to_string(root.join("routes/vtypes.add.xml")).unwrap();
    // The first `accel="2.6"` becomes `accel="fast" x="2.6"`.
    let broken = vtypes.replacen("accel=\"", "accel=\"fast\" x=\"", 1);
    assert_ne!(broken, vtypes);
    std::fs::write(routes.join("vtypes.add.xml"), broken).unwrap();
    Catalog::load(&dir.join("sumo-nets")).unwrap()
}

#[tokio::test(flavor = "current_thread")]
async fn a_vehicle_type_sumo_rejects_reads_the_same_on_both_backends() {
    let tmp = tempfile::tempdir().unwrap();
    let cat = broken_vtypes_catalog(tmp.path());
    let s = cat.get("t-left").unwrap();
    let mut messages = Vec::new();
    for backend in [Backend::Traci, Backend::Libsumo] {
        // On libsumo the env runs in a worker process, as every command runs it.
        let mut env = dqgat::env::AnyEnv::new(EnvConfig { backend, ..EnvConfig::default() });
        let err = env.reset(s, Some(Density::Regular), 1).await.expect_err("SUMO refuses the vehicle types");
        assert!(err.is_fatal(), "{backend:?}: no simulation runs: {err}");
        messages.push(err.to_string());
    }
    for m in &messages {
        assert!(!m.contains('\n'), "one line: {m:?}");
        assert!(m.contains("Invalid Car-Following-Model Attribute accel"), "SUMO's own words: {m}");
    }
}
