//! clap's errors as one line.

/// clap's error as one line that says it all: every missing flag by name, and the
/// suggestion or the valid values that clap would print on later lines. `root` is the
/// whole command line's definition, for the commands a bare `pegasus` has.
pub fn error_line(err: &clap::Error, root: &clap::Command) -> String {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    let strings = |kind| match err.get(kind) {
        Some(ContextValue::Strings(values)) => values.clone(),
        Some(ContextValue::String(value)) => vec![value.clone()],
        _ => Vec::new(),
    };
    let rendered = err.render().to_string();
    let first = rendered.lines().next().unwrap_or("error: bad arguments");
    // "Usage: pegasus train --env <ID> …": the command's words, before the first flag.
    let usage = rendered.lines().find(|l| l.starts_with("Usage:"));
    let words: Vec<&str> = (usage.unwrap_or("").split_whitespace().skip(2))
        .take_while(|w| !w.starts_with(['-', '<', '[']))
        .collect();
    match err.kind() {
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand | ErrorKind::MissingSubcommand => {
            // `pegasus` or `pegasus sim` alone: name the commands there are.
            let command = (words.iter()).fold(root.clone(), |c, w| {
                c.find_subcommand(w).cloned().unwrap_or(c)
            });
            let names: Vec<&str> = (command.get_subcommands())
                .filter(|c| !c.is_hide_set())
                .map(|c| c.get_name())
                .collect();
            let name = std::iter::once("pegasus").chain(words.iter().copied());
            let name = name.collect::<Vec<_>>().join(" ");
            let names = names.join(", ");
            format!("error: {name} needs a command: {names} (see {name} --help)")
        }
        ErrorKind::MissingRequiredArgument => {
            let missing = match strings(ContextKind::InvalidArg).split_last() {
                Some((last, [])) => last.clone(),
                Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
                None => String::new(),
            };
            format!("error: {} needs {missing}", words.join(" "))
        }
        _ => {
            let suggested: Vec<String> = [
                ContextKind::SuggestedArg,
                ContextKind::SuggestedSubcommand,
                ContextKind::SuggestedValue,
            ]
            .into_iter()
            .flat_map(strings)
            .map(|v| format!("'{v}'"))
            .collect();
            let valid = strings(ContextKind::ValidValue);
            if !suggested.is_empty() {
                format!("{first}; did you mean {}?", suggested.join(", "))
            } else if valid.is_empty() || first.contains("possible values") {
                first.to_string()
            } else {
                format!("{first}; possible values: {}", valid.join(", "))
            }
        }
    }
}
