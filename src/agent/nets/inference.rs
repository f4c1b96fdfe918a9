//! Fast evaluation-mode forward passes for acting: a frozen copy of a [`QNet`] whose BEV encoder
//! has every batch norm folded into its convolution ([`BevEncoder::folded`]) and runs in a layout
//! oneDNN is fast in on a CPU. [`InferenceLayout::Fused`] keeps activations channels-last,
//! prepacks each convolution's weights once and fuses bias, ReLU and the residual add into the
//! convolution ([`onednn`]); channels-last is faster for tiny encoders and large batches, and
//! [`InferenceOptions::fp32_for`] picks between the two. NCHW and oneDNN's blocked tensors remain
//! for comparison (blocked is the fastest for bf16). Node encoder, graph and
//! head are the network's own, in evaluation mode (running statistics, noise off). Outputs equal
//! [`QNet::forward`] with [`Mode::EVAL`] up to float rounding in fp32 (tested); bf16 trades about
//! 1e-2 of |ΔQ| for speed on CPUs with AVX-512-BF16/AMX.

use super::bev_encoder::{channels_last, BevEncoder, FoldedConv};
use super::flops::bev_encoder_macs;
use super::onednn::{self, PostOp};
use super::{Mode, NetInput, QNet, QNetConfig, QOutput};
use crate::agent::AgentError;
use std::cell::OnceCell;
use tch::{nn, Kind, Tensor};

/// How the folded BEV encoder's tensors are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InferenceLayout {
    /// Plain NCHW tensors.
    Nchw,
    /// NHWC strides (oneDNN picks its NHWC kernels, reordering the weights on every call).
    ChannelsLast,
    /// oneDNN blocked tensors end to end, weights prepacked once.
    Mkldnn,
    /// NHWC activations, weights prepacked once for the input size, and bias, ReLU and the
    /// residual add fused into each convolution ([`onednn`]): the fastest in fp32.
    Fused,
}

/// How an [`InferenceNet`] runs: the encoder's layout and the network's dtype.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InferenceOptions {
    /// Layout of the folded BEV encoder's tensors.
    pub layout: InferenceLayout,
    /// `Kind::Float` (exact up to rounding) or `Kind::BFloat16` (the whole network in bf16).
    pub kind: Kind,
}

impl Default for InferenceOptions {
    /// fp32 with the fused oneDNN convolutions where libtorch has them (every x86 build),
    /// channels-last otherwise (docs/BENCHMARKS.md).
    fn default() -> Self {
        InferenceOptions::fp32(true)
    }
}

impl InferenceOptions {
    /// The fastest exact (fp32) execution for `batch` samples of `cfg`, as measured on the
    /// developer VM (docs/BENCHMARKS.md): fused when a call's encoder work reaches
    /// [`FUSED_MIN_MACS`] and the batch is at most [`FUSED_MAX_BATCH`] (the paper net at batch 1:
    /// +20 %; the CPU net at the trainer's batch of 6: +5–12 %), channels-last otherwise (the CPU
    /// net at batch 1, where the fused operators' fixed cost per call dominates, and the paper net
    /// at batch 32).
    pub fn fp32_for(cfg: &QNetConfig, batch: i64) -> Self {
        let macs = bev_encoder_macs(&cfg.bev, cfg.bev_spec.height, cfg.bev_spec.width) * batch as f64;
        InferenceOptions::fp32(macs >= FUSED_MIN_MACS && batch <= FUSED_MAX_BATCH)
    }

    /// fp32, fused where asked for and libtorch has the fused operators, channels-last otherwise.
    fn fp32(fused: bool) -> Self {
        let fused = fused && onednn::available();
        let layout = if fused { InferenceLayout::Fused } else { InferenceLayout::ChannelsLast };
        InferenceOptions { layout, kind: Kind::Float }
    }

    /// bf16 in oneDNN's blocked layout: the fastest on CPUs with AVX-512-BF16/AMX (about 3× fp32
    /// for the paper net at batch 1), at |ΔQ| ≈ 1e-2.
    pub fn bf16() -> Self {
        InferenceOptions { layout: InferenceLayout::Mkldnn, kind: Kind::BFloat16 }
    }
}

