//! One network input on the host, between an env observation and the tensors a network takes: what
//! the replay's codec stores and the networks' input conversion reads. A leaf, so that `nets` and
//! `replay` both import it and neither imports the other.

/// One network input on the host: an env observation's BEV bytes and graph rows in the network's slots.
#[derive(Debug, Clone, PartialEq)]
pub struct HostInput {
    /// `C·H·W` pixels, row-major per plane, each 0 or 1.
    pub bev: Vec<u8>,
    /// `N·F` node features.
    pub nodes: Vec<f32>,
    /// `N` flags, true for real nodes (node 0, the ego, must be real).
    pub mask: Vec<bool>,
}

/// A rasterizer byte of a velocity plane (0 off vehicles, else 128 + 127·v/scale) → v/scale.
/// A BEV byte as the network reads it: a signed plane's 128 ± 127 as ±1 (0 stays 0: no vehicle),
/// a binary plane's 0/1 as 0/1.
pub fn plane_value(byte: u8, signed: bool) -> f32 {
    match (signed, byte) {
        (_, 0) => 0.0,
        (true, b) => ((b as f32 - 128.0) / 127.0).clamp(-1.0, 1.0),
        (false, _) => 1.0,
    }
}
