//! `dqgat bench train`: env steps/s and gradient steps/s of the training system on this machine,
//! with where the time went (SUMO, observations, replay encoding, inference, the update-ratio
//! gate, the learner), in two phases: collection alone (learner paused: no gradient steps, actors
//! never wait) and end to end at the config's update ratio. Plus the acting network's forward time
//! at batch 1 and at the actor count, which decides batched inference against per-actor copies.

use crate::agent::nets::inference::FusedBevEncoder;
use crate::agent::nets::{InferenceOptions, Mode, QNet};
use crate::train::{self, TrainConfig, TrainPlan, TrainSummary};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// `dqgat bench train`'s settings.
pub struct TrainBench {
    /// The training configuration measured (its wall time, checkpoints and demos overridden).
    pub config: TrainConfig,
    /// Its name in the report, e.g. `cpu`.
    pub config_name: String,
    /// The scenario catalog directory.
    pub catalog: PathBuf,
    /// Seconds per phase.
    pub seconds: f64,
}

/// Both phases' training summaries and the acting network's forward time.
pub struct TrainBenchReport {
    /// The configuration's name.
    pub config_name: String,
    /// Actors (each with its own SUMO).
    pub actors: usize,
    /// The learner's batch size.
    pub batch: usize,
    /// Each phase's name and summary: collection alone, then end to end.
    pub phases: Vec<(&'static str, TrainSummary)>,
    /// Forward ms of the acting network at batch 1 and at the actor count.
    pub forward_ms: (f64, f64),
}

impl TrainBench {
    /// Trains for `seconds` in each phase, in a temporary folder, then times the acting network.
    pub fn run(&self) -> Result<TrainBenchReport, train::TrainError> {
        let mut phases = Vec::new();
        for (name, collect_only) in [("collection only (learner paused)", true), ("end to end", false)] {
            let mut cfg = self.config.clone();
            cfg.run.wall_s = self.seconds;
            cfg.run.env_steps = 0;
            cfg.run.checkpoint_every = u64::MAX / 2;
            cfg.run.log_every = u64::MAX / 2;
            // The steady state is measured: the demonstration phase and pre-training come once per run.
            cfg.demos.episodes_per_actor = 0;
            if collect_only {
                cfg.schedule.updates = 0;
                cfg.schedule.max_lead = 0;
            } else {
                // Start learning within seconds rather than after the full warm-up.
                cfg.schedule.warmup = cfg.learner.batch_size.max(cfg.schedule.warmup.min(2000));
            }
            let out = tempfile::tempdir().map_err(|e| train::TrainError::io("cannot create a temporary folder", e))?;
            let mut plan = TrainPlan::new(cfg, out.path().to_path_buf(), None, &self.catalog)?;
            plan.progress = false;
            plan.final_checkpoint = false;
            phases.push((name, train::train(&plan)?));
        }
        Ok(TrainBenchReport {
            config_name: self.config_name.clone(),
            actors: self.config.run.actors,
            batch: self.config.learner.batch_size,
            phases,
            forward_ms: self.forward_ms()?,
        })
    }

    /// Median forward time of the acting network as the inference service runs it (BN-folded BEV
    /// encoder, noisy layers on, no autograd), ms.
    fn forward_ms(&self) -> Result<(f64, f64), train::TrainError> {
        tch::set_num_threads(self.config.run.inference_threads as i32); // as the service runs
        let cfg = self.config.net();
        let vs = tch::nn::VarStore::new(tch::Device::Cpu);
        let net = QNet::new(&(vs.root() / "q"), &cfg)?;
        let fused = tch::no_grad(|| {
            FusedBevEncoder::new(net.bev_encoder(), InferenceOptions::fp32_for(&cfg, self.config.run.actors as i64))
        })?;
        let time = |batch: i64| -> Result<f64, train::TrainError> {
            let obs = cfg.zero_input(batch);
            let mut times = Vec::new();
            for i in 0..25 {
                let t0 = Instant::now();
                drop(tch::no_grad(|| -> Result<_, crate::agent::AgentError> {
                    let z = fused.forward(&net.float_bev(&obs.bev)?)?;
                    Ok(net.forward_from_bev_features(&z, &obs, Mode::EXPLORE)?.q)
                })?);
                if i >= 5 {
                    times.push(t0.elapsed().as_secs_f64() * 1e3);
                }
            }
            times.sort_by(f64::total_cmp);
            Ok(times[times.len() / 2])
        };
        Ok((time(1)?, time(self.config.run.actors as i64)?))
    }
}

impl TrainBenchReport {
    /// A phase's env steps/s, gradient steps/s and samples learned/s (gradient steps/s × batch).
    pub fn rates(&self, p: &TrainSummary) -> (f64, f64, f64) {
        let wall = p.wall_s.max(1e-9);
        let grad = p.grad_steps_this_run as f64 / wall;
        (p.env_steps_this_run as f64 / wall, grad, grad * self.batch as f64)
    }

