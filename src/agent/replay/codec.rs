//! How the replay stores observations. The payload is generic: an [`ObservationCodec`] turns
//! what the environment hands over into a compact stored form and a batch of stored forms back
//! into the network's tensors. [`BitplaneCodec`] (here) stores the binary BEV bit-packed and
//! lz4-compressed; a codec that keeps a compact scene (ego pose, route id, vehicle boxes) and
//! re-renders the BEV at sample time plugs in the same way (the observation issue's renderer).

use crate::agent::batch::HostInput;
use crate::agent::{AgentError, NetInput};
use std::io::{self, Read, Write};
use tch::{Device, Kind, Tensor};

/// Stored ↔ tensors. Implementations must be deterministic: decode(encode(x)) is x exactly.
pub trait ObservationCodec: Send + Sync {
    /// What the environment hands to the replay.
    type Input: ?Sized;
    /// The compact stored form. Equality lets the replay share s′ with the next step's s.
    type Stored: PartialEq + Clone + Send + Sync;

    /// The stored form of one observation, or why it does not fit.
    fn encode(&self, obs: &Self::Input) -> Result<Self::Stored, AgentError>;
    /// One batch of observations, in `items` order.
    fn decode_batch(&self, items: &[&Self::Stored]) -> NetInput;
    /// Heap bytes held by one stored observation (for the memory figures).
    fn stored_bytes(&self, item: &Self::Stored) -> usize;
    /// Writes one stored observation as a self-delimiting record.
    fn write(&self, item: &Self::Stored, out: &mut dyn Write) -> io::Result<()>;
    /// Reads one record written by [`ObservationCodec::write`], checking its framing.
    fn read(&self, input: &mut dyn Read) -> io::Result<Self::Stored>;
}

/// Shape of the observations a [`BitplaneCodec`] stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputShape {
    /// C, BEV planes.
    pub channels: usize,
    /// H, BEV rows, px.
    pub height: usize,
    /// W, BEV columns, px.
    pub width: usize,
    /// N ≤ 64 (the mask is stored as one 64-bit word).
    pub nodes: usize,
    /// F, features per node.
    pub features: usize,
    /// Bit c set: plane c holds signed values (DenseBEV's velocity or heading planes: byte
    /// 128 ± 127 ↔ ±1, 0 outside footprints), so the BEV is stored byte-wise instead of
    /// bit-packed and handed over as float planes. 0: a binary BEV.
    pub speed_planes: u64,
}

impl InputShape {
    /// The input shape of a network: its BEV planes and node slots.
    pub fn of_net(cfg: &crate::agent::nets::QNetConfig) -> InputShape {
        let (planes, [nodes, features]) = cfg.input_shapes();
        InputShape {
            channels: planes[0] as usize,
            height: planes[1] as usize,
            width: planes[2] as usize,
            nodes: nodes as usize,
            features: features as usize,
            speed_planes: cfg.bev_spec.signed_planes(),
        }
    }

    /// C·H·W, the BEV's pixels.
    pub fn pixels(&self) -> usize {
        self.channels * self.height * self.width
    }

    /// Every plane is 0/1.
    pub fn is_binary(&self) -> bool {
        self.speed_planes == 0
    }

    /// Stored bit-packed: a binary BEV whose pixels fill whole bytes. Any other BEV (signed
    /// planes, or C·H·W not a multiple of 8, e.g. 3×50×70 at 1 m/px) is stored one byte per
    /// pixel, lz4 alone, and handed over as float planes.
    pub fn is_bit_packed(&self) -> bool {
        self.is_binary() && self.pixels() % 8 == 0
    }
}

/// A binary BEV bit-packed then lz4-compressed (the map plane is large uniform areas, the route
/// and vehicle planes mostly empty, so runs compress well); only real nodes' features kept.
#[derive(Debug, Clone, PartialEq)]
pub struct PackedInput {
    bev: Box<[u8]>,
    mask: u64,
    nodes: Box<[f32]>,
}

/// How [`BitplaneCodec::decode_batch`] hands the BEV over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BevLayout {
    /// Bit-packed `[B, C·H·W/8]` u8, unpacked by the network straight into its float input
    /// ([`crate::agent::nets::unpack_bev`]). Sampling then only decompresses: 8× fewer bytes
    /// written per batch than unpacked planes.
    #[default]
    Packed,
    /// `[B, C, H, W]` u8 planes of 0/1.
    Unpacked,
}

