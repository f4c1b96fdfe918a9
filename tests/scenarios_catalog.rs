//! The scenario catalog as data: the six paper scenarios and their traffic are complete and
//! consistent; bad files give one clear error naming the file; a seventh scenario is only a new
//! folder; the committed nets are what netconvert builds from their sources.

use dqgat::scenario::build::{build_all, build_one, NetStatus};
use dqgat::scenario::{Catalog, Density, EpisodeFiles, ScenarioError, ScenarioSet, SumoOptions, TrafficDraw, EGO_ID};
use dqgat::traci::{vehicle, Client, SumoConfig};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn catalog() -> Catalog {
    Catalog::load(&repo().join("sumo-nets")).expect("the bundled catalog loads")
}

#[test]
fn catalog_holds_the_six_paper_scenarios() {
    let cat = catalog();
    let names: Vec<&str> = cat.names();
    assert_eq!(names, ["int-cross", "int-left", "t-left", "t-merge", "five-way", "roundabout"]);
    let display: Vec<&str> = cat.scenarios.iter().map(|s| s.display.as_str()).collect();
    assert_eq!(display, ["Int-Cross", "Int-Left", "T-Left", "T-Merge", "Five-Way", "Roundabout"]);
    let unseen: Vec<&str> =
        cat.scenarios.iter().filter(|s| s.set == ScenarioSet::Unseen).map(|s| s.name.as_str()).collect();
    assert_eq!(unseen, ["five-way", "roundabout"]);
    for s in &cat.scenarios {
        let j = &s.net.junctions[&s.junction];
        assert!(j.kind.starts_with("priority") || j.kind == "allway_stop", "{}: junction type {}", s.name, j.kind);
        assert!(s.net.junctions.values().all(|j| j.kind != "unregulated"), "{}: unregulated junction", s.name);
        assert!(s.ego.start_before_stop_line_m >= 40.0 && s.ego.goal_after_exit_m >= 20.0, "{}", s.name);
        assert_eq!((s.ego.vehicle.length_m, s.ego.vehicle.width_m), (4.6, 1.9));
        // The ego yields: its first edge has a lower priority than some other edge into the junction.
        let ego_prio = s.net.edges[&s.ego.route[0]].priority;
        assert!(
            s.net.normal_edges().any(|e| e.to == s.junction && e.priority > ego_prio),
            "{}: the ego must approach on the minor road",
            s.name
        );
        for lane in s.net.normal_edges().flat_map(|e| e.lanes.iter()) {
            assert!(
                (lane.width - 3.5).abs() < 1e-9 || s.name == "roundabout",
                "{}: lane {} width {}",
                s.name,
                lane.id,
                lane.width
            );
        }
        for e in s.net.source_edges() {
            assert!(e.length() >= 150.0, "{}: approach {} is only {:.0} m", s.name, e.id, e.length());
        }
    }
    let four_lane = cat.get("int-left").unwrap();
    assert!(["W2C", "E2C", "S2C", "N2C"].iter().all(|e| four_lane.net.edges[*e].lanes.len() == 2));
    let speed = four_lane.net.edges["W2C"].lanes[0].speed;
    assert!((speed * 3.6 - 50.0).abs() < 0.1, "major road at 50 km/h, got {speed} m/s");
    let roundabout = cat.get("roundabout").unwrap();
    let arms = roundabout.net.source_edges().len();
    assert!(arms >= 4, "roundabout has {arms} arms");
}

#[test]
fn traffic_covers_every_approach_and_legal_movement_with_dense_at_least_1_8_times_regular() {
    for s in &catalog().scenarios {
        let t = &s.traffic;
        let approach_edges: BTreeSet<&str> = t.approaches.iter().map(|a| a.edge()).collect();
        for e in s.net.source_edges() {
            assert!(approach_edges.contains(e.id.as_str()), "{}: no traffic enters on {}", s.name, e.id);
        }
        // Every legal movement at the scenario's junction(s) is driven by some route.
        let driven: BTreeSet<(String, String)> = t
            .approaches
            .iter()
            .flat_map(|a| a.routes.iter())
            .flat_map(|r| r.edges.windows(2).map(|w| (w[0].clone(), w[1].clone())))
            .collect();
        for c in &s.net.connections {
            assert!(
                driven.contains(&(c.from.clone(), c.to.clone())),
                "{}: movement {} -> {} unused",
                s.name,
                c.from,
                c.to
            );
        }
        for (i, a) in t.approaches.iter().enumerate() {
            let (r, d) = (t.approach_vph(i, Density::Regular), t.approach_vph(i, Density::Dense));
            assert!(r > 0.0 && d >= 1.8 * r, "{}: approach {} regular {r} dense {d}", s.name, a.name);
        }
    }
}

