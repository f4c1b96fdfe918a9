//! Training scalars, each written twice: to `scalars.csv` (read back by `dqgat plot` and by any
//! script) and to a TensorBoard event file in the same folder (for `tensorboard --logdir`).
//!
//! The CSV is opened for appending, so a resumed run continues its own file. Each row reaches the
//! file whole (see [`ScalarLog::log`]), so it can be read while training runs.
//!
//! Tags, and what the plot reads: rates are fractions in [0, 1] (the plot shows them as percent).

use super::events::EventWriter;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The CSV's file name inside a training output folder.
pub const CSV_NAME: &str = "scalars.csv";
const HEADER: &str = "env_steps,wall_s,tag,value";

/// Return of one episode, one row per episode.
pub const EPISODE_REWARD: &str = "episode/reward";
/// 1 for a reached goal, 0 otherwise, one row per episode.
pub const EPISODE_SUCCESS: &str = "episode/success";
/// Mean return of the last 100 episodes (the plot's left panel).
pub const REWARD_MEAN100: &str = "episode/reward_mean100";
/// Success fraction of the last 100 episodes, all scenarios (the plot's black line).
pub const SUCCESS_RATE100: &str = "episode/success_rate100";
/// Prefix of the per-scenario success fraction of its last 100 episodes: `success_rate100/int-cross`.
pub const SCENARIO_SUCCESS_PREFIX: &str = "success_rate100/";
/// Tag: mean TD loss (plus the margin loss on demonstrations) since the last log.
pub const TRAIN_LOSS: &str = "train/loss";
/// Tag: mean Q(s, a) of the sampled batches since the last log.
pub const TRAIN_MEAN_Q: &str = "train/mean_q";
/// Tag: mean gradient norm before clipping since the last log.
pub const TRAIN_GRAD_NORM: &str = "train/grad_norm";
/// Tag: the success (1 or 0) of each FSM-TTC demonstration episode, logged as it ends.
pub const DEMOS_SUCCESS: &str = "demos/success";
/// Tag: the DQfD margin loss on the demonstrations in the batch (only with `[demos]`).
pub const TRAIN_MARGIN_LOSS: &str = "train/margin_loss";
/// Tag: `dqgat imitate`'s cross-entropy on its training split.
pub const IMITATE_LOSS: &str = "imitate/loss";
/// Tag: `dqgat imitate`'s accuracy (0–1) on its training split.
pub const IMITATE_ACCURACY: &str = "imitate/accuracy";
/// Tag: `dqgat imitate`'s cross-entropy on its validation split.
pub const IMITATE_VAL_LOSS: &str = "imitate/val_loss";
/// Tag: `dqgat imitate`'s accuracy (0–1) on its validation split.
pub const IMITATE_VAL_ACCURACY: &str = "imitate/val_accuracy";
/// Tag: the agent's transitions in the prioritized replay (the demonstrations, kept apart, not counted).
pub const REPLAY_TRANSITIONS: &str = "replay/transitions";
/// Tag: SUMO processes the actors restarted (a crashed or hung simulator), over the run and its earlier parts.
pub const SUMO_RESTARTS: &str = "faults/sumo_restarts";
/// Tag: this process's resident memory, MB (`/proc/self/statm`).
pub const RSS_MB: &str = "perf/rss_mb";
/// Tag: bytes glibc's allocator has handed out and not had back, MB (`mallinfo2`). In the `dqgat`
/// binary that is libtorch's tensors: Rust's allocations, the replay's among them, go to mimalloc.
pub const HEAP_IN_USE_MB: &str = "perf/heap_in_use_mb";
/// Tag: bytes freed and kept by glibc's allocator for reuse, MB (`mallinfo2`): fragmentation
/// shows here, not in [`HEAP_IN_USE_MB`].
pub const HEAP_FREE_MB: &str = "perf/heap_free_mb";
/// Tag: env steps (0.1 s of SUMO each) per wall second since the last log.
pub const ENV_STEPS_PER_S: &str = "perf/env_steps_per_s";
/// Tag: gradient steps per wall second since the last log.
pub const GRAD_STEPS_PER_S: &str = "perf/grad_steps_per_s";
/// Tag: the learner's wall time per gradient step since the last log, sampling included, ms.
pub const LEARN_MS_PER_STEP: &str = "perf/learn_ms_per_step";
/// Tag: of it, sampling the batch from the replays, ms.
pub const SAMPLE_MS_PER_STEP: &str = "perf/sample_ms_per_step";
/// Tag: the share of wall time the learner waited for transitions (the actors were the bottleneck).
pub const LEARNER_IDLE_SHARE: &str = "perf/learner_idle_share";
/// Tag: the actors' seconds at the update-ratio gate per second of wall time, summed over actors (the
/// learner was the bottleneck).
pub const ACTOR_GATE_S_PER_S: &str = "perf/actor_gate_s_per_s";
/// Tag: the share of the machine's CPU time (all cores) that was idle since the last log.
pub const CPU_IDLE_SHARE: &str = "perf/cpu_idle_share";
/// Tag: the share of the machine's CPU time the hypervisor gave other guests since the last log.
pub const CPU_STEAL_SHARE: &str = "perf/cpu_steal_share";
/// Tag: cores busy in the learner's threads (the thread that trains and its intra-op threads).
pub const CORES_LEARNER: &str = "perf/cores_learner";
/// Tag: cores busy in the actors' threads (`actor-N`).
pub const CORES_ACTORS: &str = "perf/cores_actors";
/// Tag: cores busy in the inference thread and its intra-op threads.
pub const CORES_INFERENCE: &str = "perf/cores_inference";
/// Tag: cores busy outside this process: the SUMO processes, and anything else on the machine.
pub const CORES_OUTSIDE: &str = "perf/cores_outside";
/// Tag: this process's minor page faults per second (pages mapped without I/O).
pub const MINOR_FAULTS_PER_S: &str = "perf/minor_faults_per_s";
/// Tag: this process's major page faults per second (pages read back from disk).
pub const MAJOR_FAULTS_PER_S: &str = "perf/major_faults_per_s";
/// Tag: times per second the scheduler took the CPU from the learner's threads while they wanted it.
pub const LEARNER_PREEMPTIONS_PER_S: &str = "perf/learner_preemptions_per_s";
/// Tag: µs for a fixed piece of integer arithmetic on the learner's thread (the machine's speed).
pub const CANARY_ALU_US: &str = "perf/canary_alu_us";
/// Tag: µs for a fixed sum over 8 MB on the learner's thread (the machine's memory bandwidth).
pub const CANARY_MEMORY_US: &str = "perf/canary_memory_us";

