//! The worker side, `dqgat env-worker`: one [`Env`] on a single-threaded runtime, serving the
//! parent's requests from stdin in order until `Close` or the end of stdin (the parent is done or
//! gone), then closing the env so that SUMO and its temporary files go with it.

use super::protocol::{decode, encode, read_frame_sync, FrameError, Reply, Request, Status, WireStep, PROTOCOL};
use super::wire::WireError;
use super::WorkerError;
use crate::env::{Env, EnvError, StepResult};
use crate::sim::Backend;
use std::io::Write;

/// Runs the worker on this process's stdin and stdout until the parent closes it.
pub fn serve() -> Result<(), WorkerError> {
    use std::io::IsTerminal;
    if std::io::stdin().is_terminal() || std::io::stdout().is_terminal() {
        return Err(WorkerError::Start(
            "`dqgat env-worker` speaks a binary protocol to the dqgat that starts it (for --backend libsumo); \
             it is not run by hand"
                .into(),
        ));
    }
    let mut out = std::io::BufWriter::new(protocol_stdout()?);
    let mut input = std::io::BufReader::new(std::io::stdin().lock());
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| WorkerError::Start(format!("cannot start the worker's async runtime: {e}")))?;
    let pid = std::process::id();
    send(&mut out, &Reply::Hello { protocol: PROTOCOL, version: env!("CARGO_PKG_VERSION").into(), pid })?;
    eprintln!("dqgat env-worker {pid}: ready");
    let mut env: Option<Env> = None;
    loop {
        let request: Request = match read_frame_sync(&mut input).and_then(|payload| decode(&payload)) {
            Ok(r) => r,
            Err(FrameError::Eof) => break,
            Err(e) => return Err(WorkerError::Protocol { pid, request: "a request", reason: e.to_string() }),
        };
        if let Request::Close = request {
            let closed = env.take().map(|e| rt.block_on(e.close())).unwrap_or(Ok(()));
            return send(&mut out, &reply_or_failure(closed.map(|()| Reply::Done), None));
        }
        let reply = rt.block_on(handle(&mut env, request));
        send(&mut out, &reply)?;
    }
    eprintln!("dqgat env-worker {pid}: stdin closed, exiting");
    if let Some(e) = env.take() {
        let _ = rt.block_on(e.close());
    }
    Ok(())
}

async fn handle(env: &mut Option<Env>, request: Request) -> Reply {
    let Some(e) = env.as_mut() else {
        return match request {
            Request::Init { config } => {
                *env = Some(Env::new(*config));
                Reply::Done
            }
            _ => failure(WireError::Other { message: "env worker: a request before init".into(), fatal: false }, None),
        };
    };
    let result = match request {
        Request::Init { .. } => {
            return failure(WireError::Other { message: "env worker: init twice".into(), fatal: false }, Some(&*e))
        }
        Request::Reset { scenario, density, seed, driver } => {
            e.set_driver(driver);
            e.reset(&scenario, density, seed)
                .await
                .map(|o| Reply::Reset { observation: Box::new(o.into()), status: status(e) })
        }
        Request::Step { action } => e.step(action as usize).await.map(|s| step_reply(e, s, 1)),
        Request::StepDecision { action, steps } => {
            e.step_decision(action as usize, steps).await.map(|(s, taken)| step_reply(e, s, taken))
        }
        // `serve` closes the env itself before it gets here.
        Request::Close => Ok(Reply::Done),
    };
    reply_or_failure(result, Some(&*e))
}

fn step_reply(env: &Env, step: StepResult, taken: u32) -> Reply {
    let step = WireStep {
        observation: step.observation.into(),
        reward: step.reward,
        outcome: step.outcome.map(Into::into),
        in_junction: step.in_junction,
    };
    Reply::Step { step: Box::new(step), taken, status: status(env) }
}

fn reply_or_failure(result: Result<Reply, EnvError>, env: Option<&Env>) -> Reply {
    match result {
        Ok(reply) => reply,
        Err(e) => failure(WireError::from(&e), env),
    }
}

fn failure(error: WireError, env: Option<&Env>) -> Reply {
    Reply::Failed { error, status: env.map(status).unwrap_or_default() }
}

/// Under libsumo SUMO is this process.
fn status(env: &Env) -> Status {
    let own = (env.config.backend == Backend::Libsumo).then(std::process::id);
    Status {
        elapsed: env.elapsed(),
        sumo_pid: env.sumo_pid().or(own),
        times: env.times().into(),
        background_collisions: env.background_collisions(),
    }
}

fn send(out: &mut impl Write, reply: &Reply) -> Result<(), WorkerError> {
    let pid = std::process::id();
    let frame = encode(reply).map_err(|e| WorkerError::Protocol { pid, request: "a reply", reason: e.to_string() })?;
    out.write_all(&frame).and_then(|()| out.flush()).map_err(|e| WorkerError::Protocol {
        pid,
        request: "a reply",
        reason: format!("cannot write to the parent: {e}"),
    })
}

/// The protocol's channel: a private copy of stdout. Stdout itself is pointed at stderr, so that
/// whatever else prints there (SUMO's library writes its messages to stdout) cannot corrupt a
/// frame.
fn protocol_stdout() -> Result<std::fs::File, WorkerError> {
    use std::os::fd::FromRawFd;
    // SAFETY: plain fd calls; the new fd is owned by the File alone. CLOEXEC keeps it out of SUMO.
    unsafe {
        let fd = libc::fcntl(libc::STDOUT_FILENO, libc::F_DUPFD_CLOEXEC, 3);
        if fd < 0 || libc::dup2(libc::STDERR_FILENO, libc::STDOUT_FILENO) < 0 {
            let e = std::io::Error::last_os_error();
            return Err(WorkerError::Start(format!("cannot set up the worker's output: {e}")));
        }
        Ok(std::fs::File::from_raw_fd(fd))
    }
}
