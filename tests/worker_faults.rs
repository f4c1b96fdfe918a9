//! Faults around env worker processes: a worker killed mid-episode, a hung worker, a missing or
//! foreign worker binary, dropping an env, and a worker killed under `dqgat train`.

use dqgat::env::{EnvConfig, EnvError, WorkerEnv, WorkerError, WorkerOptions};
use dqgat::scenario::{Catalog, Density};
use dqgat::sim::Backend;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
}

fn options() -> WorkerOptions {
    WorkerOptions { exe: Some(env!("CARGO_BIN_EXE_dqgat").into()), ..WorkerOptions::default() }
}

fn gone(pid: u32) -> bool {
    !Path::new(&format!("/proc/{pid}")).exists()
}

#[tokio::test(flavor = "current_thread")]
async fn a_worker_killed_mid_episode_is_one_fatal_line_and_the_next_reset_restarts_it() {
    let cat = catalog();
    let s = cat.get("int-left").unwrap();
    // A libsumo worker, SUMO inside it: SIGKILL as `kill -9`, SIGABRT as a crash inside SUMO (an
    // uncaught C++ exception or a failed assertion aborts).
    let config = EnvConfig { backend: Backend::Libsumo, ..EnvConfig::default() };
    let mut env = WorkerEnv::with_options(config, options());
    env.reset(s, Some(Density::Regular), 1).await.unwrap();
    for signal in [libc::SIGKILL, libc::SIGABRT] {
        for _ in 0..20 {
            env.step(3).await.unwrap();
        }
        let pid = env.worker_pid().unwrap();
        unsafe { libc::kill(pid as i32, signal) };
        let err = env.step(3).await.unwrap_err();
        let text = err.to_string();
        assert!(err.is_fatal(), "{text}");
        assert!(matches!(err, EnvError::Worker(WorkerError::Died { pid: p, .. }) if p == pid), "{err:?}");
        assert!(text.contains(&format!("env worker {pid} died during step")), "{text}");
        assert!(text.contains(&format!("killed by signal {signal}")), "{text}");
        assert!(text.contains(&format!("dqgat env-worker {pid}: ready")), "the stderr tail: {text}");
        assert!(!text.contains('\n'), "one line: {text}");
        assert!(gone(pid), "the dead worker is reaped");
        assert!(matches!(env.step(3).await, Err(EnvError::NotRunning)), "no episode until the next reset");
        env.reset(s, Some(Density::Regular), 1).await.unwrap();
        let fresh = env.worker_pid().unwrap();
        assert_ne!(fresh, pid);
    }
    env.step(3).await.unwrap();
    env.close().await.unwrap();
}

#[tokio::test(flavor = "current_thread")]
async fn a_hung_worker_times_out_and_is_killed() {
    let cat = catalog();
    let s = cat.get("t-left").unwrap();
    let opts = WorkerOptions { timeout: Duration::from_millis(1500), ..options() };
    let mut env = WorkerEnv::with_options(EnvConfig::default(), opts);
    env.reset(s, None, 1).await.unwrap();
    env.step(2).await.unwrap();
    let pid = env.worker_pid().unwrap();
    unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
    let err = env.step(2).await.unwrap_err();
    assert!(matches!(err, EnvError::Worker(WorkerError::Timeout { .. })) && err.is_fatal(), "{err:?}");
    let text = err.to_string();
    assert!(text.contains(&format!("env worker {pid} did not answer step")) && text.contains("killed it"), "{text}");
    assert!(gone(pid), "killed and reaped");
    env.reset(s, None, 1).await.unwrap();
    env.close().await.unwrap();
}

#[tokio::test(flavor = "current_thread")]
async fn a_missing_or_foreign_worker_binary_is_a_one_line_error_naming_the_fix() {
    let cat = catalog();
    let s = cat.get("t-left").unwrap();
    let missing = WorkerOptions { exe: Some("/nonexistent/dqgat".into()), ..options() };
    let err = WorkerEnv::with_options(EnvConfig::default(), missing).reset(s, None, 1).await.unwrap_err();
    let text = err.to_string();
    assert!(err.is_fatal() && text.contains("/nonexistent/dqgat") && text.contains("DQGAT_WORKER_EXE"), "{text}");
    // A program that exits instead of greeting.
    let foreign = WorkerOptions { exe: Some("/bin/true".into()), ..options() };
    let err = WorkerEnv::with_options(EnvConfig::default(), foreign).reset(s, None, 1).await.unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, EnvError::Worker(WorkerError::Start(_))), "{err:?}");
    assert!(
        text.contains("/bin/true is not this build's `dqgat env-worker`") && text.contains("exit status 0"),
        "{text}"
    );
    assert!(!text.contains('\n'), "{text}");
}

#[tokio::test(flavor = "current_thread")]
async fn dropping_a_worker_env_ends_its_worker_and_sumo() {
    let cat = catalog();
    let mut env = WorkerEnv::with_options(EnvConfig::default(), options());
    env.reset(cat.get("t-left").unwrap(), Some(Density::Regular), 2).await.unwrap();
    let (worker, sumo) = (env.worker_pid().unwrap(), env.sumo_pid().unwrap());
    assert!(!gone(worker) && !gone(sumo));
    drop(env);
    // The worker closed its env (ending and reaping SUMO) at the end of its stdin, then exited.
    assert!(gone(worker), "worker reaped");
    assert!(gone(sumo), "SUMO reaped by the worker");
}

/// The `dqgat` processes whose parent is `pid` (a trainer's workers).
fn worker_children(pid: u32) -> Vec<u32> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else { continue };
        let Some(close) = stat.rfind(')') else { continue };
        let comm = &stat[stat.find('(').unwrap_or(0) + 1..close];
        let mut rest = stat[close + 2..].split_whitespace();
        let (state, ppid) = (rest.next(), rest.next().and_then(|p| p.parse::<u32>().ok()));
        if comm == "dqgat" && ppid == Some(pid) && state != Some("Z") {
            found.push(child);
        }
    }
    found
}

fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        assert!(t0.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// As tests/train_live.rs does with a `sumo` child, with the actors' envs in worker processes.
#[test]
fn a_worker_killed_under_training_is_restarted_and_training_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = std::fs::read_to_string(root.join("configs/smoke.toml")).unwrap();
    let config = config.replace("env_steps = 1500", "env_steps = 2500");
    assert!(config.contains("env_steps = 2500"), "configs/smoke.toml sets run.env_steps = 1500");
    std::fs::write(tmp.path().join("config.toml"), config).unwrap();
    let out = tmp.path().join("run");
    let child = Command::new(env!("CARGO_BIN_EXE_dqgat"))
        .current_dir(root)
        .args(["train", "--quiet", "--backend", "libsumo", "--config"])
        .arg(tmp.path().join("config.toml"))
        .arg("--out")
        .arg(&out)
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    wait_for("two env workers", Duration::from_secs(60), || worker_children(pid).len() == 2);
    wait_for("the first episodes", Duration::from_secs(120), || {
        out.join("scalars.csv").metadata().is_ok_and(|m| m.len() > 200)
    });
    let victim = worker_children(pid)[0];
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let o = child.wait_with_output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{text}");
    assert!(text.contains("SUMO restarts: 1"), "{text}");
    assert!(text.contains(&format!("env worker {victim} died")), "the warning names the worker: {text}");
    assert!(worker_children(pid).is_empty(), "no worker outlives the trainer");
}
