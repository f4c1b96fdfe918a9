//! The Q-networks without SUMO: shapes, gradient flow, masking, permutation invariance, the
//! dueling identity and the noise switch, for every variant.

use dqgat::agent::nets::bev_encoder::BevEncoderConfig;
use dqgat::agent::nets::gat::GatConfig;
use dqgat::agent::nets::node_encoder::NodeEncoderConfig;
use dqgat::agent::nets::{Attention, Mode, NetInput, QNet, QNetConfig, Variant};
use tch::{nn, Device, Kind, Tensor};

const VARIANTS: [Variant; 4] = [Variant::DqGat, Variant::GcnUniform, Variant::GcnDistance, Variant::DenseBev];

/// A small network of the given variant on a 32 × 40 BEV with 6 node slots.
fn small(variant: Variant) -> QNetConfig {
    let mut cfg = QNetConfig::cpu(variant);
    cfg.bev_spec.height = 32;
    cfg.bev_spec.width = 40;
    cfg.bev = BevEncoderConfig { input_pool: 1, widths: vec![8, 16], blocks: vec![1, 1], stem_channels: 8, ..cfg.bev };
    cfg.nodes = NodeEncoderConfig { features: 10, hidden: vec![16], out: 16 };
    cfg.gat = GatConfig { heads: 2, hidden: 8, ..GatConfig::default() };
    cfg.gcn.hidden = 16;
    cfg.head.hidden = 16;
    cfg.max_nodes = 6;
    cfg
}

fn build(cfg: &QNetConfig, seed: i64) -> (nn::VarStore, QNet) {
    tch::manual_seed(seed);
    let vs = nn::VarStore::new(Device::Cpu);
    let net = QNet::new(&vs.root(), cfg).unwrap();
    (vs, net)
}

/// Random observations with `real[b]` real nodes in sample b (node 0, the ego, always real).
fn random_obs(cfg: &QNetConfig, real: &[i64]) -> NetInput {
    let (bev, [n, f]) = cfg.input_shapes();
    let b = real.len() as i64;
    let mask =
        Tensor::arange(n, (Kind::Int64, Device::Cpu)).unsqueeze(0).lt_tensor(&Tensor::from_slice(real).unsqueeze(1));
    NetInput {
        bev: Tensor::rand([b, bev[0], bev[1], bev[2]], (Kind::Float, Device::Cpu)).gt(0.7).to_kind(Kind::Uint8),
        nodes: Tensor::randn([b, n, f], (Kind::Float, Device::Cpu)) * 5.0,
        mask,
    }
}

fn max_diff(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).abs().max().double_value(&[])
}

#[test]
fn every_variant_maps_observations_to_one_q_per_action() {
    for variant in VARIANTS {
        let cfg = small(variant);
        let (_vs, net) = build(&cfg, 1);
        let out = net.forward(&random_obs(&cfg, &[1, 3, 6]), Mode::EVAL).unwrap();
        assert_eq!(out.q.size(), [3, 5], "{variant:?}");
        assert!(bool::try_from(out.q.isfinite().all()).unwrap());
        match (variant, out.attention) {
            (Variant::DqGat, Some(Attention::Gat { layer1, layer2 })) => {
                assert_eq!(layer1.size(), [3, 2, 6, 6]);
                assert_eq!(layer2.size(), [3, 2, 6]);
            }
            (Variant::GcnUniform | Variant::GcnDistance, Some(Attention::Gcn { adjacency })) => {
                assert_eq!(adjacency.size(), [3, 6, 6])
            }
            (Variant::DenseBev, None) => {}
            (v, a) => panic!("{v:?} returned attention {a:?}"),
        }
    }
}

#[test]
fn the_paper_sized_networks_take_the_paper_sized_observation() {
    for variant in [Variant::DqGat, Variant::DenseBev] {
        let cfg = QNetConfig::paper(variant);
        let (vs, net) = build(&cfg, 2);
        let obs = cfg.zero_input(1);
        assert_eq!(obs.bev.size()[1..], [cfg.bev_spec.channel_count(), 200, 280]);
        assert_eq!(net.q_values(&obs, Mode::EVAL).unwrap().size(), [1, 5]);
        let params = dqgat::agent::nets::parameter_count(&vs);
        assert!(params > 11_000_000, "ResNet-18 dominates: {params}");
    }
}

#[test]
fn gradients_reach_every_parameter() {
    for variant in VARIANTS {
        let cfg = small(variant);
        let (vs, net) = build(&cfg, 3);
        let q = net.q_values(&random_obs(&cfg, &[2, 4, 6, 5]), Mode::TRAIN).unwrap();
        // Random per-action weights: a plain sum would cancel the centred advantage's gradient.
        (q * Tensor::randn([4, 5], (Kind::Float, Device::Cpu))).sum(Kind::Float).backward();
        for (name, var) in vs.variables() {
            if !var.requires_grad() {
                continue; // batch-norm running statistics
            }
            let grad = var.grad();
            assert!(grad.defined(), "{variant:?}: {name} got no gradient");
            assert!(grad.abs().sum(Kind::Float).double_value(&[]) > 0.0, "{variant:?}: {name} has a zero gradient");
        }
    }
}

