//! BEV encoder: a ResNet (He et al. 2015) without its classifier, BEV `[B, C, H, W]` → z `[B, D]`.
//! The paper's is ResNet-18 (D = 512). The depth, widths, stem and an input average-pool are
//! configurable so the same code builds the 5-channel DenseBEV encoder and the CPU-sized one.
//! Variable names follow tch's / torchvision's ResNet (`conv1`, `bn1`, `layer1.0.conv1`, …), so
//! torchvision ResNet-18 weights load into the paper-sized encoder.

use super::Mode;
use serde::{Deserialize, Serialize};
use tch::{nn, Kind, Tensor};

/// Sizes of the ResNet BEV encoder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BevEncoderConfig {
    /// BEV planes (3 for DQ-GAT: map, route, vehicles; 5 for DenseBEV).
    pub in_channels: i64,
    /// Average-pool factor applied to the BEV before the stem: 2 turns 0.25 m/px into 0.5 m/px.
    pub input_pool: i64,
    /// Output channels of the stem convolution (64 in ResNet-18).
    pub stem_channels: i64,
    /// Kernel size of the stem convolution, px (7 in ResNet-18).
    pub stem_kernel: i64,
    /// 2 in ResNet; 4 with kernel 4 makes a "patchify" stem that skips the high-resolution layers.
    pub stem_stride: i64,
    /// The stem's 3×3/2 max-pool (ResNet has it).
    pub stem_max_pool: bool,
    /// Output channels of each stage; the last is z's size.
    pub widths: Vec<i64>,
    /// Basic blocks per stage (ResNet-18: 2, 2, 2, 2).
    pub blocks: Vec<i64>,
}

impl Default for BevEncoderConfig {
    /// ResNet-18 on the paper's 3-channel BEV.
    fn default() -> Self {
        BevEncoderConfig {
            in_channels: 3,
            input_pool: 1,
            stem_channels: 64,
            stem_kernel: 7,
            stem_stride: 2,
            stem_max_pool: true,
            widths: vec![64, 128, 256, 512],
            blocks: vec![2, 2, 2, 2],
        }
    }
}

impl BevEncoderConfig {
    /// z's size.
    pub fn out_dim(&self) -> i64 {
        *self.widths.last().unwrap_or(&self.stem_channels)
    }

    /// (k − s + 1) / 2: ResNet's 3 for 7×7/2, none for a 4×4/4 patchify stem.
    pub fn stem_padding(&self) -> i64 {
        ((self.stem_kernel - self.stem_stride + 1) / 2).max(0)
    }

    /// Checks that `widths` and `blocks` are non-empty and of equal length and every size is ≥ 1.
    pub fn validate(&self) -> Result<(), String> {
        if self.widths.is_empty() || self.widths.len() != self.blocks.len() {
            return Err(format!(
                "bev: widths {:?} and blocks {:?} must be non-empty and of equal length",
                self.widths, self.blocks
            ));
        }
        let positive = [self.in_channels, self.input_pool, self.stem_channels, self.stem_kernel, self.stem_stride];
        if positive.iter().chain(&self.blocks).chain(&self.widths).any(|&v| v < 1) {
            return Err(
                "bev: in_channels, input_pool, stem_channels, stem_kernel, stem_stride and every widths and blocks \
                 entry must be ≥ 1"
                    .into(),
            );
        }
        Ok(())
    }
}

fn conv(p: nn::Path, c_in: i64, c_out: i64, k: i64, stride: i64) -> nn::Conv2D {
    let cfg = nn::ConvConfig { stride, padding: k / 2, bias: false, ..Default::default() };
    nn::conv2d(p, c_in, c_out, k, cfg)
}

/// ε of every batch norm here (tch's default, which `nn::batch_norm2d` is built with).
pub const BN_EPS: f64 = 1e-5;

