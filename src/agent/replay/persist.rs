//! Saving and loading the replay memory for resume. Layout (little-endian): magic, version, the
//! config as JSON, counters, the largest priority and their CRC-32C, then per slot its push number, action,
//! reward, done flag and bootstrap steps, priority, s (codec record) and s′ (codec record or a slot
//! reference) followed by the CRC-32C of those bytes, then the per-stream last slots and their CRC-32C. Written
//! atomically and durably ([`crate::atomic`]). The checksum is why a flipped bit is an error: a
//! compressed BEV with a flipped byte often still decompresses, into a different picture.

use super::codec::read_u32;
use super::{Next, ObservationCodec, PrioritizedReplay, ReplayConfig, Slot};
use crate::agent::AgentError;
use std::collections::HashMap;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::Path;

const MAGIC: &[u8; 8] = b"DQGATRPL";
/// 3: each slot ends with its CRC-32C. 2 (read too): the done byte also holds the transition's
/// bootstrap steps (bits 1–7). 1 (read too): done only.
const VERSION: u32 = 3;

/// Passes bytes through to `inner` and keeps their CRC-32C, so a slot is checked as it is parsed.
struct Summing<'a, T: ?Sized> {
    inner: &'a mut T,
    crc: u32,
}

impl<'a, T: ?Sized> Summing<'a, T> {
    fn new(inner: &'a mut T) -> Self {
        Summing { inner, crc: 0 }
    }
}

impl<T: Read + ?Sized> Read for Summing<'_, T> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.crc = crc32c::crc32c_append(self.crc, &buf[..n]);
        Ok(n)
    }
}

impl<T: Write + ?Sized> Write for Summing<'_, T> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.crc = crc32c::crc32c_append(self.crc, &buf[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

fn u64_of(input: &mut dyn Read) -> io::Result<u64> {
    let mut b = [0u8; 8];
    input.read_exact(&mut b)?;
    Ok(u64::from_le_bytes(b))
}

fn f64_of(input: &mut dyn Read) -> io::Result<f64> {
    Ok(f64::from_bits(u64_of(input)?))
}

fn invalid(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.into())
}

impl<C: ObservationCodec> PrioritizedReplay<C> {
    /// Writes the whole replay (slots, priorities, counters) to `path`, atomically and durably.
    pub fn save(&self, path: &Path) -> Result<(), AgentError> {
        crate::atomic::write_with(path, |file| {
            let mut out = BufWriter::new(file);
            self.write_to(&mut out)?;
            out.flush()
        })
        .map_err(|e| AgentError::io(format!("cannot write replay {}", path.display()), e))
    }

    fn write_to(&self, out: &mut dyn Write) -> io::Result<()> {
        let mut summed = Summing::new(&mut *out);
        self.write_header(&mut summed)?;
        let crc = summed.crc;
        out.write_all(&crc.to_le_bytes())?;
        for i in 0..self.slots.len() {
            let mut summed = Summing::new(&mut *out);
            self.write_slot(i, &mut summed)?;
            let crc = summed.crc;
            out.write_all(&crc.to_le_bytes())?;
        }
        let mut summed = Summing::new(&mut *out);
        self.write_streams(&mut summed)?;
        let crc = summed.crc;
        out.write_all(&crc.to_le_bytes())?;
        out.write_all(MAGIC)
    }

    fn write_header(&self, out: &mut dyn Write) -> io::Result<()> {
        out.write_all(MAGIC)?;
        out.write_all(&VERSION.to_le_bytes())?;
        let cfg = serde_json::to_vec(&self.cfg).map_err(io::Error::other)?;
        out.write_all(&(cfg.len() as u32).to_le_bytes())?;
        out.write_all(&cfg)?;
        for v in [self.pushes, self.samples, self.slots.len() as u64] {
            out.write_all(&v.to_le_bytes())?;
        }
        out.write_all(&self.max_priority.to_bits().to_le_bytes())
    }

    fn write_streams(&self, out: &mut dyn Write) -> io::Result<()> {
        out.write_all(&(self.last_of_stream.len() as u64).to_le_bytes())?;
        let mut streams: Vec<_> = self.last_of_stream.iter().collect();
        streams.sort();
        for (stream, (slot, push)) in streams {
            out.write_all(&stream.to_le_bytes())?;
            out.write_all(&(*slot as u64).to_le_bytes())?;
            out.write_all(&push.to_le_bytes())?;
        }
        Ok(())
    }

    fn write_slot(&self, i: usize, out: &mut dyn Write) -> io::Result<()> {
        let s = &self.slots[i];
        out.write_all(&s.push.to_le_bytes())?;
        out.write_all(&s.action.to_le_bytes())?;
        out.write_all(&s.reward.to_le_bytes())?;
        out.write_all(&[s.done as u8 | (s.steps << 1)])?;
        out.write_all(&self.tree.get(i).to_bits().to_le_bytes())?;
        self.codec.write(&s.obs, out)?;
        match &s.next {
            Next::Own(n) => {
                out.write_all(&[0])?;
                self.codec.write(n, out)?;
            }
            Next::InSlot { slot, push } => {
                out.write_all(&[1])?;
                out.write_all(&(*slot as u64).to_le_bytes())?;
                out.write_all(&push.to_le_bytes())?;
            }
        }
        Ok(())
    }

