//! `dqgat train` end to end on live SUMO: the smoke run trains, checkpoints, resumes and its
//! checkpoint evaluates; a killed `sumo` child is restarted and training goes on; a kill -9 in
//! the middle of a checkpoint write leaves the last checkpoint loadable and no SUMO behind;
//! SIGTERM checkpoints and stops. tests/sumo_1_28.rs runs these against SUMO 1.28 too; the smoke
//! run of the config options and the config errors, which do not depend on the SUMO version, are
//! in tests/train_config_live.rs.

#[path = "common/train_cli.rs"] // a path, so that tests/sumo_1_28.rs can include this file as a module
mod train_cli;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use train_cli::{config_with, dqgat, run, text};

#[test]
fn smoke_run_trains_checkpoints_resumes_and_evaluates() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = run(dqgat().args(["train", "--config", "configs/smoke.toml", "--quiet", "--out"]).arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let first = dqgat::train::checkpoint::resolve(&out).unwrap();
    let state = dqgat::train::checkpoint::read_state(&first).unwrap();
    assert!(state.env_steps >= 1500 && state.grad_steps > 0 && state.episodes > 0, "{state:?}");
    // The update ratio holds: at most 300 per 4000 env steps after the warm-up of 200.
    assert!(state.grad_steps as f64 <= (state.env_steps - 200) as f64 * 0.075 + 1.0, "{state:?}");
    for f in ["scalars.csv", "episodes.csv", "config.toml"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let rows = dqgat::telemetry::scalars::read_csv(&out.join("scalars.csv")).unwrap();
    assert!(rows.iter().any(|r| r.tag == "train/loss" && r.value.is_finite()));
    assert!(rows.iter().any(|r| r.tag == "episode/success_rate100"));

    let o = run(dqgat()
        .args(["train", "--config", "configs/smoke.toml", "--quiet", "--env-steps", "2500", "--resume"])
        .arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("resuming"), "{}", text(&o));
    let resumed = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(resumed.env_steps >= 2500 && resumed.grad_steps > state.grad_steps && resumed.episodes > state.episodes);
    // Each actor continued its own episode sequence rather than restarting it.
    for (before, after) in state.actors.iter().zip(&resumed.actors) {
        assert!(after.episode >= before.episode, "{before:?} -> {after:?}");
    }

    let o = run(dqgat().args(["plot"]).arg(&out));
    assert!(o.status.success() && out.join("curves.png").is_file(), "{}", text(&o));

    let results = tmp.path().join("eval");
    let o = run(dqgat()
        .args([
            "eval",
            "--policy",
            "dqgat",
            "--trials",
            "2",
            "--scenarios",
            "int-cross",
            "--traffic",
            "regular",
            "--quiet",
            "--model",
        ])
        .arg(&out)
        .arg("--out")
        .arg(&results));
    assert!(o.status.success(), "{}", text(&o));
    let r = dqgat::eval::EvalResults::read(&results).unwrap();
    assert_eq!(r.records.len(), 2);
}

/// The `sumo` processes whose parent is `pid`.
fn sumo_children(pid: u32) -> Vec<u32> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else { continue };
        // pid (comm) state ppid ...
        let Some(close) = stat.rfind(')') else { continue };
        let comm = &stat[stat.find('(').unwrap_or(0) + 1..close];
        let ppid = stat[close + 2..].split_whitespace().nth(1).and_then(|p| p.parse::<u32>().ok());
        if comm == "sumo" && ppid == Some(pid) {
            found.push(child);
        }
    }
    found
}

/// The state letter of `/proc/<pid>[/task/<tid>]/stat` (R, S, T, Z, ...), `None` once it is gone.
fn proc_state(stat: &Path) -> Option<char> {
    let stat = std::fs::read_to_string(stat).ok()?;
    stat[stat.rfind(')')? + 1..].trim_start().chars().next()
}

fn alive(pid: u32) -> bool {
    proc_state(Path::new(&format!("/proc/{pid}/stat"))).is_some_and(|s| s != 'Z' && s != 'X')
}

/// Every thread of `pid` has stopped (a SIGSTOP took effect everywhere) or is gone.
fn stopped(pid: u32) -> Result<(), String> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).map_err(|e| format!("no /proc/{pid}/task: {e}"))?;
    let running: Vec<String> = tasks
        .flatten()
        .filter_map(|t| Some((t.file_name(), proc_state(&t.path().join("stat"))?)))
        .filter(|(_, state)| !matches!(state, 'T' | 't' | 'Z' | 'X'))
        .map(|(tid, state)| format!("{} {state}", tid.to_string_lossy()))
        .collect();
    if running.is_empty() {
        Ok(())
    } else {
        Err(format!("threads not stopped yet: {running:?}"))
    }
}