/// Stores binary BEVs bit-packed and lz4-compressed, and real nodes' features ([`PackedInput`]).
#[derive(Debug, Clone)]
pub struct BitplaneCodec {
    shape: InputShape,
    layout: BevLayout,
    /// Byte b → the 8 pixels it packs, as one little-endian word: unpacking is one store per byte.
    unpack: Box<[u64; 256]>,
}

impl BitplaneCodec {
    /// A codec for `shape`: 1 to 64 nodes, C ≤ 64.
    pub fn new(shape: InputShape) -> Result<BitplaneCodec, AgentError> {
        if shape.nodes == 0 || shape.nodes > 64 || shape.channels > 64 {
            return Err(AgentError::Config(format!(
                "bit-plane replay needs 1..=64 nodes and at most 64 planes, got {shape:?}"
            )));
        }
        let mut unpack = Box::new([0u64; 256]);
        for (byte, word) in unpack.iter_mut().enumerate() {
            *word = (0..8).map(|bit| (((byte >> bit) & 1) as u64) << (8 * bit)).sum();
        }
        Ok(BitplaneCodec { shape, layout: BevLayout::default(), unpack })
    }

    /// The same codec handing BEVs over in `layout`.
    pub fn with_layout(self, layout: BevLayout) -> BitplaneCodec {
        BitplaneCodec { layout, ..self }
    }

    /// The shape of the observations it stores.
    pub fn shape(&self) -> InputShape {
        self.shape
    }

    /// How it hands sampled BEVs over.
    pub fn layout(&self) -> BevLayout {
        self.layout
    }

    /// Bytes of one BEV before compression: bit-packed, or one per pixel ([`InputShape::is_bit_packed`]).
    fn packed_len(&self) -> usize {
        match self.shape.is_bit_packed() {
            true => self.shape.pixels() / 8,
            false => self.shape.pixels(),
        }
    }

    fn unpack_into(&self, packed: &[u8], out: &mut [u8]) {
        for (byte, pixels) in packed.iter().zip(out.chunks_exact_mut(8)) {
            pixels.copy_from_slice(&self.unpack[*byte as usize].to_le_bytes());
        }
    }

    fn decode_bev(&self, items: &[&PackedInput]) -> Tensor {
        let s = self.shape;
        if !s.is_bit_packed() {
            return self.decode_bytewise_bev(items);
        }
        let per_item = match self.layout {
            BevLayout::Packed => self.packed_len(),
            BevLayout::Unpacked => s.pixels(),
        };
        let dims = match self.layout {
            BevLayout::Packed => vec![items.len() as i64, self.packed_len() as i64],
            BevLayout::Unpacked => vec![items.len() as i64, s.channels as i64, s.height as i64, s.width as i64],
        };
        let bev = Tensor::empty(dims, (Kind::Uint8, Device::Cpu));
        if items.is_empty() {
            return bev; // no pointer to take
        }
        // SAFETY: `bev` is a freshly allocated, contiguous CPU u8 tensor of exactly this many
        // bytes that nothing else references; writing into it in place saves a copy per batch.
        let out = unsafe { std::slice::from_raw_parts_mut(bev.data_ptr() as *mut u8, items.len() * per_item) };
        let mut packed = vec![0u8; if self.layout == BevLayout::Unpacked { self.packed_len() } else { 0 }];
        for (item, out) in items.iter().zip(out.chunks_exact_mut(per_item)) {
            // Records come from `encode` or from `read`, which checked that they decompress.
            let target = if self.layout == BevLayout::Packed { &mut *out } else { &mut packed[..] };
            let n = lz4_flex::block::decompress_into(&item.bev, target).unwrap_or(0);
            if n != self.packed_len() {
                // Unreachable for records of this codec; a blank BEV rather than a panic.
                target.fill(0);
            }
            if self.layout == BevLayout::Unpacked {
                self.unpack_into(&packed, out);
            }
        }
        bev
    }
}

