//! The Q-networks of Fig. 2, one block per file: [`bev_encoder`] (ResNet-18 family) → z,
//! [`node_encoder`] (MLP) → e_k, g_k = [e_k ‖ z], [`gat`] (two graph-attention layers) or [`gcn`]
//! (the GCN baselines) → h_1, [`dueling`] head of [`noisy_linear`] layers → Q. [`qnet`] assembles
//! them and selects the variant from its config.

pub mod bev_encoder;
pub mod bev_spec;
pub mod dueling;
pub mod env_input;
pub mod flops;
pub mod gat;
pub mod gcn;
pub mod inference;
pub mod node_encoder;
pub mod noisy_linear;
pub mod onednn;
pub mod qnet;

pub use env_input::{legacy_observation, plane_for};
pub use inference::{bf16_kernels_available, InferenceLayout, InferenceNet, InferenceOptions, BF16_UNSUPPORTED};
pub use qnet::{Attention, QNet, QNetConfig, QOutput, Variant};
use tch::{Device, Kind, Tensor};

/// How a forward pass behaves. Batch-norm statistics and exploration noise are separate switches
/// because acting during training wants noise but running statistics (a batch of one has none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mode {
    /// Batch norm normalises with the batch's statistics (and updates the running ones).
    pub batch_stats: bool,
    /// Noisy layers draw fresh factorised noise; off = their mean weights (deterministic).
    pub noise: bool,
    /// With noise: one draw per sample of the batch instead of one for the batch.
    pub per_sample_noise: bool,
}

impl Mode {
    /// Gradient steps: batch statistics and noise.
    pub const TRAIN: Mode = Mode { batch_stats: true, noise: true, per_sample_noise: false };
    /// Acting while training: exploration noise, running statistics.
    pub const EXPLORE: Mode = Mode { batch_stats: false, noise: true, per_sample_noise: false };
    /// Acting while training, each sample of a batched call (each actor) with its own noise.
    pub const EXPLORE_PER_SAMPLE: Mode = Mode { batch_stats: false, noise: true, per_sample_noise: true };
    /// Evaluation and deployment: deterministic.
    pub const EVAL: Mode = Mode { batch_stats: false, noise: false, per_sample_noise: false };

    /// What the noisy layers draw in this mode.
    pub fn noise_kind(self) -> noisy_linear::Noise {
        match (self.noise, self.per_sample_noise) {
            (false, _) => noisy_linear::Noise::Off,
            (true, false) => noisy_linear::Noise::Shared,
            (true, true) => noisy_linear::Noise::PerSample,
        }
    }
}

/// A batch of the network's inputs (one name per meaning: [`crate::obs::Observation`] is what the env
/// observes, `NetInput` the tensors the network takes, [`crate::agent::batch::HostInput`] one input on the host,
/// [`crate::agent::replay::PackedInput`] one input as the replay stores it).
#[derive(Debug)]
pub struct NetInput {
    /// `[B, C, H, W]`; binary planes as `u8` or `f32` (converted to `f32` on entry). Or bit-packed,
    /// what the bit-plane replay hands the learner: a 2-d `u8` tensor `[B, C·H·W/8]`, byte k holding
    /// pixels 8k..8k+7 of the flattened planes, least significant bit first ([`unpack_bev`]).
    pub bev: Tensor,
    /// `[B, N, F]` node features, node 0 the ego.
    pub nodes: Tensor,
    /// `[B, N]` bool, true for real nodes; node 0 (the ego) must be real.
    pub mask: Tensor,
}

impl NetInput {
    /// Zeros of the given shape with only the ego node real: a shape probe for tests and benches.
    pub fn zeros(batch: i64, bev: [i64; 3], nodes: i64, features: i64) -> NetInput {
        let mask = Tensor::zeros([batch, nodes], (Kind::Bool, Device::Cpu));
        let _ = mask.narrow(1, 0, 1).fill_(1);
        NetInput {
            bev: Tensor::zeros([batch, bev[0], bev[1], bev[2]], (Kind::Float, Device::Cpu)),
            nodes: Tensor::zeros([batch, nodes, features], (Kind::Float, Device::Cpu)),
            mask,
        }
    }

    /// B, the number of observations in the batch.
    pub fn batch_size(&self) -> i64 {
        self.bev.size()[0]
    }

    /// The rows `index` (an int64 tensor) of every field.
    pub fn select(&self, index: &Tensor) -> NetInput {
        NetInput {
            bev: self.bev.index_select(0, index),
            nodes: self.nodes.index_select(0, index),
            mask: self.mask.index_select(0, index),
        }
    }

    /// A copy of every field on `device`.
    pub fn to_device(&self, device: Device) -> NetInput {
        NetInput {
            bev: self.bev.to_device(device),
            nodes: self.nodes.to_device(device),
            mask: self.mask.to_device(device),
        }
    }
}

/// Pixel j of byte value v is bit j (least significant first): the table the unpacking gathers
/// from, `[256, 8]`.
fn bit_table(kind: Kind, device: Device) -> Tensor {
    let table: Vec<f32> = (0..256 * 8).map(|i| ((i / 8) >> (i % 8) & 1) as f32).collect();
    Tensor::from_slice(&table).view([256, 8]).to_kind(kind).to_device(device)
}

