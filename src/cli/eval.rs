//! `dqgat eval`: arguments → a validated [`EvalPlan`] → trials → result files and the table.

use anyhow::{bail, Context, Result};
use dqgat::agent::precision::Precision;
use dqgat::env::FsmTtcConfig;
use dqgat::eval::{self, EvalError, EvalPlan, EvalResults, Journal};
use dqgat::policy::{PolicySpec, POLICY_NAMES};
use dqgat::scenario::Density;
use dqgat::sim::Backend;
use std::path::{Path, PathBuf};

/// The arguments of a run that `--resume` may not change (they fix the trials).
const FIXED_BY_RESUME: [&str; 16] = [
    "policy",
    "model",
    "precision",
    "name",
    "policy_config",
    "scenarios",
    "densities",
    "trials",
    "seed_base",
    "max_recounts",
    "out",
    "compare",
    "catalog",
    "backend",
    "objective",
    "tuning",
];

#[derive(clap::Args, Clone, serde::Serialize, serde::Deserialize)]
pub struct EvalArgs {
    /// fsm-ttc, sumo, constant:V (km/h), random or dqgat.
    #[arg(long)]
    pub policy: Option<String>,
    /// Checkpoint folder for --policy dqgat (default: models/dqgat-cpu, the checkout's or the installed
    /// one, else the copy built into the binary).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Arithmetic of --policy dqgat's network: fp32 (exact) or bf16 (3–4× faster for the paper-sized
    /// net on CPUs with AVX-512-BF16/AMX, |ΔQ| ≈ 1e-2).
    #[arg(long, value_enum, default_value = "fp32")]
    pub precision: Precision,
    /// The policy's name in the results and tables (default: its own: dqgat, fsm-ttc, constant:40,
    /// …), e.g. il-conser for an imitation model run as --policy dqgat.
    #[arg(long)]
    pub name: Option<String>,
    /// TOML file with the policy's settings (FSM-TTC thresholds; see configs/fsm-ttc.toml).
    #[arg(long)]
    pub policy_config: Option<PathBuf>,
    /// `all` or a comma-separated list of scenario names.
    #[arg(long, default_value = "all")]
    pub scenarios: String,
    #[arg(long = "traffic", value_enum, value_delimiter = ',', default_value = "regular,dense")]
    pub densities: Vec<Density>,
    /// Trials per scenario and density.
    #[arg(long, default_value_t = 300)]
    pub trials: u32,
    /// First seed (default 1000000000, the first evaluation seed, which training never uses; with
    /// --tuning 900000000, training seeds).
    #[arg(long)]
    pub seed_base: Option<u64>,
    /// Timeouts are rerun with a fresh seed up to this often (the paper's recount).
    #[arg(long, default_value_t = eval::DEFAULT_MAX_RECOUNTS)]
    pub max_recounts: u32,
    /// Parallel SUMO instances (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Result folder (default: results/<policy>; with --compare: results/compare).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Merge these result folders into one table and plot instead of running trials.
    #[arg(long, num_args = 1..)]
    pub compare: Vec<PathBuf>,
    #[arg(long, help = super::CATALOG_HELP)]
    pub catalog: Option<PathBuf>,
    /// Which SUMO the envs drive: traci (a `sumo` child per env) or libsumo (SUMO inside a
    /// worker process per env).
    #[arg(long, value_enum, default_value_t = Backend::Traci)]
    pub backend: Backend,
    /// Training config (TOML) whose MDP scores every trial: each cell reports its trials' mean
    /// discounted return under it (default: a dqgat model's own config.toml, else the paper's MDP).
    #[arg(long, value_name = "CONFIG")]
    pub objective: Option<PathBuf>,
    /// Allow seeds outside the evaluation range (to tune a policy on training seeds; the
    /// results say so).
    #[arg(long)]
    pub tuning: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Continue the evaluation that was interrupted in this result folder, from the trials it
    /// wrote (its own arguments; only --jobs and --quiet may change). The results are those of an
    /// uninterrupted run.
    #[arg(long, value_name = "DIR", conflicts_with_all = FIXED_BY_RESUME)]
    #[serde(skip)]
    pub resume: Option<PathBuf>,
}

