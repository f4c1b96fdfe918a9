//! `dqgat nets generate` against live netconvert and SUMO: determinism, a sample of every family
//! passing the checks (and the checks reproducing), the rules of right-before-left and all-way
//! stop junctions, bad generator configs, the test-seed refusal of `dqgat train`, and training on
//! a generated catalog.

#[path = "common/train_cli.rs"]
mod train_cli;

use dqgat::env::junction_check::JunctionCheck;
use dqgat::env::{ConflictMap, Env, EnvConfig};
use dqgat::scenario::generate::likeness::Layout;
use dqgat::scenario::generate::{self, Family, GeneratorConfig, Request, Timings, Validator};
use dqgat::scenario::Catalog;
use dqgat::scenario::{Density, EGO_ID};
use dqgat::traci::vehicle;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use train_cli::{dqgat, run, text};

/// Seeds per family of the validated sample.
const SAMPLE: u64 = 30;

fn generate_into(out: &Path, family: &str, seed: u64, count: u64, config: Option<&Path>) -> std::process::Output {
    let mut cmd = dqgat();
    cmd.args(["nets", "generate", "--family", family, "--seed", &seed.to_string(), "--count", &count.to_string()])
        .arg("--out")
        .arg(out)
        .arg("--quiet");
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    run(&mut cmd)
}

/// Every file under `dir` by relative path, with its bytes.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// The sample: `SAMPLE` training junctions of every family in one catalog, generated once per
/// test binary (the tests below share it).
fn sample() -> &'static (tempfile::TempDir, Catalog) {
    static SAMPLE_CATALOG: OnceLock<(tempfile::TempDir, Catalog)> = OnceLock::new();
    SAMPLE_CATALOG.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        for (i, family) in Family::DRAWN.iter().enumerate() {
            let o = generate_into(dir.path(), family.name(), 1000 + 100 * i as u64, SAMPLE, None);
            assert!(o.status.success(), "{family}: {}", text(&o));
        }
        let catalog = Catalog::load(dir.path()).unwrap();
        (dir, catalog)
    })
}

#[test]
fn generating_twice_gives_the_same_bytes_and_other_seeds_other_ones() {
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for dir in [&a, &b] {
        let o = generate_into(dir.path(), "mixed", 11, 3, None);
        assert!(o.status.success(), "{}", text(&o));
    }
    let (fa, fb) = (files(a.path()), files(b.path()));
    assert!(fa.keys().filter(|p| p.ends_with("junction.net.xml")).count() == 3, "{:?}", fa.keys());
    assert_eq!(fa, fb, "the same seeds must write the same files, byte for byte");
    let o = generate_into(c.path(), "mixed", 14, 1, None);
    assert!(o.status.success(), "{}", text(&o));
    let fc = files(c.path());
    let scenario_of = |f: &BTreeMap<PathBuf, Vec<u8>>| {
        f.iter().find(|(p, _)| p.ends_with("scenario.toml")).map(|(_, b)| b.clone()).unwrap()
    };
    assert!(fa.values().all(|bytes| *bytes != scenario_of(&fc)), "seed 14 repeats one of seeds 11-13");
}

