//! `dqgat plot RUN RUN… --out DIR`: several training runs' learning curves on one figure, as the
//! paper's Figs. 5 and 6 — (left) the mean episode reward of each run's last 100 episodes with a
//! band of ± one standard deviation over those episodes, (right) their success rate; against env
//! steps or wall time. Read from each run's `episodes.csv` (and `scalars.csv` for wall time), so
//! runs can be compared while they train.

use super::curves::{line, write_figure_as, DrawResult, Figure, PlotError};
use crate::env::OutcomeKind;
use crate::plot::palette_colour;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Episodes in each point's moving window.
pub const WINDOW: usize = 100;

/// What the curves are drawn against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum XAxis {
    /// Env steps (0.1 s) of the run.
    #[default]
    EnvSteps,
    /// Wall-clock minutes since the run's first logged scalar (a resumed run's pause included).
    WallMin,
}

impl XAxis {
    fn label(self) -> &'static str {
        match self {
            XAxis::EnvSteps => "env steps",
            XAxis::WallMin => "wall time (min)",
        }
    }

    /// A tick label: env steps as 20k, 1.5M; minutes as whole numbers.
    fn tick(self, x: &f64) -> String {
        match self {
            XAxis::EnvSteps => super::curves::steps_label(x),
            XAxis::WallMin => format!("{x:.0}"),
        }
    }
}

/// One run's curves: per finished episode, (x, mean, std) of the reward and (x, success %) over
/// the last [`WINDOW`] episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct RunCurves {
    /// The legend's name.
    pub label: String,
    /// (x, mean reward, std of the reward).
    pub reward: Vec<(f64, f64, f64)>,
    /// (x, success rate in %).
    pub success: Vec<(f64, f64)>,
}

/// One episode from `episodes.csv`: when it ended, its reward and whether it succeeded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodePoint {
    /// Env steps of the run when it ended.
    pub env_steps: u64,
    /// Undiscounted reward.
    pub reward: f64,
    /// Reached the goal.
    pub success: bool,
}

impl RunCurves {
    /// The moving windows over `episodes` (in the order they ended), x from `x_of`.
    pub fn from_episodes(label: &str, episodes: &[EpisodePoint], x_of: impl Fn(u64) -> f64) -> RunCurves {
        let (mut reward, mut success) = (Vec::new(), Vec::new());
        for end in 1..=episodes.len() {
            let window = &episodes[end.saturating_sub(WINDOW)..end];
            let n = window.len() as f64;
            let mean = window.iter().map(|e| e.reward).sum::<f64>() / n;
            let var = window.iter().map(|e| (e.reward - mean).powi(2)).sum::<f64>() / n;
            let x = x_of(episodes[end - 1].env_steps);
            reward.push((x, mean, var.sqrt()));
            success.push((x, 100.0 * window.iter().filter(|e| e.success).count() as f64 / n));
        }
        RunCurves { label: label.to_string(), reward, success }
    }
}

/// Reads `run/episodes.csv`.
pub fn read_episodes(run: &Path) -> Result<Vec<EpisodePoint>, PlotError> {
    let path = run.join("episodes.csv");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}; point `dqgat plot` at training output folders", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| format!("{}: no `{name}` column", path.display()))
    };
    let (steps, outcome, reward) = (col("env_steps")?, col("outcome")?, col("reward")?);
    let mut episodes = Vec::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || format!("{} line {}: not an episode row: {line}", path.display(), i + 2);
        let env_steps = f.get(steps).and_then(|v| v.parse().ok()).ok_or_else(bad)?;
        let reward = f.get(reward).and_then(|v| v.parse().ok()).ok_or_else(bad)?;
        let kind = f.get(outcome).and_then(|o| OutcomeKind::parse(o)).ok_or_else(bad)?;
        let success = kind == OutcomeKind::Success;
        episodes.push(EpisodePoint { env_steps, reward, success });
    }
    if episodes.is_empty() {
        return Err(PlotError::Input(format!(
            "{} holds no episodes yet: plot again once some have ended",
            path.display()
        )));
    }
    Ok(episodes)
}

/// env steps → minutes since the first scalar of `run/scalars.csv`, interpolated between rows.
fn wall_minutes(run: &Path) -> Result<impl Fn(u64) -> f64, PlotError> {
    let rows = super::scalars::read_csv(&run.join(super::scalars::CSV_NAME))?;
    let mut points: Vec<(f64, f64)> = Vec::new();
    for r in &rows {
        super::curves::push(&mut points, r.env_steps as f64, r.wall_s);
    }
    let Some(&(_, t0)) = points.first() else {
        return Err(PlotError::Input(format!("{} has no scalars yet: no wall time to plot against", run.display())));
    };
    Ok(move |steps: u64| {
        let x = steps as f64;
        let i = points.partition_point(|p| p.0 < x);
        let t = match (i.checked_sub(1).map(|j| points[j]), points.get(i)) {
            (Some(a), Some(b)) if b.0 > a.0 => a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0),
            (_, Some(b)) => b.1,
            (Some(a), None) => a.1,
            (None, None) => t0,
        };
        (t - t0) / 60.0
    })
}

/// Reads every run and writes `out/<stem>.svg` and `.png`; returns their paths.
pub fn plot_runs(runs: &[(String, PathBuf)], x: XAxis, out: &Path, stem: &str) -> Result<Vec<PathBuf>, PlotError> {
    let mut curves = Vec::new();
    for (label, run) in runs {
        let episodes = read_episodes(run)?;
        curves.push(match x {
            XAxis::EnvSteps => RunCurves::from_episodes(label, &episodes, |s| s as f64),
            XAxis::WallMin => RunCurves::from_episodes(label, &episodes, wall_minutes(run)?),
        });
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    write_figure_as(out, stem, (1200, 480), &Comparison { runs: curves, x })
}

struct Comparison {
    runs: Vec<RunCurves>,
    x: XAxis,
}

impl Figure for Comparison {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let halves = root.split_evenly((1, 2));
        let xs = self.runs.iter().flat_map(|r| r.success.iter().map(|p| p.0));
        let x_max = xs.fold(1e-9, f64::max) * 1.02;
        self.reward_panel(&halves[0], x_max)?;
        self.success_panel(&halves[1], x_max)
    }
}