/// ResNet basic block: two 3×3 convs with batch norm and an identity or 1×1 projection shortcut.
#[derive(Debug)]
struct BasicBlock {
    stride: i64,
    conv1: nn::Conv2D,
    bn1: nn::BatchNorm,
    conv2: nn::Conv2D,
    bn2: nn::BatchNorm,
    shortcut: Option<(nn::Conv2D, nn::BatchNorm)>,
}

impl BasicBlock {
    fn new(p: nn::Path, c_in: i64, c_out: i64, stride: i64) -> BasicBlock {
        let shortcut = (stride != 1 || c_in != c_out).then(|| {
            let d = &p / "downsample";
            (conv(&d / "0", c_in, c_out, 1, stride), nn::batch_norm2d(&d / "1", c_out, Default::default()))
        });
        BasicBlock {
            stride,
            conv1: conv(&p / "conv1", c_in, c_out, 3, stride),
            bn1: nn::batch_norm2d(&p / "bn1", c_out, Default::default()),
            conv2: conv(&p / "conv2", c_out, c_out, 3, 1),
            bn2: nn::batch_norm2d(&p / "bn2", c_out, Default::default()),
            shortcut,
        }
    }

    fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        let y = x.apply(&self.conv1).apply_t(&self.bn1, train).relu().apply(&self.conv2).apply_t(&self.bn2, train);
        let skip = match &self.shortcut {
            Some((c, bn)) => x.apply(c).apply_t(bn, train),
            None => x.shallow_clone(),
        };
        (y + skip).relu()
    }
}

/// The ResNet BEV encoder, BEV `[B, C, H, W]` → z `[B, D]`.
#[derive(Debug)]
pub struct BevEncoder {
    input_pool: i64,
    stem_stride: i64,
    stem_padding: i64,
    stem: nn::Conv2D,
    stem_bn: nn::BatchNorm,
    stem_max_pool: bool,
    blocks: Vec<BasicBlock>,
}

impl BevEncoder {
    /// An encoder with its variables under `p`, named as torchvision's ResNet.
    pub fn new(p: nn::Path, cfg: &BevEncoderConfig) -> BevEncoder {
        let mut blocks = Vec::new();
        let mut c_in = cfg.stem_channels;
        for (stage, (&width, &count)) in cfg.widths.iter().zip(&cfg.blocks).enumerate() {
            let stage_path = &p / format!("layer{}", stage + 1);
            for b in 0..count {
                let stride = if b == 0 && stage > 0 { 2 } else { 1 };
                blocks.push(BasicBlock::new(&stage_path / b, c_in, width, stride));
                c_in = width;
            }
        }
        BevEncoder {
            input_pool: cfg.input_pool,
            stem_stride: cfg.stem_stride,
            stem_padding: cfg.stem_padding(),
            stem: nn::conv2d(
                &p / "conv1",
                cfg.in_channels,
                cfg.stem_channels,
                cfg.stem_kernel,
                nn::ConvConfig {
                    stride: cfg.stem_stride,
                    padding: cfg.stem_padding(),
                    bias: false,
                    ..Default::default()
                },
            ),
            stem_bn: nn::batch_norm2d(&p / "bn1", cfg.stem_channels, Default::default()),
            stem_max_pool: cfg.stem_max_pool,
            blocks,
        }
    }

    /// `[B, C, H, W]` (u8 planes or float) → z `[B, D]`.
    pub fn forward(&self, bev: &Tensor, mode: Mode) -> Tensor {
        let x = self.pooled_input(bev);
        let mut x = x.apply(&self.stem).apply_t(&self.stem_bn, mode.batch_stats).relu();
        if self.stem_max_pool {
            x = x.max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false);
        }
        for block in &self.blocks {
            x = block.forward(&x, mode.batch_stats);
        }
        x.adaptive_avg_pool2d([1, 1]).flatten(1, -1)
    }
}