    /// Loads a replay saved by [`save`](Self::save), with `codec` for its observations.
    pub fn load(path: &Path, codec: C) -> Result<Self, AgentError> {
        let corrupt = |reason: String| AgentError::CorruptReplay { path: path.display().to_string(), reason };
        let file = std::fs::File::open(path)
            .map_err(|e| AgentError::io(format!("cannot open replay {}", path.display()), e))?;
        let mut input = BufReader::new(file);
        let header = read_checked_header(&mut input).map_err(|e| corrupt(e.to_string()))?;
        let mut replay = PrioritizedReplay::new(header.cfg.clone(), codec).map_err(|e| corrupt(e.to_string()))?;
        replay.read_body(&mut input, &header).map_err(|e| corrupt(e.to_string()))?;
        Ok(replay)
    }

    fn read_body(&mut self, input: &mut dyn Read, header: &Header) -> io::Result<()> {
        let (version, [pushes, samples, len]) = (header.version, header.counters);
        if len as usize > self.cfg.capacity || len > pushes {
            return Err(invalid(format!("{len} slots for capacity {} after {pushes} pushes", self.cfg.capacity)));
        }
        (self.pushes, self.samples) = (pushes, samples);
        self.max_priority = header.max_priority;
        for i in 0..len as usize {
            let mut summed = Summing::new(&mut *input);
            let (slot, priority) = self.read_slot(&mut summed, i, len)?;
            let crc = summed.crc;
            if version >= 3 && read_u32(input)? != crc {
                return Err(invalid(format!("slot {i} fails its checksum (a changed or damaged file)")));
            }
            self.slots.push(slot);
            self.tree.set(i, priority);
        }
        let mut summed = Summing::new(&mut *input);
        self.last_of_stream = read_streams(&mut summed)?;
        let crc = summed.crc;
        if version >= 3 && read_u32(input)? != crc {
            return Err(invalid("the stream table fails its checksum (a changed or damaged file)"));
        }
        let mut end = [0u8; 8];
        input.read_exact(&mut end)?;
        (&end == MAGIC).then_some(()).ok_or_else(|| invalid("trailer missing: the file is truncated or corrupt"))
    }

    /// Slot `i` of `len` and its priority.
    fn read_slot(&self, input: &mut dyn Read, i: usize, len: u64) -> io::Result<(Slot<C::Stored>, f64)> {
        let (push, action) = (u64_of(input)?, u64_of(input)? as i64);
        let mut b = [0u8; 5];
        input.read_exact(&mut b)?;
        let reward = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let priority = f64_of(input)?;
        if !(priority.is_finite() && priority >= 0.0) {
            return Err(invalid(format!("slot {i} has priority {priority}")));
        }
        let obs = self.codec.read(input)?;
        let next = self.read_next(input, len)?;
        let (done, steps) = (b[4] & 1 != 0, (b[4] >> 1).max(1));
        Ok((Slot { obs, next, action, reward, done, steps, push }, priority))
    }

    fn read_next(&self, input: &mut dyn Read, len: u64) -> io::Result<Next<C::Stored>> {
        let mut tag = [0u8; 1];
        input.read_exact(&mut tag)?;
        match tag[0] {
            0 => Ok(Next::Own(self.codec.read(input)?)),
            1 => {
                let (slot, push) = (u64_of(input)?, u64_of(input)?);
                if slot >= len {
                    return Err(invalid(format!("s′ reference to slot {slot} of {len}")));
                }
                Ok(Next::InSlot { slot: slot as usize, push })
            }
            t => Err(invalid(format!("unknown s′ tag {t}"))),
        }
    }
}

/// What precedes the slots.
struct Header {
    version: u32,
    cfg: ReplayConfig,
    /// Pushes, samples, slots.
    counters: [u64; 3],
    max_priority: f64,
}

/// The header, and from version 3 on its checksum.
fn read_checked_header(input: &mut dyn Read) -> io::Result<Header> {
    let mut summed = Summing::new(&mut *input);
    let header = read_header(&mut summed)?;
    let crc = summed.crc;
    if header.version >= 3 && read_u32(input)? != crc {
        return Err(invalid("the header fails its checksum (a changed or damaged file)"));
    }
    Ok(header)
}

fn read_header(input: &mut dyn Read) -> io::Result<Header> {
    let mut magic = [0u8; 8];
    input.read_exact(&mut magic)?;
    if &magic != MAGIC {
        return Err(invalid("not a dqgat replay file"));
    }
    let version = read_u32(input)?;
    if !(1..=VERSION).contains(&version) {
        return Err(invalid(format!("replay format version {version}, this build reads {VERSION}")));
    }
    let cfg_len = read_u32(input)? as usize;
    if cfg_len > 1 << 20 {
        return Err(invalid("config record too large"));
    }
    let mut cfg = vec![0u8; cfg_len];
    input.read_exact(&mut cfg)?;
    let cfg: ReplayConfig = serde_json::from_slice(&cfg).map_err(|e| invalid(format!("config: {e}")))?;
    let counters = [u64_of(input)?, u64_of(input)?, u64_of(input)?];
    Ok(Header { version, cfg, counters, max_priority: f64_of(input)? })
}

fn read_streams(input: &mut dyn Read) -> io::Result<HashMap<u32, (usize, u64)>> {
    let count = u64_of(input)?;
    if count > 1 << 20 {
        return Err(invalid("stream table too large"));
    }
    (0..count).map(|_| Ok((read_u32(input)?, (u64_of(input)? as usize, u64_of(input)?)))).collect()
}
