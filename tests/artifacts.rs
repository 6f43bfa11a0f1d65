//! What a run leaves to look at: `curve.svg` and `heldout.svg` (valid SVG with the
//! expected series), `report.html` drawn in headless Chromium, `pegasus plot` drawing
//! the same files again, and the SVGs of `compare` and `landscape`.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use crate::common::{Scratch, assert_user_error, run, run_json, run_json_words};

/// The training series' colour (pegasus-report's style): `#1F5AA0`.
const TRAINING: &str = "#1F5AA0";
/// The held-out series' colour.
const HELDOUT: &str = "#C83C1E";

/// Parses `path` as XML with an `<svg>` root, and counts its `<polyline>`s by stroke
/// colour: a line series is one polyline in its panel and one in its legend.
fn polylines_by_colour(path: &str) -> BTreeMap<String, usize> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let document = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert_eq!(document.root_element().tag_name().name(), "svg", "{path}");
    let mut counts = BTreeMap::new();
    for node in document
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
    {
        let stroke = node.attribute("stroke").unwrap_or("none").to_string();
        *counts.entry(stroke).or_insert(0) += 1;
    }
    counts
}

fn train(dir: &Scratch, name: &str) -> String {
    train_with(dir, name, &[])
}

fn train_with(dir: &Scratch, name: &str, extra: &[&str]) -> String {
    let out = dir.join(name);
    let fixed = "train --env pendulum --scenarios 8 --seed 2 --horizon 60 --optimizer nelder-mead --budget 80 --heldout-scenarios 100 --json";
    let summary = run_json_words(fixed, &[&["--out", &out][..], extra].concat());
    assert!(
        summary["report"]
            .as_str()
            .is_some_and(|r| r.ends_with("report.html"))
    );
    out
}

#[test]
fn train_draws_the_learning_curve_and_the_heldout_histogram_with_their_series() {
    let dir = Scratch::new("artifacts-series");
    let out = train(&dir, "run");
    // Two panels (against evaluations, against seconds), two series each.
    let curve = polylines_by_colour(&format!("{out}/curve.svg"));
    assert_eq!(curve.get(TRAINING), Some(&4), "{curve:?}");
    assert_eq!(curve.get(HELDOUT), Some(&4), "{curve:?}");

    // The histogram: the bars, the mean as a line, the standard error as a band.
    let path = format!("{out}/heldout.svg");
    let text = std::fs::read_to_string(&path).unwrap();
    let document = roxmltree::Document::parse(&text).unwrap();
    let bars = (document.descendants())
        .filter(|n| n.has_tag_name("rect") && n.attribute("fill") == Some(TRAINING))
        .count();
    // √100 = 10 bins (their legend swatch is a line); empty ones have no height.
    assert_eq!(bars, 10, "{path}");
    let mean = polylines_by_colour(&path);
    assert_eq!(mean.get("#141414"), Some(&2), "{mean:?}");
    assert!(text.contains("V̂ ="), "the mean is labelled");
}

#[test]
fn heldout_checks_during_a_run_go_to_the_history_and_change_nothing_else() {
    let dir = Scratch::new("artifacts-checks");
    let plain = train(&dir, "plain");
    let checked = train_with(&dir, "checked", &["--heldout-every", "3"]);
    let read = |out: &str, name: &str| std::fs::read(format!("{out}/{name}")).unwrap();
    assert_eq!(read(&plain, "policy.json"), read(&checked, "policy.json"));
    let history = String::from_utf8(read(&checked, "history.jsonl")).unwrap();
    for line in history.lines() {
        let line: serde_json::Value = serde_json::from_str(line).unwrap();
        let batch = line["iteration"].as_u64().unwrap();
        assert_eq!(
            line["heldout"].is_f64(),
            batch.is_multiple_of(3),
            "batch {batch}: {line}"
        );
    }
    // The checks are the held-out series, with the final report at the end.
    let curve = polylines_by_colour(&format!("{checked}/curve.svg"));
    assert_eq!(curve.get(HELDOUT), Some(&4), "{curve:?}");
    let text = std::fs::read_to_string(format!("{checked}/curve.svg")).unwrap();
    let dots = text.matches("<circle").count();
    let checks = history.lines().count() / 3;
    assert_eq!(
        dots,
        2 * (checks + 1),
        "a dot per check and the end, in each panel"
    );
}

