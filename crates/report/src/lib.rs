//! What a person looks at after a run: SVG plots drawn with plotters (no bitmap
//! backend, no fonts: text stays `<text>` for the viewer to render) and the
//! self-contained `report.html` that holds them.
//!
//! Every function takes plain numbers and returns the document as a `String`; reading
//! run directories and writing files is the session's job.
//!
//! - [`learning_curve`]: best training V̂ and held-out V̂ against evaluations and
//!   against wall time (`curve.svg`);
//! - [`payoff_histogram`]: the held-out payoffs with their mean and its standard error
//!   (`heldout.svg`);
//! - [`landscape`]: V̂ along a line, on fixed and on fresh scenarios;
//! - [`comparison`]: one learning curve per optimizer at equal rollouts;
//! - [`report_page`]: the page.

#![deny(missing_docs)]

mod comparison;
mod curve;
mod histogram;
mod landscape_plot;
mod page;
mod style;

pub use comparison::{ComparedRun, comparison};
pub use curve::{CurvePoint, LearningCurve, learning_curve};
pub use histogram::{Bin, PayoffHistogram, payoff_histogram};
pub use landscape_plot::{LandscapePlot, landscape};
pub use page::{Figure, ReportPage, escape, report_page};

/// A plot that could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing finite to draw.
    #[error("{0} has no finite value to draw")]
    Empty(&'static str),
    /// plotters refused the drawing.
    #[error("drawing the plot failed: {0}")]
    Draw(String),
}

impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>>
    for PlotError
{
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> PlotError {
        PlotError::Draw(e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parses(svg: &str) -> usize {
        let document = roxmltree::Document::parse(svg).expect("valid XML");
        assert_eq!(document.root_element().tag_name().name(), "svg");
        document.descendants().count()
    }

    #[test]
    fn every_plot_is_valid_svg_even_with_markup_in_its_labels() {
        let points = [
            CurvePoint {
                evaluations: 1.0,
                seconds: 0.1,
                value: -3.0,
            },
            CurvePoint {
                evaluations: 9.0,
                seconds: 0.5,
                value: -1.0,
            },
        ];
        let title = "a <b> & \"c\"";
        let curve = learning_curve(&LearningCurve {
            title,
            count_label: "evaluations",
            training_label: "best V̂",
            heldout_scenarios: 10,
            training: &points,
            heldout: &points[1..],
        })
        .unwrap();
        assert!(parses(&curve) > 20 && curve.contains("a &lt;b&gt; &amp;"));
        let bins = [
            Bin {
                low: 0.0,
                high: 1.0,
                count: 3,
            },
            Bin {
                low: 1.0,
                high: 2.0,
                count: 1,
            },
        ];
        let histogram = PayoffHistogram {
            title,
            bins: &bins,
            mean: 0.75,
            standard_error: Some(0.25),
        };
        parses(&payoff_histogram(&histogram).unwrap());
        let ts = [-1.0, 0.0, 1.0];
        let line = LandscapePlot {
            ts: &ts,
            fixed: &ts,
            fresh: &[0.5, f64::NAN, 0.5],
            scenarios: 4,
        };
        parses(&landscape(&line).unwrap());
        let run = ComparedRun {
            name: title,
            curve: &[(10.0, 1.0), (20.0, 2.0)],
            heldout: 1.5,
        };
        parses(&comparison(title, &[run]).unwrap());
    }

    #[test]
    fn nothing_finite_to_draw_is_an_error_not_an_empty_picture() {
        let nan = [CurvePoint {
            evaluations: 1.0,
            seconds: 0.1,
            value: f64::NAN,
        }];
        let curve = LearningCurve {
            title: "t",
            count_label: "",
            training_label: "",
            heldout_scenarios: 1,
            training: &nan,
            heldout: &[],
        };
        assert!(matches!(learning_curve(&curve), Err(PlotError::Empty(_))));
    }

    #[test]
    fn the_page_escapes_what_it_quotes_and_inlines_the_svgs() {
        let svg = "<?xml version=\"1.0\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\"/>";
        let page = report_page(&ReportPage {
            title: "x < y",
            summary: &[("V̂".into(), "1 & 2".into())],
            figures: &[Figure { caption: "c", svg }],
            notes: &[(3, "<note>".into())],
            task: "{\"env\": \"lqg\"}",
            config: None,
        });
        assert!(page.contains("<title>x &lt; y</title>") && page.contains("1 &amp; 2"));
        assert!(page.contains("&lt;note&gt;") && !page.contains("<?xml"));
        assert!(page.contains("<figure><svg xmlns"));
    }
}
