//! `history.csv`: the run's history as a table that pandas and spreadsheets read
//! directly, written beside `history.jsonl`, row for line. The columns are the first
//! line's keys; each row holds its line's values in that order (numbers as JSON prints
//! them, so they read back to the same f64; null as an empty field; text quoted as
//! RFC 4180 asks when it holds a comma, a quote or a line break).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::process::error::SessionError;

/// The CSV twin of a run's history.
pub(crate) struct CsvHistory {
    path: PathBuf,
    file: BufWriter<File>,
    columns: Option<Vec<String>>,
}

impl CsvHistory {
    /// The file name in a run directory.
    pub const FILE: &str = "history.csv";

    /// A new `history.csv` in `dir`, holding the rows of the history lines `kept`
    /// (what a resumed run keeps of its history).
    pub fn create(dir: &Path, kept: &str) -> Result<CsvHistory, SessionError> {
        let path = dir.join(Self::FILE);
        let file = File::create(&path).map_err(SessionError::io("write", &path))?;
        let mut history = CsvHistory {
            path,
            file: BufWriter::new(file),
            columns: None,
        };
        for line in kept.lines() {
            if let Ok(value) = serde_json::from_str::<serde_json::Value>(line) {
                history.append(&value)?;
            }
        }
        Ok(history)
    }

    /// Appends the row of one history line (its header first, for the first line),
    /// flushed.
    pub fn append(&mut self, line: &serde_json::Value) -> Result<(), SessionError> {
        let Some(fields) = line.as_object() else {
            return Ok(());
        };
        let mut text = String::new();
        let columns = match &mut self.columns {
            Some(columns) => columns,
            empty => {
                let columns: Vec<String> = fields.keys().cloned().collect();
                text.push_str(&row(columns.iter().map(|c| quoted(c))));
                empty.insert(columns)
            }
        };
        text.push_str(&row(columns.iter().map(|c| field(fields.get(c)))));
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(SessionError::io("write", &self.path))
    }
}

fn row(fields: impl Iterator<Item = String>) -> String {
    let mut line = fields.collect::<Vec<_>>().join(",");
    line.push('\n');
    line
}

/// One value as a CSV field.
fn field(value: Option<&serde_json::Value>) -> String {
    match value {
        None | Some(serde_json::Value::Null) => String::new(),
        Some(serde_json::Value::String(text)) => quoted(text),
        Some(other) => quoted(&other.to_string()),
    }
}

/// `text`, quoted if it must be.
fn quoted(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_follow_the_first_lines_columns_and_quote_what_they_must() {
        let dir = std::env::temp_dir().join(format!("pegasus-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let kept = "{\"best\":1.5,\"iteration\":1,\"note\":\"a, \\\"b\\\"\"}\n";
        let mut history = CsvHistory::create(&dir, kept).unwrap();
        history
            .append(&serde_json::json!({"best": null, "iteration": 2, "note": "plain"}))
            .unwrap();
        let text = std::fs::read_to_string(dir.join(CsvHistory::FILE)).unwrap();
        assert_eq!(
            text,
            "best,iteration,note\n1.5,1,\"a, \"\"b\"\"\"\n,2,plain\n"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
