//! SUMO process lifecycle: find the binary, start it on a port no other instance can take from us,
//! report its stderr when it dies early, and kill and reap it on drop (never an orphan or a zombie).
//!
//! Picking a free port and then starting SUMO on it is not atomic, so two instances can race for a
//! port. Three things make that safe: ports handed out in this process are leased until the instance
//! is dropped; the client connects only once the listening socket on the port belongs to *our* child
//! (checked through `/proc`), so it can never attach to another program's SUMO; and a child that
//! fails to bind is restarted on a fresh port, a bounded number of times.

use super::error::TraciError;
use super::install::{find_sumo_tool, set_child_sumo_home, INSTALL_HINT};
use std::collections::HashSet;
use std::io::Read;
use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// How to start SUMO.
#[derive(Debug, Clone)]
pub struct SumoConfig {
    /// `sumo` (looked up with [`find_sumo_tool`]) or a path to the binary.
    pub binary: String,
    /// Everything but `--remote-port`, e.g. `["-n", "x.net.xml", "--step-length", "0.1"]`.
    pub args: Vec<String>,
    /// How often to restart on a new port when SUMO could not bind its port.
    pub port_attempts: u32,
    /// Deadline for SUMO to load and listen.
    pub start_timeout: Duration,
    /// Deadline for every exchange once connected.
    pub command_timeout: Duration,
}

impl Default for SumoConfig {
    fn default() -> Self {
        Self {
            binary: "sumo".into(),
            args: Vec::new(),
            port_attempts: 8,
            start_timeout: Duration::from_secs(30),
            command_timeout: Duration::from_secs(60),
        }
    }
}

impl SumoConfig {
    /// The default config (`sumo` from `$SUMO_HOME/bin` or PATH, 30 s to start, 60 s per exchange, 8 port
    /// attempts) with these arguments.
    pub fn new<S: Into<String>>(args: impl IntoIterator<Item = S>) -> Self {
        Self { args: args.into_iter().map(Into::into).collect(), ..Self::default() }
    }
}

static LEASED_PORTS: Mutex<Option<HashSet<u16>>> = Mutex::new(None);

/// A port reserved for one SUMO instance of this process until dropped.
struct PortLease(u16);

impl PortLease {
    fn acquire() -> std::io::Result<Self> {
        for _ in 0..64 {
            let port = TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
            let mut leased = LEASED_PORTS.lock().unwrap_or_else(|e| e.into_inner());
            if leased.get_or_insert_with(HashSet::new).insert(port) {
                return Ok(PortLease(port));
            }
        }
        Err(std::io::Error::new(std::io::ErrorKind::AddrInUse, "no free port after 64 tries"))
    }
}

impl Drop for PortLease {
    fn drop(&mut self) {
        let mut leased = LEASED_PORTS.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(set) = leased.as_mut() {
            set.remove(&self.0);
        }
    }
}

/// The last bytes a child (SUMO, an env worker) wrote to stderr, kept for error messages, and
/// whether its stderr has closed.
#[derive(Clone, Default)]
pub(crate) struct StderrTail(Arc<TailState>);

#[derive(Default)]
struct TailState {
    /// The bytes kept, and whether the pipe has closed.
    bytes: Mutex<(Vec<u8>, bool)>,
    closed: Condvar,
}

const STDERR_KEEP: usize = 16 << 10;

impl StderrTail {
    /// A thread, not a task: the pipe must be drained even when no runtime polls, or the child
    /// blocks on a full pipe.
    pub(crate) fn drain_from(&self, mut pipe: impl Read + Send + 'static) {
        let tail = self.0.clone();
        std::thread::spawn(move || {
            let mut chunk = [0u8; 4096];
            while let Ok(n @ 1..) = pipe.read(&mut chunk) {
                let mut buf = tail.bytes.lock().unwrap_or_else(|e| e.into_inner());
                buf.0.extend_from_slice(&chunk[..n]);
                if buf.0.len() > STDERR_KEEP {
                    let cut = buf.0.len() - STDERR_KEEP;
                    buf.0.drain(..cut);
                }
            }
            tail.bytes.lock().unwrap_or_else(|e| e.into_inner()).1 = true;
            tail.closed.notify_all();
        });
    }

