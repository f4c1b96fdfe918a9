//! An imitation run's `curves.svg` / `curves.png`: (left) cross-entropy of the training batches
//! and of the held-out demonstrations, (right) the share of decisions where the network picks the
//! demonstrator's action, both against gradient steps (the `env_steps` column of its
//! `scalars.csv` counts gradient steps here).

use crate::telemetry::curves::{line, push, write_figure, DrawResult, Figure, PlotError};
use crate::telemetry::scalars::{self, read_csv, CSV_NAME};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (1200, 480);

/// The four series, in (gradient step, value) points; accuracies in percent.
#[derive(Debug, Default, PartialEq)]
struct ImitationCurves {
    loss: Vec<(f64, f64)>,
    val_loss: Vec<(f64, f64)>,
    accuracy: Vec<(f64, f64)>,
    val_accuracy: Vec<(f64, f64)>,
}

/// Reads `dir/scalars.csv` of an imitation run and writes its curves; returns their paths.
pub fn plot(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let rows = read_csv(&dir.join(CSV_NAME))?;
    let mut c = ImitationCurves::default();
    for r in &rows {
        let x = r.env_steps as f64;
        match r.tag.as_str() {
            scalars::IMITATE_LOSS => push(&mut c.loss, x, r.value),
            scalars::IMITATE_VAL_LOSS => push(&mut c.val_loss, x, r.value),
            scalars::IMITATE_ACCURACY => push(&mut c.accuracy, x, 100.0 * r.value),
            scalars::IMITATE_VAL_ACCURACY => push(&mut c.val_accuracy, x, 100.0 * r.value),
            _ => {}
        }
    }
    if c.loss.is_empty() {
        return Err(PlotError::Input(format!(
            "{} has no imitate/loss rows: nothing to plot",
            dir.join(CSV_NAME).display()
        )));
    }
    write_figure(dir, SIZE, &c)
}

impl ImitationCurves {
    fn x_max(&self) -> f64 {
        self.loss.iter().chain(&self.val_loss).map(|p| p.0).fold(1.0, f64::max) * 1.02
    }
}

impl Figure for ImitationCurves {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let halves = root.split_evenly((1, 2));
        let hi = self.loss.iter().chain(&self.val_loss).map(|p| p.1).fold(0.1, f64::max) * 1.05;
        panel(&halves[0], "cross-entropy (nats)", 0.0..hi, [&self.loss, &self.val_loss], self.x_max())?;
        panel(
            &halves[1],
            "agreement with the demonstrator, %",
            0.0..102.0,
            [&self.accuracy, &self.val_accuracy],
            self.x_max(),
        )
    }
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y: std::ops::Range<f64>,
    [train, held_out]: [&Vec<(f64, f64)>; 2],
    x_max: f64,
) -> DrawResult<DB> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..x_max, y)?;
    chart.configure_mesh().x_desc("gradient steps").label_style(("sans-serif", 14)).draw()?;
    line(&mut chart, train, BLACK, Some("training batches"))?;
    if !held_out.is_empty() {
        let (r, g, b) = crate::plot::PALETTE[0];
        line(&mut chart, held_out, RGBColor(r, g, b), Some("held-out episodes"))?;
    }
    crate::plot::draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::scalars::ScalarLog;

    #[test]
    fn plots_a_synthetic_imitation_run_and_refuses_an_empty_one() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::open(dir.path()).unwrap();
        log.flush().unwrap();
        assert!(plot(dir.path()).unwrap_err().to_string().contains("no imitate/loss rows"));
        for k in 1..=20u64 {
            let t = k as f64 / 20.0;
            log.log(k * 100, scalars::IMITATE_LOSS, 1.6 - t).unwrap();
            log.log(k * 100, scalars::IMITATE_ACCURACY, 0.4 + 0.5 * t).unwrap();
            log.log(k * 100, scalars::IMITATE_VAL_LOSS, 1.7 - t).unwrap();
            log.log(k * 100, scalars::IMITATE_VAL_ACCURACY, 0.35 + 0.5 * t).unwrap();
        }
        log.flush().unwrap();
        let written = plot(dir.path()).unwrap();
        let svg = std::fs::read_to_string(&written[0]).unwrap();
        for label in ["cross-entropy", "held-out episodes", "gradient steps"] {
            assert!(svg.contains(label), "the SVG lacks {label:?}");
        }
        assert!(written[1].is_file());
    }
}
