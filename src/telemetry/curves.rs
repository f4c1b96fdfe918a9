//! `curves.svg` / `curves.png`: a training run's learning curves, as the paper's Fig. 4/5 — (left)
//! mean episode reward of the last 100 episodes, (right) success rate of the last 100 episodes,
//! overall in black and one line per scenario, all against env steps. Read from `scalars.csv`, so
//! it can be drawn at any time during or after a run.

use super::scalars::{read_csv, ScalarRow, CSV_NAME, REWARD_MEAN100, SCENARIO_SUCCESS_PREFIX, SUCCESS_RATE100};
use crate::plot::palette_colour;
pub use crate::plot::{write_figure_as, DrawResult, Figure, PlotError};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (1200, 480);

/// The series of one plot, in (env steps, value) points; success rates in percent.
#[derive(Debug, Default, PartialEq)]
struct Curves {
    reward: Vec<(f64, f64)>,
    success: Vec<(f64, f64)>,
    scenarios: BTreeMap<String, Vec<(f64, f64)>>,
}

/// Appends a point, replacing any at the same step; a step before the last one means the run was resumed from an earlier
/// checkpoint, so the points the crashed run logged from that step on are dropped (as TensorBoard
/// purges orphaned data) instead of drawn as a zigzag.
pub(crate) fn push(series: &mut Vec<(f64, f64)>, x: f64, y: f64) {
    while series.last().is_some_and(|&(last, _)| last >= x) {
        series.pop();
    }
    series.push((x, y));
}

impl Curves {
    fn from_rows(rows: &[ScalarRow]) -> Curves {
        let mut c = Curves::default();
        for r in rows {
            let x = r.env_steps as f64;
            if r.tag == REWARD_MEAN100 {
                push(&mut c.reward, x, r.value);
            } else if r.tag == SUCCESS_RATE100 {
                push(&mut c.success, x, 100.0 * r.value);
            } else if let Some(name) = r.tag.strip_prefix(SCENARIO_SUCCESS_PREFIX) {
                push(c.scenarios.entry(name.to_string()).or_default(), x, 100.0 * r.value);
            }
        }
        c
    }

    fn max_steps(&self) -> f64 {
        let all = self.reward.iter().chain(&self.success).chain(self.scenarios.values().flatten());
        all.map(|p| p.0).fold(1.0, f64::max)
    }
}

/// Reads `dir/scalars.csv` and writes `dir/curves.svg` and `dir/curves.png` (each whole or not at
/// all, so a viewer never sees half a picture); returns their paths.
pub fn plot_dir(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    if !dir.is_dir() {
        return Err(PlotError::Input(format!(
            "no folder {}: point `dqgat plot` at a training output folder (the one holding scalars.csv)",
            dir.display()
        )));
    }
    let csv = dir.join(CSV_NAME);
    if !csv.is_file() {
        let message = format!("no {CSV_NAME} in {}: point `dqgat plot` at a training output folder", dir.display());
        return Err(PlotError::Input(message));
    }
    let rows = read_csv(&csv)?;
    if rows.is_empty() {
        let message = format!("{} holds no scalars yet: plot again once training has logged some", csv.display());
        return Err(PlotError::Input(message));
    }
    let curves = Curves::from_rows(&rows);
    if curves.reward.is_empty() && curves.success.is_empty() && curves.scenarios.is_empty() {
        return Err(PlotError::Input(format!(
            "{} has no {REWARD_MEAN100} or {SUCCESS_RATE100} rows yet: plot again once the first episodes have ended",
            csv.display()
        )));
    }
    write_figure(dir, SIZE, &curves)
}

impl Figure for Curves {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        panels(root, self)
    }
}

/// Writes `figure` as `dir/curves.svg` and `dir/curves.png` ([`write_figure_as`]); returns their paths.
pub fn write_figure(dir: &Path, size: (u32, u32), figure: &impl Figure) -> Result<Vec<PathBuf>, PlotError> {
    write_figure_as(dir, "curves", size, figure)
}

/// Env steps as axis labels: 250k, 1.5M.
pub(crate) fn steps_label(x: &f64) -> String {
    let trim = |s: String| s.trim_end_matches('0').trim_end_matches('.').to_string();
    if x.abs() >= 1e6 {
        format!("{}M", trim(format!("{:.2}", x / 1e6)))
    } else if x.abs() >= 1e3 {
        format!("{}k", trim(format!("{:.1}", x / 1e3)))
    } else {
        format!("{x:.0}")
    }
}