/// `success_rate100/<scenario>`.
pub fn scenario_success_tag(scenario: &str) -> String {
    format!("{SCENARIO_SUCCESS_PREFIX}{scenario}")
}

/// One row of `scalars.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarRow {
    /// Env steps when the value was logged.
    pub env_steps: u64,
    /// Seconds since the UNIX epoch when the value was logged.
    pub wall_s: f64,
    /// What the value is (`train/loss`, `perf/rss_mb`, …).
    pub tag: String,
    /// The value.
    pub value: f64,
}

/// Writes scalars to `scalars.csv` and a TensorBoard event file in one folder.
pub struct ScalarLog {
    csv: BufWriter<File>,
    csv_path: PathBuf,
    events: EventWriter,
}

impl ScalarLog {
    /// Opens `dir/scalars.csv` for appending (header only if it is new or empty) and starts a new
    /// event file in `dir`. A last row cut short by a crash is cut off, so the resumed rows start
    /// on a line of their own and the file stays readable.
    pub fn open(dir: &Path) -> io::Result<ScalarLog> {
        let csv_path = dir.join(CSV_NAME);
        let named = |e: io::Error| io::Error::new(e.kind(), format!("cannot open {}: {e}", csv_path.display()));
        let (file, empty) = open_lines_for_append(&csv_path).map_err(named)?;
        let mut csv = BufWriter::new(file);
        if empty {
            csv.write_all(format!("{HEADER}\n").as_bytes()).map_err(named)?;
            csv.flush().map_err(named)?;
        }
        let events = EventWriter::create(dir)?;
        Ok(ScalarLog { csv, csv_path, events })
    }

