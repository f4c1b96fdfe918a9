//! `dqgat explain` on live SUMO with the shipped model: it drives the episode `dqgat render
//! --policy dqgat` drives (the same actions at every decision), its Q-values are the policy's,
//! attention over the real nodes sums to 1 in every layer and head, and it writes a PNG per
//! decision and a contact sheet. Bad input is one line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn dqgat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dqgat")).args(args).current_dir(repo()).output().unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The actions of `dqgat render`'s trace.csv, one per 0.1 s step.
fn rendered_actions(dir: &Path) -> Vec<usize> {
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    trace.lines().skip(1).map(|l| l.split(',').nth(2).unwrap().parse().unwrap()).collect()
}

#[test]
fn explain_takes_the_actions_render_takes_and_its_attention_is_a_distribution_over_real_nodes() {
    let tmp = tempfile::tempdir().unwrap();
    let (ex, re) = (tmp.path().join("explain"), tmp.path().join("render"));
    let episode = ["--scenario", "int-left", "--traffic", "dense", "--seed", "3"];
    let o = dqgat(&[&["explain", "--steps", "150", "--out", ex.to_str().unwrap()][..], &episode[..]].concat());
    ok(&o);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("decisions of Int-Left (dense traffic, seed 3"), "{said}");
    let o = dqgat(
        &[&["render", "--policy", "dqgat", "--steps", "150", "--out", re.to_str().unwrap()][..], &episode[..]].concat(),
    );
    ok(&o);

    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(ex.join("explanation.json")).unwrap()).unwrap();
    let every = json["decision_steps"].as_u64().unwrap() as usize;
    assert_eq!(every, 5, "the shipped model decides every 0.5 s");
    let decisions = json["decisions"].as_array().unwrap();
    let actions = rendered_actions(&re);
    assert_eq!(decisions.len(), actions.len().div_ceil(every), "one decision per interval of the rendered episode");
    assert!(decisions.len() >= 10);
    let mut saw_neighbours = false;
    for d in decisions {
        let step = d["step"].as_u64().unwrap() as usize;
        assert_eq!(step % every, 0);
        let action = d["action"].as_u64().unwrap() as usize;
        assert_eq!(action, actions[step], "step {step}: explain and render take the same action");
        let q: Vec<f64> = d["q"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let qe: Vec<f64> = d["q_explained"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(q.len(), 5);
        for (a, b) in q.iter().zip(&qe) {
            assert!((a - b).abs() < 1e-3, "step {step}: the explained pass's Q {qe:?} is the policy's {q:?}");
        }
        let best = q.iter().enumerate().fold(0, |b, (i, &v)| if v > q[b] { i } else { b });
        assert_eq!(best, action, "step {step}: the action is argmax Q");
        let real = d["nodes"].as_array().unwrap().len();
        saw_neighbours |= real > 1;
        assert_eq!(d["graph"]["kind"], "gat");
        for layer in ["layer1", "layer2"] {
            let heads = d["graph"][layer].as_array().unwrap();
            assert_eq!(heads.len(), 4, "S = 4 heads");
            for head in heads {
                let row: Vec<f64> = head.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
                assert_eq!(row.len(), 48, "one weight per graph slot");
                let sum: f64 = row[..real].iter().sum();
                assert!((sum - 1.0).abs() < 1e-4, "step {step} {layer}: attention over real nodes sums to {sum}");
                assert!(row[real..].iter().all(|&a| a == 0.0), "step {step} {layer}: padded slots get none");
            }
        }
        assert!(d["saliency_max"].as_f64().unwrap() >= 0.0);
        assert!(ex.join(d["image"].as_str().unwrap()).is_file());
    }
    assert!(saw_neighbours, "dense traffic puts other vehicles in the graph");
    assert!(ex.join("contact_sheet.png").is_file());
}

#[test]
fn explain_with_a_bad_model_or_scenario_is_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    for (args, says) in [
        (vec!["--scenario", "int-cross", "--model", "/nonexistent/model"], "/nonexistent/model"),
        (vec!["--scenario", "nowhere"], "nowhere"),
    ] {
        let o = dqgat(&[&["explain", "--out", out.to_str().unwrap()][..], &args[..]].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(err.contains(says), "{err}");
    }
}
