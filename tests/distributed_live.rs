//! `dqgat train --distributed` under a real `mpirun` (OpenMPI from `.ci/setup`) on loopback, with
//! live SUMOs: three ranks train the smoke config and checkpoint; every rank's transitions and
//! episodes arrive exactly once; the run resumes on two ranks; an actor rank killed mid-run ends
//! the job, and the run resumes from its last checkpoint. Without mpirun, `--distributed` is a
//! one-line error.
//!
//! Only with the `mpi` feature: a build without it has no `--distributed` to test.
#![cfg(feature = "mpi")]

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `mpirun -np N dqgat train --config configs/smoke.toml --distributed --quiet …`.
fn mpirun(ranks: usize) -> Command {
    let mut c = Command::new("mpirun");
    // Root in CI containers; more ranks than the 2 cores; no core binding (a rank's SUMOs would
    // inherit it); shared memory and loopback only, without the cross-memory-attach copies that
    // containers forbid.
    c.args(["--allow-run-as-root", "--oversubscribe", "--bind-to", "none", "--mca", "btl", "self,vader,tcp"])
        .args(["--mca", "btl_vader_single_copy_mechanism", "none", "-np"])
        .arg(ranks.to_string())
        .arg(env!("CARGO_BIN_EXE_dqgat"))
        .args(["train", "--config", "configs/smoke.toml", "--distributed", "--quiet"])
        .current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// The numbers after `word` in the line starting with `prefix`.
fn figure(out: &str, prefix: &str, word: &str) -> u64 {
    let line = out.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no {prefix:?} in {out}"));
    let before = line.split(word).next().unwrap();
    before.split_whitespace().last().unwrap().trim_matches(',').parse().unwrap_or_else(|_| panic!("{line}"))
}

/// (actor, seed) of every episode row of a run's episodes.csv.
fn episodes(run: &Path) -> Vec<(u64, u64)> {
    let csv = std::fs::read_to_string(run.join("episodes.csv")).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1].parse().unwrap(), f[4].parse().unwrap())
        })
        .collect()
}

fn state(run: &Path) -> dqgat::train::checkpoint::TrainState {
    dqgat::train::checkpoint::read_state(&dqgat::train::checkpoint::resolve(run).unwrap()).unwrap()
}

#[test]
fn three_ranks_train_checkpoint_and_resume_on_two_every_episode_arriving_once() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let o = mpirun(3).args(["--env-steps", "1000", "--out"]).arg(&run).output().unwrap();
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("on MPI ranks 1..2 (rank 0 learns)"), "{out}");
    let first = state(&run);
    assert!(first.env_steps >= 1000 && first.grad_steps > 0 && first.episodes > 0, "{first:?}");
    // What each actor rank says it sent is what rank 0 says it received, and adds up to the run's counters.
    let mut sent = (0, 0, 0);
    for rank in [1, 2] {
        let me = format!("rank {rank}: actors");
        let (t, e, s) =
            (figure(&out, &me, "transitions"), figure(&out, &me, "episodes"), figure(&out, &me, "env steps"));
        let at0 = format!("rank 0: from rank {rank}:");
        assert_eq!(
            (t, e, s),
            (figure(&out, &at0, "transitions"), figure(&out, &at0, "episodes"), figure(&out, &at0, "env steps")),
            "{out}"
        );
        assert!(t > 0 && e > 0, "rank {rank} acted: {out}");
        sent = (sent.0 + t, sent.1 + e, sent.2 + s);
    }
    assert_eq!(sent, (first.transitions, first.episodes, first.env_steps), "{out}");
    // Smoke's 2 actors: actor 0 on rank 1, actor 1 on rank 2, each episode logged once.
    let rows = episodes(&run);
    assert_eq!(rows.len() as u64, first.episodes);
    let actors: BTreeSet<u64> = rows.iter().map(|r| r.0).collect();
    assert_eq!(actors, BTreeSet::from([0, 1]));
    assert_eq!(rows.iter().collect::<BTreeSet<_>>().len(), rows.len(), "an episode arrived twice: {rows:?}");
    // The update ratio holds across ranks: at most 300 per 4000 env steps after the warm-up.
    assert!(first.grad_steps as f64 <= (first.env_steps - 200) as f64 * 0.075 + 1.0, "{first:?}");

    // On two ranks now (both actors on rank 1): the actors continue their own episode sequences.
    let o = mpirun(2).args(["--env-steps", "1800", "--resume"]).arg(&run).output().unwrap();
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("rank 1: actors 0..2"), "{out}");
    let second = state(&run);
    assert!(second.env_steps >= 1800 && second.grad_steps > first.grad_steps && second.episodes > first.episodes);
    for (before, after) in first.actors.iter().zip(&second.actors) {
        assert!(after.episode >= before.episode, "{before:?} -> {after:?}");
    }
    let rows = episodes(&run);
    assert_eq!(rows.len() as u64, second.episodes);
    assert_eq!(rows.iter().collect::<BTreeSet<_>>().len(), rows.len(), "an episode was driven twice: {rows:?}");
}

