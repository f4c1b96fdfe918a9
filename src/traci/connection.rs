//! Transport: one TCP connection to SUMO, message framing and a deadline on every exchange.
//! A failed exchange poisons the connection: the byte stream can no longer be trusted.

use super::codec::{frame_message, message_body_len};
use super::error::Fatal;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// Replies larger than this are refused as corrupt. A context subscription over 1000 vehicles with
/// ten variables is about 200 KB, so this leaves a wide margin while bounding what garbage can cost.
pub const DEFAULT_MAX_REPLY: usize = 64 << 20;

/// One TCP connection to SUMO: frames each batch of commands as a message, waits for the reply
/// within a deadline and refuses further exchanges once one has failed.
pub struct Connection {
    stream: TcpStream,
    timeout: Duration,
    max_reply: usize,
    broken: Option<String>,
    reply: Vec<u8>,
}

impl Connection {
    /// Wraps a connected socket (Nagle off), with `timeout` as the deadline of every exchange.
    pub fn new(stream: TcpStream, timeout: Duration) -> std::io::Result<Self> {
        // Commands are small and latency-bound: never let Nagle hold one back.
        stream.set_nodelay(true)?;
        Ok(Self { stream, timeout, max_reply: DEFAULT_MAX_REPLY, broken: None, reply: Vec::new() })
    }

    /// The deadline of each exchange (send plus complete reply).
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// Sets the deadline of each following exchange.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }

    /// True once an exchange failed or the connection was poisoned: every later exchange fails.
    pub fn is_broken(&self) -> bool {
        self.broken.is_some()
    }

    /// Sends framed commands as one message and returns the reply body (without its length header).
    pub async fn exchange(&mut self, commands: &[u8]) -> Result<&[u8], Fatal> {
        if let Some(why) = &self.broken {
            return Err(Fatal::Broken(why.clone()));
        }
        let timeout = self.timeout;
        let result = match tokio::time::timeout(timeout, self.exchange_inner(commands)).await {
            Ok(r) => r,
            Err(_) => Err(Fatal::Timeout(timeout)),
        };
        match result {
            Ok(()) => Ok(&self.reply),
            Err(e) => {
                self.broken = Some(e.to_string());
                Err(e)
            }
        }
    }

    async fn exchange_inner(&mut self, commands: &[u8]) -> Result<(), Fatal> {
        let msg = frame_message(commands);
        self.stream.write_all(&msg).await.map_err(io)?;
        let mut header = [0u8; 4];
        self.stream.read_exact(&mut header).await.map_err(io)?;
        let len = message_body_len(header, self.max_reply).map_err(Fatal::Protocol)?;
        // read_to_end grows the buffer as bytes arrive, so a lying header cannot make us allocate.
        self.reply.clear();
        let got = (&mut self.stream).take(len as u64).read_to_end(&mut self.reply).await.map_err(io)?;
        if got < len {
            return Err(Fatal::Closed(None));
        }
        Ok(())
    }

    /// Marks the connection unusable (after a protocol violation found while decoding).
    pub fn poison(&mut self, why: String) {
        self.broken.get_or_insert(why);
    }
}

fn io(e: std::io::Error) -> Fatal {
    match e.kind() {
        std::io::ErrorKind::UnexpectedEof | std::io::ErrorKind::ConnectionReset | std::io::ErrorKind::BrokenPipe => {
            Fatal::Closed(None)
        }
        _ => Fatal::Io(e, None),
    }
}