impl BitplaneCodec {
    /// `[B, C, H, W]` f32 planes of a BEV stored byte-wise: binary planes 0/1, signed ones
    /// (DenseBEV) decoded as the network's input does ([`crate::agent::batch::plane_value`]).
    fn decode_bytewise_bev(&self, items: &[&PackedInput]) -> Tensor {
        let s = self.shape;
        let plane = s.height * s.width;
        let mut bytes = vec![0u8; s.pixels()];
        let mut out = vec![0f32; items.len() * s.pixels()];
        for (item, out) in items.iter().zip(out.chunks_exact_mut(s.pixels())) {
            // Records come from `encode` or from `read`, which checked that they decompress.
            if lz4_flex::block::decompress_into(&item.bev, &mut bytes).ok() != Some(bytes.len()) {
                bytes.fill(0);
            }
            for (c, (src, dst)) in bytes.chunks_exact(plane).zip(out.chunks_exact_mut(plane)).enumerate() {
                let signed = s.speed_planes >> c & 1 == 1;
                dst.iter_mut().zip(src).for_each(|(d, &b)| *d = crate::agent::batch::plane_value(b, signed));
            }
        }
        let dims = [items.len() as i64, s.channels as i64, s.height as i64, s.width as i64];
        Tensor::from_slice(&out).view(dims)
    }
}

impl ObservationCodec for BitplaneCodec {
    type Input = HostInput;
    type Stored = PackedInput;

    fn encode(&self, obs: &HostInput) -> Result<PackedInput, AgentError> {
        let s = self.shape;
        if obs.bev.len() != s.pixels() || obs.nodes.len() != s.nodes * s.features || obs.mask.len() != s.nodes {
            return Err(AgentError::Shape(format!(
                "host observation has {} pixels, {} node values, {} mask flags; the replay stores {s:?}",
                obs.bev.len(),
                obs.nodes.len(),
                obs.mask.len()
            )));
        }
        if s.is_binary() && obs.bev.iter().any(|&p| p > 1) {
            return Err(AgentError::Shape("the bit-plane replay stores binary BEVs (pixels 0 or 1)".into()));
        }
        let packed = match s.is_bit_packed() {
            true => {
                let mut packed = vec![0u8; self.packed_len()];
                for (byte, pixels) in packed.iter_mut().zip(obs.bev.chunks_exact(8)) {
                    *byte = pixels.iter().enumerate().fold(0u8, |b, (bit, &p)| b | (p << bit));
                }
                packed
            }
            // Velocity planes are mostly 0 outside footprints, binary ones long runs: lz4 alone keeps them small.
            false => obs.bev.clone(),
        };
        let mask = obs.mask.iter().enumerate().fold(0u64, |m, (i, &real)| m | ((real as u64) << i));
        let nodes = obs.nodes.chunks_exact(s.features).zip(&obs.mask).filter(|(_, &real)| real).flat_map(|(f, _)| f);
        Ok(PackedInput {
            bev: lz4_flex::block::compress(&packed).into_boxed_slice(),
            mask,
            nodes: nodes.copied().collect(),
        })
    }

    fn decode_batch(&self, items: &[&PackedInput]) -> NetInput {
        let (n, f) = (self.shape.nodes, self.shape.features);
        let mut nodes = vec![0f32; items.len() * n * f];
        let mut mask = vec![false; items.len() * n];
        for (b, item) in items.iter().enumerate() {
            let mut real = item.nodes.chunks_exact(f);
            for k in (0..n).filter(|k| item.mask >> k & 1 == 1) {
                mask[b * n + k] = true;
                nodes[(b * n + k) * f..][..f].copy_from_slice(real.next().expect("one feature row per real node"));
            }
        }
        let b = items.len() as i64;
        NetInput {
            bev: self.decode_bev(items),
            nodes: Tensor::from_slice(&nodes).view([b, n as i64, f as i64]),
            mask: Tensor::from_slice(&mask).view([b, n as i64]),
        }
    }

    fn stored_bytes(&self, item: &PackedInput) -> usize {
        item.bev.len() + item.nodes.len() * 4 + std::mem::size_of::<PackedInput>()
    }

    fn write(&self, item: &PackedInput, out: &mut dyn Write) -> io::Result<()> {
        out.write_all(&(item.bev.len() as u32).to_le_bytes())?;
        out.write_all(&item.bev)?;
        out.write_all(&item.mask.to_le_bytes())?;
        out.write_all(&(item.nodes.len() as u32).to_le_bytes())?;
        item.nodes.iter().try_for_each(|v| out.write_all(&v.to_le_bytes()))
    }

