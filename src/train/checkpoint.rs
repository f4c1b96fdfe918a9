//! Training checkpoints: `OUT/checkpoints/step-<env steps>/` holds the learner (weights of both
//! networks as safetensors, Adam's moments, the learner's counters and RNG positions: see
//! [`crate::agent::checkpoint`]), the replay memory (`replay.bin`), `train.json` (env steps,
//! episodes, every actor's RNG position, fault counters) and the resolved `config.toml`.
//!
//! A checkpoint is written into a hidden temporary folder, flushed to disk and renamed into place
//! under a name no other checkpoint has, and only then named in `OUT/checkpoints/latest` (itself
//! replaced atomically, [`crate::atomic`]); the checkpoints it supersedes are removed last. A kill
//! at any moment, even mid-write or while the same step is saved again, leaves `latest` naming a
//! complete checkpoint; leftovers of an interrupted write are removed by the next save.

use super::actor::ActorState;
use super::report::EpisodeResult;
use super::{TrainConfig, TrainError};
use crate::agent::checkpoint::TrainingCounters;
use crate::agent::d3qn::D3qn;
use crate::agent::replay::{BitplaneCodec, PrioritizedReplay};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The folder of a run's checkpoints inside its output folder.
pub const FOLDER: &str = "checkpoints";
/// The file in [`FOLDER`] naming the newest complete checkpoint.
pub const LATEST: &str = "latest";
/// A checkpoint's [`TrainState`].
pub const STATE: &str = "train.json";
/// A checkpoint's agent replay.
pub const REPLAY: &str = "replay.bin";
/// The protected demonstration replay (runs with `[demos]`).
pub const DEMOS: &str = "demos.bin";
/// The resolved config, in a checkpoint and in the output folder.
pub const CONFIG: &str = "config.toml";
const FORMAT: &str = "dqgat-training";
const VERSION: u32 = 1;

/// Everything beside the learner and the replay that a resumed run continues from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainState {
    /// `dqgat-train-state`.
    pub format: String,
    /// The state file's format version.
    pub version: u32,
    /// Env steps (0.1 s) taken by all runs so far.
    pub env_steps: u64,
    /// Agent transitions stored (decisions; demonstrations excluded). Older runs: env steps.
    #[serde(default)]
    pub transitions: u64,
    /// The demonstration pre-training is done.
    #[serde(default)]
    pub pretrained: bool,
    /// Gradient steps the demonstration pre-training took (outside the update ratio), once it is
    /// done. Absent in states from before it was recorded: see [`TrainState::pretrain_steps_taken`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pretrain_steps: Option<u64>,
    /// Gradient steps taken by all runs so far.
    pub grad_steps: u64,
    /// Episodes finished by all runs so far.
    pub episodes: u64,
    /// Wall time of all runs so far, s.
    pub wall_s: f64,
    /// Each actor's RNG position and episode count, by actor number.
    pub actors: Vec<ActorState>,
    /// SUMOs (or env workers) restarted after a crash or hang.
    pub sumo_restarts: u64,
    /// Episodes cut short by a SUMO failure and left out of the logs.
    pub dropped_episodes: u64,
    /// The last episodes per scenario (stored as `[success, return]`), so rates continue across a
    /// resume.
    pub recent: Vec<(String, Vec<EpisodeResult>)>,
    /// The checkpoint or model whose weights the first run started from (`--init`), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initialised_from: Option<String>,
}

impl TrainState {
    /// The state of a fresh run with `actors` actors.
    pub fn new(actors: usize) -> TrainState {
        TrainState {
            format: FORMAT.into(),
            version: VERSION,
            env_steps: 0,
            transitions: 0,
            pretrained: false,
            pretrain_steps: None,
            grad_steps: 0,
            episodes: 0,
            wall_s: 0.0,
            actors: vec![ActorState::fresh(); actors],
            sumo_restarts: 0,
            dropped_episodes: 0,
            recent: Vec::new(),
            initialised_from: None,
        }
    }

    /// Gradient steps of the demonstration pre-training that the update ratio leaves out: those it
    /// took, as recorded; 0 before it ran or without demonstrations. A state from before they were
    /// recorded pre-trained for `demos.pretrain_steps` of the config it ran with, which is what
    /// `configured` is here.
    pub fn pretrain_steps_taken(&self, configured: u64) -> u64 {
        match self.pretrain_steps {
            Some(taken) => taken,
            None if self.pretrained => configured,
            None => 0,
        }
    }
}

/// What a checkpoint holds beside the training state: the learner and its replays.
pub struct Payload<'a> {
    /// The learner: both networks, Adam's moments, its counters and RNG.
    pub d3qn: &'a D3qn,
    /// The agent's replay.
    pub replay: &'a PrioritizedReplay<BitplaneCodec>,
    /// The protected demonstration replay, in runs with `[demos]`.
    pub demos: Option<&'a PrioritizedReplay<BitplaneCodec>>,
}