#[test]
fn padded_nodes_do_not_change_the_output() {
    for variant in VARIANTS {
        let cfg = small(variant);
        let (_vs, net) = build(&cfg, 4);
        let obs = random_obs(&cfg, &[3, 1, 4]);
        let padded = obs.mask.logical_not().unsqueeze(-1);
        let garbage = Tensor::randn(obs.nodes.size(), (Kind::Float, Device::Cpu)) * 100.0;
        let other = NetInput { nodes: obs.nodes.where_self(&padded.logical_not(), &garbage), ..clone(&obs) };
        let a = net.q_values(&obs, Mode::EVAL).unwrap();
        let b = net.q_values(&other, Mode::EVAL).unwrap();
        assert!(max_diff(&a, &b) < 1e-5, "{variant:?}: {}", max_diff(&a, &b));
    }
}

#[test]
fn permuting_the_other_vehicles_does_not_change_the_output() {
    for variant in VARIANTS {
        let cfg = small(variant);
        let (_vs, net) = build(&cfg, 5);
        let obs = random_obs(&cfg, &[6, 4]);
        let order = Tensor::from_slice(&[0i64, 4, 2, 5, 1, 3]); // the ego stays first
        let permuted = NetInput {
            bev: obs.bev.shallow_clone(),
            nodes: obs.nodes.index_select(1, &order),
            mask: obs.mask.index_select(1, &order),
        };
        let a = net.q_values(&obs, Mode::EVAL).unwrap();
        let b = net.q_values(&permuted, Mode::EVAL).unwrap();
        assert!(max_diff(&a, &b) < 1e-5, "{variant:?}: {}", max_diff(&a, &b));
    }
}

#[test]
fn eval_is_deterministic_and_noise_changes_train_outputs() {
    for variant in VARIANTS {
        let cfg = small(variant);
        let (_vs, net) = build(&cfg, 6);
        let obs = random_obs(&cfg, &[2, 5]);
        let e1 = net.q_values(&obs, Mode::EVAL).unwrap();
        let e2 = net.q_values(&obs, Mode::EVAL).unwrap();
        assert!(e1.equal(&e2), "{variant:?}: eval must be deterministic");
        let n1 = net.q_values(&obs, Mode::EXPLORE).unwrap();
        let n2 = net.q_values(&obs, Mode::EXPLORE).unwrap();
        assert!(max_diff(&n1, &n2) > 1e-4, "{variant:?}: exploring must resample noise");
    }
}

#[test]
fn a_wrong_observation_shape_is_an_error_not_a_panic() {
    let cfg = small(Variant::DqGat);
    let (_vs, net) = build(&cfg, 7);
    let mut obs = random_obs(&cfg, &[2]);
    obs.nodes = Tensor::zeros([1, 6, 7], (Kind::Float, Device::Cpu));
    let err = net.q_values(&obs, Mode::EVAL).unwrap_err().to_string();
    assert!(err.contains("nodes [B, N, 10]"), "{err}");
    let dense = QNetConfig::paper(Variant::DenseBev);
    let (_vs, net) = build(&dense, 8);
    let err = net.q_values(&QNetConfig::paper(Variant::DqGat).zero_input(1), Mode::EVAL).unwrap_err().to_string();
    assert!(err.contains("[B, 5, H, W]"), "{err}");
}

fn clone(o: &NetInput) -> NetInput {
    NetInput { bev: o.bev.copy(), nodes: o.nodes.copy(), mask: o.mask.copy() }
}

/// The learner's bf16 autocast once rounded Q itself to bf16 (steps of 0.016 at |Q| ≈ 2, coarser
/// than one decision's reward): the trunk may run in bf16, the dueling head must not.
#[test]
fn q_values_under_the_learners_bf16_autocast_are_fp32_not_rounded_to_bf16() {
    for variant in VARIANTS {
        let cfg = small(variant);
        let (vs, net) = build(&cfg, 4);
        let obs = random_obs(&cfg, &[1, 3, 6, 2]);
        let exact = net.q_values(&obs, Mode::EVAL).unwrap();
        let q = dqgat::agent::autocast::bf16_on(Device::Cpu, || net.q_values(&obs, Mode::EVAL)).unwrap().unwrap();
        assert_eq!(q.kind(), Kind::Float, "{variant:?}");
        let rounded = q.to_kind(Kind::BFloat16).to_kind(Kind::Float);
        assert!(max_diff(&q, &rounded) > 0.0, "{variant:?}: every Q is a bf16 number, the head ran in bf16");
        let scale = exact.abs().max().double_value(&[]).max(1e-3);
        assert!(max_diff(&q, &exact) < 0.1 * scale, "{variant:?}: the bf16 trunk only rounds");
        // The mixed-precision graph still trains every parameter (random per-action weights, as
        // in `gradients_reach_every_parameter`).
        let weights = Tensor::randn([4, 5], (Kind::Float, Device::Cpu));
        let q = dqgat::agent::autocast::bf16_on(Device::Cpu, || net.q_values(&obs, Mode::TRAIN)).unwrap().unwrap();
        (q * weights).sum(Kind::Float).backward();
        for (name, var) in vs.variables().into_iter().filter(|(_, v)| v.requires_grad()) {
            let grad = var.grad();
            assert!(grad.defined(), "{variant:?}: {name} got no gradient");
            assert!(grad.abs().sum(Kind::Float).double_value(&[]) > 0.0, "{variant:?}: {name} has a zero gradient");
        }
    }
}