    /// The report as Markdown tables.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
        let _ =
            writeln!(s, "config {}: {} actors, batch {}, {cores} cores\n", self.config_name, self.actors, self.batch);
        let _ = writeln!(s, "| phase | s | env steps/s | gradient steps/s | samples learned/s | SUMO | observation | replay encoding | waiting for inference | waiting for the learner (gate) | mean inference batch | learner: learning | of it sampling | learner: storing | learner: idle |");
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for (name, p) in &self.phases {
            let steps = p.env_steps_this_run.max(1) as f64;
            let sum =
                |f: fn(&crate::train::actor::ActorTimes) -> f64| p.actors.iter().map(f).sum::<f64>() / steps * 1e3;
            let batch = p.inference.requests as f64 / p.inference.batches.max(1) as f64;
            let share = |x: f64| format!("{:.0} %", 100.0 * x / p.wall_s.max(1e-9));
            let (env_per_s, grad_per_s, samples_per_s) = self.rates(p);
            let _ = writeln!(
                s,
                "| {name} | {:.0} | {:.0} | {:.2} | {:.0} | {:.2} ms | {:.2} ms | {:.2} ms | {:.2} ms | {:.2} ms | {batch:.1} | {} | {} | {} | {} |",
                p.wall_s,
                env_per_s,
                grad_per_s,
                samples_per_s,
                sum(|t| t.sumo_s),
                sum(|t| t.observe_s),
                sum(|t| t.encode_s),
                sum(|t| t.infer_s),
                sum(|t| t.gate_s),
                share(p.learner.learn_s),
                share(p.learner.sample_s),
                share(p.learner.push_s),
                share(p.learner.idle_s),
            );
        }
        let _ = writeln!(s, "\nActor times are summed over actors per env step (threads overlap, so they can exceed 1/rate); learner shares are of wall time.");
        let (one, many) = self.forward_ms;
        let _ = writeln!(
            s,
            "Acting network forward: {one:.2} ms at batch 1, {many:.2} ms at batch {} ({:.2} ms per actor): one batched service {} per-actor copies.",
            self.actors,
            many / self.actors as f64,
            if many < one * self.actors as f64 { "beats" } else { "loses to" }
        );
        s
    }
}

/// The end-to-end phase of several configs side by side: env steps/s, gradient steps/s and
/// samples learned/s (gradient steps/s × batch), each relative to the first config's.
pub fn side_by_side(reports: &[TrainBenchReport]) -> String {
    let end_to_end = |r: &TrainBenchReport| r.phases.last().map_or((0.0, 0.0, 0.0), |(_, p)| r.rates(p));
    let first = reports.first().map_or(1.0, |r| end_to_end(r).2.max(1e-9));
    let mut s = String::from(
        "end to end, side by side:\n\n| config | actors | batch | env steps/s | gradient steps/s | samples learned/s | × the first |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in reports {
        let (env, grad, samples) = end_to_end(r);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {env:.0} | {grad:.2} | {samples:.0} | {:.2} |",
            r.config_name,
            r.actors,
            r.batch,
            samples / first
        );
    }
    s
}