/// Writes one run's checkpoints: into its output folder, with its resolved config, keeping the
/// newest `run.keep_checkpoints`.
pub struct Checkpointer {
    out: PathBuf,
    config_toml: String,
    /// What the env observes: recorded in every checkpoint's manifest.
    observation: crate::obs::ObservationSpec,
    keep: usize,
    /// Write one when training ends, whatever stopped it (benchmarks do not).
    pub at_end: bool,
}

impl Checkpointer {
    /// Checkpoints of a run with `cfg` into `out`.
    pub fn new(out: &Path, cfg: &TrainConfig, at_end: bool) -> Checkpointer {
        Checkpointer {
            out: out.to_path_buf(),
            config_toml: cfg.to_toml(),
            observation: cfg.observation.clone(),
            keep: cfg.run.keep_checkpoints,
            at_end,
        }
    }

    /// Writes `state` and `payload` as the newest checkpoint (see [`save`]); returns its folder.
    pub fn save(&self, state: &TrainState, payload: Payload<'_>) -> Result<PathBuf, TrainError> {
        let counters =
            TrainingCounters { grad_steps: state.grad_steps, env_steps: state.env_steps, episodes: state.episodes };
        save(&self.out, state, &self.config_toml, self.keep, |dir| {
            crate::agent::checkpoint::save(dir, payload.d3qn, &self.observation, counters)?;
            payload.replay.save(&dir.join(REPLAY))?;
            if let Some(demos) = payload.demos {
                demos.save(&dir.join(DEMOS))?;
            }
            Ok(())
        })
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
    save_stopping(out, state, config_toml, keep, write_payload, |_| Ok(()))
}

/// The moments of a save between which a kill can land; `save_stopping`'s `at` can end a save
/// there, leaving exactly what a kill would (nothing is cleaned up on an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// The new checkpoint is complete in its temporary folder.
    Filled,
    /// It is in place under its final name; `latest` still names the previous one.
    Placed,
    /// `latest` names it; superseded and surplus checkpoints are still there.
    Named,
}

fn save_stopping(
    out: &Path,
    state: &TrainState,
    config_toml: &str,
    keep: usize,
    write_payload: impl FnOnce(&Path) -> Result<(), TrainError>,
    mut at: impl FnMut(Stage) -> Result<(), TrainError>,
) -> Result<PathBuf, TrainError> {
    let root = out.join(FOLDER);
    std::fs::create_dir_all(&root).map_err(io(format!("cannot create {}", root.display())))?;
    remove_leftovers(&root);
    let name = fresh_name(&root, state.env_steps);
    let dir = root.join(&name);
    let tmp = crate::atomic::temp_path(&dir);
    std::fs::create_dir(&tmp).map_err(io(format!("cannot create {}", tmp.display())))?;
    write_payload(&tmp)?;
    let text = serde_json::to_string_pretty(state).expect("the training state serialises");
    for (file, bytes) in [(STATE, text.as_bytes()), (CONFIG, config_toml.as_bytes())] {
        let path = tmp.join(file);
        crate::atomic::write(&path, bytes).map_err(io(format!("cannot write {}", path.display())))?;
    }
    at(Stage::Filled)?;
    crate::atomic::publish_dir(&tmp, &dir).map_err(io(format!("cannot move the checkpoint into {}", dir.display())))?;
    at(Stage::Placed)?;
    crate::atomic::write(&root.join(LATEST), name.as_bytes())
        .map_err(io(format!("cannot write {}", root.join(LATEST).display())))?;
    at(Stage::Named)?;
    prune(&root, &name, keep);
    Ok(dir)
}

/// `step-<env steps>`, or when a folder of that step exists already (a stop right after a
/// periodic save writes the same step again) `step-<env steps>.<k>`: a new checkpoint never
/// replaces the folder `latest` names, which is removed only once `latest` names the new one. (The
/// old way, removing the folder first and renaming the new one into its place, lost the latest
/// checkpoint to a kill in between.)
fn fresh_name(root: &Path, env_steps: u64) -> String {
    let step = format!("step-{env_steps:012}");
    (0u32..)
        .map(|k| if k == 0 { step.clone() } else { format!("{step}.{k}") })
        .find(|name| !root.join(name).exists())
        .expect("some revision of the step is free")
}

/// The step a checkpoint folder's name stands for (`step-…300.1` → `step-…300`).
fn step_of(name: &str) -> &str {
    name.split_once('.').map_or(name, |(step, _)| step)
}

/// Temporary folders and files of writes that were interrupted.
fn remove_leftovers(root: &Path) {
    for entry in std::fs::read_dir(root).into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(crate::atomic::TEMP_PREFIX) {
            let path = entry.path();
            let _ = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        }
    }
}

