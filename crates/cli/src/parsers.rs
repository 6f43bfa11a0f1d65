//! The value parsers flags share.

use clap::builder::{PossibleValuesParser, TypedValueParser};

/// A value parser for one of `names`, each turned into its value by `find`: clap
/// lists the names in help and in its errors.
pub fn one_of<T: Clone + Send + Sync + 'static>(
    names: impl IntoIterator<Item = &'static str>,
    find: fn(&str) -> Option<T>,
) -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(names.into_iter().collect::<Vec<_>>())
        .map(move |name| find(&name).expect("clap admits only the listed names"))
}

/// A count that must be at least 1.
pub fn positive_count(text: &str) -> Result<usize, String> {
    match text.parse::<i128>() {
        Ok(n) if n >= 1 && n <= usize::MAX as i128 => Ok(n as usize),
        Ok(n) => Err(format!("{n} is not a count of at least 1")),
        Err(_) => Err(format!("`{text}` is not a whole number")),
    }
}
