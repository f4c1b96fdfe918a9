//! `dqgat average MODEL… --out DIR`: the mean of several checkpoints' online weights as a model
//! folder ([`dqgat::agent::average`]), with the newest checkpoint's training config beside it so
//! that `dqgat eval` scores it under that objective.

use super::{model_folder, write_atomically, UsageError};
use anyhow::Result;
use dqgat::agent::checkpoint::MANIFEST;
use dqgat::train::checkpoint::CONFIG;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct AverageArgs {
    /// Checkpoint or model folders of one network, two or more (a training run's folder means its
    /// latest checkpoint)
    #[arg(required = true, num_args = 2..)]
    models: Vec<PathBuf>,
    /// The model folder to write; it must not hold a checkpoint yet
    #[arg(long)]
    out: PathBuf,
}

/// The folders to average, each resolved and checked, and the output folder.
fn plan(a: &AverageArgs) -> Result<Vec<PathBuf>> {
    let dirs: Vec<PathBuf> = a.models.iter().map(|m| model_folder(m)).collect();
    for (given, dir) in a.models.iter().zip(&dirs) {
        if !dir.join(MANIFEST).is_file() {
            return Err(UsageError(format!(
                "{} is not a checkpoint or model folder (no {MANIFEST}): name folders written by `dqgat train`",
                given.display()
            ))
            .into());
        }
    }
    if a.out.join(MANIFEST).exists() {
        return Err(UsageError(format!(
            "{} already holds a model: choose another --out, or remove it first",
            a.out.display()
        ))
        .into());
    }
    Ok(dirs)
}

/// Writes the average and says what it holds.
pub fn average(a: AverageArgs) -> Result<()> {
    let dirs = plan(&a)?;
    let done = dqgat::agent::average::average(&dirs, &a.out)?;
    if let Ok(config) = std::fs::read_to_string(dirs[done.newest].join(CONFIG)) {
        write_atomically(&a.out.join(CONFIG), &config)?;
    }
    let steps: Vec<String> = done.record.sources.iter().map(|s| s.counters.grad_steps.to_string()).collect();
    println!(
        "averaged {} checkpoints (gradient steps {}) into {}: evaluate it with `dqgat eval --policy dqgat --model {}`",
        dirs.len(),
        steps.join(", "),
        a.out.display(),
        a.out.display()
    );
    Ok(())
}