impl BevEncoder {
    /// The float input of the stem: the BEV average-pooled by `input_pool`. Binary u8 planes are
    /// pooled as u8 sums first (a pool² block of 0/1 sums to ≤ 255), so only the pooled image is
    /// converted to float: converting the full-resolution batch cost more than the whole CPU-sized
    /// encoder's convolutions.
    fn pooled_input(&self, bev: &Tensor) -> Tensor {
        let k = self.input_pool;
        if k == 1 {
            return if bev.is_floating_point() { bev.shallow_clone() } else { bev.to_kind(Kind::Float) };
        }
        if bev.is_floating_point() || k * k > 255 {
            let x = if bev.is_floating_point() { bev.shallow_clone() } else { bev.to_kind(Kind::Float) };
            return x.avg_pool2d([k, k], [k, k], [0, 0], false, true, None);
        }
        let [b, c, h, w] = bev.size()[..] else { unreachable!("the BEV is 4-d (checked by QNet)") };
        let (h, w) = (h / k, w / k);
        // Two passes of strided u8 adds (rows, then columns): 2× faster than one 6-d reduction.
        let rows = bev.narrow(2, 0, h * k).narrow(3, 0, w * k).reshape([b, c, h, k, w * k]);
        let rows = (1..k).fold(rows.select(3, 0), |acc, i| acc + rows.select(3, i));
        let cols = rows.reshape([b, c, h, w, k]);
        let sums = (1..k).fold(cols.select(4, 0), |acc, i| acc + cols.select(4, i));
        sums.to_kind(Kind::Float) / (k * k) as f64
    }
}

/// A convolution with the batch norm after it folded in, for evaluation-mode inference:
/// W′ = W·γ/√(σ² + ε) per output channel and b′ = β − μ·γ/√(σ² + ε), with the running statistics
/// (μ, σ²). Computed in f64, stored f32.
#[derive(Debug)]
pub struct FoldedConv {
    /// W′ `[out, in, k, k]`, f32.
    pub weight: Tensor,
    /// b′ `[out]`, f32.
    pub bias: Tensor,
    /// Stride, px.
    pub stride: i64,
    /// Zero padding on each side, px.
    pub padding: i64,
}

/// A basic block's convolutions with their batch norms folded in.
#[derive(Debug)]
pub struct FoldedBlock {
    /// The first 3×3 convolution, followed by ReLU.
    pub conv1: FoldedConv,
    /// The second 3×3 convolution, added to the shortcut, then ReLU.
    pub conv2: FoldedConv,
    /// The 1×1 projection shortcut; None for an identity shortcut.
    pub shortcut: Option<FoldedConv>,
}

/// The encoder with every batch norm folded into its convolution: equal to
/// [`BevEncoder::forward`] in evaluation mode up to float rounding.
#[derive(Debug)]
pub struct FoldedEncoder {
    /// Average-pool factor applied to the BEV before the stem.
    pub input_pool: i64,
    /// The stem convolution, followed by ReLU.
    pub stem: FoldedConv,
    /// Whether the stem's 3×3/2 max-pool follows it.
    pub stem_max_pool: bool,
    /// The basic blocks, stage by stage.
    pub blocks: Vec<FoldedBlock>,
}

fn fold(conv: &nn::Conv2D, bn: &nn::BatchNorm, stride: i64, padding: i64) -> FoldedConv {
    tch::no_grad(|| {
        let d = |t: &Tensor| t.detach().to_kind(Kind::Double);
        let out = conv.ws.size()[0];
        let ones = || Tensor::ones([out], (Kind::Double, conv.ws.device()));
        let gamma = bn.ws.as_ref().map_or_else(ones, d);
        let beta = bn.bs.as_ref().map_or_else(|| ones() * 0.0, d);
        let scale = gamma / (d(&bn.running_var) + BN_EPS).sqrt();
        let conv_bias = conv.bs.as_ref().map_or_else(|| ones() * 0.0, d);
        FoldedConv {
            weight: (d(&conv.ws) * scale.view([out, 1, 1, 1])).to_kind(Kind::Float),
            bias: ((conv_bias - d(&bn.running_mean)) * &scale + beta).to_kind(Kind::Float),
            stride,
            padding,
        }
    })
}