/// How long a test may wait, all its waits together, before it fails with what it saw.
const DEADLINE: Duration = Duration::from_secs(600);
const POLL: Duration = Duration::from_millis(20);

/// Polls `ready` until it holds; past `deadline` fails with what it saw last (its `Err`).
fn wait_for<T>(what: &str, deadline: Instant, mut ready: impl FnMut() -> Result<T, String>) -> T {
    loop {
        match ready() {
            Ok(v) => return v,
            Err(seen) if Instant::now() >= deadline => panic!("timed out waiting for {what}; last seen: {seen}"),
            Err(_) => std::thread::sleep(POLL),
        }
    }
}

/// `Ok` when `cond`, else `Err(seen)`: a `wait_for` condition.
fn check(cond: bool, seen: impl FnOnce() -> String) -> Result<(), String> {
    if cond {
        Ok(())
    } else {
        Err(seen())
    }
}

/// A pipe of the child read as it fills, so a failed wait can show what the child printed so far.
fn capture(mut pipe: impl Read + Send + 'static) -> (Arc<Mutex<Vec<u8>>>, JoinHandle<()>) {
    let text = Arc::new(Mutex::new(Vec::new()));
    let sink = text.clone();
    let reader = std::thread::spawn(move || {
        let mut chunk = [0u8; 4096];
        while let Ok(n @ 1..) = pipe.read(&mut chunk) {
            sink.lock().unwrap().extend_from_slice(&chunk[..n]);
        }
    });
    (text, reader)
}

/// A `dqgat train --quiet` child under the test's one deadline. Waits end on a condition, on its
/// exit (a failure naming the exit and its output, unless the exit is what is waited for) or on
/// the deadline (a failure naming what was seen and its output). Dropped, it is killed.
struct Trainer {
    child: Child,
    deadline: Instant,
    stdout: Arc<Mutex<Vec<u8>>>,
    stderr: Arc<Mutex<Vec<u8>>>,
    readers: Vec<JoinHandle<()>>,
}

