//! `dqgat bench infer`: forward passes per second of the paper-sized and CPU-sized DQ-GAT in
//! evaluation mode, at several batch sizes, under the execution options that matter on a CPU:
//! autograd on or off (`tch::no_grad`), NCHW or channels-last tensors, fp32 or bf16 (oneDNN runs
//! bf16 convolutions on AMX/AVX-512-BF16 where the CPU has them), and the fused inference copy
//! (`agent::nets::InferenceNet`: batch norm folded into the convolutions, in NCHW, channels-last,
//! oneDNN's own blocked layout with prepacked weights, or channels-last with prepacked weights and
//! bias/ReLU/add fused into the convolutions; `InferenceOptions::fp32_for` picks what `QPolicy`
//! drives with). Then the paper net's BEV encoder alone, to compare with other runtimes'
//! ResNet-18 (benches/ort_resnet18.py). Inputs are synthetic scenes.

use super::synthetic::{self, Episode};
use super::BenchError;
use crate::agent::nets::bev_encoder::{channels_last, convert_to_channels_last};
use crate::agent::nets::flops::forward_macs;
use crate::agent::nets::inference::{bf16_kernels_available, FusedBevEncoder};
use crate::agent::nets::{
    parameter_count, unpack_bev, InferenceLayout, InferenceNet, InferenceOptions, Mode, NetInput, QNet, QNetConfig,
    Variant,
};
use crate::agent::replay::ObservationCodec;
use serde::Serialize;
use std::time::Instant;
use tch::{nn, Device, Kind};

/// How a forward pass is executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Execution {
    /// fp32, NCHW, autograd recording (what a naive caller gets).
    Autograd,
    /// fp32, NCHW, inside `tch::no_grad`.
    NoGrad,
    /// fp32, channels-last weights and input, `no_grad`.
    ChannelsLast,
    /// bf16 weights and input, channels-last, `no_grad`.
    Bf16ChannelsLast,
    /// The fused inference copy (batch norm folded), fp32 NCHW.
    FusedNchw,
    /// Fused, fp32 channels-last (oneDNN reorders the weights per call).
    FusedChannelsLast,
    /// Fused, fp32, oneDNN blocked tensors with prepacked weights.
    FusedMkldnn,
    /// Fused, bf16, oneDNN blocked tensors.
    Bf16FusedMkldnn,
    /// Fused, fp32, channels-last with prepacked weights and fused post-ops (what
    /// `InferenceOptions::fp32_for` picks for the paper net at batch 1).
    FusedOneDnn,
    /// The same in bf16.
    Bf16FusedOneDnn,
}

impl Execution {
    /// Every execution, in the report's order.
    pub const ALL: [Execution; 10] = [
        Execution::Autograd,
        Execution::NoGrad,
        Execution::ChannelsLast,
        Execution::Bf16ChannelsLast,
        Execution::FusedNchw,
        Execution::FusedChannelsLast,
        Execution::FusedMkldnn,
        Execution::Bf16FusedMkldnn,
        Execution::FusedOneDnn,
        Execution::Bf16FusedOneDnn,
    ];

    /// The execution as the report's tables name it, e.g. `fp32 NCHW, no_grad`.
    pub fn label(self) -> &'static str {
        match self {
            Execution::Autograd => "fp32 NCHW, autograd on",
            Execution::NoGrad => "fp32 NCHW, no_grad",
            Execution::ChannelsLast => "fp32 channels-last, no_grad",
            Execution::Bf16ChannelsLast => "bf16 channels-last, no_grad",
            Execution::FusedNchw => "fused BN, fp32 NCHW",
            Execution::FusedChannelsLast => "fused BN, fp32 channels-last",
            Execution::FusedMkldnn => "fused BN, fp32 oneDNN blocked",
            Execution::Bf16FusedMkldnn => "fused BN, bf16 oneDNN blocked",
            Execution::FusedOneDnn => "fused BN + post-ops, fp32 prepacked channels-last",
            Execution::Bf16FusedOneDnn => "fused BN + post-ops, bf16 prepacked channels-last",
        }
    }

    /// The inference copy's options, for the fused executions.
    pub fn fused(self) -> Option<InferenceOptions> {
        let (layout, kind) = match self {
            Execution::FusedNchw => (InferenceLayout::Nchw, Kind::Float),
            Execution::FusedChannelsLast => (InferenceLayout::ChannelsLast, Kind::Float),
            Execution::FusedMkldnn => (InferenceLayout::Mkldnn, Kind::Float),
            Execution::Bf16FusedMkldnn => (InferenceLayout::Mkldnn, Kind::BFloat16),
            Execution::FusedOneDnn => (InferenceLayout::Fused, Kind::Float),
            Execution::Bf16FusedOneDnn => (InferenceLayout::Fused, Kind::BFloat16),
            _ => return None,
        };
        Some(InferenceOptions { layout, kind })
    }
}