fn panels<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Curves) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let halves = root.split_evenly((1, 2));
    let x_max = c.max_steps() * 1.02;
    reward_panel(&halves[0], c, x_max)?;
    success_panel(&halves[1], c, x_max)
}

/// Most pixel columns a line is drawn at: a panel is about 500 px wide.
const LINE_COLUMNS: usize = 500;

/// At most the lowest and the highest point of each of `columns` equal slices of the x range, in
/// order, and the first and the last point. A long run logs thousands of points per panel; a
/// 2-px line through that many sub-pixel segments came out of the bitmap backend as scattered
/// dots (the curves of run 3, 7,655 episodes). The envelope that a pixel column shows is kept.
pub(crate) fn thin(points: &[(f64, f64)], columns: usize) -> Vec<(f64, f64)> {
    let (Some(&first), Some(&last)) = (points.first(), points.last()) else { return Vec::new() };
    if points.len() <= 2 * columns + 2 || last.0 <= first.0 {
        return points.to_vec();
    }
    let width = (last.0 - first.0) / columns as f64;
    let column = |x: f64| (((x - first.0) / width) as usize).min(columns - 1);
    let mut out = vec![first];
    let mut i = 1;
    while i < points.len() - 1 {
        let c = column(points[i].0);
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < points.len() - 1 && column(points[j].0) == c {
            if points[j].1 < points[lo].1 {
                lo = j;
            }
            if points[j].1 > points[hi].1 {
                hi = j;
            }
            j += 1;
        }
        out.push(points[lo.min(hi)]);
        if lo != hi {
            out.push(points[lo.max(hi)]);
        }
        i = j;
    }
    out.push(last);
    out
}

