//! Why a Q-network chose what it chose (paper Fig. 10): the ego node's attention to every
//! neighbour in both GAT layers, and a saliency map |∂ max_a Q(s, a) / ∂X| of the BEV input X.
//! Both come from one fp32 forward pass in evaluation mode (running batch-norm statistics, noisy
//! layers at their mean weights): the pass the policy takes, with autograd on the BEV.

use crate::agent::nets::{Attention, Mode, NetInput, QNet};
use crate::agent::AgentError;
use serde::Serialize;
use tch::{Kind, Tensor};

/// What the graph block weighed, for one observation; rows are over the N node slots (node 0 the
/// ego itself), padded slots 0.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum GraphWeights {
    /// DQ-GAT: α of the ego's row in each layer, per head `[S][N]`.
    Gat {
        /// Layer 1, per head.
        layer1: Vec<Vec<f32>>,
        /// Layer 2 (whose heads are averaged into h_1), per head.
        layer2: Vec<Vec<f32>>,
    },
    /// The GCN baselines: the ego's row of the fixed adjacency `[N]`.
    Gcn {
        /// Â's row 0.
        adjacency: Vec<f32>,
    },
}

impl GraphWeights {
    /// Each layer's heads averaged, `[layers][N]` (one layer for a GCN).
    pub fn head_means(&self) -> Vec<Vec<f32>> {
        match self {
            GraphWeights::Gat { layer1, layer2 } => vec![mean_rows(layer1), mean_rows(layer2)],
            GraphWeights::Gcn { adjacency } => vec![adjacency.clone()],
        }
    }
}

fn mean_rows(rows: &[Vec<f32>]) -> Vec<f32> {
    let n = rows.first().map_or(0, Vec::len);
    (0..n).map(|j| rows.iter().map(|r| r[j]).sum::<f32>() / rows.len().max(1) as f32).collect()
}

/// One observation explained.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Explanation {
    /// Q(s, ·) of this pass.
    pub q: Vec<f32>,
    /// argmax_a Q(s, a) (the lowest index among ties).
    pub action: usize,
    /// The graph block's weights; None for DenseBEV, which has no graph.
    pub graph: Option<GraphWeights>,
    /// |∂ max_a Q / ∂X| of the BEV input, the largest over its channels, row-major `[H][W]`.
    #[serde(skip)]
    pub saliency: Vec<f32>,
    /// `[H, W]` of [`Explanation::saliency`].
    pub saliency_shape: [usize; 2],
}

impl Explanation {
    /// The largest saliency value (0 when the BEV does not move Q at all).
    pub fn saliency_max(&self) -> f32 {
        self.saliency.iter().copied().fold(0.0, f32::max)
    }
}

