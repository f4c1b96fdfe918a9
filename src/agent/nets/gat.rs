//! Two-layer graph attention network (Veličković et al. 2018; paper Eq. 8–10) over the fully
//! connected scene graph {g_k}. Layer 1 concatenates its S heads, layer 2 averages them; padded
//! nodes are masked out of every softmax. Only the ego's output h_1 is needed downstream, so the
//! last layer attends from the ego's row alone (every node is still a key), which skips N−1 of its
//! N softmax rows without changing h_1.

use serde::{Deserialize, Serialize};
use tch::{nn, nn::Module, Tensor};

/// Sizes of the two-layer GAT and the activation of its attention logits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatConfig {
    /// Heads per layer, S (4 in the paper).
    pub heads: i64,
    /// Features per head, F (256 in the paper).
    pub hidden: i64,
    /// Negative slope of the activation on attention logits: 0.2 is Veličković et al.'s
    /// LeakyReLU; 0 is the paper's literal ReLU (Eq. 9), which zeroes the gradient of every
    /// negative logit.
    pub attention_slope: f64,
}

impl Default for GatConfig {
    fn default() -> Self {
        GatConfig { heads: 4, hidden: 256, attention_slope: 0.2 }
    }
}

/// One multi-head graph-attention layer.
#[derive(Debug)]
pub struct GatLayer {
    /// W of every head at once: `[in] → [S·F]`.
    proj: nn::Linear,
    /// The halves of the attention vector a ∈ R^{2F} per head: a = [a_query ‖ a_key].
    a_query: Tensor,
    a_key: Tensor,
    heads: i64,
    hidden: i64,
    slope: f64,
}

/// A layer's output and its attention coefficients.
#[derive(Debug)]
pub struct GatLayerOutput {
    /// Concatenated heads `[B, Q, S·F]` or averaged heads `[B, Q, F]`, after ReLU.
    pub features: Tensor,
    /// α `[B, S, Q, N]`: row q is how much query node q attends to each node; Q = N or 1 (ego).
    pub attention: Tensor,
}

impl GatLayer {
    /// A layer under `p`: `input` features → S heads of F, attention vector a Glorot-uniform.
    pub fn new(p: nn::Path, input: i64, cfg: &GatConfig) -> GatLayer {
        let bound = (6.0 / (cfg.hidden + 1) as f64).sqrt();
        let init = nn::Init::Uniform { lo: -bound, up: bound };
        GatLayer {
            proj: nn::linear(
                &p / "proj",
                input,
                cfg.heads * cfg.hidden,
                nn::LinearConfig { bias: false, ..Default::default() },
            ),
            a_query: p.var("a_query", &[cfg.heads, cfg.hidden, 1], init),
            a_key: p.var("a_key", &[cfg.heads, cfg.hidden, 1], init),
            heads: cfg.heads,
            hidden: cfg.hidden,
            slope: cfg.attention_slope,
        }
    }

    /// `h: [B, N, in]`, `mask: [B, N]` bool. `ego_only`: compute node 0's row only.
    /// `concat`: concatenate heads (inner layer) or average them (last layer).
    pub fn forward(&self, h: &Tensor, mask: &Tensor, ego_only: bool, concat: bool) -> GatLayerOutput {
        let (b, n) = (h.size()[0], h.size()[1]);
        // W h_j for every head: [B, S, N, F].
        let wh = self.proj.forward(h).view([b, n, self.heads, self.hidden]).permute([0, 2, 1, 3]);
        let key_score = wh.matmul(&self.a_key).squeeze_dim(-1); // [B, S, N]
        let queries = if ego_only { wh.narrow(2, 0, 1) } else { wh.shallow_clone() };
        let query_score = queries.matmul(&self.a_query); // [B, S, Q, 1]
        let logits = query_score + key_score.unsqueeze(2); // [B, S, Q, N]
        let logits = logits.maximum(&(&logits * self.slope));
        let padded = mask.logical_not().view([b, 1, 1, n]);
        let attention = logits.masked_fill(&padded, f64::NEG_INFINITY).softmax(-1, logits.kind());
        let mixed = attention.matmul(&wh); // [B, S, Q, F]
        let q = mixed.size()[2];
        let features = if concat {
            mixed.relu().permute([0, 2, 1, 3]).reshape([b, q, self.heads * self.hidden])
        } else {
            mixed.mean_dim(1, false, mixed.kind()).relu()
        };
        // Padded query rows carry no meaning; zero them so nothing downstream can depend on them.
        let features = if ego_only { features } else { features * mask.unsqueeze(-1).to_kind(h.kind()) };
        GatLayerOutput { features, attention }
    }

