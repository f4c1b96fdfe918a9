//! `dqgat plot DIR`: a training run's learning curves (mean reward and success rate of the last 100
//! episodes against env steps) from its `scalars.csv`, during or after the run. `dqgat plot RUN…
//! --out DIR`: several runs on one figure (the paper's Figs. 5 and 6), each labelled. `dqgat plot
//! --sweep N=CANONICAL,GENERATED … --out DIR`: the N-sweep's held-out S.R. against N
//! (`eval::sweep`).

use super::UsageError;
use anyhow::Result;
use dqgat::telemetry::compare::XAxis;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct PlotArgs {
    /// Training output folders (holding scalars.csv and episodes.csv)
    #[arg(required_unless_present = "sweep")]
    runs: Vec<PathBuf>,
    /// Draw the runs together into OUT/<name>.svg and .png instead of each run's own curves
    #[arg(long)]
    out: Option<PathBuf>,
    /// The legend's name of each run, comma-separated, in order (default: the folders' names)
    #[arg(long, value_delimiter = ',')]
    labels: Vec<String>,
    /// What the runs are drawn against
    #[arg(long, value_enum, default_value_t = XAxis::EnvSteps)]
    x: XAxis,
    /// File name (without extension) of the figure in --out
    #[arg(long, default_value = "learning_curves")]
    name: String,
    /// The N-sweep instead of learning curves: per model, the number of generated junctions it trained on
    /// and its two `dqgat eval --out` folders, on the canonical six and on the generated test catalog
    /// (repeatable); writes sweep.csv, sweep.md and sweep.svg/png into --out
    #[arg(long, value_name = "N=CANONICAL,GENERATED", conflicts_with = "runs")]
    sweep: Vec<String>,
    /// A rule-based policy's two evaluations on the same trials, drawn across the sweep (repeatable)
    #[arg(long, value_name = "CANONICAL,GENERATED", requires = "sweep")]
    baseline: Vec<String>,
}

/// A bad argument: exit status 2.
macro_rules! usage {
    ($($t:tt)*) => { return Err(UsageError(format!($($t)*)).into()) };
}

/// Draws the curves (or the sweep) and prints the paths written.
pub fn plot(a: PlotArgs) -> Result<()> {
    if !a.sweep.is_empty() {
        return sweep(&a);
    }
    for run in &a.runs {
        if !run.join(dqgat::telemetry::scalars::CSV_NAME).is_file() {
            usage!(
                "no {} in {}: point `dqgat plot` at a training output folder (what `dqgat train --out` wrote)",
                dqgat::telemetry::scalars::CSV_NAME,
                run.display()
            );
        }
    }
    let written = match &a.out {
        None => {
            if a.runs.len() > 1 || !a.labels.is_empty() || a.x != XAxis::EnvSteps {
                usage!("several runs, --labels and --x draw one figure of the runs: give it a folder with --out DIR");
            }
            dqgat::telemetry::curves::plot_dir(&a.runs[0]).map_err(anyhow::Error::msg)?
        }
        Some(out) => {
            if !a.labels.is_empty() && a.labels.len() != a.runs.len() {
                usage!("--labels names {} runs, {} are given: one label per run", a.labels.len(), a.runs.len());
            }
            if a.name.is_empty() || a.name.contains(['/', '\\']) {
                usage!("--name `{}` is a file name without a folder or extension, e.g. learning_curves", a.name);
            }
            let runs: Vec<(String, PathBuf)> = a
                .runs
                .iter()
                .enumerate()
                .map(|(i, run)| {
                    let folder = run.file_name().map(|n| n.to_string_lossy().into_owned());
                    (a.labels.get(i).cloned().or(folder).unwrap_or_else(|| run.display().to_string()), run.clone())
                })
                .collect();
            dqgat::telemetry::compare::plot_runs(&runs, a.x, out, &a.name).map_err(anyhow::Error::msg)?
        }
    };
    for path in written {
        println!("{}", path.display());
    }
    Ok(())
}

/// `CANONICAL,GENERATED` as two results folders (a missing or unreadable one is one line naming it).
fn pair(text: &str, arg: &str) -> Result<(dqgat::eval::EvalResults, dqgat::eval::EvalResults)> {
    use dqgat::eval::EvalResults;
    match text.split_once(',') {
        Some((c, g)) if !c.is_empty() && !g.is_empty() && !g.contains(',') => {
            Ok((EvalResults::read(Path::new(c))?, EvalResults::read(Path::new(g))?))
        }
        _ => usage!("{arg} `{text}`: give two results folders, CANONICAL,GENERATED"),
    }
}

fn sweep(a: &PlotArgs) -> Result<()> {
    use dqgat::eval::sweep;
    let Some(out) = &a.out else { usage!("--sweep draws one figure: give it a folder with --out DIR") };
    let (mut rows, mut reference) = (Vec::new(), None);
    for text in &a.sweep {
        let Some((n, dirs)) = text.split_once('=') else {
            usage!("--sweep `{text}`: write N=CANONICAL,GENERATED, e.g. 16=docs/results/general-16,docs/results/general-16-generated")
        };
        let Ok(n) = n.parse::<u32>() else { usage!("--sweep `{text}`: N `{n}` is not a whole number of junctions") };
        let (canonical, generated) = pair(dirs, "--sweep")?;
        rows.push(sweep::row(Some(n), &canonical, &generated, None)?);
        // The rules are held to the first model's generated suite and trials.
        reference.get_or_insert(generated);
    }
    rows.sort_by_key(|r| r.n);
    let reference = reference.expect("--sweep is given at least once");
    let keep = sweep::suite(&reference);
    for text in &a.baseline {
        let (canonical, generated) = pair(text, "--baseline")?;
        rows.push(sweep::row(None, &canonical, &generated, Some((&keep, reference.trials)))?);
    }
    for path in sweep::write(&rows, out)? {
        println!("{}", path.display());
    }
    Ok(())
}
