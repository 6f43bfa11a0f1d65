//! What a new user meets first (issue "First contact"): one useful line for every
//! kind of command-line mistake, run directories that are never silently replaced,
//! and summaries whose numbers agree with each other and with their JSON.

use std::path::Path;

use crate::common::{Scratch, assert_user_error, number, run, run_json};

/// Asserts a usage error (exit 2) whose one line is exactly `expected`.
fn assert_usage_line(args: &[&str], expected: &str) {
    let output = run(args);
    assert_eq!(output.status.code(), Some(2), "pegasus {args:?}");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.trim_end(), expected, "pegasus {args:?}");
}

#[test]
fn a_missing_flag_is_named_for_every_subcommand() {
    let cases: [(&[&str], &str); 7] = [
        (
            &["train", "--env", "cartpole"],
            "train needs --scenarios <M>, --seed <S> and --out <DIR>",
        ),
        (
            &["eval"],
            "eval needs --env <ID>, --scenarios <M>, --seed <S> and --policy <FILE>",
        ),
        (
            &["compare", "--env", "lqg"],
            "compare needs --scenarios <M>, --seed <S> and --rollouts <R>",
        ),
        (
            &["landscape", "--env", "lqg", "--seed", "1"],
            "landscape needs --scenarios <M>",
        ),
        (&["sim", "step"], "sim step needs --env <ID>"),
        (
            &["worker"],
            "worker needs --prefix <PREFIX>, --root <ROOT>, --run-id <RUN_ID>, --slot <SLOT> and --parent-pid <PARENT_PID>",
        ),
        (
            &["train", "--scenarios", "4", "--seed", "1", "--out", "x"],
            "train needs --env <ID>",
        ),
    ];
    for (args, line) in cases {
        assert_usage_line(args, &format!("error: {line}"));
    }
}

#[test]
fn unknown_flags_invalid_values_and_conflicts_say_it_all_in_one_line() {
    assert_usage_line(
        &["train", "--env", "cartpole", "--scenario", "5"],
        "error: unexpected argument '--scenario' found; did you mean '--scenarios'?",
    );
    assert_usage_line(
        &["trian"],
        "error: unrecognized subcommand 'trian'; did you mean 'train'?",
    );
    assert_usage_line(
        &["train", "--optimizer", "nelder"],
        "error: invalid value 'nelder' for '--optimizer <OPTIMIZER>'; did you mean 'nelder-mead'?",
    );
    let output = run(&["eval", "--backend", "gpu"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("'gpu'") && stderr.contains("inproc, farm"),
        "{stderr}"
    );
    assert_usage_line(
        &["eval", "--workers", "x"],
        "error: invalid value 'x' for '--workers <W>': `x` is not a whole number",
    );
    assert_usage_line(
        &["train", "--env", "cartpole", "--bias", "--no-bias"],
        "error: the argument '--bias' cannot be used with '--no-bias'",
    );
}

fn train_args<'a>(out: &'a str, optimizer: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "train",
        "--env",
        "cartpole",
        "--optimizer",
        optimizer,
        "--scenarios",
        "5",
        "--seed",
        "1",
        "--heldout-scenarios",
        "50",
        "--budget",
        "200",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

fn snapshot(dir: &str) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn a_used_run_dir_is_refused_unchanged_unless_overwritten() {
    let dir = Scratch::new("used-out");
    let out = dir.join("rf");
    run_json(&train_args(&out, "fd", &["--json"]));
    let before = snapshot(&out);
    assert_user_error(
        run(&train_args(&out, "cmaes", &[])),
        "holds another run (task.json, config.toml, history.jsonl, history.csv, checkpoint.bin, best_policy.json, policy.json, summary.json, curve.svg, heldout.svg, report.html): continue it with --resume, replace it with --overwrite, or choose another --out",
    );
    assert_eq!(
        snapshot(&out),
        before,
        "a refused train changed the run dir"
    );

    let replaced = run_json(&train_args(&out, "cmaes", &["--overwrite", "--json"]));
    assert_eq!(replaced["optimizer"], "cmaes");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(Path::new(&out).join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["optimizer"], "cmaes");
    assert_ne!(snapshot(&out), before);
}

/// The number after `marker` in `text`, as printed.
fn number_after(text: &str, marker: &str) -> f64 {
    let start = text
        .find(marker)
        .unwrap_or_else(|| panic!("`{marker}` not in {text}"))
        + marker.len();
    let digits: String = text[start..]
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '-' | '.' | 'e'))
        .collect();
    digits
        .parse()
        .unwrap_or_else(|_| panic!("no number after `{marker}` in {text}"))
}