impl Comparison {
    fn reward_panel<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, x_max: f64) -> DrawResult<DB> {
        let bands = self.runs.iter().flat_map(|r| r.reward.iter());
        let (lo, hi) =
            bands.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1 - p.2), hi.max(p.1 + p.2)));
        let (lo, hi) = if lo.is_finite() && hi > lo { (lo, hi) } else { (lo.min(0.0) - 1.0, hi.max(0.0) + 1.0) };
        let mut chart = ChartBuilder::on(area)
            .caption(format!("episode reward, last {WINDOW}: mean ± std"), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc(self.x.label())
            .x_label_formatter(&|x| self.x.tick(x))
            .y_desc("reward")
            .label_style(("sans-serif", 14))
            .draw()?;
        for (i, run) in self.runs.iter().enumerate() {
            let colour = palette_colour(i);
            let upper = run.reward.iter().map(|p| (p.0, p.1 + p.2));
            let lower = run.reward.iter().rev().map(|p| (p.0, p.1 - p.2));
            chart
                .draw_series(std::iter::once(Polygon::new(upper.chain(lower).collect::<Vec<_>>(), colour.mix(0.18))))?;
            let mean: Vec<(f64, f64)> = run.reward.iter().map(|p| (p.0, p.1)).collect();
            line(&mut chart, &mean, colour, Some(&run.label))?;
        }
        crate::plot::draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    }

    fn success_panel<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, x_max: f64) -> DrawResult<DB> {
        let mut chart = ChartBuilder::on(area)
            .caption(format!("success rate, last {WINDOW} episodes (%)"), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..x_max, 0.0..102.0)?;
        chart
            .configure_mesh()
            .x_desc(self.x.label())
            .x_label_formatter(&|x| self.x.tick(x))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .y_desc("success rate (%)")
            .label_style(("sans-serif", 14))
            .draw()?;
        for (i, run) in self.runs.iter().enumerate() {
            line(&mut chart, &run.success, palette_colour(i), Some(&run.label))?;
        }
        crate::plot::draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_mean_and_std_follow_the_last_hundred_episodes() {
        let episodes: Vec<EpisodePoint> = (0..150u64)
            .map(|k| EpisodePoint {
                env_steps: 10 * (k + 1),
                reward: if k < 100 { 1.0 } else { 3.0 },
                success: k % 2 == 0,
            })
            .collect();
        let c = RunCurves::from_episodes("a", &episodes, |s| s as f64);
        assert_eq!(c.reward.len(), 150);
        assert_eq!(c.reward[0], (10.0, 1.0, 0.0));
        assert_eq!(c.reward[99], (1000.0, 1.0, 0.0));
        // Episodes 50..150: half 1.0, half 3.0: mean 2, std 1.
        let (x, mean, std) = c.reward[149];
        assert_eq!(x, 1500.0);
        assert!((mean - 2.0).abs() < 1e-12 && (std - 1.0).abs() < 1e-12, "{mean} {std}");
        assert_eq!(c.success[0], (10.0, 100.0));
        assert_eq!(c.success[149].1, 50.0);
    }

    #[test]
    fn runs_plot_on_one_figure_and_a_run_without_episodes_is_one_line() {
        let dir = tempfile::tempdir().unwrap();
        let mut runs = Vec::new();
        for (name, scale) in [("one", 1.0), ("six", 2.0)] {
            let run = dir.path().join(name);
            std::fs::create_dir_all(&run).unwrap();
            let mut csv = String::from("env_steps,actor,scenario,density,seed,outcome,steps,reward,time_s\n");
            let mut log = crate::telemetry::scalars::ScalarLog::open(&run).unwrap();
            for k in 1..=40u64 {
                let outcome = if k % 3 == 0 { "collision" } else { "success" };
                csv += &format!("{},0,t-merge,regular,{k},{outcome},100,{},10.0\n", k * 100, scale * k as f64);
                log.log(k * 100, "episode/reward", 1.0).unwrap();
            }
            log.flush().unwrap();
            std::fs::write(run.join("episodes.csv"), csv).unwrap();
            runs.push((format!("{name} actors"), run));
        }
        let out = dir.path().join("fig");
        for x in [XAxis::EnvSteps, XAxis::WallMin] {
            let written = plot_runs(&runs, x, &out, "learning_curves").unwrap();
            assert_eq!(written, [out.join("learning_curves.svg"), out.join("learning_curves.png")]);
            let svg = std::fs::read_to_string(&written[0]).unwrap();
            assert!(svg.contains("one actors") && svg.contains("six actors") && svg.contains(x.label()), "{x:?}");
        }
        let empty = dir.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        std::fs::write(empty.join("episodes.csv"), "env_steps,outcome,reward\n").unwrap();
        let err = plot_runs(&[("e".into(), empty)], XAxis::EnvSteps, &out, "x").unwrap_err().to_string();
        assert!(err.contains("holds no episodes yet") && !err.contains('\n'), "{err}");
        let err =
            plot_runs(&[("m".into(), dir.path().join("missing"))], XAxis::EnvSteps, &out, "x").unwrap_err().to_string();
        assert!(err.contains("cannot read") && err.contains("missing/episodes.csv"), "{err}");
    }
}
