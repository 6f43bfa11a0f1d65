//! `curve.svg`: how V̂ improved, against evaluations and against wall time.

use plotters::prelude::*;

use crate::PlotError;
use crate::style::{self, HELDOUT, PANEL, TRAINING};

/// V̂ at one moment of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    /// Objective evaluations spent so far (each m rollouts), or episodes.
    pub evaluations: f64,
    /// Wall time so far, in seconds.
    pub seconds: f64,
    /// V̂ there.
    pub value: f64,
}

/// A run's learning curve.
#[derive(Clone, Debug)]
pub struct LearningCurve<'a> {
    /// What ran: optimizer, environment.
    pub title: &'a str,
    /// What the first panel counts along x: "evaluations of V̂ (m rollouts each)".
    pub count_label: &'a str,
    /// What the training line is: "best V̂ on the m training scenarios".
    pub training_label: &'a str,
    /// Held-out scenarios.
    pub heldout_scenarios: usize,
    /// The best training V̂ after each batch.
    pub training: &'a [CurvePoint],
    /// Held-out V̂ of the best θ where it was checked (at least at the end).
    pub heldout: &'a [CurvePoint],
}

/// Two panels side by side, V̂ against evaluations and against seconds, each with the
/// best training V̂ as a line and the held-out checks as a line with dots.
pub fn learning_curve(curve: &LearningCurve<'_>) -> Result<String, PlotError> {
    let finite = |points: &[CurvePoint]| -> Vec<CurvePoint> {
        points
            .iter()
            .copied()
            .filter(|p| p.value.is_finite())
            .collect()
    };
    let (training, heldout) = (finite(curve.training), finite(curve.heldout));
    let values = training.iter().chain(&heldout).map(|p| p.value);
    let y = style::padded(values).ok_or(PlotError::Empty("the learning curve"))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (2 * PANEL.0, PANEL.1)).into_drawing_area();
        root.fill(&WHITE)?;
        let (left, right) = root.split_horizontally(PANEL.0);
        for (area, against_time) in [(&left, false), (&right, true)] {
            let x_of = |p: &CurvePoint| match against_time {
                true => p.seconds,
                false => p.evaluations,
            };
            let x_desc = match against_time {
                true => "wall time t (s)",
                false => curve.count_label,
            };
            let xs = training.iter().chain(&heldout).map(x_of).chain([0.0]);
            let x = style::padded(xs).ok_or(PlotError::Empty("the learning curve"))?;
            let mut chart = style::chart(area, curve.title, x, y.clone())?;
            style::axes(&mut chart, x_desc, "V̂(θ)")?;
            let line = TRAINING.stroke_width(2);
            chart
                .draw_series(LineSeries::new(
                    training.iter().map(|p| (x_of(p), p.value)),
                    line,
                ))?
                .label(curve.training_label)
                .legend(style::swatch(line));
            let dots = HELDOUT.stroke_width(2);
            chart
                .draw_series(
                    LineSeries::new(heldout.iter().map(|p| (x_of(p), p.value)), dots).point_size(4),
                )?
                .label(format!(
                    "V̂ on {} held-out scenarios",
                    curve.heldout_scenarios
                ))
                .legend(style::swatch(dots));
            style::legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        root.present()?;
    }
    Ok(svg)
}
