//! Checkpoints: a folder with the online and target weights as `safetensors` (readable by
//! PyTorch's `safetensors` package; names like `q.graph.gat1.proj.weight`), Adam's state
//! (`optimizer.safetensors`: `exp_avg.<var>`, `exp_avg_sq.<var>`, `step.<var>`) and
//! `checkpoint.json` beside them: format version, the resolved network and learner configs, the
//! training counters and every tensor's shape. Each file is written atomically and durably
//! ([`crate::atomic`]), the manifest last, so a crash mid-save leaves the previous checkpoint
//! loadable. Loading restores everything a gradient step depends on, so a resumed run continues
//! bit for bit (tested). Version-1 checkpoints (no optimizer state) load with fresh moments.

use crate::agent::d3qn::{D3qn, D3qnConfig};
use crate::agent::nets::{QNet, QNetConfig};
use crate::agent::AgentError;
use crate::obs::ObservationSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use tch::{nn, Device, Tensor};

/// The `format` value of every checkpoint manifest.
pub const FORMAT: &str = "dqgat-checkpoint";
/// The manifest version this build writes; it reads versions 1 to this one.
pub const VERSION: u32 = 3;
/// File name of the manifest in a checkpoint folder.
pub const MANIFEST: &str = "checkpoint.json";
/// File name of the online network's weights in a checkpoint folder.
pub const ONLINE: &str = "online.safetensors";
/// File name of the target network's weights in a checkpoint folder.
pub const TARGET: &str = "target.safetensors";
/// File name of Adam's state in a checkpoint folder.
pub const OPTIMIZER: &str = "optimizer.safetensors";

/// Progress a resumed run continues from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingCounters {
    /// Gradient steps the learner has taken.
    pub grad_steps: u64,
    /// Environment steps (decisions) collected, summed over all actors.
    pub env_steps: u64,
    /// Episodes finished, summed over all actors.
    pub episodes: u64,
}

/// `checkpoint.json`: the configs that rebuild the learner, its counters and the tensor shapes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// The manifest version, 1 to [`VERSION`].
    pub version: u32,
    /// The resolved config of the network the weights belong to.
    pub network: QNetConfig,
    /// What the env observed when this network was trained (its BEV and graph): evaluation
    /// configures the env with it and checks the network against it. Version 3 on; for older
    /// manifests it is what their network config implied ([`crate::agent::nets::legacy_observation`]).
    pub observation: ObservationSpec,
    /// The resolved learner config the run trained with.
    pub learner: D3qnConfig,
    /// Training progress at the save.
    pub counters: TrainingCounters,
    /// Positions of the learner's random streams (replay sampling, online noise, target noise),
    /// u128 as decimal strings.
    pub stream_positions: [String; 3],
    /// Every variable of the online network by name, with its shape.
    pub tensors: BTreeMap<String, Vec<i64>>,
    /// The optimizer-state file (`optimizer.safetensors`); absent in version 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimizer: Option<String>,
}

fn shapes(vs: &nn::VarStore) -> BTreeMap<String, Vec<i64>> {
    vs.variables().into_iter().map(|(k, v)| (k, v.size())).collect()
}

/// Writes `tensors` as safetensors, which hold plain row-major data: the learner keeps its
/// convolution kernels (and with them Adam's moments) channels-last, so each is made contiguous
/// (a no-op for the others).
fn write_row_major(tensors: &[(String, Tensor)], path: &Path) -> Result<(), AgentError> {
    // One copy to host memory per tensor of a GPU learner (a no-op on the CPU).
    let plain: Vec<(&str, Tensor)> =
        tensors.iter().map(|(n, t)| (n.as_str(), t.to_device(Device::Cpu).contiguous())).collect();
    Ok(Tensor::write_safetensors(&plain, path)?)
}

/// Saves `learner`, trained on `observation`, into folder `dir` (created if missing).
/// `counters.grad_steps` is the learner's.
pub fn save(
    dir: &Path,
    learner: &D3qn,
    observation: &ObservationSpec,
    counters: TrainingCounters,
) -> Result<(), AgentError> {
    learner.net_config().check_takes(observation)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| AgentError::io(format!("cannot create checkpoint folder {}", dir.display()), e))?;
    let counters = TrainingCounters { grad_steps: learner.grad_steps(), ..counters };
    for (vs, name) in [(learner.online_vars(), ONLINE), (learner.target_vars(), TARGET)] {
        let mut tensors = vs.variables().into_iter().collect::<Vec<_>>();
        tensors.sort_by(|a, b| a.0.cmp(&b.0));
        write_tensors(&tensors, &dir.join(name))?;
    }
    write_tensors(&learner.optimizer().state(), &dir.join(OPTIMIZER))?;
    let manifest = Manifest {
        format: FORMAT.into(),
        version: VERSION,
        network: learner.net_config().clone(),
        observation: observation.clone(),
        learner: learner.config().clone(),
        counters,
        stream_positions: learner.stream_positions().map(|p| p.to_string()),
        tensors: shapes(learner.online_vars()),
        optimizer: Some(OPTIMIZER.into()),
    };
    write_json(&dir.join(MANIFEST), &manifest)
}