impl Trainer {
    fn spawn(config: &Path, out: &Path, deadline: Instant) -> Trainer {
        let mut child = dqgat()
            .args(["train", "--quiet", "--config"])
            .arg(config)
            .arg("--out")
            .arg(out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (stdout, out_reader) = capture(child.stdout.take().unwrap());
        let (stderr, err_reader) = capture(child.stderr.take().unwrap());
        Trainer { child, deadline, stdout, stderr, readers: vec![out_reader, err_reader] }
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn printed(&self) -> String {
        let out = String::from_utf8_lossy(&self.stdout.lock().unwrap()).into_owned();
        out + &String::from_utf8_lossy(&self.stderr.lock().unwrap())
    }

    /// Polls `ready` while the trainer runs; see [`Trainer`] for how it fails.
    fn wait_until<T>(&mut self, what: &str, mut ready: impl FnMut() -> Result<T, String>) -> T {
        loop {
            let seen = match ready() {
                Ok(v) => return v,
                Err(seen) => seen,
            };
            if let Some(status) = self.child.try_wait().unwrap() {
                self.fail(&format!("the trainer exited ({status}) before {what}; last seen: {seen}"));
            }
            if Instant::now() >= self.deadline {
                self.fail(&format!("timed out waiting for {what}; last seen: {seen}"));
            }
            std::thread::sleep(POLL);
        }
    }

    /// Waits for the trainer to exit; its status and all it printed.
    fn finish(&mut self) -> Output {
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            if Instant::now() >= self.deadline {
                self.fail("timed out waiting for the trainer to exit");
            }
            std::thread::sleep(POLL);
        };
        // The pipes end with the trainer (its SUMOs are gone with it), so this ends too.
        for reader in self.readers.drain(..) {
            reader.join().unwrap();
        }
        let take = |text: &Arc<Mutex<Vec<u8>>>| std::mem::take(&mut *text.lock().unwrap());
        Output { status, stdout: take(&self.stdout), stderr: take(&self.stderr) }
    }

    fn fail(&mut self, why: &str) -> ! {
        let _ = self.child.kill();
        let _ = self.child.wait();
        panic!("{why}; it printed:\n{}", self.printed())
    }

    /// kill -9, and reaped.
    fn kill(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    fn signal(&self, signal: i32) {
        assert_eq!(unsafe { libc::kill(self.pid() as i32, signal) }, 0, "signal {signal} to the trainer");
    }
}

impl Drop for Trainer {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// `out`'s `checkpoints/latest`, which names a complete checkpoint once it exists (it is replaced
/// atomically, after the checkpoint is in place).
fn latest(out: &Path) -> PathBuf {
    out.join(dqgat::train::checkpoint::FOLDER).join(dqgat::train::checkpoint::LATEST)
}

/// Both actors' SUMOs, once training is under way: the first checkpoint is in place.
fn two_sumos_after_a_checkpoint(trainer: &mut Trainer, out: &Path) -> Vec<u32> {
    let pid = trainer.pid();
    trainer.wait_until("a first checkpoint and one SUMO per actor", || {
        let sumos = sumo_children(pid);
        let there = latest(out).is_file();
        check(there && sumos.len() == 2, || format!("latest there: {there}, SUMO children: {sumos:?}")).map(|()| sumos)
    })
}

#[test]
fn a_killed_sumo_is_restarted_and_training_goes_on() {
    let deadline = Instant::now() + DEADLINE;
    let tmp = tempfile::tempdir().unwrap();
    // The first checkpoint at 1000 env steps leaves 1500 to notice the kill and restart.
    let config = config_with(tmp.path(), &[("run", "env_steps", "2500")]);
    let out = tmp.path().join("run");
    let mut trainer = Trainer::spawn(&config, &out, deadline);
    let pid = trainer.pid();
    let sumos = two_sumos_after_a_checkpoint(&mut trainer, &out);
    unsafe { libc::kill(sumos[0] as i32, libc::SIGKILL) };
    let o = trainer.finish();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("SUMO restarts: 1"), "{}", text(&o));
    let state = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(state.env_steps >= 2500 && state.sumo_restarts == 1 && state.dropped_episodes == 1, "{state:?}");
    assert!(sumo_children(pid).is_empty(), "no SUMO outlives the trainer");
    // The trainer waits for its SUMOs before it exits, so the survivor is gone already.
    assert!(!alive(sumos[1]), "the other actor's SUMO closed with the trainer");
}

#[test]
fn kill_9_during_a_checkpoint_write_leaves_the_last_checkpoint_loadable() {
    let deadline = Instant::now() + DEADLINE;
    let tmp = tempfile::tempdir().unwrap();
    // A checkpoint every 100 env steps with a full replay: writes are frequent and take a while.
    let config = config_with(tmp.path(), &[("run", "checkpoint_every", "100"), ("run", "env_steps", "100000")]);
    let out = tmp.path().join("run");
    let mut trainer = Trainer::spawn(&config, &out, deadline);
    let pid = trainer.pid();
    let folder = out.join(dqgat::train::checkpoint::FOLDER);
    // A write under way: its temporary folder (or `latest`'s temporary file) is there.
    let writing = || {
        let temps: Vec<String> = std::fs::read_dir(&folder)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|name| name.starts_with(".tmp-"))
            .collect();
        check(!temps.is_empty(), || "no temporary entry in checkpoints/".into()).map(|()| temps)
    };
    // Past the first complete checkpoint, so a write seen from now on is a later one.
    trainer.wait_until("a first checkpoint", || check(latest(&out).is_file(), || "no checkpoints/latest".into()));
    // A write seen under way is frozen with SIGSTOP, and checked again once every thread has
    // stopped: still there, the write cannot finish before the kill. One that finished before
    // the stop took effect is let go on (SIGCONT) and the next write is caught.
    let temps = loop {
        trainer.wait_until("a checkpoint being written", writing);
        trainer.signal(libc::SIGSTOP);
        trainer.wait_until("the trainer to stop", || stopped(pid));
        if let Ok(temps) = writing() {
            break temps;
        }
        trainer.signal(libc::SIGCONT);
    };
    let sumos = sumo_children(pid);
    trainer.kill();
    assert_eq!(writing().as_ref(), Ok(&temps), "the kill left the write it interrupted");
    // SUMO dies with its parent (PR_SET_PDEATHSIG), even after a kill -9.
    wait_for("the SUMO children to exit", deadline, || {
        let left: Vec<u32> = sumos.iter().copied().filter(|&p| alive(p)).collect();
        check(left.is_empty(), || format!("still alive: {left:?}"))
    });
    let dir = dqgat::train::checkpoint::resolve(&out).unwrap();
    let state = dqgat::train::checkpoint::read_state(&dir).unwrap();
    let (learner, counters) = dqgat::agent::checkpoint::load(&dir, tch::Device::Cpu).unwrap();
    assert_eq!((counters.env_steps, learner.grad_steps()), (state.env_steps, state.grad_steps));
    let shape = dqgat::agent::replay::InputShape::of_net(learner.net_config());
    let codec = dqgat::agent::replay::BitplaneCodec::new(shape).unwrap();
    let replay = dqgat::agent::replay::PrioritizedReplay::load(&dir.join("replay.bin"), codec).unwrap();
    assert!(!replay.is_empty());
    // And the run resumes from there.
    let o = run(dqgat()
        .args(["train", "--quiet", "--env-steps"])
        .arg((state.env_steps + 300).to_string())
        .arg("--config")
        .arg(&config)
        .arg("--resume")
        .arg(&out));
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn sigterm_checkpoints_and_stops_cleanly() {
    let deadline = Instant::now() + DEADLINE;
    let tmp = tempfile::tempdir().unwrap();
    let config = config_with(tmp.path(), &[("run", "env_steps", "100000")]);
    let out = tmp.path().join("run");
    let mut trainer = Trainer::spawn(&config, &out, deadline);
    let pid = trainer.pid();
    let episodes = out.join("episodes.csv");
    // A logged episode: a whole row below the header (rows reach the file whole, at a log).
    let sumos = trainer.wait_until("a first logged episode and one SUMO per actor", || {
        let text = std::fs::read_to_string(&episodes).unwrap_or_default();
        let rows = text.matches('\n').count().saturating_sub(1);
        let sumos = sumo_children(pid);
        check(rows > 0 && sumos.len() == 2, || format!("{rows} episode rows, SUMO children: {sumos:?}")).map(|()| sumos)
    });
    trainer.signal(libc::SIGTERM);
    let o = trainer.finish();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("stopped (Signal)"), "{}", text(&o));
    let state = dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(&out).unwrap()).unwrap();
    assert!(state.env_steps > 0 && state.env_steps < 100_000 && state.episodes > 0, "{state:?}");
    assert!(sumos.iter().all(|&p| !alive(p)), "SUMO closed with the trainer");
}