/// `dqgat bench infer`'s settings.
#[derive(Debug, Clone)]
pub struct InferBench {
    /// Batch sizes to measure.
    pub batches: Vec<i64>,
    /// libtorch intra-op threads.
    pub threads: i32,
    /// Seconds measured per (network, execution, batch) cell.
    pub seconds: f64,
    /// Executions to measure.
    pub executions: Vec<Execution>,
    /// Which of "paper" and "cpu" to measure.
    pub nets: Vec<String>,
}

impl Default for InferBench {
    fn default() -> Self {
        InferBench {
            batches: vec![1, 8, 32],
            threads: 2,
            seconds: 3.0,
            executions: Execution::ALL.to_vec(),
            nets: vec!["paper".into(), "cpu".into()],
        }
    }
}

/// One network × execution × batch cell.
#[derive(Debug, Clone, Serialize)]
pub struct InferRow {
    /// `paper` or `cpu`.
    pub net: &'static str,
    /// How the forward pass ran.
    pub execution: Execution,
    /// Observations per forward pass.
    pub batch: i64,
    /// From the median call time.
    pub calls_per_s: f64,
    /// Observations per second: calls/s × batch.
    pub samples_per_s: f64,
    /// From the fastest call (what an unloaded machine approaches).
    pub best_calls_per_s: f64,
    /// Largest |ΔQ| against fp32 NCHW on the same input (precision check for bf16).
    pub max_q_error: f64,
}

/// One network's size.
#[derive(Debug, Clone, Serialize)]
pub struct NetSummary {
    /// `paper` or `cpu`.
    pub net: &'static str,
    /// Trainable parameters.
    pub parameters: i64,
    /// Floating-point operations of one observation's forward pass (2 per multiply-accumulate), GFLOP.
    pub gflops_per_sample: f64,
}

/// The paper net's BEV encoder alone (a bare ResNet-18 on 3 × 200 × 280, batch 1), to compare
/// with other runtimes' ResNet-18 (benches/ort_resnet18.py runs ONNX Runtime's).
#[derive(Debug, Clone, Serialize)]
pub struct EncoderRow {
    /// How the encoder ran (a fused execution).
    pub execution: Execution,
    /// From the median call time.
    pub calls_per_s: f64,
    /// From the fastest call.
    pub best_calls_per_s: f64,
}

/// Every figure of `dqgat bench infer`.
#[derive(Debug, Clone, Serialize)]
pub struct InferReport {
    /// libtorch intra-op threads.
    pub threads: i32,
    /// Size of each network measured.
    pub nets: Vec<NetSummary>,
    /// One row per network × execution × batch.
    pub rows: Vec<InferRow>,
    /// The paper net's BEV encoder alone, per fused execution (empty unless batch 1 and `paper` ran).
    pub encoder_rows: Vec<EncoderRow>,
    /// Executions not measured because this CPU cannot run them (bf16 oneDNN without AVX-512).
    pub left_out: Vec<Execution>,
}