/// Whether libtorch's oneDNN bf16 kernels run on this CPU: they need AVX-512 BW, VL and DQ, or
/// AVX-NE-CONVERT (libtorch's `mkldnn_check_low_precision`); without them [`InferenceNet`] in
/// bf16 is refused with [`BF16_UNSUPPORTED`] (the AMD EPYC of some developer VMs has neither).
pub fn bf16_kernels_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        (has!("avx512bw") && has!("avx512vl") && has!("avx512dq")) || has!("avxneconvert")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Why bf16 inference is refused on a CPU without [`bf16_kernels_available`].
pub const BF16_UNSUPPORTED: &str = "bf16 inference needs a CPU with AVX-512 (BW, VL, DQ) or AVX-NE-CONVERT for \
     libtorch's oneDNN bf16 kernels, and this one has neither: use fp32 (--precision fp32)";

/// BEV encoder multiply-adds per call from which [`InferenceLayout::Fused`] is the faster fp32
/// execution (between the CPU net at batch 1, 0.016 G, and at batch 6, 0.1 G).
pub const FUSED_MIN_MACS: f64 = 0.05e9;

/// The largest batch [`InferenceOptions::fp32_for`] runs fused (measured at 1, 6, 8 and 32).
pub const FUSED_MAX_BATCH: i64 = 8;

#[derive(Debug)]
struct Conv {
    weight: Tensor,
    bias: Tensor,
    stride: i64,
    padding: i64,
    /// [`InferenceLayout::Fused`]: `weight` prepacked for the first input's size.
    packed: OnceCell<Tensor>,
}

impl Conv {
    fn new(c: FoldedConv, o: InferenceOptions) -> Result<Conv, AgentError> {
        let (weight, bias) = (c.weight.to_kind(o.kind), c.bias.to_kind(o.kind));
        let (stride, padding) = ([c.stride, c.stride], [c.padding, c.padding]);
        let weight = match o.layout {
            InferenceLayout::Nchw | InferenceLayout::Fused => weight,
            InferenceLayout::ChannelsLast => channels_last(&weight),
            InferenceLayout::Mkldnn => weight.f_to_mkldnn(None::<Kind>)?.f_mkldnn_reorder_conv2d_weight(
                padding,
                stride,
                [1, 1],
                1,
                None::<&[i64]>,
            )?,
        };
        Ok(Conv { weight, bias, stride: c.stride, padding: c.padding, packed: OnceCell::new() })
    }

    /// post(conv(x) + b).
    fn forward(&self, x: &Tensor, layout: InferenceLayout, post: PostOp) -> Result<Tensor, AgentError> {
        let (s, p) = ([self.stride, self.stride], [self.padding, self.padding]);
        let mut y = match layout {
            InferenceLayout::Fused => return self.forward_fused(x, post),
            InferenceLayout::Mkldnn => x.f_mkldnn_convolution(&self.weight, Some(&self.bias), p, s, [1, 1], 1)?,
            _ => x.f_conv2d(&self.weight, Some(&self.bias), s, p, [1, 1], 1)?,
        };
        Ok(match post {
            PostOp::None => y,
            PostOp::Relu => y.f_relu_()?,
            PostOp::AddRelu(other) => y.f_add(other)?.f_relu_()?,
        })
    }

    fn forward_fused(&self, x: &Tensor, post: PostOp) -> Result<Tensor, AgentError> {
        let packed = match self.packed.get() {
            Some(w) => w,
            None => {
                let size = x.size();
                let input = [1, size[1], size[2], size[3]];
                let w = onednn::prepack(&self.weight, self.stride, self.padding, input)?;
                self.packed.get_or_init(|| w)
            }
        };
        onednn::conv(x, packed, &self.bias, self.stride, self.padding, post)
    }
}

/// The BEV encoder with batch norms folded, in one layout and dtype; evaluation mode only.
#[derive(Debug)]
pub struct FusedBevEncoder {
    options: InferenceOptions,
    input_pool: i64,
    stem: Conv,
    stem_max_pool: bool,
    blocks: Vec<(Conv, Conv, Option<Conv>)>,
}