#[test]
fn vehicle_types_are_varied() {
    let text = std::fs::read_to_string(repo().join("routes/vtypes.add.xml")).unwrap();
    for class in ["passenger", "delivery", "truck", "bus", "emergency"] {
        assert!(text.contains(&format!("vClass=\"{class}\"")), "no {class}");
    }
    assert!(text.contains("length=\"12.5\""), "a truck of at least 12 m");
    assert!(text.contains("speedFactor=\"normc("), "spread speed factors");
    assert!(text.contains("jmTimegapMinor"), "aggressive drivers at the junction");
    let probs: f64 =
        text.split("probability=\"").skip(1).map(|s| s.split('"').next().unwrap().parse::<f64>().unwrap()).sum();
    assert!((probs - 1.0).abs() < 1e-9, "type probabilities sum to {probs}");
}

#[test]
fn episode_traffic_depends_only_on_the_seed() {
    let cat = catalog();
    let s = cat.get("t-left").unwrap();
    let draw = |seed| s.traffic.routes_xml(Density::Dense, seed, 600.0, "");
    assert_eq!(draw(7), draw(7));
    assert_ne!(draw(7), draw(8));
    // Exact counts per minute: 10 minutes carry 10 x the per-minute rate (± the carried fraction).
    let xml = draw(3);
    for (i, a) in s.traffic.approaches.iter().enumerate() {
        let n = xml.matches(&format!("<vehicle id=\"{}.", a.name)).count() as f64;
        let stated = s.traffic.approach_vph(i, Density::Dense) / 6.0;
        assert!((n - stated).abs() <= 1.0, "{}: {n} vehicles in 10 min, stated {stated}", a.name);
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

fn temp_catalog(name: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("dqgat-catalog-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    copy_dir(&repo().join("sumo-nets"), &root.join("sumo-nets"));
    copy_dir(&repo().join("routes"), &root.join("routes"));
    root
}

const Y_NODES: &str = r#"<nodes>
    <node id="C" x="0" y="0" type="priority" radius="8"/>
    <node id="W" x="-200" y="0"/> <node id="E" x="200" y="0"/> <node id="SW" x="-150" y="-150"/>
</nodes>"#;
const Y_EDGES: &str = r#"<edges>
    <edge id="W2C" from="W" to="C" priority="3" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="C2E" from="C" to="E" priority="3" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="E2C" from="E" to="C" priority="3" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="C2W" from="C" to="W" priority="3" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="SW2C" from="SW" to="C" priority="1" numLanes="1" speed="13.89" width="3.5"/>
    <edge id="C2SW" from="C" to="SW" priority="1" numLanes="1" speed="13.89" width="3.5"/>
</edges>"#;
const Y_CFG: &str = r#"<configuration>
    <input><node-files value="y.nod.xml"/><edge-files value="y.edg.xml"/></input>
    <output><output-file value="y.net.xml"/></output>
    <junctions><no-turnarounds value="true"/></junctions>
</configuration>"#;
const Y_TRAFFIC: &str = r#"description = "a skewed T"
vtypes = "vtypes.add.xml"
vtype_distribution = "background"
[[approach]]
name = "west"
vph_per_lane = { regular = 200, dense = 400 }
routes = [{ edges = ["W2C", "C2E"], weight = 1 }, { edges = ["W2C", "C2SW"], weight = 1 }]
[[approach]]
name = "east"
vph_per_lane = { regular = 200, dense = 400 }
routes = [{ edges = ["E2C", "C2W"], weight = 1 }, { edges = ["E2C", "C2SW"], weight = 1 }]
[[approach]]
name = "south"
vph_per_lane = { regular = 50, dense = 90 }
routes = [{ edges = ["SW2C", "C2E"], weight = 1 }, { edges = ["SW2C", "C2W"], weight = 1 }]
"#;
const Y_SCENARIO: &str = r#"display = "Y-Left"
set = "unseen"
description = "left turn from a skewed minor arm"
net = "y.net.xml"
traffic = "../../routes/y.toml"
junction = "C"
time_limit_s = 60
warmup_s = 30
[ego]
route = ["SW2C", "C2W"]
start_before_stop_line_m = 50
goal_after_exit_m = 25
"#;

#[tokio::test(flavor = "current_thread")]
async fn a_seventh_scenario_is_only_a_new_folder() {
    let root = temp_catalog("seventh");
    let dir = root.join("sumo-nets/y-left");
    std::fs::create_dir_all(&dir).unwrap();
    for (f, text) in
        [("y.nod.xml", Y_NODES), ("y.edg.xml", Y_EDGES), ("y.netccfg", Y_CFG), ("scenario.toml", Y_SCENARIO)]
    {
        std::fs::write(dir.join(f), text).unwrap();
    }
    std::fs::write(root.join("routes/y.toml"), Y_TRAFFIC).unwrap();
    assert_eq!(build_one(&dir.join("y.netccfg"), false).unwrap().status, NetStatus::Rebuilt);
    let cat = Catalog::load(&root.join("sumo-nets")).unwrap();
    assert_eq!(cat.scenarios.len(), 7);
    let s = cat.get("y-left").unwrap();
    assert_eq!((s.display.as_str(), s.set), ("Y-Left", ScenarioSet::Unseen));
    // It runs: traffic flows and the ego is inserted where the file says.
    let draw = TrafficDraw { density: Density::Regular, seed: 1, horizon_s: 120.0 };
    let files = EpisodeFiles::write(s, Some(draw)).unwrap();
    let mut client = Client::start(&SumoConfig::new(s.sumo_args(&files, 1, &SumoOptions::default()))).await.unwrap();
    client.step_to(s.warmup_s).await.unwrap();
    assert!(!client.exec(vehicle::ids()).await.unwrap().is_empty(), "background traffic after the warm-up");
    client.exec(vehicle::add(EGO_ID, &s.ego_departure())).await.unwrap();
    client.step().await.unwrap();
    assert_eq!(client.exec(vehicle::road_id(EGO_ID)).await.unwrap(), "SW2C");
    client.close().await.unwrap();
    let _ = std::fs::remove_dir_all(root);
}

#[test]
fn committed_nets_are_what_netconvert_builds() {
    let results = build_all(&repo().join("sumo-nets"), true).unwrap();
    assert_eq!(results.len(), 4, "t-left, int-left, five-way, roundabout (t-merge and int-cross reuse two)");
    for r in results {
        assert_eq!(r.status, NetStatus::UpToDate, "{} is stale: run `dqgat nets build`", r.net.display());
    }
}

#[test]
fn a_stale_net_is_detected_and_rebuilt() {
    let root = temp_catalog("stale");
    let net = root.join("sumo-nets/t-left/t-junction.net.xml");
    let text = std::fs::read_to_string(&net).unwrap();
    std::fs::write(&net, text.replace("speed=\"13.89\"", "speed=\"20.00\"")).unwrap();
    let cfg = root.join("sumo-nets/t-left/t-junction.netccfg");
    assert_eq!(build_one(&cfg, true).unwrap().status, NetStatus::Stale);
    assert_eq!(build_one(&cfg, false).unwrap().status, NetStatus::Rebuilt);
    assert_eq!(build_one(&cfg, true).unwrap().status, NetStatus::UpToDate);
    let _ = std::fs::remove_dir_all(root);
}

/// Loads a temporary copy of the catalog after `edit` and returns the error text.
fn broken(name: &str, edit: impl FnOnce(&Path)) -> String {
    let root = temp_catalog(name);
    edit(&root);
    let err = Catalog::load(&root.join("sumo-nets")).expect_err("the edit must make the catalog fail");
    let _ = std::fs::remove_dir_all(&root);
    assert!(!err.to_string().contains('\n'), "one line: {err}");
    err.to_string()
}

fn rewrite(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "{} has no `{from}`", path.display());
    std::fs::write(path, text.replace(from, to)).unwrap();
}

/// Why the start-lane fix leaves the paper's tables alone: on every canonical approach one lane
/// continues along the ego's route (or the scenario names it), so SUMO's `best` lane was that lane.
#[test]
fn every_canonical_ego_starts_on_the_one_lane_that_continues_its_route() {
    for s in &catalog().scenarios {
        let continuing: Vec<u32> =
            s.net.driven_connections(&s.ego.route[0], &s.ego.route[1]).map(|c| c.from_lane).collect();
        assert_eq!(continuing, vec![s.ego.start_lane], "{}: the lanes that continue", s.name);
    }
}

#[test]
fn catalog_errors_name_the_file_and_the_problem() {
    let e = broken("unknown-key", |r| {
        rewrite(&r.join("sumo-nets/t-left/scenario.toml"), "warmup_s = 60", "warmup_s = 60\nwarm_up = 3")
    });
    assert!(e.contains("t-left/scenario.toml") && e.contains("unknown field `warm_up`") && e.contains("line"), "{e}");
    let e = broken("missing-net", |r| std::fs::remove_file(r.join("sumo-nets/roundabout/roundabout.net.xml")).unwrap());
    assert!(e.contains("cannot read") && e.contains("roundabout.net.xml"), "{e}");
    let e = broken("bad-xml", |r| {
        let p = r.join("sumo-nets/five-way/five-way.net.xml");
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, &text[..text.len() / 2]).unwrap();
    });
    assert!(e.contains("five-way.net.xml"), "{e}");
    let e = broken("bad-route", |r| {
        rewrite(&r.join("sumo-nets/int-left/scenario.toml"), "\"S2C\", \"C2W\"", "\"S2C\", \"C2X\"")
    });
    assert!(e.contains("int-left/scenario.toml") && e.contains("edge `C2X`"), "{e}");
    let e = broken("disconnected", |r| {
        rewrite(&r.join("routes/t-junction.toml"), "[\"W2C\", \"C2E\"]", "[\"W2C\", \"C2W\"]")
    });
    assert!(e.contains("t-junction.toml") && e.contains("no connection from `W2C` to `C2W`"), "{e}");
    let e = broken("start-lane-off-route", |r| {
        rewrite(&r.join("sumo-nets/int-left/scenario.toml"), "start_lane = 1", "start_lane = 0")
    });
    assert!(
        e.contains("int-left/scenario.toml") && e.contains("start_lane 0") && e.contains("does not connect"),
        "{e}"
    );
    let e = broken("too-close", |r| {
        rewrite(
            &r.join("sumo-nets/t-merge/scenario.toml"),
            "start_before_stop_line_m = 60",
            "start_before_stop_line_m = 10",
        )
    });
    assert!(e.contains("t-merge/scenario.toml") && e.contains(">= 40"), "{e}");
    let e = broken("no-density", |r| rewrite(&r.join("routes/roundabout.toml"), ", dense = 560", ""));
    assert!(e.contains("roundabout.toml") && e.contains("no `dense`"), "{e}");
    let e = broken("bad-junction", |r| {
        rewrite(&r.join("sumo-nets/t-left/scenario.toml"), "junction = \"C\"", "junction = \"Q\"")
    });
    assert!(e.contains("junction `Q` is not in"), "{e}");
    // An unregulated ring node the ego drives through, though the scenario's own junction is regulated.
    let e = broken("unregulated-on-route", |r| {
        rewrite(
            &r.join("sumo-nets/roundabout/roundabout.net.xml"),
            "<junction id=\"RE\" type=\"priority\"",
            "<junction id=\"RE\" type=\"unregulated\"",
        )
    });
    assert!(
        e.contains("roundabout/scenario.toml") && e.contains("crosses junction `RE`") && e.contains("unregulated"),
        "{e}"
    );
    let cat = catalog();
    let e = cat.get("t-right").unwrap_err();
    assert!(matches!(e, ScenarioError::Unknown { .. }));
    assert!(e.to_string().contains("unknown scenario `t-right`") && e.to_string().contains("t-left"), "{e}");
}

#[test]
fn cli_input_errors_are_one_line_with_exit_code_2() {
    let bin = env!("CARGO_BIN_EXE_dqgat");
    let run = |args: &[&str]| Command::new(bin).args(args).current_dir(repo()).output().unwrap();
    let out = run(&["traffic", "--scenario", "nowhere", "--duration", "10"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.starts_with("error: unknown scenario `nowhere`") && err.trim().lines().count() == 1, "{err}");
    let root = temp_catalog("cli");
    rewrite(&root.join("sumo-nets/t-left/scenario.toml"), "set = \"train\"", "set = \"training\"");
    let out = run(&["scenarios", "--catalog", root.join("sumo-nets").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("t-left/scenario.toml") && err.contains("training") && err.trim().lines().count() == 1,
        "{err}"
    );
    // What broke: the OS error was printed twice, once in the message and once as its cause.
    let out = run(&["scenarios", "--catalog", "/no/such/dir"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot read /no/such/dir") && err.trim().lines().count() == 1, "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "the OS error once: {err}");
    let out = run(&["scenarios", "--json"]);
    assert!(out.status.success());
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 6);
    assert!(rows[0]["ego_route_length_m"].as_f64().unwrap() > 80.0);
    let _ = std::fs::remove_dir_all(root);
}

/// A copy of the release binary alone in a folder of its own, run from another folder with no
/// checkout in sight (no CARGO_MANIFEST_DIR, no DQGAT_CATALOG) and a cache of the test's own.
struct Elsewhere {
    _root: tempfile::TempDir,
    exe: PathBuf,
    cwd: PathBuf,
    cache: PathBuf,
}

impl Elsewhere {
    fn new() -> Self {
        let root = tempfile::tempdir().unwrap();
        let (bin, cwd, cache) = (root.path().join("bin"), root.path().join("work"), root.path().join("cache"));
        for d in [&bin, &cwd] {
            std::fs::create_dir_all(d).unwrap();
        }
        let exe = bin.join("dqgat");
        std::fs::copy(env!("CARGO_BIN_EXE_dqgat"), &exe).unwrap();
        Elsewhere { _root: root, exe, cwd, cache }
    }

    fn run(&self, args: &[&str], cache: &Path) -> std::process::Output {
        Command::new(&self.exe)
            .args(args)
            .current_dir(&self.cwd)
            .env_remove("CARGO_MANIFEST_DIR")
            .env_remove("DQGAT_CATALOG")
            .env("XDG_CACHE_HOME", cache)
            .output()
            .unwrap()
    }
}

/// Regression: run from outside the checkout, `dqgat eval --policy fsm-ttc` said only "cannot
/// read sumo-nets: No such file or directory", and an installed or copied dqgat could not run its
/// main job at all. Now the catalog and the default model built into the binary are used.
#[test]
fn outside_the_checkout_the_main_job_runs_on_the_embedded_catalog_and_model() {
    let e = Elsewhere::new();
    let args = ["eval", "--policy", "dqgat", "--scenarios", "t-left", "--traffic", "regular", "--trials", "1"];
    let out = e.run(&[&args[..], &["--jobs", "1", "--quiet"]].concat(), &e.cache);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("catalog: ") && err.contains("sumo-nets (embedded in the binary"), "{err}");
    assert!(err.contains("(the default, embedded in the binary"), "the model's origin: {err}");
    assert!(err.contains(&e.cache.join("dqgat").display().to_string()), "unpacked to the cache: {err}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(e.cwd.join("results/dqgat/results.json")).unwrap()).unwrap();
    assert_eq!(results["records"].as_array().unwrap().len(), 1);
    let version = String::from_utf8_lossy(&e.run(&["--version"], &e.cache).stdout).into_owned();
    assert!(version.contains("catalog: ") && version.contains("embedded in the binary"), "{version}");
}

/// When even the embedded copy cannot be unpacked, the error names every place tried, why the
/// copy failed, and the fix, in one line; a DQGAT_CATALOG that names nothing says so.
#[test]
fn with_no_catalog_anywhere_the_error_names_the_places_tried_and_the_fix() {
    let e = Elsewhere::new();
    let not_a_folder = e.cwd.join("cache-is-a-file");
    std::fs::write(&not_a_folder, "").unwrap();
    let out = e.run(&["eval", "--policy", "fsm-ttc", "--trials", "1"], &not_a_folder);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.starts_with("error: no scenario catalog: none of ") && err.trim().lines().count() == 1, "{err}");
    assert!(err.contains(&e.cwd.join("sumo-nets").display().to_string()), "the working directory's: {err}");
    assert!(err.contains("share/dqgat/sumo-nets"), "the installed data's: {err}");
    assert!(err.contains("cannot unpack the embedded copy"), "why the embedded one failed: {err}");
    assert!(err.contains("--catalog DIR") && err.contains("DQGAT_CATALOG"), "the fix: {err}");

    let out = Command::new(&e.exe)
        .args(["scenarios"])
        .current_dir(&e.cwd)
        .env("DQGAT_CATALOG", "/no/such/catalog")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("DQGAT_CATALOG=/no/such/catalog: no such folder") && err.trim().lines().count() == 1, "{err}");
}

/// Regression: `dqgat scenarios | head` panicked ("failed printing to stdout: Broken pipe") when
/// the reader had gone before the listing was written.
#[test]
fn listing_into_a_closed_pipe_exits_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dqgat"))
        .args(["scenarios", "--json"])
        .current_dir(repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader closes before dqgat has read the catalog
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("panicked"), "{:?}: {err}", out.status);
}