/// Removes the checkpoints `latest` superseded (its own step saved before) and all but the newest
/// `keep` (always `latest`).
fn prune(root: &Path, latest: &str, keep: usize) {
    let (superseded, mut older): (Vec<String>, Vec<String>) = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("step-") && n != latest)
        .partition(|n| step_of(n) == step_of(latest));
    older.sort();
    let excess = (older.len() + 1).saturating_sub(keep.max(1));
    for name in superseded.into_iter().chain(older.into_iter().take(excess)) {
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
    if state.transitions == 0 && state.episodes > 0 {
        // Written before decisions and transitions were counted apart: one transition a step. Not
        // a state with no agent episode yet (taken while demonstrating or pre-training), whose
        // env steps are all demonstrations: counted as agent transitions, they shut the
        // update-ratio gate on an empty replay for good.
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

    /// What broke: a checkpoint taken while demonstrating or pre-training (no agent transition
    /// yet) read back with its env steps as agent transitions, so the resumed run's update-ratio
    /// gate stayed shut while the learner waited for a warm-up its empty replay never reached.
    #[test]
    fn a_state_from_before_the_first_agent_episode_resumes_with_no_agent_transitions() {
        let out = tempfile::tempdir().unwrap();
        let demos_only = TrainState { env_steps: 688, ..TrainState::new(2) };
        let dir = save(out.path(), &demos_only, "", 2, |_| Ok(())).unwrap();
        assert_eq!(read_state(&dir).unwrap().transitions, 0);
        // A state from before transitions were counted apart still reads one a step.
        let old = TrainState { env_steps: 900, episodes: 4, ..TrainState::new(2) };
        let dir = save(out.path(), &old, "", 2, |_| Ok(())).unwrap();
        assert_eq!(read_state(&dir).unwrap().transitions, 900);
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

    fn folder_names(out: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(out.join(FOLDER))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// What broke: saving a step a second time (a stop right after a periodic save) removed the
    /// folder `latest` named before the new one was renamed into its place, so a kill in between
    /// left `latest` naming nothing. Each save is stopped at every moment a kill can land, which
    /// leaves the folder as the kill would (a save cleans nothing up on an error).
    #[test]
    fn a_kill_while_the_same_step_is_saved_again_leaves_latest_loadable() {
        for stop in [Stage::Filled, Stage::Placed, Stage::Named] {
            let out = tempfile::tempdir().unwrap();
            save_step(out.path(), 100);
            let second = TrainState { env_steps: 100, episodes: 7, ..TrainState::new(2) };
            let killed = save_stopping(
                out.path(),
                &second,
                "",
                2,
                |dir| std::fs::write(dir.join("payload"), "second").map_err(io("payload".into())),
                |stage| if stage == stop { Err(TrainError::Actor("killed".into())) } else { Ok(()) },
            );
            assert!(killed.is_err(), "{stop:?}");
            let dir = resolve(out.path()).unwrap_or_else(|e| panic!("{stop:?}: {e}"));
            let state = read_state(&dir).unwrap();
            let payload = std::fs::read_to_string(dir.join("payload")).unwrap();
            // Until `latest` is rewritten the first save is the latest checkpoint; then the second.
            let expected = if stop == Stage::Named { (7, "second") } else { (0, "100") };
            assert_eq!((state.episodes, payload.as_str()), expected, "{stop:?}");
            // The next save of that step cleans up: its own folder is the only one left.
            let again = save_step(out.path(), 100);
            assert_eq!(resolve(out.path()).unwrap(), again);
            let name = again.file_name().unwrap().to_string_lossy().into_owned();
            assert_eq!(folder_names(out.path()), [LATEST.to_string(), name], "{stop:?}");
        }
    }

    #[test]
    fn a_step_saved_again_replaces_the_first_and_keeps_older_steps() {
        let out = tempfile::tempdir().unwrap();
        save_step(out.path(), 100);
        save_step(out.path(), 200);
        let again = save_step(out.path(), 200);
        assert!(again.ends_with("step-000000000200.1"), "{}", again.display());
        assert_eq!(folder_names(out.path()), ["latest", "step-000000000100", "step-000000000200.1"]);
        // A third save of the step takes the first free name again.
        let third = save_step(out.path(), 200);
        assert_eq!(folder_names(out.path()), ["latest", "step-000000000100", "step-000000000200"]);
        assert_eq!(resolve(out.path()).unwrap(), third);
    }

    #[test]
    fn resuming_from_a_folder_without_checkpoints_says_what_to_pass() {
        let out = tempfile::tempdir().unwrap();
        let err = resolve(out.path()).unwrap_err().to_string();
        assert!(err.contains("--out folder"), "{err}");
    }
}