/// A bit-packed BEV `[B, C·H·W/8]` (u8) → `[B, C, H, W]` of 0/1 in `kind`: one gather per packed
/// byte from a 256 × 8 table, straight to the float planes the first convolution reads (as fast as
/// the u8 → float conversion of an unpacked BEV, which it replaces).
pub fn unpack_bev(packed: &Tensor, planes: [i64; 3], kind: Kind) -> Result<Tensor, crate::agent::AgentError> {
    let size = packed.size();
    let pixels: i64 = planes.iter().product();
    if size.len() != 2 || packed.kind() != Kind::Uint8 || size[1] * 8 != pixels {
        return Err(crate::agent::AgentError::Shape(format!(
            "a bit-packed BEV must be u8 [B, {}] for {planes:?} planes, got {:?} {size:?}",
            pixels / 8,
            packed.kind()
        )));
    }
    let dims = [size[0], planes[0], planes[1], planes[2]];
    if kind == Kind::Float && packed.device() == Device::Cpu {
        return Ok(unpack_to_f32(&packed.contiguous(), dims));
    }
    let index = packed.reshape([-1]).to_kind(Kind::Int64);
    Ok(bit_table(kind, packed.device()).index_select(0, &index).view(dims))
}

/// The CPU path of [`unpack_bev`] to f32: 32 bytes from a 8 KiB table per packed byte, on torch's
/// intra-op thread count (the tensor-op gather needs an int64 index tensor 8× the packed size).
fn unpack_to_f32(packed: &Tensor, dims: [i64; 4]) -> Tensor {
    static TABLE: std::sync::OnceLock<Box<[[f32; 8]; 256]>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        let mut t = Box::new([[0f32; 8]; 256]);
        for (v, row) in t.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = ((v >> j) & 1) as f32;
            }
        }
        t
    });
    let out = Tensor::empty(dims, (Kind::Float, Device::Cpu));
    let bytes = packed.numel();
    if bytes == 0 {
        return out; // an empty batch: no pointer to take
    }
    // SAFETY: `packed` is a contiguous CPU u8 tensor of `bytes` elements, read-only here; `out` is
    // a freshly allocated contiguous CPU f32 tensor of 8 × `bytes` elements nothing else references.
    let (src, dst) = unsafe {
        (
            std::slice::from_raw_parts(packed.data_ptr() as *const u8, bytes),
            std::slice::from_raw_parts_mut(out.data_ptr() as *mut [f32; 8], bytes),
        )
    };
    let threads = (tch::get_num_threads().max(1) as usize).min(bytes / (1 << 16) + 1);
    let chunk = bytes.div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        for (s, d) in src.chunks(chunk).zip(dst.chunks_mut(chunk)) {
            scope.spawn(move || d.iter_mut().zip(s).for_each(|(d, &b)| *d = table[b as usize]));
        }
    });
    out
}

/// `[B, C, H, W]` binary planes (u8 or float, 0/1, C·H·W divisible by 8) → bit-packed u8
/// `[B, C·H·W/8]`, the inverse of [`unpack_bev`] (tests, and callers that want the small form).
pub fn pack_bev(bev: &Tensor) -> Result<Tensor, crate::agent::AgentError> {
    let size = bev.size();
    let pixels: i64 = size.iter().skip(1).product();
    if size.len() != 4 || pixels % 8 != 0 {
        return Err(crate::agent::AgentError::Shape(format!("cannot bit-pack a BEV of shape {size:?}")));
    }
    let weights = Tensor::from_slice(&[1i64, 2, 4, 8, 16, 32, 64, 128]).to_device(bev.device());
    let bits = bev.ne(0).to_kind(Kind::Int64).view([size[0], pixels / 8, 8]);
    Ok((bits * weights).sum_dim_intlist(-1, false, Kind::Int64).to_kind(Kind::Uint8))
}

/// Parameters of a var store, counted.
pub fn parameter_count(vs: &tch::nn::VarStore) -> i64 {
    vs.trainable_variables().iter().map(|t| t.numel() as i64).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unpacking_inverts_packing_on_every_path() {
        // 3 × 200 × 280 pixels: large enough for the threaded f32 path to split the work.
        let bev = Tensor::rand([2, 3, 200, 280], (Kind::Float, Device::Cpu)).gt(0.7).to_kind(Kind::Uint8);
        let packed = pack_bev(&bev).unwrap();
        assert_eq!(packed.size(), [2, 3 * 200 * 280 / 8]);
        let threaded = unpack_bev(&packed, [3, 200, 280], Kind::Float).unwrap();
        let gathered = unpack_bev(&packed, [3, 200, 280], Kind::Uint8).unwrap();
        assert!(threaded.equal(&bev.to_kind(Kind::Float)));
        assert!(gathered.equal(&bev));
        let first_byte = Vec::<u8>::try_from(packed.get(0).narrow(0, 0, 1)).unwrap()[0];
        let first_pixels = Vec::<u8>::try_from(bev.get(0).flatten(0, -1).narrow(0, 0, 8)).unwrap();
        let lsb_first = first_pixels.iter().enumerate().fold(0u8, |b, (i, &p)| b | (p << i));
        assert_eq!(first_byte, lsb_first, "pixel 8k + j is bit j of byte k");
        let err = unpack_bev(&packed, [3, 200, 200], Kind::Float).unwrap_err().to_string();
        assert!(err.contains("[B, 15000]"), "{err}");
    }
}
