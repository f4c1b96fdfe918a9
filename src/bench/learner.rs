//! `dqgat bench learner`: gradient steps per second of the D3QN learner (batch 128 by default) for the
//! paper-sized and CPU-sized DQ-GAT (prioritized sampling, double-DQN targets, backward pass,
//! clipping, Adam, priority update: one `train_step`), and the replay memory's figures —
//! bytes per transition and the time to sample and decode a batch on one core, with the
//! BEV handed over bit-packed (the default: the network unpacks it into its float input) and,
//! for comparison, unpacked to u8 planes; and what the network's side of each costs.

use super::infer::bench_nets;
use super::synthetic::{self, Episode};
use super::BenchError;
use crate::agent::d3qn::{D3qn, D3qnConfig};
use crate::agent::nets::{unpack_bev, QNetConfig};
use crate::agent::replay::{BevLayout, BitplaneCodec, PrioritizedReplay, ReplayConfig, Transition};
use rand::SeedableRng;
use serde::Serialize;
use std::time::Instant;
use tch::{Device, Kind};

/// `dqgat bench learner`'s settings.
#[derive(Debug, Clone)]
pub struct LearnerBench {
    /// Transitions per gradient step.
    pub batch: usize,
    /// libtorch intra-op threads.
    pub threads: i32,
    /// Measured gradient steps per network (after one warm-up step).
    pub paper_steps: usize,
    /// Measured gradient steps of the CPU-sized network.
    pub cpu_steps: usize,
    /// Transitions the replay-memory measurement stores.
    pub replay_transitions: usize,
    /// Steps per synthetic episode (consecutive steps share s′).
    pub episode_steps: usize,
    /// Where the learner runs (batches are sampled in host memory and moved there).
    pub device: Device,
}

impl Default for LearnerBench {
    fn default() -> Self {
        LearnerBench {
            batch: 128,
            threads: 2,
            paper_steps: 2,
            cpu_steps: 20,
            replay_transitions: 20_000,
            episode_steps: 100,
            device: Device::Cpu,
        }
    }
}

/// One learner configuration's gradient-step time.
#[derive(Debug, Clone, Serialize)]
pub struct LearnerRow {
    /// `paper` or `cpu`.
    pub net: &'static str,
    /// The target network reuses the online BEV features z(s′) (`D3qnConfig::target_shares_bev_encoder`).
    pub target_shares_bev_encoder: bool,
    /// Forward passes under autocast to bf16 (the learner's device's).
    pub bf16: bool,
    /// Gradient steps timed.
    pub steps: usize,
    /// Median over the timed steps.
    pub seconds_per_step: f64,
    /// Of which: sampling and decoding the batch.
    pub sample_seconds: f64,
}

/// One network size's replay-memory figures.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayFigures {
    /// `paper` or `cpu`.
    pub net: &'static str,
    /// BEV size, e.g. `3×200×280`.
    pub bev: String,
    /// Transitions stored.
    pub transitions: usize,
    /// Replay memory per transition (the replay's own count of its buffers), bytes.
    pub bytes_per_transition: f64,
    /// Resident-memory growth while filling, per transition (allocator overhead included).
    pub rss_bytes_per_transition: f64,
    /// Share of transitions whose s′ is the next transition's s (stored once).
    pub shared_next_fraction: f64,
    /// Time to encode and store one transition, µs.
    pub encode_us_per_transition: f64,
    /// Sampling with the BEV bit-packed (what the learner gets), one thread.
    pub sample_ms_mean: f64,
    /// 95th percentile of the same, ms.
    pub sample_ms_p95: f64,
    /// Sampling with the BEV unpacked to u8 planes, one thread.
    pub sample_unpacked_ms_mean: f64,
    /// The network's side, on the learner's threads, per batch (s or s′): bit-packed → float
    /// planes, and the u8 → float conversion it replaces.
    pub unpack_to_float_ms: f64,
    /// The u8 → float conversion of an unpacked batch, ms.
    pub u8_to_float_ms: f64,
    /// bytes_per_transition × 500K.
    pub projected_gib_at_500k: f64,
}

/// Every figure of `dqgat bench learner`.
#[derive(Debug, Clone, Serialize)]
pub struct LearnerReport {
    /// libtorch intra-op threads.
    pub threads: i32,
    /// Transitions per gradient step.
    pub batch: usize,
    /// Where the learner ran ([`crate::agent::device::describe`]).
    pub device: String,
    /// One row per network × configuration.
    pub rows: Vec<LearnerRow>,
    /// Replay figures per network size.
    pub replay: Vec<ReplayFigures>,
}

