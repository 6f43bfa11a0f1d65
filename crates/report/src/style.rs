//! What every plot shares: sizes, fonts, colours and axis ranges.

use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// A chart with real axes, as every plot here draws.
pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One panel's size in pixels.
pub const PANEL: (u32, u32) = (560, 400);
/// Font family for every label: the viewer picks the face, no font file is needed.
pub const FONT: &str = "sans-serif";
/// Training series.
pub const TRAINING: RGBColor = RGBColor(31, 90, 160);
/// Held-out series.
pub const HELDOUT: RGBColor = RGBColor(200, 60, 30);
/// Marks (means, errors).
pub const MARK: RGBColor = RGBColor(20, 20, 20);

/// Colours for one series each, distinct and readable on white.
pub const SERIES: [RGBColor; 8] = [
    RGBColor(31, 90, 160),
    RGBColor(200, 60, 30),
    RGBColor(40, 140, 60),
    RGBColor(140, 60, 160),
    RGBColor(210, 140, 0),
    RGBColor(0, 150, 150),
    RGBColor(120, 80, 40),
    RGBColor(90, 90, 90),
];

/// The range `values` span, padded by 5% (a unit either side when they are all
/// equal); `None` when none is finite.
pub fn padded(values: impl IntoIterator<Item = f64>) -> Option<Range<f64>> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    Some(lo - pad..hi + pad)
}

/// A chart on `area` with the caption, axes, labels and a light mesh every plot has.
pub fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    ChartBuilder::on(area)
        .caption(caption, (FONT, 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y)
}

/// Axes with their descriptions and a light mesh.
pub fn axes<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x: &str,
    y: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_mesh()
        .x_desc(x)
        .y_desc(y)
        .axis_desc_style((FONT, 17))
        .label_style((FONT, 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .x_labels(6)
        .y_labels(6)
        .draw()
}

/// The legend, in `position`.
pub fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()
}

/// A legend swatch: a short line in `style`.
pub fn swatch(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style)
}