/// `value` as pretty JSON, written atomically and durably ([`crate::atomic`]).
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), AgentError> {
    let text = serde_json::to_string_pretty(value).expect("checkpoint records serialise");
    crate::atomic::write(path, text.as_bytes())
        .map_err(|e| AgentError::io(format!("cannot write {}", path.display()), e))
}

/// One safetensors file, written atomically and durably ([`crate::atomic`]).
pub(crate) fn write_tensors(tensors: &[(String, Tensor)], path: &Path) -> Result<(), AgentError> {
    crate::atomic::write_via(path, |tmp| write_row_major(tensors, tmp)).map_err(|e| match e {
        crate::atomic::ViaError::Fill(e) => e,
        crate::atomic::ViaError::Io(e) => AgentError::io(format!("cannot move {} into place", path.display()), e),
    })
}

/// Reads and checks `dir/checkpoint.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, AgentError> {
    let path = dir.join(MANIFEST);
    if !path.is_file() {
        return Err(AgentError::MissingCheckpoint { path: dir.display().to_string() });
    }
    let text = std::fs::read_to_string(&path)
        .map_err(|e| AgentError::io(format!("cannot read checkpoint {}", path.display()), e))?;
    let corrupt = |reason: String| AgentError::CorruptCheckpoint { path: path.display().to_string(), reason };
    let mut value: serde_json::Value = serde_json::from_str(&text).map_err(|e| corrupt(format!("manifest: {e}")))?;
    let (format, version) =
        (value["format"].as_str().unwrap_or("?").to_owned(), value["version"].as_u64().unwrap_or(0));
    if format != FORMAT || !(1..=VERSION as u64).contains(&version) {
        return Err(corrupt(format!("format {format} v{version}, this build reads {FORMAT} v1–v{VERSION}")));
    }
    if version < 3 {
        add_legacy_observation(&mut value).map_err(|e| corrupt(format!("manifest: {e}")))?;
    }
    let m: Manifest = serde_json::from_value(value).map_err(|e| corrupt(format!("manifest: {e}")))?;
    m.network.check_takes(&m.observation).map_err(|e| corrupt(e.to_string()))?;
    Ok(m)
}

/// Versions 1 and 2 kept the graph radius in the network config and recorded no observation:
/// moves the radius out and adds the observation the network implies.
fn add_legacy_observation(value: &mut serde_json::Value) -> Result<(), String> {
    let network = value.get_mut("network").and_then(|n| n.as_object_mut()).ok_or("no network config")?;
    let radius = network.remove("graph_radius_m").and_then(|r| r.as_f64());
    let net: QNetConfig =
        serde_json::from_value(serde_json::Value::Object(network.clone())).map_err(|e| e.to_string())?;
    let spec = crate::agent::nets::legacy_observation(&net, radius).map_err(|e| e.to_string())?;
    value["observation"] = serde_json::to_value(spec).map_err(|e| e.to_string())?;
    Ok(())
}

/// Loads a checkpoint into a fresh learner built from its own configs.
pub fn load(dir: &Path, device: Device) -> Result<(D3qn, TrainingCounters), AgentError> {
    let m = read_manifest(dir)?;
    let mut learner = D3qn::new(&m.network, m.learner.clone(), device)?;
    let counters = restore(dir, &m, &mut learner)?;
    Ok((learner, counters))
}

/// Loads a checkpoint into an existing learner, which must have the same network.
pub fn load_into(dir: &Path, learner: &mut D3qn) -> Result<TrainingCounters, AgentError> {
    let m = read_manifest(dir)?;
    same_network(dir, &m, learner)?;
    restore(dir, &m, learner)
}

/// Refuses a checkpoint whose network is not the one `learner` trains.
fn same_network(dir: &Path, m: &Manifest, learner: &D3qn) -> Result<(), AgentError> {
    if &m.network == learner.net_config() {
        return Ok(());
    }
    Err(AgentError::ArchitectureMismatch {
        path: dir.display().to_string(),
        reason: format!(
            "it holds a `{}` network, this run builds `{}`{}",
            m.network.variant.name(),
            learner.net_config().variant.name(),
            if m.network.variant == learner.net_config().variant { " of another size" } else { "" }
        ),
    })
}

