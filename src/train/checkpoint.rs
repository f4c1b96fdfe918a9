//! Training checkpoints: `OUT/checkpoints/step-<env steps>/` holds the learner (weights of both
//! networks as safetensors, Adam's moments, the learner's counters and RNG positions: see
//! [`crate::agent::checkpoint`]), the replay memory (`replay.bin`), `train.json` (env steps,
//! episodes, every actor's RNG position, fault counters) and the resolved `config.toml`.
//!
//! A checkpoint is written into a hidden temporary folder, renamed into place, and only then named
//! in `OUT/checkpoints/latest` (itself replaced atomically). A kill at any moment, even mid-write,
//! leaves `latest` naming a complete checkpoint; leftovers of an interrupted write are removed by
//! the next save.

use super::actor::ActorState;
use super::TrainError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const FOLDER: &str = "checkpoints";
pub const LATEST: &str = "latest";
pub const STATE: &str = "train.json";
pub const REPLAY: &str = "replay.bin";
/// The protected demonstration replay (runs with `[demos]`).
pub const DEMOS: &str = "demos.bin";
pub const CONFIG: &str = "config.toml";
const FORMAT: &str = "dqgat-training";
const VERSION: u32 = 1;

/// Everything beside the learner and the replay that a resumed run continues from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainState {
    pub format: String,
    pub version: u32,
    pub env_steps: u64,
    /// Agent transitions stored (decisions; demonstrations excluded). Older runs: env steps.
    #[serde(default)]
    pub transitions: u64,
    /// The demonstration pre-training is done.
    #[serde(default)]
    pub pretrained: bool,
    pub grad_steps: u64,
    pub episodes: u64,
    /// Wall time of all runs so far, s.
    pub wall_s: f64,
    pub actors: Vec<ActorState>,
    pub sumo_restarts: u64,
    pub dropped_episodes: u64,
    /// The last episodes per scenario (success 1/0, return), so rates continue across a resume.
    pub recent: Vec<(String, Vec<(bool, f64)>)>,
}

impl TrainState {
    pub fn new(actors: usize) -> TrainState {
        TrainState {
            format: FORMAT.into(),
            version: VERSION,
            env_steps: 0,
            transitions: 0,
            pretrained: false,
            grad_steps: 0,
            episodes: 0,
            wall_s: 0.0,
            actors: vec![ActorState::fresh(); actors],
            sumo_restarts: 0,
            dropped_episodes: 0,
            recent: Vec::new(),
        }
    }
}

fn io(context: String) -> impl FnOnce(std::io::Error) -> TrainError {
    move |e| TrainError::io(context, e)
}

/// Writes a checkpoint of `state` into `out`; `write_payload` fills the folder with the learner's
/// and the replay's files. Returns the checkpoint's folder.
pub fn save(
    out: &Path,
    state: &TrainState,
    config_toml: &str,
    keep: usize,
    write_payload: impl FnOnce(&Path) -> Result<(), TrainError>,
) -> Result<PathBuf, TrainError> {
    let root = out.join(FOLDER);
    std::fs::create_dir_all(&root).map_err(io(format!("cannot create {}", root.display())))?;
    remove_leftovers(&root);
    let name = format!("step-{:012}", state.env_steps);
    let tmp = root.join(format!(".tmp-{name}"));
    std::fs::create_dir_all(&tmp).map_err(io(format!("cannot create {}", tmp.display())))?;
    write_payload(&tmp)?;
    let text = serde_json::to_string_pretty(state).expect("the training state serialises");
    std::fs::write(tmp.join(STATE), text).map_err(io(format!("cannot write {}", tmp.join(STATE).display())))?;
    std::fs::write(tmp.join(CONFIG), config_toml)
        .map_err(io(format!("cannot write {}", tmp.join(CONFIG).display())))?;
    let dir = root.join(&name);
    if dir.exists() {
        // The same step saved twice (a stop right after a periodic save): replace it.
        std::fs::remove_dir_all(&dir).map_err(io(format!("cannot replace {}", dir.display())))?;
    }
    std::fs::rename(&tmp, &dir).map_err(io(format!("cannot move the checkpoint into {}", dir.display())))?;
    crate::atomic::write(&root.join(LATEST), name.as_bytes())
        .map_err(io(format!("cannot write {}", root.join(LATEST).display())))?;
    prune(&root, &name, keep);
    Ok(dir)
}

