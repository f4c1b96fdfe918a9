//! An evaluation's progress on disk, so that an interrupted run can be continued (`dqgat eval
//! --resume DIR`) instead of lost. `DIR/progress.jsonl` is written while the trials run: a header
//! line with what fixes the trials ([`PlanKey`]) and the arguments that resolved the plan, then one
//! line per finished trial, appended and flushed as it arrives. A trial's record depends on its
//! seeds alone, so the trials already written plus the rest run later give the same results as
//! one uninterrupted run. The file is removed once the results are written.
//!
//! A kill can cut the last line short; a line that does not parse is dropped only when it is the
//! last (its trial is run again), anywhere else the file is refused as corrupt.

use super::results::TrialRecord;
use super::{EvalError, EvalPlan};
use crate::env::Objective;
use crate::scenario::Density;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The progress file's name in a result folder.
pub const PROGRESS: &str = "progress.jsonl";

/// Version of the progress file's layout.
const FORMAT: u32 = 1;

/// What fixes an evaluation's trials: two plans with equal keys run the same episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanKey {
    /// The policy's name in the results.
    pub policy: String,
    /// The policy's settings, as in `results.json`.
    pub policy_config: serde_json::Value,
    /// The scenarios, in plan order.
    pub scenarios: Vec<String>,
    /// The densities, in plan order.
    pub densities: Vec<Density>,
    /// Trials per cell.
    pub trials: u32,
    /// The first seed.
    pub seed_base: u64,
    /// Recounts per trial.
    pub max_recounts: u32,
    /// The objective the returns are scored under.
    pub objective: Objective,
    /// Which SUMO backend runs the trials.
    pub backend: crate::sim::Backend,
}

impl PlanKey {
    /// The key of `plan`.
    pub fn of(plan: &EvalPlan) -> Self {
        Self {
            policy: plan.policy_name(),
            policy_config: super::results::policy_config(&plan.policy),
            scenarios: plan.scenarios.iter().map(|s| s.name.clone()).collect(),
            densities: plan.densities.clone(),
            trials: plan.trials,
            seed_base: plan.seed_base,
            max_recounts: plan.max_recounts,
            objective: plan.objective.clone(),
            backend: plan.env.backend,
        }
    }

    /// The first field in which `self` (the plan now) differs from `written` (the progress file's), if any.
    fn first_difference(&self, written: &PlanKey) -> Option<&'static str> {
        let fields: [(&str, bool); 9] = [
            ("policy", self.policy == written.policy),
            ("policy settings (model folder, thresholds)", self.policy_config == written.policy_config),
            ("scenarios (the catalog changed?)", self.scenarios == written.scenarios),
            ("traffic", self.densities == written.densities),
            ("trials", self.trials == written.trials),
            ("seed base", self.seed_base == written.seed_base),
            ("max recounts", self.max_recounts == written.max_recounts),
            ("objective", self.objective == written.objective),
            ("backend", self.backend == written.backend),
        ];
        fields.into_iter().find(|(_, same)| !same).map(|(name, _)| name)
    }
}

/// The progress file's first line.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Header {
    /// The layout version (1).
    pub format: u32,
    /// What fixes the trials.
    pub plan: PlanKey,
    /// The command's arguments, as the front end resolved them (its own JSON), so that `--resume`
    /// can rebuild the same plan.
    pub args: serde_json::Value,
}

/// One finished trial, as the progress file holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finished {
    /// The trial's record.
    pub record: TrialRecord,
    /// Env steps of every episode the trial ran (for the timing).
    pub env_steps: u64,
    /// Seconds since the evaluation started (across resumes) when the trial finished.
    pub wall_s: f64,
}

/// A progress file being appended to.
pub struct Journal {
    path: PathBuf,
    file: File,
    /// The trials finished before this process started (empty for a new evaluation).
    pub before: Vec<Finished>,
}

impl Journal {
    /// Starts the progress file of a new evaluation in `dir`, replacing none: an existing one
    /// is an interrupted evaluation the user should continue or delete.
    pub fn create(dir: &Path, plan: &EvalPlan, args: serde_json::Value) -> Result<Self, EvalError> {
        let path = dir.join(PROGRESS);
        if path.exists() {
            return Err(EvalError::Input(format!(
                "{} holds an interrupted evaluation ({PROGRESS}): continue it with `dqgat eval --resume {}`, or delete \
                 the file to start over",
                dir.display(),
                dir.display()
            )));
        }
        let header = Header { format: FORMAT, plan: PlanKey::of(plan), args };
        let io = |source| EvalError::Io { path: path.clone(), source };
        let mut file = File::create(&path).map_err(io)?;
        writeln!(file, "{}", serde_json::to_string(&header).expect("a header serialises")).map_err(io)?;
        file.sync_data().map_err(io)?;
        Ok(Self { path, file, before: Vec::new() })
    }

    /// Reads `dir`'s progress file: its header and the trials it holds.
    pub fn read(dir: &Path) -> Result<(Header, Vec<Finished>), EvalError> {
        let path = dir.join(PROGRESS);
        let bad = |reason: String| EvalError::BadResults { path: path.clone(), reason };
        let text = std::fs::read_to_string(&path).map_err(|e| {
            bad(format!("{e}: no interrupted evaluation here (a folder `dqgat eval --out` wrote, before it finished)"))
        })?;
        let mut lines = text.lines().enumerate().peekable();
        let (_, first) =
            lines.next().ok_or_else(|| bad("empty: nothing to resume; start the evaluation anew".into()))?;
        let header: Header = serde_json::from_str(first).map_err(|e| bad(format!("line 1: {e}")))?;
        if header.format != FORMAT {
            return Err(bad(format!("format {} (this dqgat reads {FORMAT})", header.format)));
        }
        let mut done = Vec::new();
        while let Some((i, line)) = lines.next() {
            match serde_json::from_str::<Finished>(line) {
                Ok(f) => done.push(f),
                // The kill cut the last line short: that trial is run again.
                Err(_) if lines.peek().is_none() && !text.ends_with('\n') => break,
                Err(e) => {
                    return Err(bad(format!("line {}: {e} (the file is corrupt; delete it to start over)", i + 1)))
                }
            }
        }
        Ok((header, done))
    }