/// The first seed: evaluation seeds unless `--tuning`, which defaults to training seeds and
/// refuses an evaluation-range base (a tuning run must not see the seeds of the tables).
fn seed_base(given: Option<u64>, tuning: bool) -> Result<u64, EvalError> {
    use dqgat::env::seeds::{is_evaluation, EVALUATION, EVALUATION_BASE, TUNING_BASE};
    match (given, tuning) {
        (None, false) => Ok(EVALUATION_BASE),
        (None, true) => Ok(TUNING_BASE),
        (Some(base), true) if is_evaluation(base, 1) => Err(EvalError::Input(format!(
            "--tuning with --seed-base {base}: that is an evaluation seed ({}..{}); drop --seed-base to tune on \
             training seeds from {TUNING_BASE}, or drop --tuning to evaluate",
            EVALUATION.start, EVALUATION.end
        ))),
        (Some(base), _) => Ok(base),
    }
}

pub fn eval(a: EvalArgs) -> Result<()> {
    if !a.compare.is_empty() {
        return compare(&a);
    }
    if let Some(dir) = &a.resume {
        return resume(dir, &a);
    }
    let (plan, notes) = plan(&a)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(plan.policy_name().replace(':', "-")));
    prepare_out(&out)?;
    let journal = Journal::create(&out, &plan, stored(&a, &out)?)?;
    run_and_write(&plan, &notes, &out, journal)
}

/// `--resume DIR`: the interrupted run's own arguments (with this command's --jobs and --quiet),
/// resolved again into the same plan, and the trials it did not write.
fn resume(dir: &Path, now: &EvalArgs) -> Result<()> {
    let (header, _) = Journal::read(dir)?;
    let progress = dir.join(eval::journal::PROGRESS);
    let mut a: EvalArgs = serde_json::from_value(header.args).map_err(|e| EvalError::BadResults {
        path: progress.clone(),
        reason: format!("its arguments: {e} (written by another dqgat version? delete it to start over)"),
    })?;
    a.jobs = now.jobs.or(a.jobs);
    a.quiet = now.quiet;
    let (plan, mut notes) = plan(&a)?;
    let journal = Journal::resume(dir, &plan)?;
    notes.push(format!("resuming {}: {} trials written before", dir.display(), journal.before.len()));
    run_and_write(&plan, &notes, dir, journal)
}

/// The arguments as the progress file keeps them for `--resume`: paths absolute (a resume may run
/// from another folder) and the result folder named.
fn stored(a: &EvalArgs, out: &Path) -> Result<serde_json::Value> {
    let absolute = |p: &Option<PathBuf>| p.as_deref().map(std::path::absolute).transpose();
    let a = EvalArgs {
        model: absolute(&a.model)?,
        policy_config: absolute(&a.policy_config)?,
        catalog: absolute(&a.catalog)?,
        objective: absolute(&a.objective)?,
        out: Some(std::path::absolute(out)?),
        ..a.clone()
    };
    Ok(serde_json::to_value(a)?)
}

/// Prints the plan's `notes` (which catalog and model, ...), runs the trials not yet in `journal`,
/// writes the result files, prints the table, and removes the progress file.
fn run_and_write(plan: &EvalPlan, notes: &[String], out: &Path, mut journal: Journal) -> Result<()> {
    for note in notes {
        eprintln!("{note}");
    }
    let n = plan.scenarios.len() * plan.densities.len() * plan.trials as usize;
    eprintln!(
        "dqgat eval: {} on {n} trials with {} jobs on {}, {} -> {}",
        plan.policy_name(),
        plan.jobs,
        plan.env.backend.name(),
        dqgat::traci::describe_sumo()?,
        out.display()
    );
    let results = eval::run_journaled(plan, Some(&mut journal))?;
    results.write(out)?;
    journal.finish()?;
    eval::plot::draw(std::slice::from_ref(&results), out)?;
    print!("{}", eval::results::summary(std::slice::from_ref(&results)));
    eprintln!("wrote {}/results.{{json,csv,md}}, trials.csv, sr_ct.{{svg,png}}", out.display());
    Ok(())
}