/// Whether `shown` is `exact` rounded to the digits it shows.
fn rounds_to(shown: &str, exact: f64) -> bool {
    let decimals = shown.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
    (shown.parse::<f64>().unwrap() - exact).abs() <= 0.5 * 10f64.powi(-decimals) + 1e-12
}

#[test]
fn summaries_agree_with_their_json_and_with_each_other() {
    let dir = Scratch::new("summaries");
    let (text_out, json_out) = (dir.join("text"), dir.join("json"));
    // Without restarts, fd stops where it converged, and says so with its V̂.
    let human = run(&train_args(&text_out, "fd", &["--fd-restarts", "0"]));
    assert!(human.status.success());
    let human = String::from_utf8_lossy(&human.stdout).into_owned();
    let json = run_json(&train_args(
        &json_out,
        "fd",
        &["--fd-restarts", "0", "--json"],
    ));
    // "fd on cartpole: V̂ = 500 ± 0 on 5 training scenarios …, 500 ± 0 on 50 held-out …"
    let shown = |marker: &str| {
        let start = human.find(marker).unwrap() + marker.len();
        human[start..]
            .split_whitespace()
            .next()
            .unwrap()
            .to_string()
    };
    assert!(
        rounds_to(&shown("V̂ = "), number(&json, "objective")),
        "{human}"
    );
    assert!(
        rounds_to(
            &shown("scenarios of seed 1, "),
            number(&json, "heldout_objective")
        ),
        "{human}"
    );
    // The stop reason's V̂ is the result's.
    let stopped_at = number_after(&json["stop"].to_string(), "V̂ = ");
    assert_eq!(stopped_at, number(&json, "objective"), "{}", json["stop"]);
    assert!(human.contains(json["stop"].as_str().unwrap()), "{human}");

    // eval of the written policy says the same, in the same style.
    let policy = format!("{json_out}/policy.json");
    let eval_args = [
        "eval",
        "--env",
        "cartpole",
        "--policy",
        &policy,
        "--scenarios",
        "5",
        "--seed",
        "1",
    ];
    let eval_text = String::from_utf8_lossy(&run(&eval_args).stdout).into_owned();
    assert!(
        eval_text.contains(&format!("V̂ = {}", shown("V̂ = "))),
        "{eval_text} / {human}"
    );
    assert!(eval_text.contains("(inproc, 1 thread;"), "{eval_text}");
    let mut with_json = eval_args.to_vec();
    with_json.push("--json");
    assert_eq!(
        number(&run_json(&with_json), "objective").to_bits(),
        number(&json, "objective").to_bits()
    );
}

#[test]
fn eval_shows_a_sensible_number_of_digits_and_keeps_the_bits_in_json() {
    let dir = Scratch::new("digits");
    let policy = dir.write(
        "p.json",
        r#"{"kind": "linear", "input_dim": 4, "output_dim": 1, "weights": [[0.0, 0.0, 1.0, 0.1]], "bias": [0.01]}"#,
    );
    let args = [
        "eval",
        "--env",
        "cartpole",
        "--policy",
        &policy,
        "--scenarios",
        "40",
        "--seed",
        "3",
        "--workers",
        "2",
    ];
    let text = String::from_utf8_lossy(&run(&args).stdout).into_owned();
    let mut json_args = args.to_vec();
    json_args.push("--json");
    let json = run_json(&json_args);
    let se = number(&json, "standard_error");
    let shown_se = text
        .split("± ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap();
    assert!(shown_se.len() <= 6, "{text}");
    assert!(rounds_to(shown_se, se), "{text} vs {se}");
    assert!(text.contains("(inproc, 2 threads;"), "{text}");
}
