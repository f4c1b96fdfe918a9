//! Weight averaging (`dqgat average`): the uniform mean of the online networks of several
//! checkpoints of one network, written as an inference-only model folder that `dqgat eval`
//! drives and `dqgat train --init` starts from.
//!
//! Why: late in a run the checkpoints wander around a plateau, each trading a little safety for
//! speed or back; their mean sits nearer its centre than any one of them (stochastic weight
//! averaging, Izmailov et al. 2018; for DQN, Nikishin et al. 2018). Checkpoints of one run stay
//! in one basin, so the mean of their weights is a network of that basin, not a blend of two
//! solutions; checkpoints of unrelated runs need not be. Batch-norm running statistics are
//! averaged like the weights: SWA recomputes them on data, which for checkpoints of one run
//! changes them little. Whether an average drives better is for evaluation to say.

use crate::agent::checkpoint::{self, write_json, Manifest, TrainingCounters, MANIFEST, ONLINE};
use crate::agent::AgentError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tch::{Kind, Tensor};

/// File name of the record of what a model folder averages, beside its manifest.
pub const RECORD: &str = "average.json";

/// `average.json`: which checkpoints an averaged model is the mean of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AverageRecord {
    /// How the weights were combined.
    pub method: String,
    /// The checkpoints, in the order given.
    pub sources: Vec<AveragedSource>,
}

/// One checkpoint of an average.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AveragedSource {
    /// Its folder, as given.
    pub path: String,
    /// Its training counters.
    pub counters: TrainingCounters,
}

/// What [`average`] wrote.
#[derive(Debug, Clone)]
pub struct Averaged {
    /// The model's manifest: the newest source's without an optimizer.
    pub manifest: Manifest,
    /// Which source is the newest (the most gradient steps; the last of a tie).
    pub newest: usize,
    /// `average.json`.
    pub record: AverageRecord,
}

/// Writes the mean of the online weights of `sources` (checkpoint or model folders of one network,
/// trained on one observation) into folder `out`: `online.safetensors`, `average.json` and, last,
/// `checkpoint.json`, each atomically. The manifest is the newest source's without an optimizer,
/// so the folder is inference-only.
pub fn average(sources: &[PathBuf], out: &Path) -> Result<Averaged, AgentError> {
    if sources.len() < 2 {
        return Err(AgentError::Config(format!("averaging needs two checkpoints or more, {} given", sources.len())));
    }
    let manifests = sources.iter().map(|d| checkpoint::read_manifest(d)).collect::<Result<Vec<_>, _>>()?;
    for (dir, m) in sources.iter().zip(&manifests).skip(1) {
        same_model(&sources[0], &manifests[0], dir, m)?;
    }
    // Summed in f64 into the first source's tensors, then back to each tensor's own kind (f32 for
    // every network here). `read_tensors` holds each file to the manifest's names, so every later
    // source has exactly the first one's tensors.
    let read = |dir: &PathBuf| checkpoint::read_tensors(&dir.join(ONLINE), &manifests[0].tensors);
    let mut sum: BTreeMap<String, (Kind, Tensor)> =
        read(&sources[0])?.into_iter().map(|(name, t)| (name, (t.kind(), t.to_kind(Kind::Double)))).collect();
    for dir in &sources[1..] {
        for (name, t) in read(dir)? {
            let (_, total) = sum.get_mut(&name).expect("read_tensors returns the manifest's names");
            *total += t.to_kind(Kind::Double);
        }
    }
    let n = sources.len() as f64;
    let mean: Vec<(String, Tensor)> = sum.into_iter().map(|(k, (kind, s))| (k, (s / n).to_kind(kind))).collect();
    let newest = (0..sources.len()).max_by_key(|&i| manifests[i].counters.grad_steps).expect("two sources or more");
    let manifest = Manifest { optimizer: None, ..manifests[newest].clone() };
    std::fs::create_dir_all(out)
        .map_err(|e| AgentError::io(format!("cannot create model folder {}", out.display()), e))?;
    checkpoint::write_tensors(&mean, &out.join(ONLINE))?;
    let record = AverageRecord {
        method: format!("uniform mean of the online weights of {} checkpoints", sources.len()),
        sources: sources
            .iter()
            .zip(&manifests)
            .map(|(d, m)| AveragedSource { path: d.display().to_string(), counters: m.counters })
            .collect(),
    };
    write_json(&out.join(RECORD), &record)?;
    write_json(&out.join(MANIFEST), &manifest)?;
    Ok(Averaged { manifest, newest, record })
}

/// Refuses a checkpoint whose network, observation or tensors differ from the first one's.
fn same_model(first_dir: &Path, first: &Manifest, dir: &Path, m: &Manifest) -> Result<(), AgentError> {
    let differs = if m.network != first.network {
        "network"
    } else if m.observation != first.observation {
        "observation"
    } else if m.tensors != first.tensors {
        "tensors"
    } else {
        return Ok(());
    };
    Err(AgentError::ArchitectureMismatch {
        path: dir.display().to_string(),
        reason: format!(
            "its {differs} differs from {}'s; only checkpoints of one network average",
            first_dir.display()
        ),
    })
}