    fn read(&self, input: &mut dyn Read) -> io::Result<PackedInput> {
        let bev_len = read_u32(input)? as usize;
        if bev_len > lz4_flex::block::get_maximum_output_size(self.packed_len()) {
            return Err(io::Error::new(io::ErrorKind::InvalidData, format!("BEV record of {bev_len} bytes")));
        }
        let mut bev = vec![0u8; bev_len];
        input.read_exact(&mut bev)?;
        let mut word = [0u8; 8];
        input.read_exact(&mut word)?;
        let mask = u64::from_le_bytes(word);
        let count = read_u32(input)? as usize;
        if count != mask.count_ones() as usize * self.shape.features {
            return Err(io::Error::new(io::ErrorKind::InvalidData, "node features do not match the node mask"));
        }
        let mut raw = vec![0u8; count * 4];
        input.read_exact(&mut raw)?;
        let nodes = raw.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let mut check = vec![0u8; self.packed_len()];
        if lz4_flex::block::decompress_into(&bev, &mut check).ok() != Some(check.len()) {
            return Err(io::Error::new(io::ErrorKind::InvalidData, "BEV record does not decompress"));
        }
        Ok(PackedInput { bev: bev.into_boxed_slice(), mask, nodes })
    }
}

pub(crate) fn read_u32(input: &mut dyn Read) -> io::Result<u32> {
    let mut b = [0u8; 4];
    input.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape() -> InputShape {
        InputShape { channels: 3, height: 8, width: 16, nodes: 5, features: 3, speed_planes: 0 }
    }

    fn sample(seed: u8) -> HostInput {
        let s = shape();
        HostInput {
            bev: (0..s.pixels()).map(|i| ((i * 7 + seed as usize) % 5 == 0) as u8).collect(),
            nodes: (0..s.nodes * s.features).map(|i| i as f32 * 0.5 + seed as f32).collect(),
            mask: vec![true, false, true, true, false],
        }
    }

    #[test]
    fn packed_and_unpacked_batches_hold_the_same_pixels() {
        let codec = BitplaneCodec::new(shape()).unwrap();
        assert_eq!(codec.layout(), BevLayout::Packed);
        let stored = [codec.encode(&sample(4)).unwrap(), codec.encode(&sample(5)).unwrap()];
        let packed = codec.decode_batch(&[&stored[0], &stored[1]]).bev;
        assert_eq!(packed.size(), [2, (shape().pixels() / 8) as i64]);
        let unpacked = codec.clone().with_layout(BevLayout::Unpacked).decode_batch(&[&stored[0], &stored[1]]).bev;
        let s = shape();
        let planes = [s.channels as i64, s.height as i64, s.width as i64];
        let from_packed = crate::agent::nets::unpack_bev(&packed, planes, Kind::Float).unwrap();
        assert!(from_packed.equal(&unpacked.to_kind(Kind::Float)));
        assert!(crate::agent::nets::pack_bev(&unpacked).unwrap().equal(&packed));
    }

    /// DenseBEV's velocity planes: stored byte-wise, handed over as the float planes
    /// `NetInput::from_env` makes of the same bytes; records round-trip through write/read.
    #[test]
    fn signed_planes_are_stored_bytewise_and_decode_to_the_networks_floats() {
        let s = InputShape { speed_planes: 0b100, ..shape() };
        let codec = BitplaneCodec::new(s).unwrap();
        let plane = s.height * s.width;
        let mut host = sample(3);
        for (i, p) in host.bev[2 * plane..].iter_mut().enumerate() {
            *p = [0u8, 1, 128, 255, 200][i % 5];
        }
        let stored = codec.encode(&host).unwrap();
        let mut bytes = Vec::new();
        codec.write(&stored, &mut bytes).unwrap();
        let read = codec.read(&mut bytes.as_slice()).unwrap();
        assert_eq!(read, stored);
        let bev = codec.decode_batch(&[&read]).bev;
        assert_eq!((bev.size(), bev.kind()), (vec![1, 3, s.height as i64, s.width as i64], Kind::Float));
        let got = Vec::<f32>::try_from(bev.flatten(0, -1)).unwrap();
        for (i, (&g, &b)) in got.iter().zip(&host.bev).enumerate() {
            let want = crate::agent::batch::plane_value(b, i >= 2 * plane);
            assert_eq!(g, want, "pixel {i} (byte {b})");
        }
        assert_eq!(got[2 * plane + 3], 1.0, "255 is +1");
        assert_eq!(got[2 * plane + 1], -1.0, "1 is −1");
        // A binary plane with a byte above 1 is still refused, named.
        let mut bad = host.clone();
        bad.bev[0] = 7;
        let err = BitplaneCodec::new(shape()).unwrap().encode(&bad).unwrap_err().to_string();
        assert!(err.contains("0 or 1"), "{err}");
    }

    /// What broke: a 1 m/px BEV (3×50×70, C·H·W not a multiple of 8) was refused by the replay
    /// though every other part takes it. It is now stored byte-wise and decodes to its pixels.
    #[test]
    fn a_bev_whose_pixels_do_not_fill_whole_bytes_is_stored_bytewise_not_refused() {
        let s = InputShape { height: 5, width: 7, ..shape() };
        assert!(s.is_binary() && !s.is_bit_packed(), "105 pixels");
        let codec = BitplaneCodec::new(s).unwrap();
        let host = HostInput {
            bev: (0..s.pixels()).map(|i| (i % 3 == 0) as u8).collect(),
            nodes: (0..s.nodes * s.features).map(|i| i as f32).collect(),
            mask: vec![true, true, false, false, true],
        };
        let stored = codec.encode(&host).unwrap();
        let mut bytes = Vec::new();
        codec.write(&stored, &mut bytes).unwrap();
        let read = codec.read(&mut bytes.as_slice()).unwrap();
        assert_eq!(read, stored);
        let bev = codec.decode_batch(&[&read, &stored]).bev;
        assert_eq!((bev.size(), bev.kind()), (vec![2, 3, 5, 7], Kind::Float));
        let got = Vec::<f32>::try_from(bev.get(1).flatten(0, -1)).unwrap();
        assert_eq!(got, host.bev.iter().map(|&p| p as f32).collect::<Vec<_>>());
        let bad = HostInput { bev: vec![2; s.pixels()], ..host };
        assert!(codec.encode(&bad).unwrap_err().to_string().contains("0 or 1"));
    }

    #[test]
    fn decode_inverts_encode() {
        let codec = BitplaneCodec::new(shape()).unwrap().with_layout(BevLayout::Unpacked);
        let (a, b) = (sample(1), sample(2));
        let stored = [codec.encode(&a).unwrap(), codec.encode(&b).unwrap()];
        let obs = codec.decode_batch(&[&stored[0], &stored[1]]);
        for (i, host) in [a, b].iter().enumerate() {
            let mut bev = vec![0u8; shape().pixels()];
            let len = bev.len();
            obs.bev.get(i as i64).flatten(0, -1).copy_data(&mut bev, len);
            assert_eq!(bev, host.bev);
            let mask: Vec<bool> = Vec::<bool>::try_from(obs.mask.get(i as i64)).unwrap();
            assert_eq!(mask, host.mask);
            let nodes = Vec::<f32>::try_from(obs.nodes.get(i as i64).flatten(0, -1)).unwrap();
            for (k, real) in host.mask.iter().enumerate() {
                let want: &[f32] = if *real { &host.nodes[k * 3..k * 3 + 3] } else { &[0.0; 3] };
                assert_eq!(&nodes[k * 3..k * 3 + 3], want, "node {k}");
            }
        }
    }

    /// What broke: this test flipped two payload bytes and accepted any outcome, though a
    /// flipped byte of an lz4 block often decodes silently into another BEV. Records carry no
    /// checksum of their own; the replay file checksums each slot (`persist`,
    /// `a_flipped_byte_anywhere_in_a_saved_replay_is_refused`). Here: the framing is checked.
    #[test]
    fn records_round_trip_and_bad_framing_is_rejected() {
        let codec = BitplaneCodec::new(shape()).unwrap();
        let stored = codec.encode(&sample(3)).unwrap();
        let mut bytes = Vec::new();
        codec.write(&stored, &mut bytes).unwrap();
        assert_eq!(codec.read(&mut bytes.as_slice()).unwrap(), stored);
        let mut long = bytes.clone();
        long[..4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(codec.read(&mut long.as_slice()).unwrap_err().to_string().contains("BEV record of"));
        let bev_len = u32::from_le_bytes(bytes[..4].try_into().unwrap()) as usize;
        let mut mask = bytes.clone();
        mask[4 + bev_len] ^= 0x01;
        assert!(codec.read(&mut mask.as_slice()).unwrap_err().to_string().contains("node mask"));
        assert!(codec.read(&mut &bytes[..bytes.len() - 1]).is_err(), "a truncated record");
        assert!(codec.encode(&HostInput { bev: vec![2; shape().pixels()], ..sample(0) }).is_err());
    }
}