#[test]
fn a_sample_of_every_family_passes_the_checks_and_they_reproduce() {
    let (_dir, catalog) = sample();
    let mut per_family: BTreeMap<Family, usize> = BTreeMap::new();
    for s in &catalog.scenarios {
        let g = s.generated.as_ref().expect("a generated scenario says so");
        *per_family.entry(g.family).or_default() += 1;
        assert_eq!(g.split, generate::Split::Train);
        let text = std::fs::read_to_string(&s.file).unwrap();
        let meta: toml::Table = toml::from_str(&text).unwrap();
        let checks = &meta["generated"]["checks"];
        assert!(checks["conflicts"].as_integer().unwrap() >= 1, "{}", s.name);
        assert!(checks["fsm_ttc_try"].as_integer().unwrap() >= 1, "{}", s.name);
        assert!(checks["sumo_try"].as_integer().unwrap() >= 1, "{}", s.name);
        assert!(checks["dense_vehicles"].as_integer().unwrap() > 0, "{}", s.name);
        // The layout read back from the built net is the one drawn, and it is none of the canonical six.
        let drawn: generate::draw::JunctionDraw = meta["generated"]["draw"].clone().try_into().unwrap();
        let (from_net, from_draw) = (Layout::of_scenario(s), Layout::of_draw(&drawn));
        assert!(from_net.same_as(&from_draw), "{}: the net {from_net:?}, the draw {from_draw:?}", s.name);
        assert_eq!(generate::likeness::reproduces(&drawn), None, "{}", s.name);
    }
    // `mixed` only mixes the six, so every drawn family has its full sample.
    for f in Family::DRAWN {
        assert_eq!(per_family.get(&f), Some(&(SAMPLE as usize)), "{f}: {per_family:?}");
    }
    // The checks are a function of the scenario and its seed: rerun on one scenario of each family,
    // they pass again with the same measurements.
    let cfg = GeneratorConfig::default();
    let check = JunctionCheck::new(cfg.validation.dense_traffic_s, cfg.validation.policy_tries);
    for f in Family::DRAWN {
        let s = catalog.scenarios.iter().find(|s| s.generated.as_ref().is_some_and(|g| g.family == f)).unwrap();
        let seed = s.generated.as_ref().unwrap().seed;
        let again = check.check(s, seed, &mut Timings::default()).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        let text = std::fs::read_to_string(&s.file).unwrap();
        assert!(text.contains(&format!("fsm_ttc_try = {}", again.fsm_ttc_try)), "{}", s.name);
        assert!(text.contains(&format!("dense_vehicles = {}", again.dense_vehicles)), "{}", s.name);
    }
}

/// Regression: with SUMO's `best` departure lane, an ego on a two-lane approach could start on the
/// lane its map did not follow, so the map features and FSM-TTC lost the car ahead (a rear-end on
/// a generated roundabout, `on_path = 0` for the car straight ahead). The ego now starts on
/// `Scenario::start_lane` and keeps it, and its map follows that lane through the junction.
#[tokio::test(flavor = "current_thread")]
async fn on_a_two_lane_approach_the_ego_drives_the_lane_its_map_follows() {
    let (_dir, catalog) = sample();
    let two_lane: Vec<_> = catalog.scenarios.iter().filter(|s| s.net.edges[&s.ego.route[0]].lanes.len() >= 2).collect();
    assert!(two_lane.len() >= 3, "the sample has two-lane approaches: {}", two_lane.len());
    let mut env = Env::new(EnvConfig::default());
    for s in two_lane.iter().take(6) {
        let map = ConflictMap::new(s);
        for seed in 0..3 {
            let obs = env.reset(s, Some(Density::Dense), seed).await.unwrap();
            let lane = env.sumo().unwrap().traci().unwrap().exec(vehicle::lane_index(EGO_ID)).await.unwrap();
            assert_eq!(lane, s.ego.start_lane as i32, "{} seed {seed}: inserted on its start lane", s.name);
            let mut at = obs.scene.ego.centre();
            for _ in 0..300 {
                let off = map.ego.line.project(at).unwrap().offset;
                assert!(off < 1.0, "{} seed {seed}: {off:.2} m off its mapped path at {at:?}", s.name);
                let r = env.step(3).await.unwrap();
                if r.outcome.is_some() {
                    break;
                }
                at = r.observation.scene.ego.centre();
            }
        }
    }
    env.close().await.unwrap();
}

