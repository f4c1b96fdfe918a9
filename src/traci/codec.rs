//! The pure TraCI codec: big-endian primitives, command framing and message framing over byte buffers.
//! No I/O happens here, so everything is testable on recorded bytes.
//!
//! Wire format (SUMO's TraCI docs, "Protocol"): a message is a 4-byte total length (itself included)
//! followed by commands; a command is `length:u8, id:u8, content` when `1 + 1 + content ≤ 255`, else the
//! extended form `0:u8, length:i32, id:u8, content` where the length counts all `1 + 4 + 1 + content` bytes.

use thiserror::Error;

/// Why bytes could not be decoded. Every length field is checked against the bytes actually present
/// before anything is allocated, so a hostile or corrupt length can neither panic nor exhaust memory.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// A field needed `needed` bytes at byte `offset`, but only `available` were left.
    #[error("truncated: needed {needed} more bytes at offset {offset}, {available} left")]
    Truncated {
        /// Where the field starts, bytes into the buffer.
        offset: usize,
        /// Bytes the field needs.
        needed: usize,
        /// Bytes that were left.
        available: usize,
    },
    /// A length or count field at byte `offset` is negative, too short or larger than the bytes left.
    #[error("invalid length {length} at offset {offset}")]
    BadLength {
        /// Where the length field starts, bytes into the buffer.
        offset: usize,
        /// The length or count it announced.
        length: i64,
    },
    /// A type tag at byte `offset` is not one of TraCI's data types.
    #[error("unknown data type 0x{tag:02x} at offset {offset}")]
    UnknownType {
        /// Where the tag is, bytes into the buffer.
        offset: usize,
        /// The unknown tag.
        tag: u8,
    },
    /// Compound values nested more than `max` levels ([`MAX_NESTING`](super::value::MAX_NESTING)).
    #[error("compound values nested deeper than {max}")]
    TooDeep {
        /// The deepest nesting accepted.
        max: usize,
    },
    /// Well-framed bytes with the wrong content: another command id or status than the reply must
    /// have, or bytes left unread.
    #[error("{0}")]
    Unexpected(String),
}

/// A bounds-checked cursor over a received buffer.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    /// Bytes read so far (the offset that errors report).
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// True when every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.remaining() == 0
    }

    /// The next `n` bytes, or `Truncated`.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::Truncated { offset: self.pos, needed: n, available: self.remaining() });
        }
        let out = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        Ok(out)
    }

    /// One unsigned byte (TraCI `ubyte`).
    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.array::<1>()?[0])
    }

    /// One signed byte (TraCI `byte`).
    pub fn i8(&mut self) -> Result<i8, DecodeError> {
        Ok(self.u8()? as i8)
    }

    /// A big-endian 32-bit integer (TraCI `int`).
    pub fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_be_bytes(self.array()?))
    }

    /// A big-endian IEEE 754 double (TraCI `double`).
    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_be_bytes(self.array()?))
    }

    /// A count of items that each occupy at least `min_item_bytes`: negative counts and counts that
    /// cannot fit in the rest of the buffer are rejected before the caller allocates for them.
    pub fn count(&mut self, min_item_bytes: usize) -> Result<usize, DecodeError> {
        let offset = self.pos;
        let n = self.i32()?;
        self.check_count(offset, i64::from(n), min_item_bytes)
    }

    fn check_count(&self, offset: usize, n: i64, min_item_bytes: usize) -> Result<usize, DecodeError> {
        let fits = usize::try_from(n).ok().filter(|&n| n.saturating_mul(min_item_bytes) <= self.remaining());
        fits.ok_or(DecodeError::BadLength { offset, length: n })
    }

    /// A string: `i32` byte length, then the bytes. SUMO sends IDs as raw bytes (UTF-8 in practice);
    /// invalid UTF-8 is replaced rather than rejected so that no reply can make decoding fail here.
    pub fn string(&mut self) -> Result<String, DecodeError> {
        let n = self.count(1)?;
        Ok(String::from_utf8_lossy(self.take(n)?).into_owned())
    }

    /// A string list: `i32` count, then that many strings.
    pub fn string_list(&mut self) -> Result<Vec<String>, DecodeError> {
        let n = self.count(4)?;
        (0..n).map(|_| self.string()).collect()
    }

    /// A polygon's point count: one byte, or `0` followed by an `i32` for more than 255 points.
    pub fn shape_len(&mut self) -> Result<usize, DecodeError> {
        let offset = self.pos;
        match self.u8()? {
            0 => self.count(16),
            n => self.check_count(offset, i64::from(n), 16),
        }
    }

    /// One framed command: its id and a reader over exactly its content.
    pub fn command(&mut self) -> Result<(u8, Reader<'a>), DecodeError> {
        let offset = self.pos;
        let (header, length) = match self.u8()? {
            0 => (6, i64::from(self.i32()?)),
            n => (2, i64::from(n)),
        };
        if length < header {
            return Err(DecodeError::BadLength { offset, length });
        }
        let content_len = self.check_count(offset, length - header + 1, 1)? - 1;
        let id = self.u8()?;
        Ok((id, Reader::new(self.take(content_len)?)))
    }
}