/// The demonstrations' replay of checkpoint `dir`.
fn demos_of(dir: &Path) -> dqgat::agent::replay::PrioritizedReplay<dqgat::agent::replay::BitplaneCodec> {
    let (learner, _) = dqgat::agent::checkpoint::load(dir, tch::Device::Cpu).unwrap();
    let shape = dqgat::agent::replay::InputShape::of_net(learner.net_config());
    let codec = dqgat::agent::replay::BitplaneCodec::new(shape).unwrap();
    dqgat::agent::replay::PrioritizedReplay::load(&dir.join(dqgat::train::checkpoint::DEMOS), codec).unwrap()
}

/// A machine lost in the middle of the pre-training: the checkpoint by wall time taken during
/// it (FSM-TTC and SUMO's driver demonstrated, `run.checkpoint_every_s`) resumes on another
/// process, which finishes the pre-training where it stood, collects no demonstration twice, and
/// then learns from the agent's own episodes.
#[test]
fn a_run_killed_mid_pretraining_resumes_and_finishes_its_phase() {
    let deadline = Instant::now() + DEADLINE;
    let tmp = tempfile::tempdir().unwrap();
    let config = config_with(tmp.path(), &[("run", "env_steps", "100000"), ("run", "checkpoint_every_s", "2.0")]);
    let demos = "\n[demos]\nepisodes_per_actor = 2\ndemonstrators = [\"fsm-ttc\", \"sumo\"]\npretrain_steps = 1000\n\
                 batch_fraction = 0.5\nbatch_fraction_end = 0.1\ndecay_steps = 100\n";
    std::fs::write(&config, std::fs::read_to_string(&config).unwrap() + demos).unwrap();
    let out = tmp.path().join("run");
    let mut trainer = Trainer::spawn(&config, &out, deadline);
    let (dir, state) = trainer.wait_until("a checkpoint in the middle of the pre-training", || {
        let dir = dqgat::train::checkpoint::resolve(&out).map_err(|e| e.to_string())?;
        let state = dqgat::train::checkpoint::read_state(&dir).map_err(|e| e.to_string())?;
        let mid = !state.pretrained && state.grad_steps > 0;
        check(mid, || format!("pretrained {}, {} gradient steps", state.pretrained, state.grad_steps))
            .map(|()| (dir, state))
    });
    trainer.kill();
    // (No agent transitions yet either, but `read_state` reads a 0 there as an old state's count.)
    assert!(state.grad_steps < 1000 && state.episodes == 0, "{state:?}");
    let collected = demos_of(&dir).len();
    assert!(collected > 0, "both actors' demonstrations are in the checkpoint");

    let o = run(dqgat()
        .args(["train", "--quiet", "--env-steps"])
        .arg((state.env_steps + 400).to_string())
        .arg("--config")
        .arg(&config)
        .arg("--resume")
        .arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let dir = dqgat::train::checkpoint::resolve(&out).unwrap();
    let resumed = dqgat::train::checkpoint::read_state(&dir).unwrap();
    assert!(resumed.pretrained && resumed.pretrain_steps == Some(1000), "the phase ran to its end: {resumed:?}");
    assert!(resumed.grad_steps > 1000 && resumed.episodes > 0, "then RL: {resumed:?}");
    assert_eq!(demos_of(&dir).len(), collected, "no demonstration collected twice");
}