/// Generates `count` crosses of one right-of-way rule through the library.
fn crosses_with_rule(rule: &str, seed: u64, count: u64) -> (tempfile::TempDir, Catalog) {
    let mut config = GeneratorConfig::default();
    let w = &mut config.right_of_way;
    (w.priority, w.priority_bent, w.right_before_left, w.allway_stop) = (0.0, 0.0, 0.0, 0.0);
    match rule {
        "right_before_left" => w.right_before_left = 1.0,
        _ => w.allway_stop = 1.0,
    }
    config.task = generate::config::TaskConfig { left: 0.0, right: 0.0, ..config.task };
    let dir = tempfile::tempdir().unwrap();
    let req = Request { family: Family::Cross, seed, count, out: dir.path().to_path_buf(), config, jobs: 2 };
    let check = JunctionCheck::new(req.config.validation.dense_traffic_s, req.config.validation.policy_tries);
    generate::generate(&req, &check, &|_, _| {}).unwrap();
    let catalog = Catalog::load(dir.path()).unwrap();
    (dir, catalog)
}

/// The arm (index, counter-clockwise from east) a foe's path starts on.
fn arm_of(scenario: &dqgat::scenario::Scenario, p: [f64; 2]) -> usize {
    let text = std::fs::read_to_string(&scenario.file).unwrap();
    let meta: toml::Table = toml::from_str(&text).unwrap();
    let arms = meta["generated"]["draw"]["arm"].as_array().unwrap();
    let at = p[1].atan2(p[0]).to_degrees().rem_euclid(360.0);
    let off = |a: &toml::Value| {
        let d = (a["angle_deg"].as_float().unwrap() - at).rem_euclid(360.0);
        d.min(360.0 - d)
    };
    (0..arms.len()).min_by(|&i, &j| off(&arms[i]).total_cmp(&off(&arms[j]))).unwrap()
}

#[test]
fn at_right_before_left_the_ego_yields_to_the_right_only_and_drives_through() {
    let (_dir, catalog) = crosses_with_rule("right_before_left", 300, 3);
    for s in &catalog.scenarios {
        assert!(s.net.junctions[&s.junction].kind == "right_before_left", "{}", s.name);
        let text = std::fs::read_to_string(&s.file).unwrap();
        let meta: toml::Table = toml::from_str(&text).unwrap();
        let ego_arm = meta["generated"]["draw"]["ego"]["arm"].as_integer().unwrap() as usize;
        let map = ConflictMap::new(s);
        // Going straight, the ego crosses the streams from its right and its left.
        let (right, left) = ((ego_arm + 1) % 4, (ego_arm + 3) % 4);
        let mut seen = (false, false);
        for c in &map.conflicts {
            let from = arm_of(s, c.path.points()[0]);
            if from == right && !c.merge {
                assert!(c.ego_yields, "{}: the ego yields to the vehicle from its right", s.name);
                seen.0 = true;
            }
            if from == left && !c.merge {
                assert!(!c.ego_yields, "{}: the vehicle from the ego's left yields to it", s.name);
                seen.1 = true;
            }
        }
        assert!(seen.0 && seen.1, "{}: crossing streams from both sides", s.name);
    }
}

#[test]
fn at_an_allway_stop_every_crossing_stream_is_a_foe_and_the_drivers_get_through() {
    let (_dir, catalog) = crosses_with_rule("allway_stop", 400, 3);
    for s in &catalog.scenarios {
        assert!(s.net.junctions[&s.junction].kind == "allway_stop", "{}", s.name);
        let map = ConflictMap::new(s);
        let crossing = map.conflicts.iter().filter(|c| !c.merge).count();
        assert!(crossing >= 2, "{}: straight across an all-way stop crosses both side streams", s.name);
        assert!(
            map.conflicts.iter().all(|c| c.ego_yields),
            "{}: at an all-way stop the ego yields to every foe",
            s.name
        );
        // Kept only because FSM-TTC and SUMO's driver each got through in regular traffic.
        let text = std::fs::read_to_string(&s.file).unwrap();
        assert!(text.contains("fsm_ttc_try = ") && text.contains("sumo_try = "), "{}", s.name);
    }
}