    /// Opens `dir`'s progress file to continue it with `plan`, which must have the key it was
    /// started with. A cut last line is dropped from the file before anything is appended.
    pub fn resume(dir: &Path, plan: &EvalPlan) -> Result<Self, EvalError> {
        let (header, before) = Self::read(dir)?;
        let path = dir.join(PROGRESS);
        if let Some(field) = PlanKey::of(plan).first_difference(&header.plan) {
            return Err(EvalError::Input(format!(
                "--resume {}: the evaluation would now differ in its {field} from the one interrupted; resume it \
                 unchanged, or delete {PROGRESS} to start over",
                dir.display()
            )));
        }
        let io = |source| EvalError::Io { path: path.clone(), source };
        // Rewritten whole (atomically), so that the file ends after the last complete trial.
        let mut text = serde_json::to_string(&header).expect("a header serialises") + "\n";
        for f in &before {
            text += &(serde_json::to_string(f).expect("a trial serialises") + "\n");
        }
        crate::atomic::write(&path, text.as_bytes()).map_err(io)?;
        let file = OpenOptions::new().append(true).open(&path).map_err(io)?;
        Ok(Self { path, file, before })
    }

    /// Appends one finished trial and flushes it to the OS (a killed process loses nothing
    /// written; a power cut may lose the last lines, whose trials are then run again).
    pub fn append(&mut self, finished: &Finished) -> Result<(), EvalError> {
        let line = serde_json::to_string(finished).expect("a trial serialises") + "\n";
        self.file.write_all(line.as_bytes()).map_err(|source| EvalError::Io { path: self.path.clone(), source })
    }

    /// Removes the progress file: the results are written.
    pub fn finish(self) -> Result<(), EvalError> {
        std::fs::remove_file(&self.path).map_err(|source| EvalError::Io { path: self.path.clone(), source })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::results::tests_support::plan;

    fn finished(trial: u32) -> Finished {
        let mut record = TrialRecord::new("t-left", Density::Regular, trial);
        record.seed = 7 + trial as u64;
        record.finish(&crate::env::Outcome::Success, 12.345_678, 1.0 / 3.0, 123);
        record.discounted_return = std::f64::consts::PI;
        Finished { record, env_steps: 123, wall_s: 0.5 * trial as f64 }
    }

    #[test]
    fn trials_written_are_read_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let p = plan(Objective::default());
        let mut j = Journal::create(dir.path(), &p, serde_json::json!({"trials": 3})).unwrap();
        for t in 0..3 {
            j.append(&finished(t)).unwrap();
        }
        drop(j);
        let (header, done) = Journal::read(dir.path()).unwrap();
        assert_eq!(header.plan, PlanKey::of(&p));
        assert_eq!(header.args["trials"], 3);
        assert_eq!(done, (0..3).map(finished).collect::<Vec<_>>());
        let j = Journal::resume(dir.path(), &p).unwrap();
        assert_eq!(j.before.len(), 3);
        j.finish().unwrap();
        assert!(!dir.path().join(PROGRESS).exists());
    }

    #[test]
    fn a_last_line_cut_by_a_kill_is_dropped_and_its_trial_run_again() {
        let dir = tempfile::tempdir().unwrap();
        let p = plan(Objective::default());
        let mut j = Journal::create(dir.path(), &p, serde_json::Value::Null).unwrap();
        j.append(&finished(0)).unwrap();
        j.append(&finished(1)).unwrap();
        drop(j);
        let path = dir.path().join(PROGRESS);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, &text[..text.len() - 20]).unwrap();
        let mut j = Journal::resume(dir.path(), &p).unwrap();
        assert_eq!(j.before, vec![finished(0)]);
        j.append(&finished(1)).unwrap();
        drop(j);
        assert_eq!(Journal::read(dir.path()).unwrap().1, vec![finished(0), finished(1)]);
        // A bad line that is not the last is corruption, not a kill.
        std::fs::write(&path, text.replacen("\"record\"", "\"rec", 1)).unwrap();
        let e = Journal::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("corrupt") && !e.contains('\n'), "{e}");
    }

    #[test]
    fn a_changed_plan_or_an_existing_progress_file_is_refused_in_one_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = plan(Objective::default());
        drop(Journal::create(dir.path(), &p, serde_json::Value::Null).unwrap());
        let e = Journal::create(dir.path(), &p, serde_json::Value::Null).err().unwrap();
        assert!(e.is_input_error() && e.to_string().contains("--resume"), "{e}");
        let more = EvalPlan { trials: 4, ..p.clone() };
        let e = Journal::resume(dir.path(), &more).err().unwrap();
        assert!(e.is_input_error() && e.to_string().contains("trials"), "{e}");
        let e = Journal::read(&dir.path().join("nowhere")).unwrap_err().to_string();
        assert!(e.contains("no interrupted evaluation"), "{e}");
    }
}
