//! `heldout.svg`: how the payoffs of the held-out scenarios spread around V̂.

use plotters::prelude::*;

use crate::PlotError;
use crate::style::{self, HELDOUT, MARK, PANEL, TRAINING};

/// Scenarios whose payoff fell in `[low, high)` (the last bin includes its top).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bin {
    /// Lower edge.
    pub low: f64,
    /// Upper edge.
    pub high: f64,
    /// Scenarios in it.
    pub count: usize,
}

/// The held-out payoffs of one policy.
#[derive(Clone, Debug)]
pub struct PayoffHistogram<'a> {
    /// What was evaluated.
    pub title: &'a str,
    /// The bins, in order.
    pub bins: &'a [Bin],
    /// V̂: their mean.
    pub mean: f64,
    /// Its standard error.
    pub standard_error: Option<f64>,
}

/// Bars for the bins, the mean as a line, the mean ± its standard error as a band
/// (when there is one: a single scenario has none).
pub fn payoff_histogram(histogram: &PayoffHistogram<'_>) -> Result<String, PlotError> {
    let bins = histogram.bins;
    let se = histogram.standard_error.unwrap_or(0.0);
    let edges = bins.iter().flat_map(|b| [b.low, b.high]);
    let x = style::padded(edges.chain([histogram.mean - se, histogram.mean + se]))
        .ok_or(PlotError::Empty("the held-out payoffs"))?;
    let tallest = bins.iter().map(|b| b.count).max().unwrap_or(0).max(1) as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, PANEL).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = style::chart(&root, histogram.title, x, 0.0..tallest * 1.1)?;
        style::axes(&mut chart, "payoff of one held-out scenario", "scenarios")?;
        let top = tallest * 1.1;
        if let Some(se) = histogram.standard_error {
            let band = HELDOUT.mix(0.25);
            let (low, high) = (histogram.mean - se, histogram.mean + se);
            chart
                .draw_series([Rectangle::new([(low, 0.0), (high, top)], band.filled())])?
                .label(format!("V̂ ± its standard error ({})", short(se)))
                .legend(style::swatch(band.stroke_width(8)));
        }
        let bar = TRAINING.mix(0.7);
        chart
            .draw_series(
                bins.iter().map(|b| {
                    Rectangle::new([(b.low, 0.0), (b.high, b.count as f64)], bar.filled())
                }),
            )?
            .label("held-out scenarios")
            .legend(style::swatch(bar.stroke_width(8)));
        let mean = MARK.stroke_width(2);
        chart
            .draw_series(LineSeries::new(
                [(histogram.mean, 0.0), (histogram.mean, top)],
                mean,
            ))?
            .label(format!("V̂ = {}", short(histogram.mean)))
            .legend(style::swatch(mean));
        style::legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        root.present()?;
    }
    Ok(svg)
}

/// `x` to five significant digits.
pub(crate) fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let decimals = (4 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    format!("{x:.decimals$}")
}
