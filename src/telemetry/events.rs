//! A TensorBoard event-file writer, so a training run can be watched with `tensorboard --logdir`
//! without linking TensorFlow or a protobuf library: the three messages we need are encoded by
//! hand, each inside TensorFlow's TFRecord framing.
//!
//! ```text
//! Event   { double wall_time = 1; int64 step = 2;
//!           oneof { string file_version = 3; Summary summary = 5; SessionLog session_log = 7; } }
//! SessionLog { SessionStatus status = 1; }   (START = 1)
//! Summary { repeated Value value = 1; }
//! Value   { string tag = 1; float simple_value = 2; }
//! record  = u64 LE length, u32 LE masked CRC32C(length bytes), data, u32 LE masked CRC32C(data)
//! ```

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Protobuf wire types used here.
const VARINT: u64 = 0;
const FIXED64: u64 = 1;
const LEN: u64 = 2;
const FIXED32: u64 = 5;

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_key(out: &mut Vec<u8>, field: u64, wire: u64) {
    put_varint(out, (field << 3) | wire);
}

fn put_bytes(out: &mut Vec<u8>, field: u64, bytes: &[u8]) {
    put_key(out, field, LEN);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// What an event carries besides its time and step.
enum Payload<'a> {
    FileVersion(&'a str),
    Scalar {
        tag: &'a str,
        value: f32,
    },
    /// A (re)started session: TensorBoard drops the points at or after its step that earlier
    /// files hold (what a crashed run logged after its last checkpoint).
    SessionStart,
}

/// One `Event` message. A zero step is left out, as proto3 leaves out default values.
fn encode_event(wall_time: f64, step: i64, payload: Payload) -> Vec<u8> {
    let mut out = Vec::with_capacity(32);
    put_key(&mut out, 1, FIXED64);
    out.extend_from_slice(&wall_time.to_le_bytes());
    if step != 0 {
        // int64 is a plain varint of the two's complement: negative steps take ten bytes.
        put_key(&mut out, 2, VARINT);
        put_varint(&mut out, step as u64);
    }
    match payload {
        Payload::FileVersion(version) => put_bytes(&mut out, 3, version.as_bytes()),
        Payload::Scalar { tag, value } => {
            let mut v = Vec::with_capacity(tag.len() + 8);
            put_bytes(&mut v, 1, tag.as_bytes());
            put_key(&mut v, 2, FIXED32);
            v.extend_from_slice(&value.to_le_bytes());
            let mut summary = Vec::with_capacity(v.len() + 2);
            put_bytes(&mut summary, 1, &v);
            put_bytes(&mut out, 5, &summary);
        }
        Payload::SessionStart => {
            let mut log = Vec::with_capacity(2);
            put_key(&mut log, 1, VARINT);
            put_varint(&mut log, 1);
            put_bytes(&mut out, 7, &log);
        }
    }
    out
}

/// TFRecord's masked CRC32C, `((crc >> 15) | (crc << 17)) + 0xa282ead8`: a CRC of data that itself
/// holds CRCs is a weak check, so it is rotated and offset.
fn masked_crc(bytes: &[u8]) -> u32 {
    crc32c::crc32c(bytes).rotate_right(15).wrapping_add(0xa282_ead8)
}

/// `data` in TFRecord framing.
fn frame(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its whole length; gethostname writes at most that many bytes.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr() as *mut libc::c_char, buf.len()) };
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let name = String::from_utf8_lossy(&buf[..end]).replace(['/', '\\'], "_");
    if rc != 0 || name.is_empty() {
        "localhost".into()
    } else {
        name
    }
}

/// Appends scalar events to one `events.out.tfevents.*` file.
pub struct EventWriter {
    out: BufWriter<File>,
    path: PathBuf,
}