    /// The CSV being written.
    pub fn csv_path(&self) -> &Path {
        &self.csv_path
    }

    /// The TensorBoard event file being written.
    pub fn events_path(&self) -> &Path {
        self.events.path()
    }

    /// Buffers one value at `env_steps`, stamped with the current time; it reaches the files at
    /// the next [`ScalarLog::flush`] (or when the buffer fills). An empty tag is refused; one with a
    /// comma or a quote is quoted in the CSV.
    pub fn log(&mut self, env_steps: u64, tag: &str, value: f64) -> io::Result<()> {
        if tag.is_empty() {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, "a scalar tag must not be empty"));
        }
        let wall_s =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0);
        // Formatted first and written with one write_all, so BufWriter only hands whole rows to the
        // file and a reader never sees half a row.
        let row = crate::csv_line::line([env_steps.to_string(), format!("{wall_s:.3}"), tag.into(), value.to_string()]);
        self.csv.write_all(row.as_bytes())?;
        self.events.scalar(tag, env_steps as i64, value as f32, wall_s)
    }

    /// Marks the start of a resumed run at `env_steps` in the event file (see
    /// [`EventWriter::session_start`]); the CSV's reader (`dqgat plot`) does the same by itself.
    pub fn resumed_at(&mut self, env_steps: u64) -> io::Result<()> {
        let wall_s =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0);
        self.events.session_start(env_steps as i64, wall_s)
    }

    /// Hands everything buffered to the OS, so `dqgat plot` and TensorBoard see it while training
    /// runs.
    pub fn flush(&mut self) -> io::Result<()> {
        self.csv.flush()?;
        self.events.flush()
    }
}

/// Opens a line-per-record log for appending (created if missing), first cutting off a last line
/// that a crash left without its newline, so that the next record starts a line of its own.
/// Returns the file and whether it holds no whole line (a header is due).
pub(crate) fn open_lines_for_append(path: &Path) -> io::Result<(File, bool)> {
    let mut file = OpenOptions::new().read(true).append(true).create(true).open(path)?;
    let len = file.metadata()?.len();
    let whole = end_of_last_line(&mut file, len)?;
    if whole < len {
        file.set_len(whole)?;
    }
    Ok((file, whole == 0))
}

/// The length of `file` up to and including its last newline (0 if it has none).
fn end_of_last_line(file: &mut File, len: u64) -> io::Result<u64> {
    let mut end = len;
    let mut chunk = [0u8; 4096];
    while end > 0 {
        let start = end.saturating_sub(chunk.len() as u64);
        let buf = &mut chunk[..(end - start) as usize];
        file.seek(SeekFrom::Start(start))?;
        file.read_exact(buf)?;
        if let Some(i) = buf.iter().rposition(|&b| b == b'\n') {
            return Ok(start + i as u64 + 1);
        }
        end = start;
    }
    Ok(0)
}

/// Reads a `scalars.csv`. A last row without a newline is a row cut short by a crash; if it does
/// not parse it is skipped, any other bad row is an error naming the file and line.
pub fn read_csv(path: &Path) -> Result<Vec<ScalarRow>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let complete = text.ends_with('\n');
    let records = crate::csv_line::rows(&text);
    let mut rows = Vec::with_capacity(records.len().saturating_sub(1));
    for (i, (line, record)) in records.iter().enumerate() {
        let at = |what: String| format!("{}:{line}: {what}", path.display());
        if i == 0 {
            let header = record.as_ref().map(|r| r.iter().collect::<Vec<_>>().join(",")).unwrap_or_default();
            if header != HEADER {
                return Err(at(format!("expected the header `{HEADER}`, found `{header}`")));
            }
            continue;
        }
        match record.as_ref().map_err(Clone::clone).and_then(parse_row) {
            Ok(row) => rows.push(row),
            Err(_) if i + 1 == records.len() && !complete => {}
            Err(what) => return Err(at(what)),
        }
    }
    Ok(rows)
}