/// A replay of `count` synthetic transitions at `net`'s BEV size in episodes of `episode_steps`.
pub fn filled_replay(
    net: &QNetConfig,
    count: usize,
    episode_steps: usize,
    capacity: usize,
) -> Result<PrioritizedReplay<BitplaneCodec>, BenchError> {
    let mut replay =
        PrioritizedReplay::new(ReplayConfig { capacity, ..ReplayConfig::default() }, synthetic::codec_for(net)?)?;
    let mut pushed = 0;
    for episode in 0.. {
        let mut scene = Episode::new(episode as u64);
        let mut obs = synthetic::frame_for(net, &mut scene);
        for t in 0..episode_steps {
            if pushed == count {
                return Ok(replay);
            }
            let next = synthetic::frame_for(net, &mut scene);
            let done = t + 1 == episode_steps;
            replay
                .push(episode, Transition { obs: &obs, action: (t % 5) as i64, reward: 0.5, next_obs: &next, done })?;
            obs = next;
            pushed += 1;
        }
    }
    unreachable!("the loop returns once `count` transitions are pushed")
}

fn resident_bytes() -> f64 {
    crate::telemetry::procstat::resident_mb().unwrap_or(0.0) * 1e6
}

/// Warm-up steps of the CPU-sized net: the first steps pay for oneDNN kernel generation and for
/// growing the heap; in the first learner of a process its steps stay several times slower for
/// tens of steps (measured), so 40 (about 10 s).
pub(super) const CPU_WARMUP_STEPS: usize = 40;