/// Temporary folders of writes that were interrupted.
fn remove_leftovers(root: &Path) {
    for entry in std::fs::read_dir(root).into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(".tmp-") {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// Keeps the newest `keep` checkpoints (always `latest`).
fn prune(root: &Path, latest: &str, keep: usize) {
    let mut steps: Vec<String> = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("step-") && n != latest)
        .collect();
    steps.sort();
    let excess = (steps.len() + 1).saturating_sub(keep.max(1));
    for name in steps.into_iter().take(excess) {
        let _ = std::fs::remove_dir_all(root.join(name));
    }
}

/// The checkpoint folder `path` names: a checkpoint itself (holding train.json) or a training
/// output folder (its latest checkpoint).
pub fn resolve(path: &Path) -> Result<PathBuf, TrainError> {
    let fail = |reason: String| TrainError::Resume { path: path.display().to_string(), reason };
    if path.join(STATE).is_file() {
        return Ok(path.to_path_buf());
    }
    let latest = path.join(FOLDER).join(LATEST);
    if !latest.is_file() {
        return Err(fail(format!(
            "no {FOLDER}/{LATEST} and no {STATE} in it; pass the --out folder of a training run or one of its checkpoints"
        )));
    }
    let name = std::fs::read_to_string(&latest).map_err(|e| fail(format!("cannot read {}: {e}", latest.display())))?;
    let dir = path.join(FOLDER).join(name.trim());
    if !dir.join(STATE).is_file() {
        return Err(fail(format!("{} names {}, which holds no {STATE}", latest.display(), dir.display())));
    }
    Ok(dir)
}

/// Reads a checkpoint's training state.
pub fn read_state(dir: &Path) -> Result<TrainState, TrainError> {
    let path = dir.join(STATE);
    let fail = |reason: String| TrainError::Resume { path: path.display().to_string(), reason };
    let text = std::fs::read_to_string(&path).map_err(|e| fail(e.to_string()))?;
    let mut state: TrainState = serde_json::from_str(&text).map_err(|e| fail(format!("corrupt: {e}")))?;
    if state.transitions == 0 {
        // Written before decisions and transitions were counted apart: one transition a step.
        state.transitions = state.env_steps;
    }
    if state.format != FORMAT || state.version != VERSION {
        return Err(fail(format!("format {} v{}, this build reads {FORMAT} v{VERSION}", state.format, state.version)));
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn save_step(out: &Path, steps: u64) -> PathBuf {
        let state = TrainState { env_steps: steps, ..TrainState::new(2) };
        save(out, &state, "", 2, |dir| {
            std::fs::write(dir.join("payload"), steps.to_string()).map_err(io("payload".into()))
        })
        .unwrap()
    }

    #[test]
    fn latest_names_the_newest_complete_checkpoint_and_old_ones_are_pruned() {
        let out = tempfile::tempdir().unwrap();
        for steps in [100, 200, 300] {
            save_step(out.path(), steps);
        }
        let dir = resolve(out.path()).unwrap();
        assert!(dir.ends_with("step-000000000300"), "{}", dir.display());
        assert_eq!(read_state(&dir).unwrap().env_steps, 300);
        let kept: Vec<_> =
            std::fs::read_dir(out.path().join(FOLDER)).unwrap().flatten().filter(|e| e.path().is_dir()).collect();
        assert_eq!(kept.len(), 2, "keep = 2");
    }

    #[test]
    fn an_interrupted_write_leaves_the_previous_checkpoint_loadable() {
        let out = tempfile::tempdir().unwrap();
        save_step(out.path(), 100);
        let state = TrainState { env_steps: 200, ..TrainState::new(2) };
        let err = save(out.path(), &state, "", 2, |_| Err(TrainError::Actor("killed mid-write".into()))).unwrap_err();
        assert!(err.to_string().contains("killed"));
        assert_eq!(read_state(&resolve(out.path()).unwrap()).unwrap().env_steps, 100);
        save_step(out.path(), 300);
        let leftovers = std::fs::read_dir(out.path().join(FOLDER)).unwrap().flatten();
        assert!(leftovers.into_iter().all(|e| !e.file_name().to_string_lossy().starts_with(".tmp")));
    }

    #[test]
    fn resuming_from_a_folder_without_checkpoints_says_what_to_pass() {
        let out = tempfile::tempdir().unwrap();
        let err = resolve(out.path()).unwrap_err().to_string();
        assert!(err.contains("--out folder"), "{err}");
    }
}
