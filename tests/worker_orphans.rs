//! `kill -9` of a dqgat process leaves no env worker and no SUMO behind. Alone in its test binary:
//! it makes this process a child subreaper (orphans of its descendants become its children, so
//! it can wait for them), which would change what other tests see of their processes.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// `worker=123 sumo=456` from the parent's debug line after a worker's first reset.
fn pids_of(line: &str) -> Option<(u32, u32)> {
    let field = |name: &str| -> Option<u32> {
        let at = line.find(&format!("{name}="))? + name.len() + 1;
        line[at..].split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()
    };
    line.contains("env worker reset").then_some(())?;
    Some((field("worker")?, field("sumo")?))
}

/// Blocks in `waitpid` (the process is this one's child by then) on a helper thread; the status, or
/// None past `timeout` (the process is killed then, so the test fails instead of hanging).
fn wait_child(pid: u32, timeout: Duration) -> Option<i32> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut status = 0;
        let r = unsafe { libc::waitpid(pid as i32, &mut status, 0) };
        let _ = tx.send((r, status));
    });
    match rx.recv_timeout(timeout) {
        Ok((r, status)) if r == pid as i32 => Some(status),
        Ok((r, _)) => panic!("waitpid({pid}) = {r}: {}", std::io::Error::last_os_error()),
        Err(_) => {
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            None
        }
    }
}

#[test]
fn killing_the_parent_leaves_no_worker_or_sumo_behind() {
    assert_eq!(unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1) }, 0);
    let tmp = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // A long eval (standing still until every time limit) on one worker.
    let mut eval = Command::new(env!("CARGO_BIN_EXE_dqgat"))
        .current_dir(root)
        .args(["eval", "--policy", "constant:0", "--scenarios", "t-left", "--traffic", "regular"])
        .args(["--trials", "300", "--jobs", "1", "--backend", "libsumo", "--quiet", "--out"])
        .arg(tmp.path())
        .env("RUST_LOG", "warn,dqgat::env::worker=debug")
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = BufReader::new(eval.stderr.take().unwrap());
    let mut seen = Vec::new();
    let mut pids = None;
    for line in stderr.lines() {
        let line = line.unwrap();
        pids = pids_of(&line);
        seen.push(line);
        if pids.is_some() {
            break;
        }
    }
    let Some((worker, sumo)) = pids else { panic!("no worker reset logged; stderr: {seen:?}") };
    // Stopped, the worker cannot see its stdin close and exit by itself: only the parent-death
    // signal can end it (SIGKILL ends stopped processes too).
    unsafe { libc::kill(worker as i32, libc::SIGSTOP) };
    unsafe { libc::kill(eval.id() as i32, libc::SIGKILL) };
    let status = eval.wait().unwrap();
    assert_eq!(std::os::unix::process::ExitStatusExt::signal(&status), Some(libc::SIGKILL));
    // The worker (now this process's child) dies of its parent-death signal, then its SUMO child if
    // it has one (a TraCI env).
    let worker_status = wait_child(worker, Duration::from_secs(30)).expect("the worker outlived its parent");
    assert!(libc::WIFSIGNALED(worker_status) && libc::WTERMSIG(worker_status) == libc::SIGKILL, "{worker_status}");
    if sumo != worker {
        // A TraCI env's SUMO: its parent-death signal, or its own end when it notices the dead
        // worker first (SIGPIPE, or an exit on the closed connection). Either way it is gone.
        assert!(wait_child(sumo, Duration::from_secs(30)).is_some(), "SUMO outlived its worker");
    }
    // On libsumo SUMO runs inside the worker (it reports its own pid as SUMO's): nothing else to reap.
    for pid in [worker, sumo] {
        assert!(!Path::new(&format!("/proc/{pid}")).exists(), "process {pid} is still there");
    }
}