/// The validated plan, and the lines that say what it resolved (printed once the run starts, so
/// that a refused command prints its one line only).
fn plan(a: &EvalArgs) -> Result<(EvalPlan, Vec<String>)> {
    let mut notes = Vec::new();
    let Some(name) = a.policy.as_deref() else {
        bail!(EvalError::Input(format!("--policy is required: one of {POLICY_NAMES}")));
    };
    let fsm = match &a.policy_config {
        Some(path) if name == "fsm-ttc" => read_fsm_config(path)?,
        Some(_) => bail!(EvalError::Input(format!("--policy-config is only for --policy fsm-ttc, not `{name}`"))),
        None => FsmTtcConfig::default(),
    };
    if let Some(model) = &a.model {
        if !model.is_dir() {
            bail!(EvalError::Input(format!("--model {}: no such folder (a dqgat checkpoint folder)", model.display())));
        }
    }
    let model = a.model.as_deref().map(super::model_folder);
    let policy = PolicySpec::parse(name, model, fsm)?.with_precision(a.precision)?;
    if let Some(n) = &a.name {
        if n.trim().is_empty() || n.contains([',', '|', '\n', '\r', '"']) {
            bail!(EvalError::Input(format!(
                "--name {n:?}: give a non-empty name without , | or quotes (it labels table rows)"
            )));
        }
    }
    if a.precision == Precision::Bf16 && !Precision::bf16_is_native() {
        tracing::warn!("--precision bf16: this CPU has no AVX-512-BF16/AMX, so bf16 runs slower than fp32 here");
    }
    if let PolicySpec::Dqgat { model, .. } = &policy {
        if !model.is_dir() {
            bail!(EvalError::Input(format!(
                "no model at {}: train one with `dqgat train` or pass --model DIR",
                model.display()
            )));
        }
    }
    let cat = match &a.catalog {
        Some(dir) => dqgat::scenario::Catalog::load(dir)?,
        None => {
            let found = dqgat::scenario::default_catalog()?;
            notes.push(format!(
                "catalog: {} ({}; --catalog DIR for another)",
                found.path.display(),
                found.origin.describe()
            ));
            dqgat::scenario::Catalog::load(&found.path)?
        }
    };
    let scenarios = if a.scenarios == "all" {
        cat.scenarios.clone()
    } else {
        let mut v = Vec::new();
        for name in a.scenarios.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            v.push(cat.get(name)?.clone());
        }
        v
    };
    let mut densities = a.densities.clone();
    densities.dedup();
    let jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    a.backend.check().map_err(anyhow::Error::msg)?;
    let env = dqgat::env::EnvConfig { backend: a.backend, ..policy.env_config()? };
    let (objective, objective_from, note) = eval::audit_objective(&policy, a.objective.as_deref())?;
    let plan = EvalPlan {
        policy,
        scenarios,
        densities,
        trials: a.trials,
        seed_base: seed_base(a.seed_base, a.tuning)?,
        max_recounts: a.max_recounts,
        jobs,
        env,
        objective,
        objective_from,
        progress: !a.quiet,
        name: a.name.clone(),
    };
    plan.validate()?;
    drop(plan.policy.build(&plan.env)?); // a bad constant or a broken model fails here
    if !plan.uses_evaluation_seeds() && !a.tuning {
        let range = dqgat::env::seeds::EVALUATION;
        bail!(EvalError::Input(format!(
            "--seed-base {}: trials and recounts would use seeds outside the evaluation range {}..{} (training may use them); \
             pick a base in that range, or pass --tuning to tune on training seeds",
            plan.seed_base, range.start, range.end
        )));
    }
    if let PolicySpec::Dqgat { model, .. } = &plan.policy {
        let how = match (&a.model, dqgat::policy::default_model_found()) {
            (Some(_), _) => "--model".to_string(),
            (None, Ok(found)) => format!("the default, {}; --model DIR for another", found.origin.describe()),
            (None, Err(_)) => "the default; --model DIR for another".to_string(),
        };
        notes.push(format!("model: {} ({how})", model.display()));
        notes.push(format!("observation: {} (the model's, from its manifest)", plan.env.observation.describe()));
    }
    if let Some(note) = note {
        notes.push(format!("note: {note}"));
    }
    Ok((plan, notes))
}

fn read_fsm_config(path: &Path) -> Result<FsmTtcConfig> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| EvalError::Input(format!("--policy-config {}: {e}", path.display())))?;
    let config: FsmTtcConfig = toml::from_str(&text).map_err(|e| {
        let msg = e.message().to_string();
        EvalError::Input(format!("--policy-config {}: {msg}", path.display()))
    })?;
    Ok(config)
}

fn prepare_out(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create the result folder {}", out.display()))
}

fn compare(a: &EvalArgs) -> Result<()> {
    if a.policy.is_some() {
        bail!(EvalError::Input("--compare merges existing result folders: drop --policy".into()));
    }
    let mut sets = Vec::new();
    for dir in &a.compare {
        sets.push(EvalResults::read(dir)?);
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results/compare"));
    prepare_out(&out)?;
    let md = eval::results::markdown(&sets);
    eval::results::write_atomically(&out.join("results.md"), &md)?;
    eval::results::write_atomically(&out.join("results.csv"), &eval::results::cells_csv(&sets))?;
    eval::plot::draw(&sets, &out)?;
    print!("{}", eval::results::summary(&sets));
    eprintln!("wrote {}/results.{{md,csv}}, sr_ct.{{svg,png}}", out.display());
    Ok(())
}
