//! The TraCI client: a connection plus (optionally) the SUMO process it owns.

use super::codec::Writer;
use super::connection::Connection;
use super::constants as c;
use super::error::{Fatal, TraciError};
use super::install::SUPPORTED_API;
use super::pipeline::{Pipeline, Replies};
use super::process::{SumoConfig, SumoProcess};
use super::request::{Control, GetVersion, Request, Step};
use super::response::{decode_reply, SubscriptionResponse};
use super::value::Value;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::net::TcpStream;

/// The TraCI API level of SUMO 1.15, whose constants this client mirrors; newer SUMOs up to
/// [`SUPPORTED_API`]'s end are tested too.
pub const API_VERSION: i32 = c::TRACI_VERSION;

/// A TraCI connection to one SUMO, and the SUMO process when this client started it: commands are
/// sent one per round trip ([`Client::exec`]) or many per message ([`Client::run`] on a [`Pipeline`]).
pub struct Client {
    conn: Connection,
    process: Option<SumoProcess>,
    version: (i32, String),
    pipeline: Pipeline,
}

impl Client {
    /// Starts SUMO as configured and connects to it.
    pub async fn start(config: &SumoConfig) -> Result<Client, TraciError> {
        Self::attach(SumoProcess::start(config)?, config).await
    }

    /// Connects to a SUMO this process started and checks that the connection SUMO accepted is
    /// this one ([`SumoProcess::check_peer`]).
    pub async fn attach(mut process: SumoProcess, config: &SumoConfig) -> Result<Client, TraciError> {
        let addr = SocketAddr::from(([127, 0, 0, 1], process.port()));
        let deadline = Instant::now() + config.start_timeout;
        let stream = loop {
            match TcpStream::connect(addr).await {
                Ok(s) => break s,
                Err(e) => {
                    process.check_no_peer()?;
                    if let Some(report) = process.exit_report() {
                        return Err(TraciError::Start(format!("SUMO exited before accepting a connection: {report}")));
                    }
                    if Instant::now() > deadline {
                        return Err(TraciError::Start(format!("cannot connect to SUMO on {addr}: {e}")));
                    }
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            }
        };
        let ours = stream.local_addr().map_err(|e| TraciError::Start(format!("socket setup: {e}")))?;
        process.check_peer(ours, deadline)?;
        Self::handshake(stream, Some(process), config.command_timeout).await
    }

    /// Connects to a SUMO that is already running with `--remote-port`.
    pub async fn connect(addr: SocketAddr, timeout: Duration) -> Result<Client, TraciError> {
        let stream = TcpStream::connect(addr)
            .await
            .map_err(|e| TraciError::Start(format!("cannot connect to SUMO on {addr}: {e}")))?;
        Self::handshake(stream, None, timeout).await
    }

    async fn handshake(
        stream: TcpStream,
        process: Option<SumoProcess>,
        timeout: Duration,
    ) -> Result<Client, TraciError> {
        let conn = Connection::new(stream, timeout).map_err(|e| TraciError::Start(format!("socket setup: {e}")))?;
        let mut client = Client { conn, process, version: (0, String::new()), pipeline: Pipeline::new() };
        let (api, identifier) = match client.exec(GetVersion).await {
            Ok(v) => v,
            // SUMO listens before it loads its inputs: bad arguments end the process right after accept.
            Err(e) => match client.process.as_mut().and_then(SumoProcess::exit_report) {
                Some(report) => return Err(TraciError::Start(format!("SUMO exited during startup: {report}"))),
                None => return Err(e),
            },
        };
        if api < *SUPPORTED_API.start() {
            return Err(TraciError::Start(format!(
                "{identifier} speaks TraCI API {api}; dqgat needs API {API_VERSION} (SUMO 1.15) or newer: {}",
                super::install::INSTALL_HINT
            )));
        }
        if api > *SUPPORTED_API.end() {
            tracing::warn!(
                "{identifier} speaks TraCI API {api}, newer than {} (SUMO 1.28) which dqgat was tested with",
                SUPPORTED_API.end()
            );
        }
        client.version = (api, identifier);
        Ok(client)
    }

    /// `(API level, "SUMO 1.15.0")` as reported on connect.
    pub fn version(&self) -> (i32, &str) {
        (self.version.0, &self.version.1)
    }

    /// The SUMO process this client started and owns; `None` after [`Client::connect`] to a running SUMO.
    pub fn process(&self) -> Option<&SumoProcess> {
        self.process.as_ref()
    }

    /// Deadline for each exchange from now on.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.conn.set_timeout(timeout);
    }

    /// Runs one command in its own round trip.
    pub async fn exec<R: Request>(&mut self, request: R) -> Result<R::Output, TraciError> {
        let mut pipeline = std::mem::take(&mut self.pipeline);
        pipeline.clear();
        let slot = pipeline.push(request);
        let result = self.run(&mut pipeline).await;
        self.pipeline = pipeline;
        result?.take(slot)
    }

    /// Sends every command of the pipeline in one message and decodes all replies. A fatal error
    /// fails the whole batch; SUMO refusing a command shows up when its slot is taken. The pipeline
    /// is left as it was so a loop can `clear` and refill it without reallocating.
    pub async fn run(&mut self, pipeline: &mut Pipeline) -> Result<Replies, TraciError> {
        pipeline.check()?;
        let reply = match self.conn.exchange(pipeline.bytes()).await {
            Ok(reply) => reply,
            Err(reason) => {
                let exit = self.process.as_mut().and_then(SumoProcess::exit_report);
                return Err(TraciError::fatal(pipeline.describe(), reason.with_exit(exit)));
            }
        };
        match decode_reply(reply, &pipeline.commands) {
            Ok(results) => Ok(Replies::new(results, std::mem::take(&mut pipeline.names))),
            Err(e) => {
                self.conn.poison(format!("protocol violation: {e}"));
                Err(TraciError::fatal(pipeline.describe(), Fatal::Protocol(e)))
            }
        }
    }

    /// One simulation step; returns the subscription results that came with it.
    pub async fn step(&mut self) -> Result<Vec<SubscriptionResponse>, TraciError> {
        self.exec(Step { target: 0.0 }).await
    }

    /// Simulates up to `time` seconds in one command (no-op when `time` is not ahead of now).
    pub async fn step_to(&mut self, time: f64) -> Result<Vec<SubscriptionResponse>, TraciError> {
        self.exec(Step { target: time }).await
    }

    /// Restarts the simulation in the same process with new arguments (everything but the binary and
    /// `--remote-port`, e.g. a new `--seed`). Subscriptions end with the old simulation.
    pub async fn load<S: AsRef<str>>(&mut self, args: &[S]) -> Result<(), TraciError> {
        let mut w = Writer::new();
        Value::StringList(args.iter().map(|s| s.as_ref().to_string()).collect()).encode(&mut w);
        self.exec(Control { name: "simulation.load", command: c::CMD_LOAD, content: w.into_bytes() }).await
    }

    /// Ends the simulation, lets SUMO exit (bounded wait) and reaps it.
    pub async fn close(mut self) -> Result<(), TraciError> {
        let result = self.exec(Control { name: "simulation.close", command: c::CMD_CLOSE, content: Vec::new() }).await;
        if let Some(process) = self.process.take() {
            process.wait_or_kill(Duration::from_secs(5));
        }
        result
    }
}