#[test]
fn bad_generator_configs_are_refused_in_one_line_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    for (name, body, expected) in [
        ("unknown", "[arms]\nbogus = 1\n", "unknown field `bogus`"),
        ("min-above-max", "[roads]\nspeed_kmh = [70.0, 30.0]\n", "roads.speed_kmh"),
        ("seven-arms", "[roundabout]\narms = [3, 7]\n", "roundabout.arms"),
        ("negative-radius", "[roundabout]\nradius_m = [-5.0, 20.0]\n", "roundabout.radius_m"),
    ] {
        let config = dir.path().join(format!("{name}.toml"));
        std::fs::write(&config, body).unwrap();
        let o = generate_into(&dir.path().join("out"), "t", 1, 1, Some(&config));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
        assert_eq!(err.trim().lines().count(), 1, "{name}: one line: {err}");
        assert!(err.contains(expected) && err.contains(&format!("{name}.toml")), "{name}: {err}");
    }
    let o = generate_into(&dir.path().join("out"), "t", 999_999_999, 2, None);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("generate each split separately"), "{}", text(&o));
    assert!(!dir.path().join("out").exists(), "nothing is written for a refused request");
}

#[test]
fn train_refuses_junctions_generated_from_test_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let cat = dir.path().join("test-junctions");
    let o = generate_into(&cat, "t", 1_000_000_000, 1, None);
    assert!(o.status.success(), "{}", text(&o));
    let cfg = train_cli::config_with(dir.path(), &[]);
    let as_catalog = run(dqgat()
        .args(["train", "--quiet", "--config"])
        .arg(&cfg)
        .arg("--catalog")
        .arg(&cat)
        .arg("--out")
        .arg(dir.path().join("a")));
    let listed = format!("run.catalogs=[\"{}\"]", cat.display());
    let as_pool = run(dqgat()
        .args(["train", "--quiet", "--config"])
        .arg(&cfg)
        .args(["--set", &listed])
        .arg("--out")
        .arg(dir.path().join("b")));
    for o in [as_catalog, as_pool] {
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let t = text(&o);
        assert!(t.contains("generated from test seeds") && t.contains("run.allow_test_junctions"), "{t}");
    }
}

#[test]
fn a_generated_catalog_trains_with_the_canonical_scenarios_left_out() {
    let (dir, _) = sample();
    let work = tempfile::tempdir().unwrap();
    let cfg = train_cli::config_with(
        work.path(),
        &[("run", "env_steps", "400"), ("run", "catalogs", &format!("[\"{}\"]", dir.path().display()))],
    );
    let out = work.path().join("run");
    // With the map features and a traffic level per episode (configs/general.toml's), as the generalist trains.
    let map = ["--set", "observation.graph.features=\"map\"", "--set", "run.density={ from = 0.5, to = 2.3 }"];
    let o = run(dqgat().args(["train", "--quiet", "--config"]).arg(&cfg).args(map).arg("--out").arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let resolved = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(resolved.contains("features = \"map\"") && resolved.contains("from = 0.5"), "{resolved}");
    // The model drives a generated junction, its env configured with the map features it was trained on.
    let junction = Catalog::load(dir.path()).unwrap().scenarios[0].name.clone();
    let results = work.path().join("eval");
    let o = run(dqgat()
        .args(["eval", "--policy", "dqgat", "--trials", "1", "--traffic", "regular", "--quiet", "--catalog"])
        .arg(dir.path())
        .args(["--scenarios", &junction, "--model"])
        .arg(&out)
        .arg("--out")
        .arg(&results));
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(dqgat::eval::EvalResults::read(&results).unwrap().records.len(), 1);
    let episodes = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    let generated_names: Vec<&str> = Family::DRAWN.iter().map(|f| f.name()).collect();
    let rows: Vec<&str> = episodes.lines().skip(1).collect();
    assert!(!rows.is_empty(), "some episodes ran: {episodes}");
    for row in rows {
        assert!(generated_names.iter().any(|f| row.contains(&format!(",{f}-"))), "a generated junction: {row}");
    }
}
