//! The GCN baselines of the paper's Sec. V-B (after Chen et al. 2020's U-GCNRL / D-GCNRL): two
//! graph-convolution layers H' = ReLU(Â H W) over the same scene graph as the GAT, with a fixed
//! row-normalised adjacency Â instead of learned attention. GCN(U): every real node weighs the
//! same. GCN(D): weights fall off with inter-vehicle distance, exp(−‖p_k − p_j‖ / λ).

use serde::{Deserialize, Serialize};
use tch::{nn, nn::Module, Tensor};

/// How the GCN baselines weigh a node's neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Adjacency {
    /// Every real node the same: GCN(U).
    Uniform,
    /// exp(−‖p_k − p_j‖ / λ): GCN(D).
    Distance,
}

/// Sizes and adjacency of the GCN baselines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GcnConfig {
    /// Output width of both layers (256, as the GAT's F).
    pub hidden: i64,
    /// Uniform for GCN(U), distance-weighted for GCN(D).
    pub adjacency: Adjacency,
    /// λ of the distance weights, in the units of the node features' x and y.
    pub distance_scale: f64,
    /// Which node features are x and y (the ego-frame position: features 0 and 1).
    pub position_features: [i64; 2],
}

impl Default for GcnConfig {
    fn default() -> Self {
        GcnConfig { hidden: 256, adjacency: Adjacency::Uniform, distance_scale: 10.0, position_features: [0, 1] }
    }
}

/// The two-layer GCN baseline; returns h_1.
#[derive(Debug)]
pub struct Gcn {
    layer1: nn::Linear,
    layer2: nn::Linear,
    cfg: GcnConfig,
}

/// h_1 `[B, hidden]` and the adjacency used, `[B, N, N]`.
#[derive(Debug)]
pub struct GcnOutput {
    /// h_1 `[B, hidden]`.
    pub ego: Tensor,
    /// Â `[B, N, N]`, each row summing to 1 over the real nodes.
    pub adjacency: Tensor,
}

impl Gcn {
    /// The layers `gcn1` and `gcn2` under `p`, taking `input` features per node.
    pub fn new(p: nn::Path, input: i64, cfg: &GcnConfig) -> Gcn {
        Gcn {
            layer1: nn::linear(&p / "gcn1", input, cfg.hidden, Default::default()),
            layer2: nn::linear(&p / "gcn2", cfg.hidden, cfg.hidden, Default::default()),
            cfg: cfg.clone(),
        }
    }

    /// The size of h_1 (`hidden`).
    pub fn out_dim(&self) -> i64 {
        self.cfg.hidden
    }

    /// `g: [B, N, in]`, raw `nodes: [B, N, F]` (for positions), `mask: [B, N]` → h_1.
    pub fn forward(&self, g: &Tensor, nodes: &Tensor, mask: &Tensor) -> GcnOutput {
        let adjacency = self.adjacency(nodes, mask);
        let real = mask.unsqueeze(-1).to_kind(g.kind());
        let h1 = adjacency.matmul(&self.layer1.forward(g)).relu() * real;
        // Layer 2 only for the ego's row, as for the GAT.
        let ego = adjacency.narrow(1, 0, 1).matmul(&self.layer2.forward(&h1)).relu().squeeze_dim(1);
        GcnOutput { ego, adjacency }
    }

    /// Row-normalised Â over real nodes (self-loops included).
    fn adjacency(&self, nodes: &Tensor, mask: &Tensor) -> Tensor {
        let (b, n) = (mask.size()[0], mask.size()[1]);
        let keys = mask.view([b, 1, n]).to_kind(nodes.kind());
        let weights = match self.cfg.adjacency {
            Adjacency::Uniform => keys.expand([b, n, n], false).shallow_clone(),
            Adjacency::Distance => {
                let [ix, iy] = self.cfg.position_features;
                let xy = Tensor::stack(&[nodes.select(-1, ix), nodes.select(-1, iy)], -1); // [B, N, 2]
                let dist = (xy.unsqueeze(2) - xy.unsqueeze(1)).square().sum_dim_intlist(-1, false, nodes.kind()).sqrt();
                (dist / -self.cfg.distance_scale).exp() * keys
            }
        };
        &weights / weights.sum_dim_intlist(-1, true, weights.kind()).clamp_min(1e-12)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn adjacency_rows_sum_to_one_and_prefer_near_nodes() {
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = GcnConfig { hidden: 4, adjacency: Adjacency::Distance, ..Default::default() };
        let gcn = Gcn::new(vs.root(), 3, &cfg);
        let mut nodes = Tensor::zeros([1, 3, 10], (Kind::Float, Device::Cpu));
        let _ = nodes.get(0).get(1).get(0).fill_(5.0);
        let _ = nodes.get(0).get(2).get(0).fill_(20.0);
        let mask = Tensor::from_slice(&[true, true, true]).view([1, 3]);
        let a = gcn.adjacency(&nodes, &mask);
        assert!(a.sum_dim_intlist(-1, false, Kind::Float).allclose(
            &Tensor::ones([1, 3], (Kind::Float, Device::Cpu)),
            1e-5,
            1e-6,
            false
        ));
        let row: Vec<f64> = (0..3).map(|j| a.double_value(&[0, 0, j])).collect();
        assert!(row[0] > row[1] && row[1] > row[2], "closer vehicles weigh more: {row:?}");
        let _ = nodes.zero_();
        let uniform = Gcn::new(vs.root() / "u", 3, &GcnConfig { hidden: 4, ..Default::default() });
        let half = Tensor::from_slice(&[true, true, false]).view([1, 3]);
        assert!((uniform.adjacency(&nodes, &half).double_value(&[0, 0, 1]) - 0.5).abs() < 1e-6);
    }
}