/// The README's learning curve is a committed run's `curve.svg`: `pegasus plot` of
/// the run's files draws it again, byte for byte.
#[test]
fn the_readme_learning_curve_is_what_pegasus_plot_draws_of_its_run() {
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/pendulum-run");
    let dir = Scratch::new("artifacts-readme");
    let copy = dir.join("run");
    std::fs::create_dir_all(&copy).unwrap();
    for name in [
        "task.json",
        "summary.json",
        "history.jsonl",
        "policy.json",
        "config.toml",
    ] {
        std::fs::copy(committed.join(name), format!("{copy}/{name}")).unwrap();
    }
    run_json(&["plot", &copy, "--json"]);
    for name in ["curve.svg", "heldout.svg"] {
        let drawn = std::fs::read(format!("{copy}/{name}")).unwrap();
        assert!(
            drawn == std::fs::read(committed.join(name)).unwrap(),
            "{name} differs: run pegasus plot docs/pendulum-run"
        );
    }
}

#[test]
fn plot_draws_the_same_files_again_from_the_run_directory() {
    let dir = Scratch::new("artifacts-plot");
    let out = train(&dir, "run");
    let names = ["curve.svg", "heldout.svg", "report.html"];
    let drawn: Vec<Vec<u8>> = names
        .iter()
        .map(|n| std::fs::read(format!("{out}/{n}")).unwrap())
        .collect();
    for name in names {
        std::fs::remove_file(format!("{out}/{name}")).unwrap();
    }
    let plotted = run_json(&["plot", &out, "--json"]);
    assert_eq!(plotted["files"].as_array().map(Vec::len), Some(3));
    for (name, before) in names.iter().zip(drawn) {
        assert_eq!(
            std::fs::read(format!("{out}/{name}")).unwrap(),
            before,
            "{name}"
        );
    }
    // The page holds the plots, the summary, the notes, the task and the config.
    let page = std::fs::read_to_string(format!("{out}/report.html")).unwrap();
    for needle in [
        "<svg",
        "held-out V̂ ± s.e.",
        "from batch",
        "&quot;env&quot;: &quot;pendulum&quot;",
        "optimizer = &quot;nelder-mead&quot;",
    ] {
        assert!(page.contains(needle), "`{needle}` not in report.html");
    }
    assert!(!page.contains("<script"), "no script");
    assert!(
        !page.contains("src=\"http") && !page.contains("href=\"http"),
        "no network"
    );
}

#[test]
fn plot_of_a_directory_without_a_finished_run_is_one_line() {
    let dir = Scratch::new("artifacts-not-a-run");
    assert_user_error(
        run(&["plot", &dir.join("")]),
        "holds no finished run: no summary.json",
    );
    assert_user_error(
        run(&["plot", &dir.join("missing")]),
        "holds no finished run",
    );
}

#[test]
fn a_reinforce_run_plots_its_mean_return_against_episodes() {
    let dir = Scratch::new("artifacts-reinforce");
    let out = dir.join("run");
    run_json_words(
        "train --env cartpole --scenarios 4 --seed 1 --horizon 50 --optimizer reinforce --budget 64 --heldout-scenarios 30 --json",
        &["--out", &out],
    );
    let text = std::fs::read_to_string(format!("{out}/curve.svg")).unwrap();
    assert!(
        text.contains("mean return of the batch"),
        "labelled as reinforce's"
    );
    assert!(text.contains("episodes"));
    assert_eq!(
        polylines_by_colour(&format!("{out}/curve.svg")).get(TRAINING),
        Some(&4)
    );
}