/// Explains one observation (`input` a batch of one).
pub fn explain(net: &QNet, input: &NetInput) -> Result<Explanation, AgentError> {
    if input.batch_size() != 1 {
        return Err(AgentError::Shape(format!("explain takes one observation, not {}", input.batch_size())));
    }
    let bev = net.float_bev(&input.bev)?.to_kind(Kind::Float).detach().set_requires_grad(true);
    let z = net.encode_bev(&bev, Mode::EVAL)?;
    let out = net.forward_from_bev_features(&z, input, Mode::EVAL)?;
    let q: Vec<f32> = Vec::<f32>::try_from(out.q.detach().squeeze_dim(0))?;
    let best = q.iter().enumerate().fold((0, f32::NEG_INFINITY), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
    if !best.1.is_finite() {
        return Err(AgentError::NonFinite { step: 0, what: "Q-value of the greedy action", value: best.1 as f64 });
    }
    let graph = match &out.attention {
        None => None,
        Some(Attention::Gat { layer1, layer2 }) => Some(GraphWeights::Gat {
            // Layer 1 is [1, S, N, N]: the ego's row is query 0.
            layer1: rows(&layer1.detach().get(0).select(1, 0))?,
            layer2: rows(&layer2.detach().get(0))?,
        }),
        Some(Attention::Gcn { adjacency }) => {
            Some(GraphWeights::Gcn { adjacency: Vec::<f32>::try_from(adjacency.detach().get(0).get(0))? })
        }
    };
    let grads = Tensor::run_backward(&[out.q.get(0).get(best.0 as i64)], &[&bev], false, false);
    let grad = grads.into_iter().next().ok_or_else(|| AgentError::Shape("no gradient for the BEV".into()))?;
    let heat = grad.abs().get(0).amax([0i64].as_slice(), false);
    let [h, w] = [heat.size()[0] as usize, heat.size()[1] as usize];
    let saliency = Vec::<f32>::try_from(heat.flatten(0, -1))?;
    Ok(Explanation { q, action: best.0, graph, saliency, saliency_shape: [h, w] })
}

/// `[S, N]` → rows.
fn rows(t: &Tensor) -> Result<Vec<Vec<f32>>, AgentError> {
    let t = t.to_kind(Kind::Float).contiguous();
    let s = t.size()[0];
    (0..s).map(|i| Ok(Vec::<f32>::try_from(t.get(i))?)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::nets::{QNetConfig, Variant};
    use tch::{nn, Device};

    fn tiny(variant: Variant) -> (nn::VarStore, QNet, QNetConfig) {
        tch::manual_seed(7);
        let mut cfg = QNetConfig::cpu(variant);
        cfg.max_nodes = 6;
        let vs = nn::VarStore::new(Device::Cpu);
        let net = QNet::new(&(vs.root() / "q"), &cfg).unwrap();
        (vs, net, cfg)
    }

    /// Three real nodes (ego + two) of six, a random binary BEV.
    fn input(cfg: &QNetConfig) -> NetInput {
        let mut x = cfg.zero_input(1);
        let (bev, _) = cfg.input_shapes();
        x.bev = Tensor::rand([1, bev[0], bev[1], bev[2]], (Kind::Float, Device::Cpu)).gt(0.7).to_kind(Kind::Float);
        x.nodes = Tensor::randn([1, cfg.max_nodes, cfg.nodes.features], (Kind::Float, Device::Cpu));
        let _ = x.mask.narrow(1, 0, 3).fill_(1);
        x
    }

    #[test]
    fn attention_over_real_neighbours_sums_to_one_and_padded_nodes_get_none() {
        let (_vs, net, cfg) = tiny(Variant::DqGat);
        let e = explain(&net, &input(&cfg)).unwrap();
        let Some(GraphWeights::Gat { layer1, layer2 }) = &e.graph else { panic!("a GAT explains with attention") };
        assert_eq!((layer1.len(), layer2.len()), (cfg.gat.heads as usize, cfg.gat.heads as usize));
        for row in layer1.iter().chain(layer2) {
            assert_eq!(row.len(), cfg.max_nodes as usize);
            let real: f32 = row[..3].iter().sum();
            assert!((real - 1.0).abs() < 1e-5, "attention over the real nodes sums to {real}");
            assert!(row[3..].iter().all(|&a| a == 0.0), "padded nodes get no attention: {row:?}");
        }
        for mean in e.graph.as_ref().unwrap().head_means() {
            assert!((mean.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn saliency_has_the_bevs_shape_and_is_non_negative() {
        let (_vs, net, cfg) = tiny(Variant::DqGat);
        let e = explain(&net, &input(&cfg)).unwrap();
        let (bev, _) = cfg.input_shapes();
        assert_eq!(e.saliency_shape, [bev[1] as usize, bev[2] as usize]);
        assert_eq!(e.saliency.len(), (bev[1] * bev[2]) as usize);
        assert!(e.saliency.iter().all(|&s| s >= 0.0 && s.is_finite()));
        assert!(e.saliency_max() > 0.0, "the BEV moves Q somewhere");
    }

    #[test]
    fn the_explained_q_values_are_the_evaluation_passes() {
        let (_vs, net, cfg) = tiny(Variant::DqGat);
        let x = input(&cfg);
        let e = explain(&net, &x).unwrap();
        let q = Vec::<f32>::try_from(net.q_values(&x, Mode::EVAL).unwrap().squeeze_dim(0)).unwrap();
        for (a, b) in e.q.iter().zip(&q) {
            assert!((a - b).abs() < 1e-5, "{:?} against {q:?}", e.q);
        }
        let argmax = q.iter().enumerate().fold(0, |b, (i, &v)| if v > q[b] { i } else { b });
        assert_eq!(e.action, argmax);
    }

    #[test]
    fn a_gcn_explains_with_its_adjacency_and_dense_bev_with_none() {
        let (_vs, net, cfg) = tiny(Variant::GcnDistance);
        let e = explain(&net, &input(&cfg)).unwrap();
        let Some(GraphWeights::Gcn { adjacency }) = &e.graph else { panic!("a GCN explains with its adjacency") };
        assert!(adjacency[3..].iter().all(|&a| a == 0.0));
        let (_vs, net, cfg) = tiny(Variant::DenseBev);
        assert_eq!(explain(&net, &input(&cfg)).unwrap().graph, None);
    }

    #[test]
    fn a_batch_of_two_is_refused() {
        let (_vs, net, cfg) = tiny(Variant::DqGat);
        let err = explain(&net, &cfg.zero_input(2)).unwrap_err().to_string();
        assert!(err.contains("one observation"), "{err}");
    }
}