/// Builds outgoing bytes; the typed-value half lives in `value.rs`.
#[derive(Debug, Clone, Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    /// An empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// The bytes written, handed over.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    /// The bytes written so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf
    }

    /// Number of bytes written so far.
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// True when nothing has been written since creation or the last [`Writer::clear`].
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    /// Forgets the bytes written, keeping the allocation.
    pub fn clear(&mut self) {
        self.buf.clear();
    }

    /// Appends one unsigned byte.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// Appends one signed byte.
    pub fn i8(&mut self, v: i8) -> &mut Self {
        self.u8(v as u8)
    }

    /// Appends a big-endian 32-bit integer.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.buf.extend_from_slice(&v.to_be_bytes());
        self
    }

    /// Appends a big-endian IEEE 754 double.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.buf.extend_from_slice(&v.to_be_bytes());
        self
    }

    /// Appends raw bytes as they are.
    pub fn bytes(&mut self, v: &[u8]) -> &mut Self {
        self.buf.extend_from_slice(v);
        self
    }

    /// Lengths are `i32` on the wire; a string longer than 2 GiB cannot be sent and is a caller bug.
    pub fn string(&mut self, v: &str) -> &mut Self {
        self.len_i32(v.len()).bytes(v.as_bytes())
    }

    /// Appends a string list: `i32` count, then each string with its `i32` byte length.
    pub fn string_list<S: AsRef<str>>(&mut self, v: &[S]) -> &mut Self {
        self.len_i32(v.len());
        for s in v {
            self.string(s.as_ref());
        }
        self
    }

    pub(crate) fn len_i32(&mut self, n: usize) -> &mut Self {
        self.i32(i32::try_from(n).expect("TraCI lengths must fit in an i32"))
    }

    /// Appends one framed command (short form when it fits in a byte, extended otherwise).
    pub fn command(&mut self, id: u8, content: &[u8]) -> &mut Self {
        let short = 2 + content.len();
        if short <= 255 {
            self.u8(short as u8);
        } else {
            self.u8(0).len_i32(6 + content.len());
        }
        self.u8(id).bytes(content)
    }
}

/// Wraps framed commands into a message: 4-byte total length (itself included), then the commands.
pub fn frame_message(commands: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(commands.len() + 4);
    let total = i32::try_from(commands.len() + 4).expect("TraCI message larger than 2 GiB");
    out.extend_from_slice(&total.to_be_bytes());
    out.extend_from_slice(commands);
    out
}

/// The body length announced by a message header, checked against `max` (the connection's limit).
pub fn message_body_len(header: [u8; 4], max: usize) -> Result<usize, DecodeError> {
    let total = i32::from_be_bytes(header);
    usize::try_from(total)
        .ok()
        .and_then(|t| t.checked_sub(4))
        .filter(|&n| n <= max)
        .ok_or(DecodeError::BadLength { offset: 0, length: i64::from(total) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_and_extended_command_frames_round_trip() {
        for len in [0usize, 1, 253, 254, 300, 70_000] {
            let content: Vec<u8> = (0..len).map(|i| i as u8).collect();
            let mut w = Writer::new();
            w.command(0xa4, &content);
            let bytes = w.into_bytes();
            let expected_header = if len + 2 <= 255 { 2 } else { 6 };
            assert_eq!(bytes.len(), expected_header + len, "len {len}");
            let mut r = Reader::new(&bytes);
            let (id, mut body) = r.command().unwrap();
            assert_eq!(id, 0xa4);
            assert_eq!(body.take(len).unwrap(), &content[..]);
            assert!(r.is_empty() && body.is_empty());
        }
    }

    #[test]
    fn simulation_step_message_is_byte_exact() {
        // simulationStep(0): length 14 = 4 + [length 10, CMD_SIMSTEP 0x02, 8-byte double 0.0]
        let mut w = Writer::new();
        w.command(0x02, &0f64.to_be_bytes());
        let msg = frame_message(w.as_bytes());
        assert_eq!(msg, [0, 0, 0, 14, 10, 0x02, 0, 0, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn get_version_message_is_byte_exact() {
        let mut w = Writer::new();
        w.command(0x00, &[]);
        assert_eq!(frame_message(w.as_bytes()), [0, 0, 0, 6, 2, 0]);
    }

    #[test]
    fn truncated_input_is_an_error_not_a_panic() {
        let mut r = Reader::new(&[0, 0, 0]);
        assert!(matches!(r.i32(), Err(DecodeError::Truncated { .. })));
        let mut r = Reader::new(&[0x7f, 0xff, 0xff, 0xff, b'a']);
        assert!(matches!(r.string(), Err(DecodeError::BadLength { .. })));
        let mut r = Reader::new(&[0xff, 0xff, 0xff, 0xff]);
        assert!(matches!(r.string_list(), Err(DecodeError::BadLength { .. })));
    }

    #[test]
    fn command_length_shorter_than_its_header_is_rejected() {
        for bytes in [&[1u8, 0xa4][..], &[0, 0, 0, 0, 5, 0xa4], &[0, 0xff, 0xff, 0xff, 0xff, 1]] {
            assert!(matches!(Reader::new(bytes).command(), Err(DecodeError::BadLength { .. })), "{bytes:?}");
        }
    }

    #[test]
    fn message_length_limits() {
        assert_eq!(message_body_len([0, 0, 0, 14], 100), Ok(10));
        assert!(message_body_len([0, 0, 0, 3], 100).is_err());
        assert!(message_body_len([0xff, 0, 0, 0], 100).is_err());
        assert!(message_body_len([0, 0, 1, 0], 100).is_err());
    }
}