    /// The text kept, once the pipe has closed (a dying child's last words) or `wait` has passed.
    pub(crate) fn text(&self, wait: Duration) -> String {
        let guard = self.0.bytes.lock().unwrap_or_else(|e| e.into_inner());
        let (guard, _) = self.0.closed.wait_timeout_while(guard, wait, |b| !b.1).unwrap_or_else(|e| e.into_inner());
        String::from_utf8_lossy(&guard.0).trim().to_string()
    }
}

/// A running SUMO child. Dropping it kills and reaps the process.
pub struct SumoProcess {
    child: Child,
    stderr: StderrTail,
    _lease: PortLease,
}

enum Launch {
    Listening(SumoProcess),
    PortTaken,
}

impl SumoProcess {
    /// Starts SUMO and waits until it listens; returns the process and its port.
    pub fn start(config: &SumoConfig) -> Result<SumoProcess, TraciError> {
        let binary = match config.binary.contains('/') {
            true => PathBuf::from(&config.binary),
            false => find_sumo_tool(&config.binary)?,
        };
        let deadline = Instant::now() + config.start_timeout;
        for _ in 0..config.port_attempts.max(1) {
            if let Launch::Listening(p) = Self::launch(&binary, config, deadline)? {
                return Ok(p);
            }
        }
        Err(TraciError::Start(format!(
            "SUMO could not bind a TraCI port in {} attempts (ports taken by other programs)",
            config.port_attempts
        )))
    }

    fn launch(binary: &Path, config: &SumoConfig, deadline: Instant) -> Result<Launch, TraciError> {
        let lease = PortLease::acquire().map_err(|e| TraciError::Start(format!("no free TCP port: {e}")))?;
        let mut cmd = Command::new(binary);
        cmd.args(&config.args)
            .args(["--remote-port", &lease.0.to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        set_child_sumo_home(&mut cmd, binary);
        detach_and_tie_to_parent(&mut cmd);
        let mut child = cmd
            .spawn()
            .map_err(|e| TraciError::Start(format!("cannot run {}: {e}; {INSTALL_HINT}", binary.display())))?;
        let stderr = StderrTail::default();
        if let Some(pipe) = child.stderr.take() {
            stderr.drain_from(pipe);
        }
        let mut process = SumoProcess { child, stderr, _lease: lease };
        loop {
            if let Some(status) = process.try_exit()? {
                let text = process.stderr_after_exit();
                if text.contains("bind") || text.contains("in use") {
                    return Ok(Launch::PortTaken);
                }
                return Err(TraciError::Start(format!(
                    "SUMO exited during startup: SUMO {status}: {}",
                    last_lines(&text)
                )));
            }
            match listener_owned_by(process.child.id(), process.port()) {
                // Without /proc (not Linux) the client's connect retries take over.
                Some(true) | None => return Ok(Launch::Listening(process)),
                Some(false) if Instant::now() > deadline => {
                    return Err(TraciError::Start(format!(
                        "SUMO did not listen on port {} within the start timeout; its stderr: {}",
                        process.port(),
                        last_lines(&process.stderr.text(Duration::ZERO))
                    )))
                }
                _ => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    }

    /// The TCP port SUMO was told to listen on (`--remote-port`).
    pub fn port(&self) -> u16 {
        self._lease.0
    }

    /// SUMO's process ID.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    fn try_exit(&mut self) -> Result<Option<ExitStatus>, TraciError> {
        self.child.try_wait().map_err(|e| TraciError::Start(format!("cannot wait for SUMO: {e}")))
    }

    /// After an exit, give the drain thread a moment to collect SUMO's last words.
    fn stderr_after_exit(&self) -> String {
        self.stderr.text(Duration::from_millis(20))
    }

    /// `Some("SUMO exited with ...: <stderr>")` if SUMO has exited or does so within a moment, for
    /// fatal-error messages. (A dying process closes its sockets before it can be reaped, so a lost
    /// connection is seen slightly before the exit.)
    pub fn exit_report(&mut self) -> Option<String> {
        self.exit_report_within(Duration::from_millis(300))
    }

    /// As [`SumoProcess::exit_report`], waiting at most `wait` for the exit.
    fn exit_report_within(&mut self, wait: Duration) -> Option<String> {
        let deadline = Instant::now() + wait;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return Some(format!("SUMO {status}: {}", last_lines(&self.stderr_after_exit()))),
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
                _ => return None,
            }
        }
    }

    /// Waits up to `timeout` for SUMO to exit on its own (after `close`), then kills it.
    pub fn wait_or_kill(mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for SumoProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// The last three non-empty lines as one.
pub(crate) fn last_lines(text: &str) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    match &lines[lines.len().saturating_sub(3)..] {
        [] => "(no output)".into(),
        tail => tail.join(" | "),
    }
}

/// Own process group (a Ctrl-C in the terminal reaches us, not the child, so we can shut down in
/// order) and SIGKILL when the parent dies, so even `kill -9` of dqgat leaves no SUMO or env worker
/// behind; a parent that died before `prctl` took effect is caught by comparing the parent's pid.
/// Linux's parent-death signal follows the spawning *thread*: spawn from threads that outlive the
/// child.
pub(crate) fn detach_and_tie_to_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::setpgid(0, 0);
            #[cfg(target_os = "linux")]
            {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
            }
            Ok(())
        });
    }
}