/// The median seconds of `steps` gradient steps (at least one) after `warmup` untimed ones: the
/// median is robust to the other processes that share this VM's two cores.
pub(super) fn median_step_seconds(
    learner: &mut D3qn,
    replay: &mut PrioritizedReplay<BitplaneCodec>,
    warmup: usize,
    steps: usize,
) -> Result<f64, BenchError> {
    for _ in 0..warmup {
        learner.train_step(replay)?;
    }
    let mut times: Vec<f64> = (0..steps.max(1))
        .map(|_| {
            let t = Instant::now();
            learner.train_step(replay).map(|_| t.elapsed().as_secs_f64())
        })
        .collect::<Result<_, _>>()?;
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

impl LearnerBench {
    /// Measures the replay figures first (so freed tensors do not hide memory growth), then the gradient steps.
    pub fn run(&self) -> Result<LearnerReport, BenchError> {
        crate::agent::tune_allocator();
        tch::set_num_threads(self.threads);
        // Replay figures first, so that resident-memory growth is not hidden by freed tensors.
        let replay = bench_nets().iter().map(|(name, net)| self.replay_figures(name, net)).collect::<Result<_, _>>()?;
        let mut rows = Vec::new();
        for (name, net) in bench_nets() {
            let steps = if name == "paper" { self.paper_steps } else { self.cpu_steps };
            if steps == 0 {
                continue; // e.g. --paper-steps 0 skips the paper-sized net
            }
            let mut memory = filled_replay(&net, 4 * self.batch, 32, 4 * self.batch)?;
            for (shares, bf16) in [(true, false), (true, true), (false, false)] {
                rows.push(self.measure(name, &net, shares, bf16, steps, &mut memory)?);
            }
        }
        let device = crate::agent::device::describe(self.device);
        Ok(LearnerReport { threads: self.threads, batch: self.batch, device, rows, replay })
    }

    fn measure(
        &self,
        name: &'static str,
        net: &QNetConfig,
        shares: bool,
        bf16: bool,
        steps: usize,
        replay: &mut PrioritizedReplay<BitplaneCodec>,
    ) -> Result<LearnerRow, BenchError> {
        let cfg =
            D3qnConfig { batch_size: self.batch, target_shares_bev_encoder: shares, bf16, ..D3qnConfig::default() };
        let mut learner = D3qn::new(net, cfg, self.device)?;
        let warmup = if name == "paper" { 1 } else { CPU_WARMUP_STEPS };
        let seconds_per_step = median_step_seconds(&mut learner, replay, warmup, steps)?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let start = Instant::now();
        for _ in 0..5 {
            drop(replay.sample(self.batch, &mut rng)?);
        }
        let sample_seconds = start.elapsed().as_secs_f64() / 5.0;
        Ok(LearnerRow { net: name, target_shares_bev_encoder: shares, bf16, steps, seconds_per_step, sample_seconds })
    }

    /// Fills a replay with consecutive synthetic steps and times batch sampling on one thread.
    fn replay_figures(&self, name: &'static str, net: &QNetConfig) -> Result<ReplayFigures, BenchError> {
        let n = self.replay_transitions.max(self.batch);
        let rss_before = resident_bytes();
        let start = Instant::now();
        let mut replay = filled_replay(net, n, self.episode_steps, n)?;
        let encode_us_per_transition = start.elapsed().as_secs_f64() * 1e6 / n as f64;
        let rss_after = resident_bytes();
        tch::set_num_threads(1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut sample_times = |replay: &mut PrioritizedReplay<BitplaneCodec>| -> Result<Vec<f64>, BenchError> {
            let mut times: Vec<f64> = (0..50)
                .map(|_| {
                    let t = Instant::now();
                    let batch = replay.sample(self.batch, &mut rng);
                    let ms = t.elapsed().as_secs_f64() * 1e3;
                    batch.map(|_| ms)
                })
                .collect::<Result<_, _>>()?;
            times.sort_by(f64::total_cmp);
            Ok(times)
        };
        replay.set_bev_layout(BevLayout::Unpacked);
        let unpacked = sample_times(&mut replay)?;
        replay.set_bev_layout(BevLayout::Packed);
        let times = sample_times(&mut replay)?;
        tch::set_num_threads(self.threads);
        let (unpack_to_float_ms, u8_to_float_ms) = self.network_side(net, &mut replay)?;
        let bytes_per_transition = replay.memory_bytes() as f64 / n as f64;
        Ok(ReplayFigures {
            net: name,
            bev: format!("{}×{}×{}", 3, net.bev_spec.height, net.bev_spec.width),
            transitions: n,
            bytes_per_transition,
            rss_bytes_per_transition: (rss_after - rss_before) / n as f64,
            shared_next_fraction: replay.shared_next_count() as f64 / n as f64,
            encode_us_per_transition,
            sample_ms_mean: times.iter().sum::<f64>() / times.len() as f64,
            sample_ms_p95: times[times.len() * 95 / 100],
            sample_unpacked_ms_mean: unpacked.iter().sum::<f64>() / unpacked.len() as f64,
            unpack_to_float_ms,
            u8_to_float_ms,
            projected_gib_at_500k: bytes_per_transition * 500_000.0 / (1u64 << 30) as f64,
        })
    }
}

impl LearnerBench {
    /// Best-of-20 ms, on the learner's threads, of turning one sampled batch's BEV into the float
    /// planes the encoder reads: from bit-packed (now) and from u8 planes (before).
    fn network_side(
        &self,
        net: &QNetConfig,
        replay: &mut PrioritizedReplay<BitplaneCodec>,
    ) -> Result<(f64, f64), BenchError> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let packed = replay.sample(self.batch, &mut rng)?.obs.bev;
        let planes = [3, net.bev_spec.height, net.bev_spec.width];
        let unpacked = unpack_bev(&packed, planes, Kind::Uint8)?;
        let best = |f: &dyn Fn() -> Result<tch::Tensor, crate::agent::AgentError>| -> Result<f64, BenchError> {
            let mut best = f64::MAX;
            for _ in 0..20 {
                let t = Instant::now();
                drop(f()?);
                best = best.min(t.elapsed().as_secs_f64() * 1e3);
            }
            Ok(best)
        };
        let from_packed = best(&|| unpack_bev(&packed, planes, Kind::Float))?;
        let from_u8 = best(&|| Ok(unpacked.to_kind(Kind::Float)))?;
        Ok((from_packed, from_u8))
    }
}

impl LearnerReport {
    /// The report as Markdown tables.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "learner on {}, torch threads: {}, batch {}\n\n| net | Q̂ shares the BEV encoder | forward | steps timed | median s/step | steps/s | of which sampling, ms |\n|---|---|---|---:|---:|---:|---:|\n",
            self.device, self.threads, self.batch
        );
        for r in &self.rows {
            s += &format!(
                "| {} | {} | {} | {} | {:.3} | {:.2} | {:.1} |\n",
                r.net,
                if r.target_shares_bev_encoder { "yes (paper)" } else { "no" },
                if r.bf16 { "bf16 autocast" } else { "fp32" },
                r.steps,
                r.seconds_per_step,
                1.0 / r.seconds_per_step,
                r.sample_seconds * 1e3
            );
        }
        s += &format!(
            "\nreplay memory (synthetic episodes, bit-plane + lz4 codec, s′ shared within episodes; sampling on 1 thread; \
             the network's BEV conversion per batch on the learner's threads):\n\n\
             | net | BEV | transitions | bytes/transition | RSS growth/transition | s′ shared | encode µs/transition | \
             sample {b} mean ms (packed) | p95 ms | sample {b} mean ms (unpacked u8) | net: packed → float ms | net: u8 → float ms | projected at 500K |\n\
             |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            b = self.batch
        );
        for m in &self.replay {
            s += &format!(
                "| {} | {} | {} | {:.0} | {:.0} | {:.0} % | {:.0} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} GiB |\n",
                m.net,
                m.bev,
                m.transitions,
                m.bytes_per_transition,
                m.rss_bytes_per_transition,
                m.shared_next_fraction * 100.0,
                m.encode_us_per_transition,
                m.sample_ms_mean,
                m.sample_ms_p95,
                m.sample_unpacked_ms_mean,
                m.unpack_to_float_ms,
                m.u8_to_float_ms,
                m.projected_gib_at_500k
            );
        }
        s
    }
}
