//! The assembled Q-network (Fig. 2) and its variants, selected by [`QNetConfig::variant`]:
//! BEV → z (ResNet), nodes → e_k (MLP), g_k = [e_k ‖ z], graph → h_1, dueling noisy head → Q.
//! DenseBEV skips the graph: z goes straight to the head.

use super::bev_encoder::{BevEncoder, BevEncoderConfig};
use super::bev_spec::BevSpec;
use super::dueling::{DuelingConfig, DuelingHead};
use super::gat::{Gat, GatConfig};
use super::gcn::{Adjacency, Gcn, GcnConfig};
use super::node_encoder::{NodeEncoder, NodeEncoderConfig};
use super::noisy_linear::NoiseSource;
use super::{Mode, NetInput};
use crate::agent::AgentError;
use serde::{Deserialize, Serialize};
use tch::{nn, Kind, Tensor};

/// Which Q-network: DQ-GAT or one of the paper's baselines (Sec. V-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// The paper's network: GAT over {g_k}.
    DqGat,
    /// GCN(U): GCN with uniform adjacency.
    GcnUniform,
    /// GCN(D): GCN with distance-weighted adjacency.
    GcnDistance,
    /// DenseBEV: ResNet-18 on a dynamics-rasterising BEV, no graph.
    DenseBev,
}

impl Variant {
    /// The variant's name in configs and on the command line (`dq-gat`, `gcn-uniform`, …).
    pub fn name(self) -> &'static str {
        match self {
            Variant::DqGat => "dq-gat",
            Variant::GcnUniform => "gcn-uniform",
            Variant::GcnDistance => "gcn-distance",
            Variant::DenseBev => "dense-bev",
        }
    }
}

/// A Q-network's architecture: its variant, input shapes and every block's sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QNetConfig {
    /// Which network: DQ-GAT or a baseline.
    pub variant: Variant,
    /// |A|: the paper's target speeds {0, 10, 20, 30, 40} km/h.
    pub actions: i64,
    /// The BEV the network takes: planes, rows, columns and resolution.
    pub bev_spec: BevSpec,
    /// The ResNet BEV encoder's sizes.
    pub bev: BevEncoderConfig,
    /// The node encoder MLP's sizes.
    pub nodes: NodeEncoderConfig,
    /// N, the node slots per observation (ego + up to N−1 vehicles).
    pub max_nodes: i64,
    /// The GAT's heads and widths (DQ-GAT only).
    pub gat: GatConfig,
    /// The GCN's width and adjacency (the GCN baselines only).
    pub gcn: GcnConfig,
    /// The dueling head's width and noisy-layer initialisation.
    pub head: DuelingConfig,
}

impl Default for QNetConfig {
    fn default() -> Self {
        QNetConfig::paper(Variant::DqGat)
    }
}

impl QNetConfig {
    /// Paper-sized: ResNet-18 on 3×200×280, e_k ∈ R^128, GAT S = 4, F = 256.
    pub fn paper(variant: Variant) -> QNetConfig {
        let mut cfg = QNetConfig {
            variant,
            actions: 5,
            bev_spec: BevSpec::default(),
            bev: BevEncoderConfig::default(),
            nodes: NodeEncoderConfig::default(),
            max_nodes: 32,
            gat: GatConfig::default(),
            gcn: GcnConfig::default(),
            head: DuelingConfig::default(),
        };
        match variant {
            Variant::GcnDistance => cfg.gcn.adjacency = Adjacency::Distance,
            Variant::DenseBev => {
                cfg.bev_spec = BevSpec::dense();
                cfg.bev.in_channels = cfg.bev_spec.channel_count();
            }
            Variant::DqGat | Variant::GcnUniform => {}
        }
        cfg
    }

    /// CPU-sized: the same structure on the same 70 m × 50 m region rasterised at 0.5 m/px
    /// (3 × 100 × 140), a light ResNet (4×4/4 patchify stem, one basic block per stage, widths
    /// 16–128), e_k ∈ R^64, GAT S = 4, F = 32, head width 128. Sized so a batch-128 double-DQN
    /// step takes about 0.25 s on 2 CPU cores (docs/AGENT.md). The BEV is rendered at 0.5 m/px
    /// rather than pooled inside the network: converting and pooling a full-resolution batch cost
    /// more than all of this encoder's convolutions, and the replay stores 4× fewer bits.
    pub fn cpu(variant: Variant) -> QNetConfig {
        let mut cfg = QNetConfig::paper(variant);
        cfg.bev_spec.height = 100;
        cfg.bev_spec.width = 140;
        cfg.bev_spec.metres_per_pixel = 0.5;
        cfg.bev = BevEncoderConfig {
            in_channels: cfg.bev.in_channels,
            input_pool: 1,
            stem_channels: 16,
            stem_kernel: 4,
            stem_stride: 4,
            stem_max_pool: false,
            widths: vec![16, 32, 64, 128],
            blocks: vec![1, 1, 1, 1],
        };
        cfg.nodes = NodeEncoderConfig { features: 10, hidden: vec![32], out: 64 };
        cfg.gat = GatConfig { heads: 4, hidden: 32, ..GatConfig::default() };
        cfg.gcn.hidden = 128;
        cfg.head.hidden = 128;
        cfg
    }

