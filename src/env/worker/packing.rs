//! Observations on the wire: the BEV's planes are 0/1 bytes, so they travel as bits, eight pixels a
//! byte, before lz4 sees them (lz4 alone on the bytes costs more than a SUMO step). A BEV with any
//! other byte (a speed-coded layer) travels as bytes.

use crate::obs::{Bev, Observation, Scene, VehicleGraph};
use serde::{Deserialize, Serialize};

/// An [`Observation`] on the wire, its BEV packed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireObservation {
    /// The vehicles it was built from.
    pub scene: Scene,
    /// The bird's-eye view, as bits when it is binary.
    pub bev: WireBev,
    /// The vehicle graph.
    pub graph: VehicleGraph,
}

/// A [`Bev`] on the wire: a binary BEV as bits, eight pixels a byte; any other as bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireBev {
    /// Number of channels.
    pub channels: u32,
    /// Rows per channel.
    pub height: u32,
    /// Columns per row.
    pub width: u32,
    /// `data` holds one bit per pixel (least significant first) rather than one byte.
    pub bits: bool,
    /// The pixels, `channels × height × width` of them, as bits or as bytes (see `bits`).
    pub data: serde_bytes::ByteBuf,
}

impl From<Observation> for WireObservation {
    fn from(o: Observation) -> Self {
        WireObservation { scene: o.scene, bev: WireBev::from(o.bev), graph: o.graph }
    }
}

impl WireObservation {
    /// The observation, or why the BEV's size does not add up.
    pub fn into_observation(self) -> Result<Observation, String> {
        Ok(Observation { scene: self.scene, bev: self.bev.into_bev()?, graph: self.graph })
    }
}

impl From<Bev> for WireBev {
    fn from(b: Bev) -> Self {
        let (channels, height, width) = (b.channels as u32, b.height as u32, b.width as u32);
        match pack(&b.data) {
            Some(packed) => WireBev { channels, height, width, bits: true, data: packed.into() },
            None => WireBev { channels, height, width, bits: false, data: b.data.into() },
        }
    }
}

impl WireBev {
    fn into_bev(self) -> Result<Bev, String> {
        let (channels, height, width) = (self.channels as usize, self.height as usize, self.width as usize);
        let pixels = channels.checked_mul(height).and_then(|n| n.checked_mul(width));
        let want = pixels.map(|n| if self.bits { n.div_ceil(8) } else { n });
        if want != Some(self.data.len()) {
            return Err(format!(
                "a {channels}×{height}×{width} BEV with {} bytes of {}",
                self.data.len(),
                if self.bits { "bits" } else { "pixels" }
            ));
        }
        let pixels = pixels.unwrap_or(0);
        let data = if self.bits { unpack(&self.data, pixels) } else { self.data.into_vec() };
        Ok(Bev { channels, height, width, data })
    }
}

/// Eight 0/1 bytes a byte, least significant first; None if a byte is neither 0 nor 1.
fn pack(bytes: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(bytes.len().div_ceil(8));
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let word = u64::from_le_bytes(c.try_into().ok()?);
        if word & !0x0101_0101_0101_0101 != 0 {
            return None;
        }
        // Gathers bit 0 of each byte into the top byte: byte i's bit lands at 56 + i.
        out.push((word.wrapping_mul(0x0102_0408_1020_4080) >> 56) as u8);
    }
    let rest = chunks.remainder();
    if rest.iter().any(|&v| v > 1) {
        return None;
    }
    if !rest.is_empty() {
        out.push(rest.iter().enumerate().fold(0u8, |b, (i, &v)| b | (v << i)));
    }
    Some(out)
}

/// Byte `b` spread over eight 0/1 bytes, bit i to byte i.
const SPREAD: [[u8; 8]; 256] = {
    let mut table = [[0u8; 8]; 256];
    let mut b = 0;
    while b < 256 {
        let mut i = 0;
        while i < 8 {
            table[b][i] = ((b >> i) & 1) as u8;
            i += 1;
        }
        b += 1;
    }
    table
};

fn unpack(bits: &[u8], pixels: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(bits.len() * 8);
    for &b in bits {
        out.extend_from_slice(&SPREAD[b as usize]);
    }
    out.truncate(pixels);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn binary_planes_pack_to_bits_and_back(bits in proptest::collection::vec(0u8..=1, 0..300)) {
            let packed = pack(&bits).expect("0/1 bytes pack");
            prop_assert_eq!(packed.len(), bits.len().div_ceil(8));
            prop_assert_eq!(unpack(&packed, bits.len()), bits);
        }

        #[test]
        fn other_bytes_travel_unpacked(mut bytes in proptest::collection::vec(0u8..=1, 1..300), at in 0usize..300, v in 2u8..) {
            let i = at % bytes.len();
            bytes[i] = v;
            prop_assert!(pack(&bytes).is_none());
            let bev = Bev { channels: 1, height: 1, width: bytes.len(), data: bytes.clone() };
            let wire = WireBev::from(bev.clone());
            prop_assert!(!wire.bits);
            prop_assert_eq!(wire.into_bev().unwrap(), bev);
        }
    }

    #[test]
    fn pixels_are_bits_least_significant_first() {
        assert_eq!(pack(&[1, 0, 0, 0, 0, 0, 0, 1, 0, 1]), Some(vec![0x81, 0x02]));
        assert_eq!(pack(&[0, 1, 1, 0, 1, 0, 1, 1]), Some(vec![0b1101_0110]));
        assert_eq!(unpack(&[0x81, 0x02], 10), vec![1, 0, 0, 0, 0, 0, 0, 1, 0, 1]);
    }

    #[test]
    fn a_bev_whose_size_does_not_add_up_is_refused() {
        let wire = WireBev { channels: 3, height: 200, width: 280, bits: true, data: vec![0; 100].into() };
        let err = wire.into_bev().unwrap_err();
        assert!(err.contains("3×200×280") && err.contains("100 bytes of bits"), "{err}");
        let huge = WireBev { channels: u32::MAX, height: u32::MAX, width: u32::MAX, bits: false, data: vec![].into() };
        assert!(huge.into_bev().is_err());
    }
}
