//! `report.html`: one file that opens from disk with no server and no network; the
//! plots are inline SVG, the style is inline, there is no script.

use std::fmt::Write as _;

/// A plot on the page.
#[derive(Clone, Debug)]
pub struct Figure<'a> {
    /// What it shows, under it.
    pub caption: &'a str,
    /// The SVG document, inlined as it is.
    pub svg: &'a str,
}

/// What the page holds.
#[derive(Clone, Debug)]
pub struct ReportPage<'a> {
    /// The heading.
    pub title: &'a str,
    /// The summary table: (what, value) rows.
    pub summary: &'a [(String, String)],
    /// The plots.
    pub figures: &'a [Figure<'a>],
    /// The optimizer's notes: (batch, note) where the note changed.
    pub notes: &'a [(usize, String)],
    /// The task spec, as JSON.
    pub task: &'a str,
    /// The flags the run ran with, as TOML, if written.
    pub config: Option<&'a str>,
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1200px;color:#222}\
h1{font-size:1.5em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ddd}\
table{border-collapse:collapse}td,th{padding:.2em .8em;text-align:left;border-bottom:1px solid #eee}\
td.n{text-align:right;font-variant-numeric:tabular-nums}figure{margin:1em 0}\
figcaption{color:#555;font-size:.9em}svg{max-width:100%;height:auto}\
pre{background:#f6f6f6;padding:.8em;overflow:auto}";

/// The page, as one HTML document.
pub fn report_page(page: &ReportPage<'_>) -> String {
    let mut html = String::new();
    let title = escape(page.title);
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>{title}</title><style>{STYLE}</style></head><body>\n<h1>{title}</h1>\n"
    );
    html.push_str("<h2>Summary</h2>\n<table>\n");
    for (what, value) in page.summary {
        let _ = writeln!(
            html,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(what),
            escape(value)
        );
    }
    html.push_str("</table>\n<h2>Plots</h2>\n");
    for figure in page.figures {
        let _ = writeln!(
            html,
            "<figure>{}<figcaption>{}</figcaption></figure>",
            without_prolog(figure.svg),
            escape(figure.caption)
        );
    }
    html.push_str("<h2>The optimizer's notes</h2>\n");
    if page.notes.is_empty() {
        html.push_str("<p>The optimizer left no notes.</p>\n");
    } else {
        html.push_str("<table>\n<tr><th>from batch</th><th>note</th></tr>\n");
        for (batch, note) in page.notes {
            let _ = writeln!(
                html,
                "<tr><td class=\"n\">{batch}</td><td>{}</td></tr>",
                escape(note)
            );
        }
        html.push_str("</table>\n");
    }
    let _ = writeln!(
        html,
        "<h2>Task</h2>\n<pre>{}</pre>",
        escape(page.task.trim_end())
    );
    if let Some(config) = page.config {
        let _ = writeln!(
            html,
            "<h2>Config</h2>\n<p>Re-run with <code>pegasus train --config config.toml --out OTHER</code>.</p>\n<pre>{}</pre>",
            escape(config.trim_end())
        );
    }
    html.push_str("</body></html>\n");
    html
}

/// `text` safe inside HTML elements and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// An SVG document from its `<svg` on: an XML prolog has no place inside HTML.
fn without_prolog(svg: &str) -> &str {
    svg.find("<svg").map_or(svg, |start| &svg[start..])
}