    /// Checks that the sizes agree and are in range (`bev.in_channels` fits `bev_spec`, N ≤ 64, …).
    pub fn validate(&self) -> Result<(), AgentError> {
        let fail = |m: String| Err(AgentError::Config(m));
        self.bev.validate().map_err(AgentError::Config)?;
        if self.bev.in_channels != self.bev_spec.channel_count() {
            return fail(format!(
                "bev.in_channels is {} but bev_spec lists {} planes",
                self.bev.in_channels,
                self.bev_spec.channel_count()
            ));
        }
        if self.max_nodes > 64 {
            return fail(format!(
                "max_nodes is {}, at most 64 (the replay stores the node mask in 64 bits)",
                self.max_nodes
            ));
        }
        if self.actions < 2 || self.max_nodes < 1 || self.nodes.features < 1 {
            return fail("actions must be ≥ 2, max_nodes and nodes.features ≥ 1".into());
        }
        if self.nodes.out < 1 || self.nodes.hidden.iter().any(|&h| h < 1) {
            return fail("nodes.out and every nodes.hidden entry must be ≥ 1".into());
        }
        let spec = &self.bev_spec;
        if spec.height < 1 || spec.width < 1 || !(spec.metres_per_pixel > 0.0 && spec.metres_per_pixel.is_finite()) {
            return fail(format!("bev_spec needs height, width ≥ 1 and metres_per_pixel > 0: {spec:?}"));
        }
        let [x, y] = self.gcn.position_features;
        if !(0..self.nodes.features).contains(&x) || !(0..self.nodes.features).contains(&y) {
            return fail(format!("gcn.position_features {:?} are not node features", self.gcn.position_features));
        }
        if self.gat.heads < 1 || self.gat.hidden < 1 || self.gcn.hidden < 1 || self.head.hidden < 1 {
            return fail("gat.heads, gat.hidden, gcn.hidden and head.hidden must be ≥ 1".into());
        }
        Ok(())
    }

    /// Input shapes `[C, H, W]` of the BEV and `[N, F]` of the nodes.
    pub fn input_shapes(&self) -> ([i64; 3], [i64; 2]) {
        ([self.bev.in_channels, self.bev_spec.height, self.bev_spec.width], [self.max_nodes, self.nodes.features])
    }

    /// A zero observation batch of this network's shape.
    pub fn zero_input(&self, batch: i64) -> NetInput {
        let (bev, nodes) = self.input_shapes();
        NetInput::zeros(batch, bev, nodes[0], nodes[1])
    }
}

/// The graph block of a variant.
#[derive(Debug)]
enum Graph {
    Gat(Gat),
    Gcn(Gcn),
    None,
}

/// What the graph block attended to, for visualisation.
#[derive(Debug)]
pub enum Attention {
    /// GAT: layer 1 `[B, S, N, N]`, layer 2's ego row `[B, S, N]`.
    Gat {
        /// α of layer 1, every node attending to every node: `[B, S, N, N]`.
        layer1: Tensor,
        /// α of layer 2, the ego attending to every node: `[B, S, N]`.
        layer2: Tensor,
    },
    /// GCN: the fixed adjacency `[B, N, N]` (row 0 is the ego's weights).
    Gcn {
        /// Â `[B, N, N]`, row-normalised over the real nodes.
        adjacency: Tensor,
    },
}

/// What a forward pass returns.
#[derive(Debug)]
pub struct QOutput {
    /// `[B, actions]`.
    pub q: Tensor,
    /// What the graph block attended to; None for DenseBEV.
    pub attention: Option<Attention>,
}

/// The Q-network of Fig. 2, in the variant its config selects.
#[derive(Debug)]
pub struct QNet {
    cfg: QNetConfig,
    bev: BevEncoder,
    nodes: Option<NodeEncoder>,
    graph: Graph,
    head: DuelingHead,
    noise: NoiseSource,
}

impl QNet {
    /// A network whose exploration noise comes from a stream seeded with 0.
    pub fn new(p: &nn::Path, cfg: &QNetConfig) -> Result<QNet, AgentError> {
        QNet::with_noise_seed(p, cfg, 0)
    }

    /// Weights are initialised from tch's generator (seed it with `tch::manual_seed`); the noisy
    /// layers draw from their own stream seeded with `noise_seed`.
    pub fn with_noise_seed(p: &nn::Path, cfg: &QNetConfig, noise_seed: u64) -> Result<QNet, AgentError> {
        cfg.validate()?;
        let noise = NoiseSource::new(noise_seed);
        let bev = BevEncoder::new(p / "bev", &cfg.bev);
        let z = cfg.bev.out_dim();
        let g = cfg.nodes.out + z;
        let (nodes, graph, head_in) = match cfg.variant {
            Variant::DqGat => {
                let gat = Gat::new(p / "graph", g, &cfg.gat);
                let out = gat.out_dim();
                (Some(NodeEncoder::new(p / "nodes", &cfg.nodes)), Graph::Gat(gat), out)
            }
            Variant::GcnUniform | Variant::GcnDistance => {
                let gcn = Gcn::new(p / "graph", g, &cfg.gcn);
                let out = gcn.out_dim();
                (Some(NodeEncoder::new(p / "nodes", &cfg.nodes)), Graph::Gcn(gcn), out)
            }
            Variant::DenseBev => (None, Graph::None, z),
        };
        let head = DuelingHead::new(p / "head", head_in, cfg.actions, &cfg.head, &noise);
        Ok(QNet { cfg: cfg.clone(), bev, nodes, graph, head, noise })
    }

