//! The network ablation's runs on live SUMO (paper Fig. 6): the smoke config with `--set
//! network.variant=…` trains GCN(U), GCN(D) and DenseBEV (whose velocity planes the replay stores
//! byte-wise), each checkpoint evaluates, and `dqgat plot RUN… --out` draws the runs on one figure.
//! A bad `--set` is one line before anything starts.

use std::path::Path;
use std::process::{Command, Output};

fn dqgat() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dqgat"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

const DENSE_BEV_PLANES: &str =
    r#"observation.bev.channels=["drivable-marked", "route", "others", "others-speed-x", "others-speed-y"]"#;

fn train(out: &Path, sets: &[&str]) -> Output {
    let mut c = dqgat();
    c.args(["train", "--quiet", "--config", "configs/smoke.toml", "--env-steps", "800", "--out"]).arg(out);
    for s in sets {
        c.args(["--set", s]);
    }
    c.output().unwrap()
}

#[test]
fn every_network_variant_trains_through_set_evaluates_and_plots_on_one_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let variants: [(&str, &[&str]); 3] = [
        ("gcn-uniform", &["network.variant=gcn-uniform"]),
        ("gcn-distance", &["network.variant=gcn-distance"]),
        ("dense-bev", &["network.variant=dense-bev", DENSE_BEV_PLANES]),
    ];
    let mut runs = Vec::new();
    for (variant, sets) in variants {
        let out = tmp.path().join(variant);
        let o = train(&out, sets);
        assert!(o.status.success(), "{variant}: {}", text(&o));
        let dir = dqgat::train::checkpoint::resolve(&out).unwrap();
        let state = dqgat::train::checkpoint::read_state(&dir).unwrap();
        assert!(state.grad_steps > 0 && state.episodes > 0, "{variant}: {state:?}");
        let manifest = dqgat::agent::checkpoint::read_manifest(&dir).unwrap();
        assert_eq!(manifest.network.variant.name(), variant);
        let resolved = std::fs::read_to_string(out.join("config.toml")).unwrap();
        assert!(resolved.contains(&format!("variant = \"{variant}\"")), "{variant}: the override is recorded");
        if variant == "dense-bev" {
            assert_eq!(manifest.network.bev_spec.channel_count(), 5);
            assert_eq!(manifest.network.bev_spec.signed_planes(), 0b11000, "two velocity planes");
        }
        let results = tmp.path().join(format!("{variant}-eval"));
        let args = ["eval", "--policy", "dqgat", "--scenarios", "t-merge", "--traffic", "regular", "--trials", "1"];
        let o = dqgat().args(args).args(["--quiet", "--model"]).arg(&out).arg("--out").arg(&results).output().unwrap();
        assert!(o.status.success(), "{variant}: {}", text(&o));
        let r = dqgat::eval::EvalResults::read(&results).unwrap();
        assert_eq!(r.records.len(), 1, "{variant}");
        runs.push(out);
    }

    // The runs on one figure, labelled.
    let fig = tmp.path().join("fig");
    let o = dqgat()
        .arg("plot")
        .args(&runs)
        .args(["--labels", "GCN(U),GCN(D),DenseBEV", "--x", "wall-min", "--out"])
        .arg(&fig)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let svg = std::fs::read_to_string(fig.join("learning_curves.svg")).unwrap();
    for label in ["GCN(U)", "GCN(D)", "DenseBEV", "wall time (min)"] {
        assert!(svg.contains(label), "the figure names {label}");
    }
    assert!(fig.join("learning_curves.png").is_file());
    // Several runs without --out, or labels that do not match, are one line.
    let o = dqgat().arg("plot").args(&runs).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.code() == Some(2) && err.contains("--out DIR") && err.trim().lines().count() == 1, "{err}");
    let o = dqgat().arg("plot").args(&runs).args(["--labels", "a,b", "--out"]).arg(&fig).output().unwrap();
    assert!(o.status.code() == Some(2) && text(&o).contains("one label per run"), "{}", text(&o));
    // A folder that is not a training run is bad input too (exit 2, it used to be 1), one line naming it.
    let o = dqgat().arg("plot").arg(tmp.path().join("no-such-run")).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no-such-run") && err.contains("scalars.csv") && err.trim().lines().count() == 1, "{err}");
}

#[test]
fn a_bad_set_is_one_line_naming_it_and_nothing_starts() {
    let tmp = tempfile::tempdir().unwrap();
    for (set, says) in
        [("network.variant=gcn-sideways", "gcn-sideways"), ("run.actorz=3", "actorz"), ("run", "--set run")]
    {
        let out = tmp.path().join("run");
        let o = train(&out, &[set]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{set}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{set}: {err}");
        assert!(err.contains(says) && !out.exists(), "{set}: {err}");
    }
}