/// The pid of `mpirun`'s child that is MPI rank `rank` (OpenMPI sets OMPI_COMM_WORLD_RANK).
fn rank_pid(mpirun: u32, rank: usize) -> Option<u32> {
    let children = std::fs::read_to_string(format!("/proc/{mpirun}/task/{mpirun}/children")).ok()?;
    children.split_whitespace().filter_map(|p| p.parse().ok()).find(|pid: &u32| {
        std::fs::read(format!("/proc/{pid}/environ"))
            .map(|env| env.split(|b| *b == 0).any(|kv| kv == format!("OMPI_COMM_WORLD_RANK={rank}").as_bytes()))
            .unwrap_or(false)
    })
}

/// Processes whose command line names `path` (the ranks of a job writing there).
fn processes_naming(path: &Path) -> Vec<u32> {
    let needle = path.to_string_lossy().into_owned();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .map(|c| String::from_utf8_lossy(&c).contains(&needle))
                .unwrap_or(false)
        })
        .collect()
}

#[test]
fn a_killed_actor_rank_ends_the_job_and_the_run_resumes_from_its_last_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let mut job = mpirun(3)
        .args(["--set", "run.checkpoint_every=300", "--env-steps", "100000", "--out"])
        .arg(&run)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let latest = run.join("checkpoints").join("latest");
    let t0 = Instant::now();
    while !latest.exists() {
        assert!(t0.elapsed() < Duration::from_secs(600), "no checkpoint within 10 minutes");
        assert!(job.try_wait().unwrap().is_none(), "the job ended before its first checkpoint");
        std::thread::sleep(Duration::from_millis(200));
    }
    let victim = rank_pid(job.id(), 1).expect("rank 1 is a child of mpirun");
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = job.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(180), "mpirun did not end the job within 3 minutes of rank 1 dying");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(!status.success(), "a job with a dead rank must fail");
    let saved = state(&run);
    assert!(saved.env_steps >= 300, "{saved:?}");
    // No rank outlives the job: they may take a moment to exit, not forever.
    let t0 = Instant::now();
    while !processes_naming(&run).is_empty() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(processes_naming(&run), Vec::<u32>::new(), "ranks of the dead job still run after 30 s");

    let o = mpirun(3)
        .args(["--env-steps"])
        .arg((saved.env_steps + 400).to_string())
        .arg("--resume")
        .arg(&run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let resumed = state(&run);
    assert!(resumed.env_steps >= saved.env_steps + 400 && resumed.grad_steps > saved.grad_steps, "{resumed:?}");
    let by_actor: BTreeMap<usize, u64> = resumed.actors.iter().map(|a| a.episode).enumerate().collect();
    for (a, before) in saved.actors.iter().enumerate() {
        assert!(by_actor[&a] >= before.episode);
    }
}

#[test]
fn distributed_without_mpirun_is_one_line_naming_mpirun() {
    let o = Command::new(env!("CARGO_BIN_EXE_dqgat"))
        .args(["train", "--config", "configs/smoke.toml", "--distributed", "--quiet", "--out"])
        .arg(tempfile::tempdir().unwrap().path().join("run"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("{err}"));
    assert!(line.contains("mpirun -np N"), "{err}");
}