/// Starts `learner` from the online weights of a checkpoint or shipped model (`dqgat train
/// --init`): both of its networks take them; Adam, counters and random streams stay fresh. The
/// model must hold the learner's network.
pub fn init_from(dir: &Path, learner: &mut D3qn) -> Result<Manifest, AgentError> {
    let m = read_manifest(dir)?;
    same_network(dir, &m, learner)?;
    let device = learner.online_vars().device();
    let online = read_weights(&dir.join(ONLINE), learner.online_vars(), device)?;
    learner.start_from(&online)?;
    Ok(m)
}

/// The files a learner resumes from that `dir` lacks: none in a checkpoint written by training;
/// the target network (and the optimizer state its manifest names) in a model shipped for
/// evaluation, which keeps only the online network.
pub fn missing_for_training(dir: &Path, m: &Manifest) -> Vec<String> {
    std::iter::once(TARGET.to_string()).chain(m.optimizer.clone()).filter(|f| !dir.join(f).is_file()).collect()
}

fn restore(dir: &Path, m: &Manifest, learner: &mut D3qn) -> Result<TrainingCounters, AgentError> {
    let missing = missing_for_training(dir, m);
    if !missing.is_empty() {
        return Err(AgentError::InferenceOnly { path: dir.display().to_string(), missing: missing.join(", ") });
    }
    let device = learner.online_vars().device();
    let online = read_weights(&dir.join(ONLINE), learner.online_vars(), device)?;
    let target = read_weights(&dir.join(TARGET), learner.target_vars(), device)?;
    let optimizer = match &m.optimizer {
        Some(file) => {
            let path = dir.join(file);
            let state = read_tensors(&path, &learner.optimizer().state_shapes())?;
            Some(state.into_iter().map(|(k, t)| (k, t.to_device(device))).collect::<BTreeMap<_, _>>())
        }
        None => {
            tracing::warn!("checkpoint {} has no optimizer state: Adam restarts its moments", dir.display());
            None
        }
    };
    let mut streams = [0u128; 3];
    for (out, text) in streams.iter_mut().zip(&m.stream_positions) {
        *out = text.parse().map_err(|_| AgentError::CorruptCheckpoint {
            path: dir.join(MANIFEST).display().to_string(),
            reason: format!("stream position {text:?} is not a number"),
        })?;
    }
    learner.restore(&online, &target, optimizer.as_ref(), m.counters.grad_steps, streams)?;
    Ok(m.counters)
}

/// The tensors of a safetensors file, which must hold exactly `want`'s names with exactly its
/// shapes (`VarStore::load` alone would broadcast a wrong shape).
pub(crate) fn read_tensors(
    path: &Path,
    want: &BTreeMap<String, Vec<i64>>,
) -> Result<BTreeMap<String, Tensor>, AgentError> {
    let shown = path.display().to_string();
    if !path.exists() {
        return Err(AgentError::io(
            format!("cannot read checkpoint weights {shown}"),
            std::io::ErrorKind::NotFound.into(),
        ));
    }
    let tensors = Tensor::read_safetensors(path).map_err(|e| AgentError::CorruptCheckpoint {
        path: shown.clone(),
        reason: crate::agent::first_line(&e.to_string()).to_string(),
    })?;
    let file: BTreeMap<String, Tensor> = tensors.into_iter().collect();
    let mismatch = |reason: String| AgentError::ArchitectureMismatch { path: shown.clone(), reason };
    if let Some(extra) = file.keys().find(|k| !want.contains_key(*k)) {
        return Err(mismatch(format!("tensor {extra} is not part of this network")));
    }
    for (name, shape) in want {
        match file.get(name) {
            None => return Err(mismatch(format!("tensor {name} is missing"))),
            Some(t) if &t.size() != shape => {
                return Err(mismatch(format!("tensor {name} is {:?}, this network's is {shape:?}", t.size())))
            }
            Some(_) => {}
        }
    }
    Ok(file)
}

/// A var store shaped like `like`, filled from a safetensors file of exactly its tensors.
fn read_weights(path: &Path, like: &nn::VarStore, device: Device) -> Result<nn::VarStore, AgentError> {
    let file = read_tensors(path, &shapes(like))?;
    let out = nn::VarStore::new(device);
    tch::no_grad(|| {
        for (name, t) in &file {
            let mut path = out.root();
            let parts: Vec<&str> = name.split('.').collect();
            for p in &parts[..parts.len() - 1] {
                path = path.sub(*p);
            }
            let _ = path.var_copy(parts[parts.len() - 1], &t.to_device(device));
        }
    });
    Ok(out)
}

/// Loads only the online network for evaluation or deployment.
pub fn load_network(dir: &Path, device: Device) -> Result<(nn::VarStore, QNet), AgentError> {
    let m = read_manifest(dir)?;
    let mut vs = nn::VarStore::new(device);
    let net = QNet::new(&(vs.root() / "q"), &m.network)?;
    let weights = read_weights(&dir.join(ONLINE), &vs, device)?;
    vs.copy(&weights)?;
    Ok((vs, net))
}
