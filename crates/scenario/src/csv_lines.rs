//! The line reader of every CSV input (vehicle traces, command files): one line at a time,
//! each at most [`MAX_LINE_BYTES`] (checked before more of the file is read), UTF-8, blank lines
//! and `#` comments skipped, 1-based line numbers for the errors.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::ScenarioError;

/// Longest accepted line of a CSV file, bytes, without its line end (a cuetwin
/// `timeseries.csv` row is about 1.5 KB).
pub const MAX_LINE_BYTES: usize = 4096;

/// The data lines of a CSV file.
pub(crate) struct CsvLines {
    path: PathBuf,
    reader: Box<dyn BufRead>,
    bytes: Vec<u8>,
    line_no: usize,
    /// Which column a line-level error names, and how to write a line.
    column: &'static str,
    layout: &'static str,
}

impl CsvLines {
    /// Opens `path`; `column` and `layout` go into the errors of a line as a whole (too long,
    /// not text), e.g. `"t_s"` and `"one sample per line, comma-separated"`.
    pub(crate) fn open(
        path: &Path,
        column: &'static str,
        layout: &'static str,
    ) -> Result<Self, ScenarioError> {
        let io = |error| ScenarioError::Io {
            path: path.to_path_buf(),
            error,
        };
        // a bundled file is read from the binary, never from a folder of that name
        let reader: Box<dyn BufRead> = match crate::bundled::is_bundled(path) {
            true => Box::new(crate::bundled::read(path).map_err(io)?.as_bytes()),
            false => Box::new(BufReader::new(std::fs::File::open(path).map_err(io)?)),
        };
        Ok(Self {
            path: path.to_path_buf(),
            reader,
            bytes: Vec::new(),
            line_no: 0,
            column,
            layout,
        })
    }

    /// The next line that is neither blank nor a comment, with its 1-based number, into `buf`.
    pub(crate) fn next_into(&mut self, buf: &mut String) -> Result<Option<usize>, ScenarioError> {
        loop {
            self.bytes.clear();
            // room for the line end, "\r\n", beyond the longest accepted line
            let read = (&mut self.reader)
                .take(MAX_LINE_BYTES as u64 + 2)
                .read_until(b'\n', &mut self.bytes)
                .map_err(|error| ScenarioError::Io {
                    path: self.path.clone(),
                    error,
                })?;
            if read == 0 {
                return Ok(None);
            }
            self.line_no += 1;
            let mut content = self.bytes.as_slice();
            if self.line_no == 1 {
                // spreadsheets export UTF-8 with a byte-order mark: not part of the first name
                content = content.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(content);
            }
            content = content.strip_suffix(b"\n").unwrap_or(content);
            content = content.strip_suffix(b"\r").unwrap_or(content);
            if content.len() > MAX_LINE_BYTES {
                return Err(self.error(
                    format!("the line is longer than {MAX_LINE_BYTES} bytes"),
                    format!("write {}", self.layout),
                ));
            }
            let Ok(l) = std::str::from_utf8(content) else {
                return Err(self.error(
                    "the line is not UTF-8 text".into(),
                    "write the file as plain text (ASCII or UTF-8)".into(),
                ));
            };
            if !l.trim().is_empty() && !l.starts_with('#') {
                buf.clear();
                buf.push_str(l);
                return Ok(Some(self.line_no));
            }
        }
    }

    fn error(&self, problem: String, fix: String) -> ScenarioError {
        csv_error(&self.path, self.line_no, self.column, problem, &fix)
    }
}

/// The error of `column` on `line` (1-based) of the CSV file `path`.
pub(crate) fn csv_error(
    path: &Path,
    line: usize,
    column: &str,
    problem: String,
    fix: &str,
) -> ScenarioError {
    ScenarioError::Csv {
        path: path.to_path_buf(),
        line,
        column: column.to_string(),
        problem,
        fix: fix.to_string(),
    }
}