impl FusedBevEncoder {
    /// A copy of `encoder`'s current weights and running statistics (later training does not
    /// reach it).
    pub fn new(encoder: &BevEncoder, options: InferenceOptions) -> Result<FusedBevEncoder, AgentError> {
        if !matches!(options.kind, Kind::Float | Kind::BFloat16) {
            return Err(AgentError::Config(format!("inference runs in Float or BFloat16, not {:?}", options.kind)));
        }
        if options.kind == Kind::BFloat16 && !bf16_kernels_available() {
            return Err(AgentError::Config(BF16_UNSUPPORTED.into()));
        }
        let folded = encoder.folded();
        let blocks = folded
            .blocks
            .into_iter()
            .map(|b| {
                let shortcut = b.shortcut.map(|c| Conv::new(c, options)).transpose()?;
                Ok((Conv::new(b.conv1, options)?, Conv::new(b.conv2, options)?, shortcut))
            })
            .collect::<Result<_, AgentError>>()?;
        Ok(FusedBevEncoder {
            options,
            input_pool: folded.input_pool,
            stem: Conv::new(folded.stem, options)?,
            stem_max_pool: folded.stem_max_pool,
            blocks,
        })
    }

    /// Float planes `[B, C, H, W]` (any float kind) → z `[B, D]` in the encoder's kind.
    pub fn forward(&self, bev: &Tensor) -> Result<Tensor, AgentError> {
        let layout = self.options.layout;
        let k = self.input_pool;
        let mut x = bev.f_to_kind(self.options.kind)?;
        if k > 1 {
            x = x.f_avg_pool2d([k, k], [k, k], [0, 0], false, true, None)?;
        }
        x = match layout {
            InferenceLayout::Nchw => x.f_contiguous()?,
            InferenceLayout::ChannelsLast | InferenceLayout::Fused => channels_last(&x),
            InferenceLayout::Mkldnn => x.f_contiguous()?.f_to_mkldnn(None::<Kind>)?,
        };
        let mut x = self.stem.forward(&x, layout, PostOp::Relu)?;
        if self.stem_max_pool {
            x = x.f_max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false)?;
        }
        for (conv1, conv2, shortcut) in &self.blocks {
            let skip = match shortcut {
                Some(c) => c.forward(&x, layout, PostOp::None)?,
                None => x.shallow_clone(),
            };
            let y = conv1.forward(&x, layout, PostOp::Relu)?;
            x = conv2.forward(&y, layout, PostOp::AddRelu(&skip))?;
        }
        let pooled = x.f_adaptive_avg_pool2d([1, 1])?;
        let pooled = if layout == InferenceLayout::Mkldnn { pooled.f_to_dense(None, false)? } else { pooled };
        Ok(pooled.f_flatten(1, -1)?)
    }
}

/// A frozen [`QNet`] for acting: the fused BEV encoder, the network's other blocks in evaluation
/// mode, everything without autograd.
#[derive(Debug)]
pub struct InferenceNet {
    _vars: nn::VarStore,
    net: QNet,
    bev: FusedBevEncoder,
    options: InferenceOptions,
}

impl InferenceNet {
    /// Takes the network and its var store (so the weights stay alive and frozen). With
    /// `Kind::BFloat16` the var store is converted in place after the encoder is folded in f32.
    pub fn new(mut vars: nn::VarStore, net: QNet, options: InferenceOptions) -> Result<InferenceNet, AgentError> {
        let bev = tch::no_grad(|| FusedBevEncoder::new(net.bev_encoder(), options))?;
        if options.kind == Kind::BFloat16 {
            vars.bfloat16();
        }
        vars.freeze();
        Ok(InferenceNet { _vars: vars, net, bev, options })
    }

    /// The network's config.
    pub fn config(&self) -> &QNetConfig {
        self.net.config()
    }

    /// The layout and dtype it runs in.
    pub fn options(&self) -> InferenceOptions {
        self.options
    }

    /// Q-values (f32) and attention, as [`QNet::forward`] with [`Mode::EVAL`].
    pub fn forward(&self, obs: &NetInput) -> Result<QOutput, AgentError> {
        tch::no_grad(|| {
            let z = self.bev.forward(&self.net.float_bev(&obs.bev)?)?;
            let out = self.net.forward_from_bev_features(&z, obs, Mode::EVAL)?;
            Ok(QOutput { q: out.q.f_to_kind(Kind::Float)?, attention: out.attention })
        })
    }