impl EventWriter {
    /// Creates `dir/events.out.tfevents.<unix secs>.<hostname>.<pid>` (with `.1`, `.2`, … added if a
    /// writer of this process already made that name this second, so nothing is overwritten) and
    /// writes the `brain.Event:2` header event TensorBoard expects first.
    pub fn create(dir: &Path) -> io::Result<EventWriter> {
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        let base = format!("events.out.tfevents.{}.{}.{}", now.as_secs(), hostname(), std::process::id());
        let mut n = 0;
        let (file, path) = loop {
            let name = if n == 0 { base.clone() } else { format!("{base}.{n}") };
            let path = dir.join(name);
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(file) => break (file, path),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && n < 1000 => n += 1,
                Err(e) => return Err(io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display()))),
            }
        };
        let mut writer = EventWriter { out: BufWriter::new(file), path };
        writer.write_event(&encode_event(now.as_secs_f64(), 0, Payload::FileVersion("brain.Event:2")))?;
        writer.flush()?;
        Ok(writer)
    }

    /// The event file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Buffers one scalar; it reaches the file at the next [`EventWriter::flush`].
    pub fn scalar(&mut self, tag: &str, step: i64, value: f32, wall_time: f64) -> io::Result<()> {
        self.write_event(&encode_event(wall_time, step, Payload::Scalar { tag, value }))
    }

    /// Marks a resumed run starting at `step`: TensorBoard then shows what this file logs from
    /// `step` on instead of what earlier files logged there.
    pub fn session_start(&mut self, step: i64, wall_time: f64) -> io::Result<()> {
        self.write_event(&encode_event(wall_time, step, Payload::SessionStart))
    }

    /// Hands everything buffered to the OS, so TensorBoard sees it while training runs.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    fn write_event(&mut self, event: &[u8]) -> io::Result<()> {
        // One write_all per record: BufWriter then only ever hands whole records to the file.
        self.out.write_all(&frame(event))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads TFRecord framing back, checking both CRCs.
    fn read_records(mut bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut records = Vec::new();
        while !bytes.is_empty() {
            assert!(bytes.len() >= 16, "truncated record header");
            let (len_bytes, rest) = bytes.split_at(8);
            let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
            assert_eq!(u32::from_le_bytes(rest[..4].try_into().unwrap()), masked_crc(len_bytes), "length crc");
            let data = &rest[4..4 + len];
            let crc = u32::from_le_bytes(rest[4 + len..8 + len].try_into().unwrap());
            assert_eq!(crc, masked_crc(data), "data crc");
            records.push(data.to_vec());
            bytes = &rest[8 + len..];
        }
        records
    }

    #[test]
    fn crc32c_check_value() {
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn framing_round_trips() {
        let a = b"hello".to_vec();
        let b: Vec<u8> = (0..=255).collect();
        let mut bytes = frame(&a);
        bytes.extend(frame(&b));
        bytes.extend(frame(&[]));
        assert_eq!(read_records(&bytes), vec![a, b, vec![]]);
    }

    #[test]
    fn scalar_event_matches_hand_encoding() {
        let got = encode_event(2.0, 5, Payload::Scalar { tag: "loss", value: 1.5 });
        #[rustfmt::skip]
        let want: &[u8] = &[
            0x09, 0, 0, 0, 0, 0, 0, 0, 0x40,          // wall_time = 2.0 (field 1, fixed64)
            0x10, 0x05,                               // step = 5 (field 2, varint)
            0x2a, 0x0d,                               // summary (field 5), 13 bytes
            0x0a, 0x0b,                               //   value (field 1), 11 bytes
            0x0a, 0x04, b'l', b'o', b's', b's',       //     tag = "loss"
            0x15, 0x00, 0x00, 0xc0, 0x3f,             //     simple_value = 1.5f (field 2, fixed32)
        ];
        assert_eq!(got, want);
    }

    #[test]
    fn header_event_and_negative_step() {
        let got = encode_event(0.0, 0, Payload::FileVersion("brain.Event:2"));
        let mut want = vec![0x09, 0, 0, 0, 0, 0, 0, 0, 0, 0x1a, 13];
        want.extend_from_slice(b"brain.Event:2");
        assert_eq!(got, want);
        let neg = encode_event(0.0, -1, Payload::FileVersion(""));
        assert_eq!(&neg[9..], &[0x10, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01, 0x1a, 0x00]);
    }

    #[test]
    fn writer_writes_header_then_scalars() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventWriter::create(dir.path()).unwrap();
        let second = EventWriter::create(dir.path()).unwrap();
        assert_ne!(w.path(), second.path(), "a second writer must not overwrite the first");
        w.scalar("train/loss", 7, 0.25, 123.5).unwrap();
        w.flush().unwrap();
        let name = w.path().file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with("events.out.tfevents."), "{name}");
        let records = read_records(&std::fs::read(w.path()).unwrap());
        assert_eq!(records.len(), 2);
        assert!(records[0].ends_with(b"brain.Event:2"));
        assert_eq!(records[1], encode_event(123.5, 7, Payload::Scalar { tag: "train/loss", value: 0.25 }));
    }
}