/// One line, with a marker where it has a single point (a line needs two).
pub fn line<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    points: &[(f64, f64)],
    color: RGBColor,
    label: Option<&str>,
) -> DrawResult<DB> {
    // A dense series goes up and down within a pixel column; a 2-px line's joins there spike far
    // out of the chart in the bitmap backend, so it is drawn 1 px wide.
    let width = if points.len() > LINE_COLUMNS { 1 } else { 2 };
    let series = chart.draw_series(LineSeries::new(thin(points, LINE_COLUMNS), color.stroke_width(width)))?;
    if let Some(label) = label {
        series.label(label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    if let [p] = points {
        chart.draw_series(std::iter::once(Circle::new(*p, 3, color.filled())))?;
    }
    Ok(())
}

fn reward_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, c: &Curves, x_max: f64) -> DrawResult<DB> {
    let lo = c.reward.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = c.reward.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if !lo.is_finite() || !hi.is_finite() {
        (0.0, 1.0)
    } else if hi - lo < 1e-9 {
        (lo - 1.0, hi + 1.0)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    };
    let mut chart = ChartBuilder::on(area)
        .caption("mean episode reward (last 100)", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("env steps")
        .y_desc("reward")
        .x_label_formatter(&steps_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    line(&mut chart, &c.reward, BLACK, None)
}

fn success_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, c: &Curves, x_max: f64) -> DrawResult<DB> {
    let mut chart = ChartBuilder::on(area)
        .caption("success rate (last 100), %", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..x_max, 0.0..102.0)?;
    chart
        .configure_mesh()
        .x_desc("env steps")
        .y_desc("success rate (%)")
        .x_label_formatter(&steps_label)
        .y_label_formatter(&|y| format!("{y:.0}"))
        .label_style(("sans-serif", 14))
        .draw()?;
    for (i, (name, points)) in c.scenarios.iter().enumerate() {
        line(&mut chart, points, palette_colour(i), Some(name))?;
    }
    // Drawn last, so the overall line lies on top of the scenarios'.
    line(&mut chart, &c.success, BLACK, Some("all scenarios"))?;
    crate::plot::draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::scalars::{scenario_success_tag, ScalarLog, EPISODE_REWARD, TRAIN_LOSS};

    #[test]
    fn plots_a_synthetic_run() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::open(dir.path()).unwrap();
        for k in 1..=50u64 {
            let steps = k * 2_000;
            let t = k as f64 / 50.0;
            log.log(steps, EPISODE_REWARD, t).unwrap();
            log.log(steps, REWARD_MEAN100, -2.0 + 3.0 * t).unwrap();
            log.log(steps, SUCCESS_RATE100, 0.9 * t).unwrap();
            log.log(steps, &scenario_success_tag("int-cross"), 0.8 * t).unwrap();
            log.log(steps, &scenario_success_tag("t-merge"), t).unwrap();
            log.log(steps, TRAIN_LOSS, 1.0 - t).unwrap();
        }
        log.flush().unwrap();
        let written = plot_dir(dir.path()).unwrap();
        assert_eq!(written, [dir.path().join("curves.svg"), dir.path().join("curves.png")]);
        let svg = std::fs::read_to_string(&written[0]).unwrap();
        for label in ["int-cross", "t-merge", "all scenarios", "mean episode reward (last 100)", "100k"] {
            assert!(svg.contains(label), "the SVG lacks {label:?}");
        }
        let png = image::load_from_memory(&std::fs::read(&written[1]).unwrap()).unwrap();
        assert_eq!((png.width(), png.height()), SIZE);
        assert!(!dir.path().join("curves.tmp").exists());
    }

    #[test]
    fn errors_name_the_path_and_the_fix() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope");
        let err = |dir: &Path| plot_dir(dir).unwrap_err().to_string();
        assert!(err(&missing).starts_with(&format!("no folder {}", missing.display())));
        assert!(err(dir.path()).contains("no scalars.csv in"));
        let mut log = ScalarLog::open(dir.path()).unwrap();
        log.flush().unwrap();
        assert!(err(dir.path()).contains("holds no scalars yet"));
        log.log(10, TRAIN_LOSS, 0.5).unwrap();
        log.flush().unwrap();
        let err = err(dir.path());
        assert!(err.contains("no episode/reward_mean100 or episode/success_rate100 rows yet"), "{err}");
        assert!(!err.contains('\n'));
    }

    #[test]
    fn a_long_run_is_thinned_to_each_columns_lowest_and_highest_point() {
        // 10,000 points of a zigzag riding a slow wave: 100 columns of 100 points each.
        let points: Vec<(f64, f64)> =
            (0..10_000).map(|i| (i as f64, (i as f64 / 1_000.0).sin() + if i % 2 == 0 { 0.1 } else { -0.1 })).collect();
        let thinned = thin(&points, 100);
        assert!(thinned.len() <= 2 * 100 + 2, "{} points", thinned.len());
        assert_eq!((thinned[0], *thinned.last().unwrap()), (points[0], points[9_999]));
        assert!(thinned.windows(2).all(|w| w[0].0 < w[1].0), "in order, no point twice");
        let extreme = |f: fn(f64, f64) -> f64, p: &[(f64, f64)]| p.iter().map(|q| q.1).fold(p[0].1, f);
        assert_eq!(extreme(f64::max, &thinned), extreme(f64::max, &points), "the envelope is kept");
        assert_eq!(extreme(f64::min, &thinned), extreme(f64::min, &points));
        // Each column keeps its own extremes: column 17 (points 1,700..1,799).
        let column: Vec<_> = points[1_700..1_800].to_vec();
        for f in [f64::max as fn(f64, f64) -> f64, f64::min] {
            let want = extreme(f, &column);
            assert!(thinned.iter().any(|p| (1_700.0..1_800.0).contains(&p.0) && p.1 == want));
        }
        // Short series are drawn as they are.
        assert_eq!(thin(&points[..150], 100), points[..150].to_vec());
        assert!(thin(&[], 100).is_empty());
    }

    #[test]
    fn a_resumed_run_replaces_the_orphaned_points() {
        let row = |env_steps, value| ScalarRow { env_steps, wall_s: 0.0, tag: REWARD_MEAN100.into(), value };
        let c = Curves::from_rows(&[row(10, 1.0), row(20, 2.0), row(30, 3.0), row(20, 5.0), row(40, 6.0)]);
        assert_eq!(c.reward, [(10.0, 1.0), (20.0, 5.0), (40.0, 6.0)]);
        assert_eq!(steps_label(&1_500_000.0), "1.5M");
        assert_eq!(steps_label(&250_000.0), "250k");
        assert_eq!(steps_label(&0.0), "0");
    }
}
