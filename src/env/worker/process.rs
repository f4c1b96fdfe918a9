//! A worker process from the parent's side: which binary, spawning it (exec, never a bare fork),
//! one request and its reply under a deadline, and what to say when it dies. Dropping it ends the
//! worker (politely, then by force) and reaps it.

use super::protocol::{decode, read_frame, write_message, FrameError, Reply, Request, PROTOCOL};
use super::{WorkerError, EXE_VAR, SUBCOMMAND};
use crate::traci::process::{detach_and_tie_to_parent, last_lines, StderrTail};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use tokio::io::BufReader;
use tokio::process::{ChildStdin, ChildStdout};

const BINARY: &str = "dqgat";

/// The `dqgat` binary to run workers: `explicit`, else `$DQGAT_WORKER_EXE`, else this executable
/// when it is `dqgat`, else a `dqgat` beside it or one folder up (integration tests run from
/// `target/release/deps/`, the binary sits in `target/release/`).
pub fn worker_exe(explicit: Option<&Path>) -> Result<PathBuf, WorkerError> {
    if let Some(exe) = explicit.map(Path::to_path_buf).or_else(|| std::env::var_os(EXE_VAR).map(PathBuf::from)) {
        return match exe.is_file() {
            true => Ok(exe),
            false => Err(WorkerError::Start(format!(
                "the worker binary {} does not exist: point {EXE_VAR} at a built `dqgat`",
                exe.display()
            ))),
        };
    }
    let me =
        std::env::current_exe().map_err(|e| WorkerError::Start(format!("cannot tell this executable's path: {e}")))?;
    if me.file_name().is_some_and(|n| n == BINARY) {
        return Ok(me);
    }
    let dir = me.parent().unwrap_or(Path::new("."));
    let candidates = [dir.join(BINARY), dir.parent().unwrap_or(dir).join(BINARY)];
    candidates.iter().find(|p| p.is_file()).cloned().ok_or_else(|| {
        WorkerError::Start(format!(
            "no `dqgat` binary beside {} or in {} to run env workers: build it with `cargo build --release`, \
             or set {EXE_VAR} to its path",
            me.display(),
            candidates[1].parent().unwrap_or(dir).display()
        ))
    })
}

/// A running worker. Dropping it closes its stdin (the worker ends its SUMO and exits), waits a
/// moment, then kills and reaps it.
pub struct WorkerProcess {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    stderr: StderrTail,
    pid: u32,
}