impl SumoProcess {
    /// Waits until SUMO has accepted its one TraCI connection and checks that the peer is
    /// `ours` (our socket's local address). SUMO 1.15 listens on every interface and TraCI has no
    /// authentication: a program that connects between SUMO's listen and ours takes the only
    /// client slot and can drive the simulation (`load` with output options writes files). Such a
    /// SUMO is refused here, and killed when the caller drops it. Without `/proc` nothing is checked.
    pub fn check_peer(&mut self, ours: SocketAddr, deadline: Instant) -> Result<(), TraciError> {
        loop {
            let Some(peers) = accepted_peers(self.pid(), self.port()) else { return Ok(()) };
            if peers.iter().any(|p| *p == proc_net_addr(ours)) {
                return Ok(());
            }
            self.refuse_intruders(&peers)?;
            // SUMO listens before it loads its inputs: bad arguments end it here.
            if let Some(report) = self.exit_report_within(Duration::ZERO) {
                return Err(TraciError::Start(format!("SUMO exited during startup: {report}")));
            }
            if Instant::now() > deadline {
                return Err(TraciError::Start(format!(
                    "SUMO did not accept dqgat's connection on port {} within the start timeout",
                    self.port()
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Before our connect has gone through: an error if SUMO has accepted anyone (SUMO stops
    /// listening once its one client is in, so our connect is then refused).
    pub fn check_no_peer(&self) -> Result<(), TraciError> {
        self.refuse_intruders(&accepted_peers(self.pid(), self.port()).unwrap_or_default())
    }

    fn refuse_intruders(&self, foreign: &[String]) -> Result<(), TraciError> {
        if foreign.is_empty() {
            return Ok(());
        }
        Err(TraciError::Start(format!(
            "another program connected to SUMO's TraCI port {} before dqgat did (from {}, as /proc/net/tcp \
             writes it): SUMO was stopped; TraCI has no authentication, so keep the port unreachable (a \
             firewall) or use --backend libsumo",
            self.port(),
            foreign.join(", ")
        )))
    }
}

/// An address as /proc/net/tcp writes it: `0100007F:1F90` (IPv4, little-endian hex).
fn proc_net_addr(addr: SocketAddr) -> String {
    match addr {
        SocketAddr::V4(a) => format!("{:08X}:{:04X}", u32::from_le_bytes(a.ip().octets()), a.port()),
        SocketAddr::V6(a) => {
            let words: String = a
                .ip()
                .octets()
                .chunks(4)
                .map(|w| format!("{:08X}", u32::from_le_bytes([w[0], w[1], w[2], w[3]])))
                .collect();
            format!("{words}:{:04X}", a.port())
        }
    }
}

/// Remote ends (in /proc's notation, IPv4-mapped IPv6 written as IPv4) of process `pid`'s
/// ESTABLISHED TCP sockets whose local port is `port`: SUMO's accepted TraCI connections.
fn accepted_peers(pid: u32, port: u16) -> Option<Vec<String>> {
    let own: HashSet<String> = socket_inodes(pid)?;
    let established = tcp_sockets_on(port)?.into_iter().filter(|s| s.state == "01" && own.contains(&s.inode));
    // ::ffff:a.b.c.d is 0000000000000000FFFF0000 followed by the IPv4 word.
    Some(
        established
            .map(|s| s.remote.strip_prefix("0000000000000000FFFF0000").map(str::to_string).unwrap_or(s.remote))
            .collect(),
    )
}

/// The inodes of process `pid`'s sockets; `None` if `/proc` cannot tell.
fn socket_inodes(pid: u32) -> Option<HashSet<String>> {
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?;
    Some(
        fds.flatten()
            .filter_map(|fd| {
                let target = std::fs::read_link(fd.path()).ok()?;
                let target = target.to_string_lossy();
                Some(target.strip_prefix("socket:[")?.strip_suffix(']')?.to_string())
            })
            .collect(),
    )
}

/// Whether process `pid` holds the listening TCP socket on `port`; `None` if `/proc` cannot tell.
fn listener_owned_by(pid: u32, port: u16) -> Option<bool> {
    let inodes = listening_inodes(port)?;
    if inodes.is_empty() {
        return Some(false);
    }
    let own = socket_inodes(pid)?;
    Some(inodes.iter().any(|i| own.contains(i)))
}

/// Inodes of sockets in state LISTEN (0A) on `port`.
fn listening_inodes(port: u16) -> Option<Vec<String>> {
    Some(tcp_sockets_on(port)?.into_iter().filter(|s| s.state == "0A").map(|s| s.inode).collect())
}

/// A row of /proc/net/tcp{,6}, in its own notation.
struct TcpSocket {
    remote: String,
    /// `0A` listening, `01` established.
    state: String,
    inode: String,
}

/// The TCP sockets whose local port is `port`, from /proc/net/tcp and tcp6; `None` if neither
/// table can be read.
fn tcp_sockets_on(port: u16) -> Option<Vec<TcpSocket>> {
    let want = format!(":{port:04X}");
    let mut found = None;
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let Ok(text) = std::fs::read_to_string(table) else {
            continue;
        };
        let list = found.get_or_insert_with(Vec::new);
        for line in text.lines().skip(1) {
            let cols: Vec<&str> = line.split_whitespace().collect();
            if cols.len() > 9 && cols[1].ends_with(&want) {
                list.push(TcpSocket { remote: cols[2].into(), state: cols[3].into(), inode: cols[9].into() });
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_tool_names_the_fix() {
        let err = find_sumo_tool("sumo-does-not-exist").unwrap_err().to_string();
        assert!(err.contains("sumo-does-not-exist") && err.contains("apt-get install sumo"), "{err}");
    }

    #[test]
    fn leased_ports_are_distinct() {
        let leases: Vec<PortLease> = (0..32).map(|_| PortLease::acquire().unwrap()).collect();
        let ports: HashSet<u16> = leases.iter().map(|l| l.0).collect();
        assert_eq!(ports.len(), 32);
    }

    #[test]
    fn addresses_are_written_as_proc_net_tcp_does() {
        let v4: SocketAddr = "127.0.0.1:8080".parse().unwrap();
        assert_eq!(proc_net_addr(v4), "0100007F:1F90");
    }

    #[test]
    fn accepted_connections_are_seen_with_their_peer() {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = l.local_addr().unwrap().port();
        assert_eq!(accepted_peers(std::process::id(), port), Some(vec![]));
        let client = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
        let _accepted = l.accept().unwrap();
        let peers = accepted_peers(std::process::id(), port).unwrap();
        assert_eq!(peers, [proc_net_addr(client.local_addr().unwrap())]);
    }

    #[test]
    fn our_own_listener_is_recognised() {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = l.local_addr().unwrap().port();
        assert_eq!(listener_owned_by(std::process::id(), port), Some(true));
        assert_eq!(listener_owned_by(1, port), Some(false));
    }
}
