//! `dqgat plot DIR`: a training run's learning curves (mean reward and success rate of the last 100
//! episodes against env steps) from its `scalars.csv`, during or after the run. `dqgat plot RUN…
//! --out DIR`: several runs on one figure (the paper's Figs. 5 and 6), each labelled.

use super::UsageError;
use anyhow::Result;
use dqgat::train::compare::XAxis;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct PlotArgs {
    /// Training output folders (holding scalars.csv and episodes.csv)
    #[arg(required = true)]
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
}

/// A bad argument: exit status 2.
macro_rules! usage {
    ($($t:tt)*) => { return Err(UsageError(format!($($t)*)).into()) };
}

/// Draws the curves and prints the paths written.
pub fn plot(a: PlotArgs) -> Result<()> {
    for run in &a.runs {
        if !run.join(dqgat::train::scalars::CSV_NAME).is_file() {
            usage!(
                "no {} in {}: point `dqgat plot` at a training output folder (what `dqgat train --out` wrote)",
                dqgat::train::scalars::CSV_NAME,
                run.display()
            );
        }
    }
    let written = match &a.out {
        None => {
            if a.runs.len() > 1 || !a.labels.is_empty() || a.x != XAxis::EnvSteps {
                usage!("several runs, --labels and --x draw one figure of the runs: give it a folder with --out DIR");
            }
            dqgat::train::curves::plot_dir(&a.runs[0]).map_err(anyhow::Error::msg)?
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
            dqgat::train::compare::plot_runs(&runs, a.x, out, &a.name).map_err(anyhow::Error::msg)?
        }
    };
    for path in written {
        println!("{}", path.display());
    }
    Ok(())
}
