//! `sr_ct.svg` / `sr_ct.png`: success rate against completion time per policy, as the paper's
//! Fig. 7 — (a) the training scenarios, (b) the unseen ones; a solid marker at the mean over the
//! set's scenario × density cells, a shaded box of ± one standard deviation around it.

use super::{EvalError, EvalResults};
use crate::plot::{DrawResult, Figure, PALETTE};
use crate::scenario::ScenarioSet;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A policy's point in one panel.
#[derive(Debug, Clone, PartialEq)]
pub struct SetPoint {
    /// The policy, as in its results.
    pub policy: String,
    /// C.T.: mean and standard deviation over the set's cells of their mean completion time, s.
    pub ct: (f64, f64),
    /// S.R.: mean and standard deviation over the set's cells of their success rate, %.
    pub sr: (f64, f64),
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let (m, s) = super::results::mean_std(xs);
    (m.unwrap_or(0.0), s.unwrap_or(0.0))
}

/// One point per policy with successes in `set`.
pub fn set_points(sets: &[EvalResults], set: ScenarioSet) -> Vec<SetPoint> {
    sets.iter()
        .filter_map(|r| {
            let cells: Vec<_> = r.cells.iter().filter(|c| c.set == set).collect();
            let cts: Vec<f64> = cells.iter().filter_map(|c| c.completion_mean_s).collect();
            if cells.is_empty() || cts.is_empty() {
                return None;
            }
            let srs: Vec<f64> = cells.iter().map(|c| c.success_rate).collect();
            Some(SetPoint { policy: r.policy.clone(), ct: mean_std(&cts), sr: mean_std(&srs) })
        })
        .collect()
}

/// Writes `sr_ct.svg` and `sr_ct.png` into `dir`.
pub fn draw(sets: &[EvalResults], dir: &Path) -> Result<(), EvalError> {
    crate::plot::write_figure_as(dir, "sr_ct", (1100, 480), &SrCt(sets))?;
    Ok(())
}

/// The figure: one panel per scenario set.
struct SrCt<'a>(&'a [EvalResults]);

impl Figure for SrCt<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        panels(root, self.0)
    }
}

fn panels<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, sets: &[EvalResults]) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let halves = root.split_evenly((1, 2));
    let titles = [(ScenarioSet::Train, "(a) training scenarios"), (ScenarioSet::Unseen, "(b) unseen scenarios")];
    for (area, (set, title)) in halves.iter().zip(titles) {
        panel(area, sets, set, title)?;
    }
    Ok(())
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    sets: &[EvalResults],
    set: ScenarioSet,
    title: &str,
) -> DrawResult<DB> {
    let points = set_points(sets, set);
    let x_max = points.iter().map(|p| p.ct.0 + p.ct.1).fold(10.0, f64::max) * 1.15;
    let y_min = points.iter().map(|p| p.sr.0 - p.sr.1).fold(80.0, f64::min).max(0.0);
    let y_min = (y_min / 10.0).floor() * 10.0;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..x_max, y_min..102.0)?;
    chart
        .configure_mesh()
        .x_desc("completion time C.T. (s)")
        .y_desc("success rate S.R. (%)")
        .label_style(("sans-serif", 14))
        .draw()?;
    for (i, p) in points.iter().enumerate() {
        let (r, g, b) = PALETTE[i % PALETTE.len()];
        let color = RGBColor(r, g, b);
        let lo = (p.ct.0 - p.ct.1, (p.sr.0 - p.sr.1).max(y_min));
        let hi = (p.ct.0 + p.ct.1, (p.sr.0 + p.sr.1).min(102.0));
        chart.draw_series(std::iter::once(Rectangle::new([lo, hi], color.mix(0.18).filled())))?;
        chart
            .draw_series(std::iter::once(Circle::new((p.ct.0, p.sr.0), 6, color.filled())))?
            .label(format!("{} ({:.1} %, {:.1} s)", p.policy, p.sr.0, p.ct.0))
            .legend(move |(x, y)| Circle::new((x, y), 5, color.filled()));
    }
    if !points.is_empty() {
        crate::plot::draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    }
    Ok(())
}
