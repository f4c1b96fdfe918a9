//! Our hand-encoded TensorBoard event files, read back by TensorBoard's own reader (Python's
//! `tensorboard` package, EventAccumulator): the proof that `tensorboard --logdir` shows them.
//! Needs `/usr/bin/python3` with `tensorboard`, which `.ci/setup` installs; fails, never skips,
//! without it.

use dqgat::telemetry::scalars::{scenario_success_tag, ScalarLog, REWARD_MEAN100, SUCCESS_RATE100, TRAIN_LOSS};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

const READER: &str = r#"
import json, sys
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
acc = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0})  # 0: keep every event, no sampling
acc.Reload()
scalars = {tag: [[e.step, e.value] for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}
print(json.dumps({"file_version": acc.file_version, "scalars": scalars}))
"#;

/// What TensorBoard reads from `dir`: the file version and each tag's (step, value) pairs.
fn tensorboard_read(dir: &Path) -> (f64, BTreeMap<String, Vec<(i64, f64)>>) {
    let out = Command::new("/usr/bin/python3").arg("-c").arg(READER).arg(dir).output().unwrap_or_else(|e| {
        panic!("cannot run /usr/bin/python3 ({e}): install it and Python's tensorboard with .ci/setup")
    });
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "reading {} with tensorboard's EventAccumulator failed ({}); if tensorboard is missing, run .ci/setup:\n{stderr}",
        dir.display(),
        out.status
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("the reader printed no JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)));
    let version = json["file_version"].as_f64().expect("file_version");
    let mut scalars = BTreeMap::new();
    for (tag, points) in json["scalars"].as_object().expect("scalars") {
        let points = points
            .as_array()
            .expect("points")
            .iter()
            .map(|p| (p[0].as_i64().expect("step"), p[1].as_f64().expect("value")))
            .collect();
        scalars.insert(tag.clone(), points);
    }
    (version, scalars)
}

#[test]
fn tensorboard_reads_what_scalar_log_wrote() {
    let dir = tempfile::tempdir().expect("temp dir");
    let int_cross = scenario_success_tag("int-cross");
    let mut want: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    let mut log = ScalarLog::open(dir.path()).expect("open");
    for k in 0..40u64 {
        let steps = k * 1_000 + 7;
        let values = [
            (REWARD_MEAN100, -3.5 + 0.1 * k as f64),
            (SUCCESS_RATE100, k as f64 / 40.0),
            (int_cross.as_str(), (k % 7) as f64 / 7.0),
            (TRAIN_LOSS, 1e-3 / (1.0 + k as f64)),
        ];
        for (tag, value) in values {
            log.log(steps, tag, value).expect("log");
            want.entry(tag.to_string()).or_default().push((steps as i64, value));
        }
        if k == 20 {
            // Readable while training runs.
            log.flush().expect("flush");
            let (_, partial) = tensorboard_read(dir.path());
            assert_eq!(partial[REWARD_MEAN100].len(), 21);
        }
    }
    drop(log);
    // A resumed run: a second event file in the same folder, read after the first. It resumes
    // from a checkpoint at step 30,007, so what the first run logged from there on is replaced.
    let mut log = ScalarLog::open(dir.path()).expect("reopen");
    let resume = 30_007;
    log.resumed_at(resume).expect("session start");
    for points in want.values_mut() {
        points.retain(|&(step, _)| step < resume as i64);
    }
    log.log(resume, TRAIN_LOSS, 7.0).expect("log");
    log.log(1 << 40, TRAIN_LOSS, 42.0).expect("log");
    log.flush().expect("flush");
    want.get_mut(TRAIN_LOSS).expect("loss").extend([(resume as i64, 7.0), (1 << 40, 42.0)]);

    let (version, got) = tensorboard_read(dir.path());
    assert_eq!(version, 2.0);
    assert_eq!(got.keys().collect::<Vec<_>>(), want.keys().collect::<Vec<_>>(), "tags");
    for (tag, want) in &want {
        let got = &got[tag];
        assert_eq!(got.len(), want.len(), "{tag}: number of events");
        for (&(gs, gv), &(ws, wv)) in got.iter().zip(want) {
            assert_eq!(gs, ws, "{tag}: step");
            let tol = 1e-6 * wv.abs().max(1e-30);
            assert!((gv - (wv as f32) as f64).abs() <= tol, "{tag} at {ws}: tensorboard read {gv}, we wrote {wv}");
        }
    }
}