    /// Q-values `[B, actions]` (f32) only.
    pub fn q_values(&self, obs: &NetInput) -> Result<Tensor, AgentError> {
        Ok(self.forward(obs)?.q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::nets::bev_encoder::BevEncoderConfig;
    use crate::agent::nets::Variant;
    use tch::Device;

    fn small() -> QNetConfig {
        let mut cfg = QNetConfig::cpu(Variant::DqGat);
        cfg.bev_spec.height = 40;
        cfg.bev_spec.width = 56;
        cfg.bev = BevEncoderConfig { widths: vec![8, 16], blocks: vec![1, 2], stem_channels: 8, ..cfg.bev };
        cfg.max_nodes = 6;
        cfg
    }

    /// A network whose batch norms hold non-trivial statistics and affine parameters.
    fn trained_net(cfg: &QNetConfig) -> (nn::VarStore, QNet) {
        tch::manual_seed(4);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = QNet::new(&vs.root(), cfg).unwrap();
        tch::no_grad(|| {
            for (name, mut v) in vs.variables() {
                if name.contains("bn") || name.contains("downsample.1") {
                    v.copy_(&(Tensor::rand_like(&v) + 0.5));
                }
            }
            for _ in 0..3 {
                let obs = cfg.zero_input(4);
                let obs = NetInput { bev: Tensor::rand_like(&obs.bev).gt(0.6).to_kind(Kind::Uint8), ..obs };
                let _ = net.forward(&obs, Mode::TRAIN).unwrap();
            }
        });
        (vs, net)
    }

    #[test]
    fn the_fused_network_equals_the_unfused_one_in_every_layout() {
        let cfg = small();
        let obs = cfg.zero_input(3);
        let obs = NetInput {
            bev: Tensor::rand_like(&obs.bev).gt(0.5).to_kind(Kind::Uint8),
            nodes: Tensor::randn_like(&obs.nodes),
            mask: obs.mask.ones_like(),
        };
        for layout in
            [InferenceLayout::Nchw, InferenceLayout::ChannelsLast, InferenceLayout::Mkldnn, InferenceLayout::Fused]
        {
            let (vs, net) = trained_net(&cfg);
            let reference = tch::no_grad(|| net.q_values(&obs, Mode::EVAL)).unwrap();
            let fused = InferenceNet::new(vs, net, InferenceOptions { layout, kind: Kind::Float }).unwrap();
            let q = fused.q_values(&obs).unwrap();
            let err = (&q - &reference).abs().max().double_value(&[]);
            assert!(err < 1e-4, "{layout:?}: |ΔQ| = {err}");
            assert!(q.abs().max().double_value(&[]) > 1e-3, "non-trivial Q");
        }
        let (vs, net) = trained_net(&cfg);
        let reference = tch::no_grad(|| net.q_values(&obs, Mode::EVAL)).unwrap();
        let bf16 =
            InferenceNet::new(vs, net, InferenceOptions { layout: InferenceLayout::Mkldnn, kind: Kind::BFloat16 });
        if bf16_kernels_available() {
            let err = (bf16.unwrap().q_values(&obs).unwrap() - reference).abs().max().double_value(&[]);
            assert!(err < 0.1, "bf16 |ΔQ| = {err}");
        } else {
            assert_eq!(bf16.unwrap_err().to_string(), format!("invalid configuration: {BF16_UNSUPPORTED}"));
        }
    }

    #[test]
    fn folding_matches_the_encoder_with_running_statistics() {
        let cfg = small();
        let (_vs, net) = trained_net(&cfg);
        let x = Tensor::rand([2, 3, 40, 56], (Kind::Float, Device::Cpu));
        let want = tch::no_grad(|| net.bev_encoder().forward(&x, Mode::EVAL));
        let opts = InferenceOptions { layout: InferenceLayout::Nchw, kind: Kind::Float };
        let got = tch::no_grad(|| FusedBevEncoder::new(net.bev_encoder(), opts).unwrap().forward(&x)).unwrap();
        assert!(got.allclose(&want, 1e-4, 1e-5, false));
        let train = tch::no_grad(|| net.bev_encoder().forward(&x, Mode::TRAIN));
        assert!(!got.allclose(&train, 1e-4, 1e-5, false), "the test distinguishes running from batch statistics");
    }
}