    /// Features per output node: S·F with `concat`, F without.
    pub fn out_dim(&self, concat: bool) -> i64 {
        if concat {
            self.heads * self.hidden
        } else {
            self.hidden
        }
    }
}

/// The paper's two-layer GAT; returns h_1 (the ego's aggregated feature).
#[derive(Debug)]
pub struct Gat {
    layer1: GatLayer,
    layer2: GatLayer,
}

/// h_1 `[B, F]` and both layers' attention coefficients.
#[derive(Debug)]
pub struct GatOutput {
    /// h_1, the ego's aggregated feature.
    pub ego: Tensor,
    /// Layer 1: `[B, S, N, N]`.
    pub layer1: Tensor,
    /// Layer 2, the ego's row: `[B, S, N]`.
    pub layer2: Tensor,
}

impl Gat {
    /// The two layers `gat1` and `gat2` under `p`, taking `input` features per node.
    pub fn new(p: nn::Path, input: i64, cfg: &GatConfig) -> Gat {
        let layer1 = GatLayer::new(&p / "gat1", input, cfg);
        let layer2 = GatLayer::new(&p / "gat2", layer1.out_dim(true), cfg);
        Gat { layer1, layer2 }
    }

    /// F, the size of h_1.
    pub fn out_dim(&self) -> i64 {
        self.layer2.out_dim(false)
    }

    /// `g: [B, N, in]`, `mask: [B, N]` → h_1.
    pub fn forward(&self, g: &Tensor, mask: &Tensor) -> GatOutput {
        let l1 = self.layer1.forward(g, mask, false, true);
        let l2 = self.layer2.forward(&l1.features, mask, true, false);
        GatOutput { ego: l2.features.squeeze_dim(1), layer1: l1.attention, layer2: l2.attention.squeeze_dim(2) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    fn mask(rows: &[&[bool]]) -> Tensor {
        let flat: Vec<bool> = rows.iter().flat_map(|r| r.iter().copied()).collect();
        Tensor::from_slice(&flat).view([rows.len() as i64, -1])
    }

    #[test]
    fn attention_rows_are_distributions_over_real_nodes() {
        tch::manual_seed(2);
        let vs = nn::VarStore::new(Device::Cpu);
        let gat = Gat::new(vs.root(), 6, &GatConfig { heads: 2, hidden: 5, attention_slope: 0.2 });
        let g = Tensor::randn([2, 4, 6], (Kind::Float, Device::Cpu));
        let m = mask(&[&[true, true, false, true], &[true, false, false, false]]);
        let out = gat.forward(&g, &m);
        assert_eq!(out.ego.size(), [2, 5]);
        assert_eq!(out.layer1.size(), [2, 2, 4, 4]);
        assert_eq!(out.layer2.size(), [2, 2, 4]);
        let sums = out.layer2.sum_dim_intlist(-1, false, Kind::Float);
        assert!(sums.allclose(&Tensor::ones([2, 2], (Kind::Float, Device::Cpu)), 1e-5, 1e-5, false));
        let on_padded = out.layer1.masked_select(&m.logical_not().view([2, 1, 1, 4]).expand([2, 2, 4, 4], false));
        assert_eq!(on_padded.abs().sum(Kind::Float).double_value(&[]), 0.0, "no attention on padded nodes");
        // A lone ego attends only to itself.
        assert!((out.layer2.get(1).select(1, 0) - 1.0).abs().max().double_value(&[]) < 1e-6);
    }

    #[test]
    fn ego_only_last_layer_equals_the_full_layers_first_row() {
        tch::manual_seed(4);
        let vs = nn::VarStore::new(Device::Cpu);
        let layer = GatLayer::new(vs.root(), 6, &GatConfig { heads: 3, hidden: 4, attention_slope: 0.2 });
        let g = Tensor::randn([2, 5, 6], (Kind::Float, Device::Cpu));
        let m = mask(&[&[true; 5], &[true, true, true, false, false]]);
        let full = layer.forward(&g, &m, false, false);
        let ego = layer.forward(&g, &m, true, false);
        assert!(full.features.narrow(1, 0, 1).allclose(&ego.features, 1e-5, 1e-6, false));
    }
}
