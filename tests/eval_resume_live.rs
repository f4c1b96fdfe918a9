//! `dqgat eval --resume DIR` on live SUMO: an evaluation killed mid-run (SIGKILL, nothing
//! flushed at exit) and resumed gives the same results, to the byte, as one that ran through; a
//! killed run's folder is not overwritten by the same command, and a resume that would change the
//! trials is refused in one line.

use dqgat::eval::journal::PROGRESS;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const TRIALS: &str = "12";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn dqgat() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dqgat"));
    c.current_dir(root());
    c
}

/// FSM-TTC on regular T-Left, `TRIALS` trials, into `out`.
fn evaluation(out: &Path) -> Command {
    let mut c = dqgat();
    c.args(["eval", "--policy", "fsm-ttc", "--scenarios", "t-left", "--traffic", "regular", "--quiet"])
        .args(["--trials", TRIALS, "--jobs", "2", "--out"])
        .arg(out);
    c
}

fn trials_written(out: &Path) -> usize {
    std::fs::read_to_string(out.join(PROGRESS)).map_or(0, |t| t.lines().count().saturating_sub(1))
}

fn one_line_refusal(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(needle) && err.trim().lines().count() == 1 && !err.contains("panicked"), "{err}");
}

/// The result files that depend on the trials alone (results.json also holds the timing).
fn trial_files(out: &Path) -> (serde_json::Value, String, String) {
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("timing");
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    (json, read("results.csv"), read("trials.csv"))
}

#[test]
fn an_evaluation_killed_mid_run_and_resumed_gives_the_uninterrupted_results() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, cut) = (dir.path().join("whole"), dir.path().join("cut"));
    let o = evaluation(&whole).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!whole.join(PROGRESS).exists(), "a finished evaluation leaves no progress file");

    let mut child = evaluation(&cut).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    while trials_written(&cut) < 3 && Instant::now() < deadline && child.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let written = trials_written(&cut);
    assert!((3..12).contains(&written), "killed after {written} of {TRIALS} trials");
    assert!(!cut.join("results.json").exists());

    // The same command again would start over and lose them: refused, naming the fix.
    one_line_refusal(&evaluation(&cut).output().unwrap(), &format!("--resume {}", cut.display()));
    // A resume may not change what fixes the trials.
    let o = dqgat().args(["eval", "--resume"]).arg(&cut).args(["--trials", "20"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));

    let o = dqgat().args(["eval", "--quiet", "--jobs", "1", "--resume"]).arg(&cut).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains(&format!("{written} trials written before")), "{err}");
    assert_eq!(trial_files(&cut), trial_files(&whole));
    assert!(!cut.join(PROGRESS).exists());

    // Nothing left to resume: one line.
    one_line_refusal(&dqgat().args(["eval", "--resume"]).arg(&cut).output().unwrap(), "no interrupted evaluation");
}
