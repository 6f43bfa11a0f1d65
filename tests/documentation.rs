//! The documentation stays true to the program: the command-line reference is clap's
//! own `--help`, the README stays a short door, every relative link resolves, and
//! the history stays in `CHANGELOG.md` and git.

use std::path::{Path, PathBuf};

use crate::common::run;

/// The commands whose `--help` the reference shows, in its order.
const COMMANDS: [&[&str]; 11] = [
    &[],
    &["envs"],
    &["sim"],
    &["sim", "step"],
    &["eval"],
    &["train"],
    &["compare"],
    &["landscape"],
    &["plot"],
    &["lqg-optimum"],
    &["bench"],
];

/// Set to rewrite `docs/cli.md` from the binary instead of comparing it.
const BLESS: &str = "PEGASUS_BLESS_DOCS";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `docs/cli.md` as the binary's help makes it.
fn cli_reference() -> String {
    let mut page = String::from(
        "# Command line\n\n\
         Every command's `--help`, as the binary prints it. A test compares this page \
         with the binary;\n`PEGASUS_BLESS_DOCS=1 cargo test --test tests documentation` \
         writes it again.\n",
    );
    for command in COMMANDS {
        let args: Vec<&str> = command.iter().copied().chain(["--help"]).collect();
        let output = run(&args);
        assert!(output.status.success(), "pegasus {args:?} failed");
        let help = String::from_utf8(output.stdout).expect("help is UTF-8");
        let title = ["pegasus"]
            .iter()
            .chain(command)
            .copied()
            .collect::<Vec<_>>();
        page.push_str(&format!(
            "\n## `{}`\n\n```text\n{}\n```\n",
            title.join(" "),
            help.trim_end()
        ));
    }
    page
}

#[test]
fn the_command_line_reference_is_clap_s_help() {
    let path = root().join("docs/cli.md");
    let generated = cli_reference();
    if std::env::var_os(BLESS).is_some() {
        std::fs::write(&path, &generated).expect("write docs/cli.md");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "docs/cli.md is not the binary's --help: run {BLESS}=1 cargo test --test tests documentation"
    );
}

#[test]
fn the_readme_is_a_door_with_the_two_commands() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let lines = readme.lines().count();
    assert!(lines <= 250, "README.md has {lines} lines");
    let commands: Vec<&str> = readme.lines().skip(3).take(2).collect();
    assert!(
        commands[0].starts_with("cargo run --release -- train")
            && commands[1].starts_with("scripts/test"),
        "the README's first block is not the two commands: {commands:?}"
    );
}

/// Markdown link targets `](target)` in `text` that are paths, not URLs or anchors.
fn relative_links(text: &str) -> Vec<&str> {
    text.match_indices("](")
        .filter_map(|(at, _)| {
            let rest = &text[at + 2..];
            let target = &rest[..rest.find(')')?];
            let path = target.split('#').next().unwrap_or_default();
            (!path.is_empty() && !path.contains("://")).then_some(path)
        })
        .collect()
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let docs = root().join("docs");
    let mut pages: Vec<PathBuf> = vec![root().join("README.md"), root().join("CHANGELOG.md")];
    pages.extend(
        std::fs::read_dir(&docs)
            .expect("docs/")
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "md")),
    );
    let mut broken = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(page).expect("a page");
        let base = page.parent().unwrap_or(Path::new("."));
        for link in relative_links(&text) {
            if !base.join(link).exists() {
                broken.push(format!("{}: {link}", page.display()));
            }
        }
    }
    assert!(broken.is_empty(), "broken links: {broken:?}");
}

/// Where `text` names an issue by its number (the word, a space, a digit).
fn issue_numbers(text: &str) -> Vec<String> {
    let lower = text.to_lowercase();
    let word = ["iss", "ue "].concat();
    lower
        .match_indices(&word)
        .filter(|(at, _)| lower[at + word.len()..].starts_with(|c: char| c.is_ascii_digit()))
        .map(|(at, _)| lower[at..].chars().take(24).collect())
        .collect()
}

fn files_under(dir: &Path, extension: &str, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        if path.is_dir() {
            files_under(&path, extension, out);
        } else if path.extension().is_some_and(|e| e == extension) {
            out.push(path);
        }
    }
}

#[test]
fn history_lives_in_the_changelog_not_in_code_or_docs() {
    let mut files = vec![root().join("README.md")];
    files_under(&root().join("docs"), "md", &mut files);
    for dir in ["crates", "tests", "benches", "bin", "python", "examples"] {
        files_under(&root().join(dir), "rs", &mut files);
        files_under(&root().join(dir), "py", &mut files);
    }
    let mut found = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap_or_default();
        for hit in issue_numbers(&text) {
            found.push(format!("{}: {hit}", file.display()));
        }
    }
    assert!(found.is_empty(), "history outside CHANGELOG.md: {found:?}");
}

/// `examples/custom_environment.rs`, the environment that `docs/adding-an-environment.md`
/// describes, built outside the registry, gives the same bits on the serial, threaded
/// and farm backends (its farm's workers are the example itself).
#[test]
fn the_example_environment_runs_alike_on_every_backend() {
    // `cargo test` of every target builds the examples into target/PROFILE/examples.
    let exe = std::env::current_exe().expect("the test binary");
    let example = exe
        .parent()
        .and_then(Path::parent)
        .map(|profile| profile.join("examples/custom_environment"))
        .expect("target/PROFILE");
    assert!(
        example.exists(),
        "{} is missing: `cargo test` of every target builds it (or `cargo build --examples`)",
        example.display()
    );
    let output = std::process::Command::new(&example)
        .output()
        .expect("run the example");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    for backend in ["serial", "threads", "farm"] {
        assert!(stdout.contains(backend), "{stdout}");
    }
    assert!(
        stdout.contains("the same bits on every backend"),
        "{stdout}"
    );
}