#[test]
fn compare_and_landscape_draw_one_series_per_optimizer_and_per_kind_of_point() {
    let dir = Scratch::new("artifacts-compare");
    let svg = dir.join("compare.svg");
    run_json_words(
        "compare --env lqg --scenarios 8 --seed 1 --rollouts 800 --optimizers fd,nelder-mead,random-search --heldout-scenarios 20 --json",
        &["--svg", &svg],
    );
    let lines = polylines_by_colour(&svg);
    let series: Vec<_> = lines.iter().filter(|&(_, &n)| n == 2).collect();
    assert_eq!(
        series.len(),
        3,
        "a line and a legend entry per optimizer: {lines:?}"
    );

    let line = dir.join("line.svg");
    run_json_words(
        "landscape --env lqg --scenarios 8 --seed 1 --points 9 --json",
        &["--svg", &line],
    );
    let text = std::fs::read_to_string(&line).unwrap();
    let document = roxmltree::Document::parse(&text).unwrap();
    let dots = (document.descendants())
        .filter(|n| n.has_tag_name("circle") && n.attribute("fill") == Some(HELDOUT))
        .count();
    assert_eq!(
        dots,
        9 + 1,
        "a fresh estimate per point and one in the legend"
    );
    assert_eq!(polylines_by_colour(&line).get(TRAINING), Some(&2));
}

/// Debian's headless Chromium, if installed (scripts/test installs it; with
/// PEGASUS_REQUIRE_CHROMIUM set a missing one fails the test).
fn chromium() -> Option<&'static str> {
    let found = ["chromium", "chromium-browser"].into_iter().find(|name| {
        Command::new(name)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    });
    crate::common::or_skip(
        found,
        "PEGASUS_REQUIRE_CHROMIUM",
        "chromium (apt-get install chromium)",
    )
}

/// Loads report.html into a page of its own beside it, and writes into that page how
/// many of the report's SVGs have a drawn, non-empty bounding box.
const HARNESS: &str = r#"<!DOCTYPE html><html><body><pre id="drawn">not loaded</pre>
<iframe id="report" src="report.html" width="1280" height="2400"></iframe>
<script>
window.addEventListener('load', () => {
  const page = document.getElementById('report').contentDocument;
  const svgs = page ? Array.from(page.querySelectorAll('svg')) : [];
  const boxes = svgs.map(svg => svg.getBBox());
  const drawn = boxes.filter(b => b.width > 50 && b.height > 50).length;
  const texts = page ? page.querySelectorAll('svg text').length : 0;
  document.getElementById('drawn').textContent =
    'svgs=' + svgs.length + ' drawn=' + drawn + ' texts=' + texts;
});
</script></body></html>"#;

fn headless(chromium: &str, profile: &Path, args: &[&str]) -> std::process::Output {
    Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .output()
        .expect("run chromium")
}

#[test]
fn report_html_renders_in_headless_chromium_with_every_plot_drawn() {
    let Some(chromium) = chromium() else {
        return;
    };
    let dir = Scratch::new("artifacts-chromium");
    let out = train(&dir, "run");
    let harness = format!("{out}/harness.html");
    std::fs::write(&harness, HARNESS).unwrap();
    let profile = Path::new(&dir.join("profile")).to_path_buf();
    let dom = headless(
        chromium,
        &profile,
        &[
            "--allow-file-access-from-files",
            "--virtual-time-budget=10000",
            "--dump-dom",
            &format!("file://{harness}"),
        ],
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("svgs=2 drawn=2"),
        "both plots drawn with non-empty boxes: {dom}"
    );
    let texts: usize = (dom.split("texts=").nth(1))
        .and_then(|t| t.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(texts > 20, "axis labels and legends are text: {dom}");

    // And a screenshot of the page as a person opens it, from disk, kept to look at.
    let png = format!("{}/report.png", env!("CARGO_TARGET_TMPDIR"));
    let _ = std::fs::remove_file(&png);
    let shot = headless(
        chromium,
        &profile,
        &[
            &format!("--screenshot={png}"),
            "--window-size=1280,1800",
            &format!("file://{out}/report.html"),
        ],
    );
    let bytes = std::fs::read(&png).unwrap_or_else(|e| {
        panic!(
            "no screenshot ({e}): {}",
            String::from_utf8_lossy(&shot.stderr)
        )
    });
    assert!(bytes.starts_with(b"\x89PNG"), "a PNG");
    assert!(
        bytes.len() > 20_000,
        "a page with plots, not a blank one: {} bytes",
        bytes.len()
    );
}
