//! `sr_ct.svg` / `sr_ct.png`: success rate against completion time per policy, as the paper's
//! Fig. 7 — (a) the training scenarios, (b) the unseen ones; a solid marker at the mean over the
//! set's scenario × density cells, a shaded box of ± one standard deviation around it. With more
//! than [`families::MANY_SCENARIOS`] scenarios, some generated, the generated ones are drawn as one
//! point per policy × family × density instead (pooled S.R. and C.T., a circle for regular traffic,
//! a triangle for dense, labelled with the family) and the hand-written ones keep their set point.

use super::families::{self, FamilySummary};
use super::{EvalError, EvalResults};
use crate::plot::{palette_colour as color, DrawResult, Figure};
use crate::scenario::{Density, ScenarioSet};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A policy's point in one panel.
#[derive(Debug, Clone, PartialEq)]
pub struct SetPoint {
    /// The policy, as in its results.
    pub policy: String,
    /// Which result set (the policy's colour, the same in both panels).
    pub index: usize,
    /// C.T.: mean and standard deviation over the set's cells of their mean completion time, s.
    pub ct: (f64, f64),
    /// S.R.: mean and standard deviation over the set's cells of their success rate, %.
    pub sr: (f64, f64),
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let (m, s) = super::results::mean_std(xs);
    (m.unwrap_or(0.0), s.unwrap_or(0.0))
}

/// One point per policy with successes in `set` (over its hand-written cells only when the
/// generated ones are drawn per family).
pub fn set_points(sets: &[EvalResults], set: ScenarioSet) -> Vec<SetPoint> {
    let per_family = families::many(sets);
    sets.iter()
        .enumerate()
        .filter_map(|(index, r)| {
            let cells: Vec<_> =
                r.cells.iter().filter(|c| c.set == set && !(per_family && c.family.is_some())).collect();
            let cts: Vec<f64> = cells.iter().filter_map(|c| c.completion_mean_s).collect();
            if cells.is_empty() || cts.is_empty() {
                return None;
            }
            let srs: Vec<f64> = cells.iter().map(|c| c.success_rate).collect();
            Some(SetPoint { policy: r.policy.clone(), index, ct: mean_std(&cts), sr: mean_std(&srs) })
        })
        .collect()
}

/// A policy's family × density point in one panel.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyPoint {
    /// The policy, as in its results.
    pub policy: String,
    /// Which result set (the policy's colour).
    pub index: usize,
    /// The family's cells in the panel's set, pooled.
    pub summary: FamilySummary,
}

/// With more than [`families::MANY_SCENARIOS`] scenarios: one point per policy, family and density
/// of the generated cells in `set` that have a success (a C.T.); none otherwise.
pub fn family_points(sets: &[EvalResults], set: ScenarioSet) -> Vec<FamilyPoint> {
    if !families::many(sets) {
        return Vec::new();
    }
    let mut points = Vec::new();
    for (index, r) in sets.iter().enumerate() {
        for summary in families::of(r.cells.iter().filter(|c| c.set == set)) {
            if summary.ct_s.is_some() {
                points.push(FamilyPoint { policy: r.policy.clone(), index, summary });
            }
        }
    }
    points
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
    if !families::many(sets) {
        for (area, (set, title)) in halves.iter().zip(titles) {
            chart(area, title, &set_points(sets, set), &[], true)?;
        }
        return Ok(());
    }
    // Per family the points spread over the whole panel: each panel's legend goes below its
    // chart, in a strip as high in both panels so that their axes line up.
    let panels: Vec<_> = titles.iter().map(|&(set, _)| (set_points(sets, set), family_points(sets, set))).collect();
    let entries: Vec<Vec<(usize, String)>> = panels.iter().map(|(points, fam)| legend(sets, points, fam)).collect();
    let strip = 12 + 20 * entries.iter().map(Vec::len).max().unwrap_or(0) as i32;
    for (((area, (_, title)), (points, fam)), entries) in halves.iter().zip(titles).zip(&panels).zip(&entries) {
        let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 as i32 - strip);
        chart(&top, title, points, fam, false)?;
        for (k, (i, label)) in entries.iter().enumerate() {
            let y = 6 + 20 * k as i32;
            bottom.draw(&Circle::new((70, y + 8), 5, color(*i).filled()))?;
            bottom.draw(&Text::new(label.as_str(), (82, y), ("sans-serif", 14)))?;
        }
    }
    Ok(())
}

/// A panel's legend entries (colour index, label): per policy, its set point and its family points.
fn legend(sets: &[EvalResults], points: &[SetPoint], fam: &[FamilyPoint]) -> Vec<(usize, String)> {
    let mut entries = Vec::new();
    for (i, r) in sets.iter().enumerate() {
        if let Some(p) = points.iter().find(|p| p.index == i) {
            entries.push((i, set_label(p)));
        }
        if fam.iter().any(|p| p.index == i) {
            entries.push((i, format!("{}: one point per family (● regular, ▲ dense traffic)", r.policy)));
        }
    }
    entries
}

fn set_label(p: &SetPoint) -> String {
    format!("{} ({:.1} %, {:.1} s)", p.policy, p.sr.0, p.ct.0)
}

fn chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    points: &[SetPoint],
    fam: &[FamilyPoint],
    legend: bool,
) -> DrawResult<DB> {
    let name = |p: &FamilyPoint| p.summary.family.title().to_string();
    let fam_xy = |p: &FamilyPoint| (p.summary.ct_s.unwrap_or(0.0), p.summary.sr);
    let x_max =
        points.iter().map(|p| p.ct.0 + p.ct.1).chain(fam.iter().map(|p| fam_xy(p).0)).fold(10.0, f64::max) * 1.15;
    let y_min =
        points.iter().map(|p| p.sr.0 - p.sr.1).chain(fam.iter().map(|p| fam_xy(p).1)).fold(80.0, f64::min).max(0.0);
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
    for p in points {
        let color = color(p.index);
        let lo = (p.ct.0 - p.ct.1, (p.sr.0 - p.sr.1).max(y_min));
        let hi = (p.ct.0 + p.ct.1, (p.sr.0 + p.sr.1).min(102.0));
        chart.draw_series(std::iter::once(Rectangle::new([lo, hi], color.mix(0.18).filled())))?;
        chart
            .draw_series(std::iter::once(Circle::new((p.ct.0, p.sr.0), 6, color.filled())))?
            .label(set_label(p))
            .legend(move |(x, y)| Circle::new((x, y), 5, color.filled()));
    }
    for p in fam {
        let (color, xy) = (color(p.index), fam_xy(p));
        match p.summary.density {
            Density::Regular => chart.draw_series(std::iter::once(Circle::new(xy, 5, color.filled())))?,
            Density::Dense => chart.draw_series(std::iter::once(TriangleMarker::new(xy, 6, color.filled())))?,
        };
        let font = ("sans-serif", 12).into_font().color(&color);
        chart.draw_series(std::iter::once(EmptyElement::at(xy) + Text::new(name(p), (7, -14), font)))?;
    }
    if legend && !points.is_empty() {
        crate::plot::draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    }
    Ok(())
}