/// The two sizes every agent benchmark measures.
pub fn bench_nets() -> [(&'static str, QNetConfig); 2] {
    [("paper", QNetConfig::paper(Variant::DqGat)), ("cpu", QNetConfig::cpu(Variant::DqGat))]
}

/// `batch` synthetic observations (32 node slots, a 3-plane BEV of `cfg`'s size) as float tensors.
pub fn synthetic_batch(cfg: &QNetConfig, batch: i64, seed: u64) -> NetInput {
    let codec = synthetic::codec_for(cfg).expect("the synthetic shape is valid");
    let frame = |i: i64| synthetic::frame_for(cfg, &mut Episode::new(seed + i as u64));
    let stored: Vec<_> = (0..batch).map(|i| codec.encode(&frame(i)).expect("valid")).collect();
    let obs = codec.decode_batch(&stored.iter().collect::<Vec<_>>());
    let (planes, _) = cfg.input_shapes();
    let bev = unpack_bev(&obs.bev, [3, planes[1], planes[2]], Kind::Float).expect("the codec packs this shape");
    NetInput { bev, ..obs }
}

fn prepared(obs: &NetInput, execution: Execution) -> NetInput {
    match execution {
        Execution::Autograd | Execution::NoGrad => obs.to_device(Device::Cpu),
        // The inference copy converts and lays out its input itself.
        Execution::FusedNchw
        | Execution::FusedChannelsLast
        | Execution::FusedMkldnn
        | Execution::Bf16FusedMkldnn
        | Execution::FusedOneDnn
        | Execution::Bf16FusedOneDnn => obs.to_device(Device::Cpu),
        Execution::ChannelsLast => NetInput { bev: channels_last(&obs.bev), ..obs.to_device(Device::Cpu) },
        Execution::Bf16ChannelsLast => NetInput {
            bev: channels_last(&obs.bev.to_kind(Kind::BFloat16)),
            nodes: obs.nodes.to_kind(Kind::BFloat16),
            mask: obs.mask.shallow_clone(),
        },
    }
}

/// Calls per second of `f`: the inverse of the median call time (robust to the other processes
/// that share this VM's two cores) and of the fastest call, after five warm-up calls (oneDNN
/// generates its kernels on the first ones), over about `seconds` and ≥ 5 calls.
fn rate(seconds: f64, mut f: impl FnMut()) -> (f64, f64) {
    (0..5).for_each(|_| f());
    let start = Instant::now();
    let mut times = Vec::new();
    while times.len() < 5 || start.elapsed().as_secs_f64() < seconds {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (1.0 / times[times.len() / 2], 1.0 / times[0])
}

impl InferBench {
    /// Builds each network (seeded weights) and measures every execution at every batch size.
    pub fn run(&self) -> Result<InferReport, BenchError> {
        crate::agent::tune_allocator();
        tch::set_num_threads(self.threads);
        let runs = |e: &Execution| e.fused().is_none_or(|o| o.kind != Kind::BFloat16 || bf16_kernels_available());
        let (executions, left_out) = self.executions.iter().copied().partition(runs);
        let plan = InferBench { executions, ..self.clone() };
        let mut report = InferReport {
            threads: self.threads,
            nets: Vec::new(),
            rows: Vec::new(),
            encoder_rows: Vec::new(),
            left_out,
        };
        for (name, cfg) in bench_nets().into_iter().filter(|(n, _)| self.nets.iter().any(|m| m == n)) {
            tch::manual_seed(0);
            let vs = nn::VarStore::new(Device::Cpu);
            let net = QNet::new(&vs.root(), &cfg)?;
            let gflops = 2.0 * forward_macs(&cfg, cfg.max_nodes).total() / 1e9;
            report.nets.push(NetSummary { net: name, parameters: parameter_count(&vs), gflops_per_sample: gflops });
            for &batch in &self.batches {
                plan.measure(name, &cfg, &vs, &net, batch, &mut report.rows)?;
            }
            if name == "paper" && self.batches.contains(&1) {
                report.encoder_rows = plan.encoder_alone(&cfg, &net)?;
            }
        }
        Ok(report)
    }

    /// The fused executions of the paper net's BEV encoder alone at batch 1.
    fn encoder_alone(&self, cfg: &QNetConfig, net: &QNet) -> Result<Vec<EncoderRow>, BenchError> {
        let bev = synthetic_batch(cfg, 1, 1000).bev;
        let mut rows = Vec::new();
        for execution in self.executions.iter().copied() {
            let Some(options) = execution.fused() else { continue };
            let encoder = tch::no_grad(|| FusedBevEncoder::new(net.bev_encoder(), options))?;
            let (calls_per_s, best_calls_per_s) = rate(self.seconds, || drop(tch::no_grad(|| encoder.forward(&bev))));
            rows.push(EncoderRow { execution, calls_per_s, best_calls_per_s });
        }
        Ok(rows)
    }

    /// Every execution at one batch size; each gets a fresh copy of the weights in its layout.
    fn measure(
        &self,
        name: &'static str,
        cfg: &QNetConfig,
        base: &nn::VarStore,
        net: &QNet,
        batch: i64,
        rows: &mut Vec<InferRow>,
    ) -> Result<(), BenchError> {
        let obs = synthetic_batch(cfg, batch, 1000);
        let reference = tch::no_grad(|| net.q_values(&obs, Mode::EVAL))?;
        for &execution in &self.executions {
            let mut vs = nn::VarStore::new(Device::Cpu);
            let net = QNet::new(&vs.root(), cfg)?;
            vs.copy(base).map_err(crate::agent::AgentError::from)?;
            let input = prepared(&obs, execution);
            let (q, (calls_per_s, best_calls_per_s)) = match execution.fused() {
                Some(options) => {
                    let fused = InferenceNet::new(vs, net, options)?;
                    (fused.q_values(&input)?, rate(self.seconds, || drop(fused.q_values(&input))))
                }
                None => {
                    if execution == Execution::Bf16ChannelsLast {
                        vs.bfloat16();
                    }
                    if matches!(execution, Execution::ChannelsLast | Execution::Bf16ChannelsLast) {
                        convert_to_channels_last(&vs);
                    }
                    let forward = || net.q_values(&input, Mode::EVAL).map(|q| q.to_kind(Kind::Float));
                    let q = tch::no_grad(forward)?;
                    let rates = if execution == Execution::Autograd {
                        rate(self.seconds, || drop(forward()))
                    } else {
                        rate(self.seconds, || drop(tch::no_grad(forward)))
                    };
                    (q, rates)
                }
            };
            rows.push(InferRow {
                net: name,
                execution,
                batch,
                calls_per_s,
                samples_per_s: calls_per_s * batch as f64,
                best_calls_per_s,
                max_q_error: (q - &reference).abs().max().double_value(&[]),
            });
        }
        Ok(())
    }
}

impl InferReport {
    /// The report as Markdown tables.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "torch threads: {}\n\n| net | parameters | GFLOP/sample (32 nodes) |\n|---|---:|---:|\n",
            self.threads
        );
        for n in &self.nets {
            s += &format!("| {} | {} | {:.3} |\n", n.net, n.parameters, n.gflops_per_sample);
        }
        s += "\n| net | execution | batch | forwards/s (median) | samples/s | forwards/s (fastest call) | max abs ΔQ vs fp32 |\n\
              |---|---|---:|---:|---:|---:|---:|\n";
        for r in &self.rows {
            s += &format!(
                "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1e} |\n",
                r.net,
                r.execution.label(),
                r.batch,
                r.calls_per_s,
                r.samples_per_s,
                r.best_calls_per_s,
                r.max_q_error
            );
        }
        if !self.encoder_rows.is_empty() {
            s += "\nthe paper net's BEV encoder alone (ResNet-18, 3×200×280, batch 1):\n\n\
                  | execution | forwards/s (median) | forwards/s (fastest call) |\n|---|---:|---:|\n";
            for r in &self.encoder_rows {
                s += &format!("| {} | {:.1} | {:.1} |\n", r.execution.label(), r.calls_per_s, r.best_calls_per_s);
            }
        }
        if !self.left_out.is_empty() {
            let names: Vec<_> = self.left_out.iter().map(|e| e.label()).collect();
            s += &format!("\nleft out ({}): {}\n", names.join("; "), crate::agent::nets::BF16_UNSUPPORTED);
        }
        s
    }
}
