//! V̂ along a line through parameter space: a curve on fixed scenarios, a cloud on
//! fresh random numbers. The picture of why PEGASUS makes the search easy.

use plotters::prelude::*;

use crate::PlotError;
use crate::style::{self, HELDOUT, PANEL, TRAINING};

/// V̂ at points θ₀ + t·u of a line.
#[derive(Clone, Debug)]
pub struct LandscapePlot<'a> {
    /// The steps t.
    pub ts: &'a [f64],
    /// V̂ on the fixed scenarios at each t (NaN where undefined).
    pub fixed: &'a [f64],
    /// V̂ on fresh scenarios of its own at each t (NaN where undefined).
    pub fresh: &'a [f64],
    /// Scenarios per point.
    pub scenarios: usize,
}

/// The fixed-scenario curve as a line, the fresh estimates as dots.
pub fn landscape<'a>(line: &LandscapePlot<'a>) -> Result<String, PlotError> {
    let x = style::padded(line.ts.iter().copied()).ok_or(PlotError::Empty("the line"))?;
    let values = line.fixed.iter().chain(line.fresh).copied();
    let y = style::padded(values).ok_or(PlotError::Empty("V̂ along the line"))?;
    let finite = |values: &'a [f64]| {
        (line.ts.iter().copied())
            .zip(values.iter().copied())
            .filter(|(_, v)| v.is_finite())
    };
    let m = line.scenarios;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (PANEL.0 + 160, PANEL.1)).into_drawing_area();
        root.fill(&WHITE)?;
        let caption = "V̂ along θ = θ₀ + t·u: fixed scenarios against fresh random numbers";
        let mut chart = style::chart(&root, caption, x, y)?;
        style::axes(
            &mut chart,
            "step t along the unit direction u",
            "V̂(θ₀ + t·u)",
        )?;
        let curve = TRAINING.stroke_width(2);
        chart
            .draw_series(LineSeries::new(finite(line.fixed), curve))?
            .label(format!("{m} fixed scenarios (PEGASUS)"))
            .legend(style::swatch(curve));
        chart
            .draw_series(finite(line.fresh).map(|p| Circle::new(p, 3, HELDOUT.filled())))?
            .label(format!("{m} fresh scenarios at each point"))
            .legend(|(x, y)| Circle::new((x + 9, y), 3, HELDOUT.filled()));
        style::legend(&mut chart, SeriesLabelPosition::LowerMiddle)?;
        root.present()?;
    }
    Ok(svg)
}