fn parse_row(fields: &csv::StringRecord) -> Result<ScalarRow, String> {
    let fields: Vec<&str> = fields.iter().collect();
    let [steps, wall, tag, value] = fields[..] else {
        return Err(format!("expected 4 comma-separated fields (env_steps,wall_s,tag,value), found {}", fields.len()));
    };
    let env_steps = steps.parse().map_err(|_| format!("env_steps `{steps}` is not a whole number"))?;
    let wall_s = wall.parse().map_err(|_| format!("wall_s `{wall}` is not a number"))?;
    let value = value.parse().map_err(|_| format!("value `{value}` is not a number"))?;
    if tag.is_empty() {
        return Err("empty tag".into());
    }
    Ok(ScalarRow { env_steps, wall_s, tag: tag.to_string(), value })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_reopen_append_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::open(dir.path()).unwrap();
        log.log(100, REWARD_MEAN100, -1.25).unwrap();
        log.log(100, &scenario_success_tag("int-cross"), 0.5).unwrap();
        log.flush().unwrap();
        // Readable while the log is still open.
        assert_eq!(read_csv(log.csv_path()).unwrap().len(), 2);
        drop(log);
        let mut log = ScalarLog::open(dir.path()).unwrap();
        log.log(200, TRAIN_LOSS, 0.125).unwrap();
        log.flush().unwrap();
        let text = std::fs::read_to_string(dir.path().join(CSV_NAME)).unwrap();
        assert_eq!(text.matches(HEADER).count(), 1, "{text}");
        let rows = read_csv(&dir.path().join(CSV_NAME)).unwrap();
        let got: Vec<(u64, &str, f64)> = rows.iter().map(|r| (r.env_steps, r.tag.as_str(), r.value)).collect();
        assert_eq!(
            got,
            [(100, REWARD_MEAN100, -1.25), (100, "success_rate100/int-cross", 0.5), (200, TRAIN_LOSS, 0.125)]
        );
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64();
        assert!(rows.iter().all(|r| (now - r.wall_s).abs() < 60.0));
        let events = std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| e.as_ref().is_ok_and(|e| e.file_name().to_string_lossy().starts_with("events.out.tfevents.")));
        assert_eq!(events.count(), 2, "one event file per open");
    }

    #[test]
    fn torn_last_row_is_skipped_on_read_and_cut_on_reopen() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(CSV_NAME);
        std::fs::write(&path, format!("{HEADER}\n5,1.000,a,1\n6,1.0")).unwrap();
        assert_eq!(read_csv(&path).unwrap().len(), 1);
        let mut log = ScalarLog::open(dir.path()).unwrap();
        log.log(7, "b", 2.0).unwrap();
        log.flush().unwrap();
        let tags: Vec<String> = read_csv(&path).unwrap().into_iter().map(|r| r.tag).collect();
        assert_eq!(tags, ["a", "b"]);
        // A header cut short is cut away too, and written anew.
        std::fs::write(&path, "env_st").unwrap();
        drop(ScalarLog::open(dir.path()).unwrap());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), format!("{HEADER}\n"));
    }

    #[test]
    fn bad_lines_name_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(CSV_NAME);
        std::fs::write(&path, format!("{HEADER}\n5,1.000,a,1\nx,1.0,b,2\n")).unwrap();
        let err = read_csv(&path).unwrap_err();
        assert!(err.starts_with(&format!("{}:3: env_steps `x`", path.display())), "{err}");
        std::fs::write(&path, "steps,value\n").unwrap();
        assert!(read_csv(&path).unwrap_err().contains(":1: expected the header"));
        let mut log = ScalarLog::open(dir.path()).unwrap();
        assert!(log.log(1, "", 1.0).is_err());
    }

    #[test]
    fn a_tag_with_a_comma_or_quote_reads_back_whole() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::open(dir.path()).unwrap();
        log.log(3, "success_rate100/t \"left\", dense", 0.25).unwrap();
        log.flush().unwrap();
        let rows = read_csv(log.csv_path()).unwrap();
        assert_eq!(
            (rows[0].env_steps, rows[0].tag.as_str(), rows[0].value),
            (3, "success_rate100/t \"left\", dense", 0.25)
        );
    }
}
