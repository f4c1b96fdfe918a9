//! Analytic multiply-accumulate counts of one forward pass per sample (convolutions, linear
//! layers, attention products; batch norm, activations and pooling are ignored as they are
//! O(activations), not O(weights × activations)). 1 MAC = 2 FLOPs.

use super::bev_encoder::BevEncoderConfig;
use super::qnet::{QNetConfig, Variant};

/// MACs per sample of each block.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ForwardMacs {
    /// MACs of the ResNet BEV encoder.
    pub bev_encoder: f64,
    /// MACs of the node encoder over the real nodes.
    pub node_encoder: f64,
    /// MACs of the GAT or GCN (0 for DenseBEV).
    pub graph: f64,
    /// MACs of the dueling head.
    pub head: f64,
}

impl ForwardMacs {
    /// MACs of the whole forward pass.
    pub fn total(&self) -> f64 {
        self.bev_encoder + self.node_encoder + self.graph + self.head
    }
}

fn conv_out(size: i64, k: i64, stride: i64) -> i64 {
    conv_out_padded(size, k, stride, k / 2)
}

fn conv_out_padded(size: i64, k: i64, stride: i64, padding: i64) -> i64 {
    (size + 2 * padding - k) / stride + 1
}

/// MACs of the ResNet on an `h × w` BEV.
pub fn bev_encoder_macs(cfg: &BevEncoderConfig, h: i64, w: i64) -> f64 {
    let (mut h, mut w) = (h / cfg.input_pool, w / cfg.input_pool);
    let (k, s, p) = (cfg.stem_kernel, cfg.stem_stride, cfg.stem_padding());
    let (h1, w1) = (conv_out_padded(h, k, s, p), conv_out_padded(w, k, s, p));
    let mut macs = (h1 * w1 * cfg.stem_channels * cfg.in_channels * cfg.stem_kernel * cfg.stem_kernel) as f64;
    (h, w) = (h1, w1);
    if cfg.stem_max_pool {
        (h, w) = (conv_out(h, 3, 2), conv_out(w, 3, 2));
    }
    let mut c_in = cfg.stem_channels;
    for (stage, (&c, &count)) in cfg.widths.iter().zip(&cfg.blocks).enumerate() {
        for b in 0..count {
            let stride = if b == 0 && stage > 0 { 2 } else { 1 };
            (h, w) = (conv_out(h, 3, stride), conv_out(w, 3, stride));
            let px = (h * w) as f64;
            macs += px * (c * c_in * 9 + c * c * 9) as f64;
            if stride != 1 || c_in != c {
                macs += px * (c * c_in) as f64;
            }
            c_in = c;
        }
    }
    macs
}

/// MACs of the whole network per sample with `nodes` real node slots.
pub fn forward_macs(cfg: &QNetConfig, nodes: i64) -> ForwardMacs {
    let bev_encoder = bev_encoder_macs(&cfg.bev, cfg.bev_spec.height, cfg.bev_spec.width);
    let head_in;
    let (mut node_encoder, mut graph) = (0.0, 0.0);
    let n = nodes as f64;
    let g = cfg.nodes.out + cfg.bev.out_dim();
    match cfg.variant {
        Variant::DenseBev => head_in = cfg.bev.out_dim(),
        _ => {
            let widths: Vec<i64> = std::iter::once(cfg.nodes.features)
                .chain(cfg.nodes.hidden.iter().copied())
                .chain([cfg.nodes.out])
                .collect();
            node_encoder = n * widths.windows(2).map(|w| (w[0] * w[1]) as f64).sum::<f64>();
            if cfg.variant == Variant::DqGat {
                let (s, f) = (cfg.gat.heads as f64, cfg.gat.hidden as f64);
                // Layer 1: projection, N×N logits and mixing; layer 2: projection, the ego row.
                graph = n * g as f64 * s * f + 2.0 * s * n * n * f + n * s * f * s * f + 2.0 * s * n * f;
                head_in = cfg.gat.hidden;
            } else {
                let h = cfg.gcn.hidden as f64;
                graph = n * g as f64 * h + n * n * h + n * h * h + n * h;
                head_in = cfg.gcn.hidden;
            }
        }
    }
    let hd = cfg.head.hidden;
    let head = (head_in * hd * 2 + hd * (1 + cfg.actions)) as f64;
    ForwardMacs { bev_encoder, node_encoder, graph, head }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resnet18_at_224_is_the_published_1_8_gmacs() {
        let macs = bev_encoder_macs(&BevEncoderConfig::default(), 224, 224);
        assert!((macs / 1e9 - 1.81).abs() < 0.03, "{macs}");
    }

    #[test]
    fn the_paper_gat_costs_about_0_05_gmacs_with_32_nodes() {
        let m = forward_macs(&QNetConfig::paper(Variant::DqGat), 32);
        assert!((m.graph / 1e9 - 0.054).abs() < 0.005, "{}", m.graph);
    }
}