impl BevEncoder {
    /// A batch-norm-free copy of the current weights and running statistics (see [`FoldedConv`]).
    pub fn folded(&self) -> FoldedEncoder {
        let pad = |c: &nn::Conv2D| c.ws.size()[2] / 2;
        FoldedEncoder {
            input_pool: self.input_pool,
            stem: fold(&self.stem, &self.stem_bn, self.stem_stride, self.stem_padding),
            stem_max_pool: self.stem_max_pool,
            blocks: self
                .blocks
                .iter()
                .map(|b| FoldedBlock {
                    conv1: fold(&b.conv1, &b.bn1, b.stride, pad(&b.conv1)),
                    conv2: fold(&b.conv2, &b.bn2, 1, pad(&b.conv2)),
                    shortcut: b.shortcut.as_ref().map(|(c, bn)| fold(c, bn, b.stride, 0)),
                })
                .collect(),
        }
    }
}

/// The same values in channels-last (NHWC) strides, which oneDNN's convolutions prefer.
pub fn channels_last(t: &Tensor) -> Tensor {
    t.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
}

/// Re-lays every 4-d variable (the conv kernels) of `vs` out channels-last, in place.
pub fn convert_to_channels_last(vs: &nn::VarStore) {
    tch::no_grad(|| {
        for (_, mut v) in vs.variables() {
            if v.dim() == 4 {
                v.set_data(&channels_last(&v));
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn the_default_is_resnet18_and_names_match_tch() {
        let vs = nn::VarStore::new(Device::Cpu);
        let enc = BevEncoder::new(vs.root() / "bev", &BevEncoderConfig::default());
        let reference = nn::VarStore::new(Device::Cpu);
        let _ = tch::vision::resnet::resnet18_no_final_layer(&(reference.root() / "bev"));
        let mut ours: Vec<_> = vs.variables().into_iter().map(|(k, v)| (k, v.size())).collect();
        let mut theirs: Vec<_> = reference.variables().into_iter().map(|(k, v)| (k, v.size())).collect();
        ours.sort();
        theirs.sort();
        assert_eq!(ours, theirs, "same variables as tch's ResNet-18");
        let z = enc.forward(&Tensor::rand([2, 3, 64, 80], (Kind::Float, Device::Cpu)), Mode::EVAL);
        assert_eq!(z.size(), [2, 512]);
    }

    #[test]
    fn u8_pooling_equals_float_average_pooling() {
        let cfg = BevEncoderConfig { input_pool: 2, ..Default::default() };
        let vs = nn::VarStore::new(Device::Cpu);
        let enc = BevEncoder::new(vs.root(), &cfg);
        let bits = Tensor::rand([2, 3, 10, 14], (Kind::Float, Device::Cpu)).gt(0.5);
        let as_u8 = enc.pooled_input(&bits.to_kind(Kind::Uint8));
        let as_float = enc.pooled_input(&bits.to_kind(Kind::Float));
        assert_eq!(as_u8.size(), [2, 3, 5, 7]);
        assert!(as_u8.allclose(&as_float, 1e-6, 1e-6, false));
    }

    #[test]
    fn channels_last_keeps_the_output() {
        tch::manual_seed(1);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = BevEncoderConfig { widths: vec![8, 16], blocks: vec![1, 1], stem_channels: 8, ..Default::default() };
        let enc = BevEncoder::new(vs.root(), &cfg);
        let x = Tensor::rand([2, 3, 32, 40], (Kind::Float, Device::Cpu));
        let before = enc.forward(&x, Mode::EVAL);
        convert_to_channels_last(&vs);
        let after = enc.forward(&channels_last(&x), Mode::EVAL);
        assert!(before.allclose(&after, 1e-5, 1e-5, false));
    }
}
