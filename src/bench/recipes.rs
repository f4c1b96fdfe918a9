//! `dqgat bench learner --config A --config B …`: the learner of each training config as that
//! config builds it (its network on its BEV, batch size, bf16, target sharing, device, libtorch
//! threads), timed on the same synthetic replay, side by side. The figure that compares recipes
//! is samples learned per second (gradient steps/s × batch), not gradient steps/s alone: a
//! recipe that halves the batch doubles its steps and learns no faster.

use super::learner::{filled_replay, median_step_seconds, CPU_WARMUP_STEPS};
use super::BenchError;
use crate::agent::d3qn::D3qn;
use crate::train::TrainConfig;
use std::fmt::Write as _;

/// One config's learner, timed.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecipeRow {
    /// The config's name (its path as given).
    pub name: String,
    /// BEV planes × height × width.
    pub bev: String,
    /// Transitions per gradient step.
    pub batch: usize,
    /// Forward passes under bf16 autocast (as the config resolved it on this machine).
    pub bf16: bool,
    /// libtorch threads the learner used (`run.torch_threads`).
    pub threads: usize,
    /// Median seconds per gradient step.
    pub seconds_per_step: f64,
}

impl RecipeRow {
    /// Gradient steps per second.
    pub fn steps_per_s(&self) -> f64 {
        1.0 / self.seconds_per_step
    }

    /// Samples learned per second: gradient steps/s × batch.
    pub fn samples_per_s(&self) -> f64 {
        self.batch as f64 / self.seconds_per_step
    }
}

/// Times `steps` gradient steps (after 40 warm-up steps) of each named config's learner.
pub fn measure(configs: &[(String, TrainConfig)], steps: usize) -> Result<Vec<RecipeRow>, BenchError> {
    crate::agent::tune_allocator();
    let mut rows = Vec::new();
    for (name, cfg) in configs {
        let threads = cfg.run.learner_threads();
        tch::set_num_threads(threads as i32);
        let net = cfg.net();
        let batch = cfg.learner.batch_size;
        let device = cfg.learner.device.resolve()?;
        let mut replay = filled_replay(&net, 4 * batch, 32, 4 * batch)?;
        let mut learner = D3qn::new(&net, cfg.learner.clone(), device)?;
        let seconds_per_step = median_step_seconds(&mut learner, &mut replay, CPU_WARMUP_STEPS, steps)?;
        rows.push(RecipeRow {
            name: name.clone(),
            bev: format!("3×{}×{}", net.bev_spec.height, net.bev_spec.width),
            batch,
            bf16: cfg.learner.bf16,
            threads,
            seconds_per_step,
        });
    }
    Ok(rows)
}

/// The rows as a Markdown table, each relative to the first.
pub fn markdown(rows: &[RecipeRow]) -> String {
    let mut s = String::from(
        "| config | BEV | batch | forward | threads | median s/step | gradient steps/s | samples learned/s | × the first |\n\
         |---|---|---:|---|---:|---:|---:|---:|---:|\n",
    );
    let first = rows.first().map_or(1.0, RecipeRow::samples_per_s);
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.3} | {:.2} | {:.0} | {:.2} |",
            r.name,
            r.bev,
            r.batch,
            if r.bf16 { "bf16 autocast" } else { "fp32" },
            r.threads,
            r.seconds_per_step,
            r.steps_per_s(),
            r.samples_per_s(),
            r.samples_per_s() / first
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_learned_are_steps_times_batch_and_relative_to_the_first() {
        let row = |name: &str, batch, s| RecipeRow {
            name: name.into(),
            bev: "3×100×140".into(),
            batch,
            bf16: false,
            threads: 2,
            seconds_per_step: s,
        };
        let rows = [row("old", 64, 0.2), row("new", 128, 0.1)];
        assert_eq!(rows[0].samples_per_s(), 320.0);
        assert_eq!(rows[1].steps_per_s(), 10.0);
        let table = markdown(&rows);
        assert!(table.contains("| old | 3×100×140 | 64 | fp32 | 2 | 0.200 | 5.00 | 320 | 1.00 |"), "{table}");
        assert!(table.contains("| new | 3×100×140 | 128 | fp32 | 2 | 0.100 | 10.00 | 1280 | 4.00 |"), "{table}");
    }
}