    /// The config the network was built from.
    pub fn config(&self) -> &QNetConfig {
        &self.cfg
    }

    /// The exploration-noise stream (its position goes into checkpoints).
    pub fn noise(&self) -> &NoiseSource {
        &self.noise
    }

    /// Q-values and attention.
    pub fn forward(&self, obs: &NetInput, mode: Mode) -> Result<QOutput, AgentError> {
        let z = self.encode_bev(&obs.bev, mode)?;
        self.forward_from_bev_features(&z, obs, mode)
    }

    /// Q-values only.
    pub fn q_values(&self, obs: &NetInput, mode: Mode) -> Result<Tensor, AgentError> {
        Ok(self.forward(obs, mode)?.q)
    }

    /// z `[B, D]` from the BEV (u8 or float planes, or bit-packed u8).
    pub fn encode_bev(&self, bev: &Tensor, mode: Mode) -> Result<Tensor, AgentError> {
        Ok(self.bev.forward(&self.float_bev(bev)?, mode))
    }

    /// The BEV as the float planes the encoder reads: unpacked if bit-packed, converted if u8; a
    /// float BEV keeps its precision (bf16 inference passes bf16). Checks the channel count.
    pub fn float_bev(&self, bev: &Tensor) -> Result<Tensor, AgentError> {
        let (want, _) = self.cfg.input_shapes();
        let size = bev.size();
        if size.len() == 2 {
            return super::unpack_bev(bev, want, Kind::Float);
        }
        if size.len() != 4 || size[1] != want[0] {
            return Err(AgentError::Shape(format!(
                "BEV is {size:?}, the network takes [B, {}, H, W] (or bit-packed [B, {}])",
                want[0],
                want.iter().product::<i64>() / 8
            )));
        }
        Ok(if bev.is_floating_point() { bev.shallow_clone() } else { bev.to_kind(Kind::Float) })
    }

    /// The BEV encoder (for building a fused inference copy).
    pub fn bev_encoder(&self) -> &BevEncoder {
        &self.bev
    }

    /// The rest of the network given z: lets a target network reuse the online encoder's z
    /// (the paper's Q and Q̂ share the CNN encoder, Sec. III-B).
    pub fn forward_from_bev_features(&self, z: &Tensor, obs: &NetInput, mode: Mode) -> Result<QOutput, AgentError> {
        let (graph_out, attention) = match (&self.graph, &self.nodes) {
            (Graph::None, _) | (_, None) => (z.shallow_clone(), None),
            (graph, Some(node_encoder)) => {
                self.check_nodes(obs)?;
                let nodes = obs.nodes.to_kind(z.kind());
                let mask = obs.mask.to_kind(Kind::Bool);
                let e = node_encoder.forward(&nodes);
                let n = e.size()[1];
                let g = Tensor::cat(&[e, z.unsqueeze(1).expand([-1, n, -1], false)], -1);
                match graph {
                    Graph::Gat(gat) => {
                        let out = gat.forward(&g, &mask);
                        (out.ego, Some(Attention::Gat { layer1: out.layer1, layer2: out.layer2 }))
                    }
                    Graph::Gcn(gcn) => {
                        let out = gcn.forward(&g, &nodes, &mask);
                        (out.ego, Some(Attention::Gcn { adjacency: out.adjacency }))
                    }
                    Graph::None => unreachable!("handled above"),
                }
            }
        };
        // The head in fp32 under the learner's bf16 autocast: bf16 Q-values would step by 0.016
        // at |Q| ≈ 2, coarser than one decision's reward (autocast::fp32_within).
        // (Outside autocast the features keep their kind: a bf16 inference copy stays bf16.)
        let autocast = crate::agent::autocast::active();
        let q = crate::agent::autocast::fp32_within(|| {
            let h = if autocast { graph_out.to_kind(Kind::Float) } else { graph_out };
            self.head.forward(&h, mode.noise_kind()).q
        });
        Ok(QOutput { q, attention })
    }

    fn check_nodes(&self, obs: &NetInput) -> Result<(), AgentError> {
        let (ns, ms) = (obs.nodes.size(), obs.mask.size());
        let b = obs.bev.size()[0];
        if ns.len() != 3 || ns[2] != self.cfg.nodes.features || ns[0] != b || ms != [ns[0], ns[1]] {
            return Err(AgentError::Shape(format!(
                "nodes {ns:?} / mask {ms:?} with a batch of {b}: the network takes nodes [B, N, {}] and mask [B, N]",
                self.cfg.nodes.features
            )));
        }
        Ok(())
    }
}
