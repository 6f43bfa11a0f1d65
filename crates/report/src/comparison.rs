//! Optimizers side by side at an equal rollout budget.

use plotters::prelude::*;

use crate::PlotError;
use crate::style::{self, PANEL, SERIES};

/// One optimizer's run.
#[derive(Clone, Debug)]
pub struct ComparedRun<'a> {
    /// The optimizer.
    pub name: &'a str,
    /// (rollouts spent, best training V̂ so far; reinforce: its batch's mean return)
    /// after each batch.
    pub curve: &'a [(f64, f64)],
    /// V̂ of its result on the held-out scenarios.
    pub heldout: f64,
}

/// A line per optimizer, best training V̂ against rollouts, with its held-out V̂ as a
/// dot at its last rollout.
pub fn comparison(title: &str, runs: &[ComparedRun<'_>]) -> Result<String, PlotError> {
    let finite = |run: &ComparedRun<'_>| -> Vec<(f64, f64)> {
        run.curve
            .iter()
            .copied()
            .filter(|(_, v)| v.is_finite())
            .collect()
    };
    let curves: Vec<Vec<(f64, f64)>> = runs.iter().map(finite).collect();
    let ends = runs.iter().zip(&curves).filter_map(|(run, curve)| {
        let (x, _) = curve.last()?;
        run.heldout.is_finite().then_some((*x, run.heldout))
    });
    let ends: Vec<(f64, f64)> = ends.collect();
    let points = curves.iter().flatten().chain(&ends);
    let x = style::padded(points.clone().map(|p| p.0).chain([0.0]))
        .ok_or(PlotError::Empty("the comparison"))?;
    let y = style::padded(points.map(|p| p.1)).ok_or(PlotError::Empty("the comparison"))?;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (PANEL.0 + 200, PANEL.1 + 80)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = style::chart(&root, title, x, y)?;
        style::axes(
            &mut chart,
            "rollouts",
            "best training V̂(θ); dots: held-out V̂",
        )?;
        for (i, (run, curve)) in runs.iter().zip(&curves).enumerate() {
            let colour = SERIES[i % SERIES.len()];
            let line = colour.stroke_width(2);
            chart
                .draw_series(LineSeries::new(curve.iter().copied(), line))?
                .label(run.name)
                .legend(style::swatch(line));
            if let Some(&(x, _)) = curve.last()
                && run.heldout.is_finite()
            {
                chart.draw_series([Circle::new((x, run.heldout), 4, colour.filled())])?;
            }
        }
        style::legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present()?;
    }
    Ok(svg)
}