impl WorkerProcess {
    /// Starts `exe env-worker` and reads its greeting. Call inside a tokio runtime, from a thread
    /// that outlives the worker (Linux's parent-death signal follows the spawning thread).
    pub async fn spawn(exe: &Path, timeout: Duration) -> Result<WorkerProcess, WorkerError> {
        let mut cmd = Command::new(exe);
        cmd.arg(SUBCOMMAND).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped());
        // libsumo, like the `sumo` binary, warns without SUMO_HOME and cannot find its XML schemas.
        if let Ok(sumo) = crate::traci::find_sumo_tool("sumo") {
            crate::traci::install::set_child_sumo_home(&mut cmd, &sumo);
        }
        detach_and_tie_to_parent(&mut cmd);
        let mut child = cmd.spawn().map_err(|e| {
            WorkerError::Start(format!(
                "cannot run {}: {e}; build it, or set {EXE_VAR} to a `dqgat` binary",
                exe.display()
            ))
        })?;
        let pid = child.id();
        let stderr = StderrTail::default();
        if let Some(pipe) = child.stderr.take() {
            stderr.drain_from(pipe);
        }
        let pipes = child.stdin.take().zip(child.stdout.take());
        let wrap = |(i, o): (std::process::ChildStdin, std::process::ChildStdout)| -> std::io::Result<_> {
            Ok((ChildStdin::from_std(i)?, ChildStdout::from_std(o)?))
        };
        let (stdin, stdout) = match pipes.map(wrap) {
            Some(Ok(p)) => p,
            other => {
                let _ = child.kill();
                let _ = child.wait();
                let why = other.and_then(Result::err).map_or("no pipes".to_string(), |e| e.to_string());
                return Err(WorkerError::Start(format!("cannot talk to {}: {why}", exe.display())));
            }
        };
        let mut worker = WorkerProcess { child, stdin: Some(stdin), stdout: BufReader::new(stdout), stderr, pid };
        worker.greeting(exe, timeout).await?;
        Ok(worker)
    }

    async fn greeting(&mut self, exe: &Path, timeout: Duration) -> Result<(), WorkerError> {
        let hello = match tokio::time::timeout(timeout, read_frame(&mut self.stdout)).await {
            Ok(Ok(payload)) => decode::<Reply>(&payload).map_err(|e| e.to_string()),
            Ok(Err(e)) => Err(self.lost("start", e).await.to_string()),
            Err(_) => Err(format!("no greeting within {timeout:?}")),
        };
        let why = match hello {
            Ok(Reply::Hello { protocol: PROTOCOL, .. }) => return Ok(()),
            Ok(Reply::Hello { protocol, version, .. }) => {
                format!("it speaks protocol {protocol} (dqgat {version}), this build {PROTOCOL}")
            }
            Ok(other) => format!("it greeted with {other:?}"),
            Err(e) => e,
        };
        self.kill();
        Err(WorkerError::Start(format!(
            "{} is not this build's `dqgat env-worker`: {why}; rebuild it, or point {EXE_VAR} at this build's dqgat",
            exe.display()
        )))
    }

    /// The worker's process ID.
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// Sends `request` and reads its reply within `timeout`. Any failure here is fatal and leaves
    /// the worker dead and reaped.
    pub async fn call(&mut self, request: &Request, timeout: Duration) -> Result<Reply, WorkerError> {
        let name = request_name(request);
        let exchange = async {
            let stdin = self.stdin.as_mut().ok_or(FrameError::Eof)?;
            write_message(stdin, request).await?;
            read_frame(&mut self.stdout).await
        };
        let payload = match tokio::time::timeout(timeout, exchange).await {
            Ok(Ok(payload)) => payload,
            Ok(Err(e)) => return Err(self.lost(name, e).await),
            Err(_) => {
                self.kill();
                return Err(WorkerError::Timeout { pid: self.pid, request: name, timeout });
            }
        };
        decode(&payload).map_err(|e| {
            self.kill();
            WorkerError::Protocol { pid: self.pid, request: name, reason: e.to_string() }
        })
    }

    /// After the pipe broke or closed: the worker's exit status and last words, or a protocol
    /// error if it is still alive.
    async fn lost(&mut self, request: &'static str, e: FrameError) -> WorkerError {
        let gone = matches!(&e, FrameError::Eof | FrameError::Truncated { .. })
            || matches!(&e, FrameError::Io(io) if io.kind() == std::io::ErrorKind::BrokenPipe);
        // A dying process closes its pipes just before it can be reaped.
        let status = match gone {
            true => self.exit_within(Duration::from_secs(2)).await,
            false => None,
        };
        match status {
            Some(status) => {
                let stderr = last_lines(&self.stderr.text(Duration::from_millis(500)));
                WorkerError::Died { pid: self.pid, request, status: describe(status), stderr }
            }
            None => {
                self.kill();
                WorkerError::Protocol { pid: self.pid, request, reason: e.to_string() }
            }
        }
    }

    async fn exit_within(&mut self, wait: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + wait;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return Some(status),
                Ok(None) if Instant::now() < deadline => tokio::time::sleep(Duration::from_millis(2)).await,
                _ => return None,
            }
        }
    }

    /// Closes stdin and waits for the worker to exit on its own (after `Close` or at EOF), then
    /// kills it; the exit status if it exited by itself.
    pub async fn finish(mut self, wait: Duration) -> Option<ExitStatus> {
        self.stdin = None;
        let status = self.exit_within(wait).await;
        if status.is_none() {
            self.kill();
        }
        status
    }

    fn kill(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

impl Drop for WorkerProcess {
    fn drop(&mut self) {
        // EOF first: the worker closes its env (SUMO, temporary files) and exits.
        self.stdin = None;
        let deadline = Instant::now() + Duration::from_secs(2);
        while let Ok(None) = self.child.try_wait() {
            if Instant::now() > deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        self.kill();
    }
}

fn request_name(request: &Request) -> &'static str {
    match request {
        Request::Init { .. } => "init",
        Request::Reset { .. } => "reset",
        Request::Step { .. } => "step",
        Request::StepDecision { .. } => "a decision's steps",
        Request::Close => "close",
    }
}

/// `killed by signal 9 (SIGKILL)`, `exit status 1`.
fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status {code}"),
        (None, Some(sig)) => format!("killed by signal {sig} ({})", signal_name(sig)),
        _ => status.to_string(),
    }
}

fn signal_name(sig: i32) -> String {
    // SAFETY: strsignal returns a pointer to a static (or thread-local) string, copied at once.
    let text = unsafe { libc::strsignal(sig) };
    if text.is_null() {
        return format!("signal {sig}");
    }
    unsafe { std::ffi::CStr::from_ptr(text) }.to_string_lossy().into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_explicit_binary_that_does_not_exist_names_the_variable() {
        let err = worker_exe(Some(Path::new("/nonexistent/dqgat"))).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/dqgat") && err.contains(EXE_VAR), "{err}");
    }

    #[test]
    fn exit_statuses_read_as_words() {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(describe(ExitStatus::from_raw(1 << 8)), "exit status 1");
        let killed = describe(ExitStatus::from_raw(9));
        assert!(killed.starts_with("killed by signal 9 (") && killed.to_lowercase().contains("kill"), "{killed}");
    }
}
