//! The results file of a run — the `jsonl` sink — written and read back one row per line (the
//! row type, [`Row`], and the file's format are documented in `sharpy_messages::results`).

use crate::error::{IoError, IoResult};
pub use sharpy_messages::results::{GroundTruthRow, HandRow, Row};
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `row` as one line (no flush: see [`JsonlWriter`]).
pub fn write_row(out: &mut impl Write, row: &Row) -> std::io::Result<()> {
    serde_json::to_writer(&mut *out, row)?;
    out.write_all(b"\n")
}

/// Reads every row of a results file; a bad line is an error naming its number. Blank lines are
/// skipped.
pub fn read_rows(path: impl AsRef<Path>) -> IoResult<Vec<Row>> {
    let path = path.as_ref();
    let f = File::open(path).map_err(|e| IoError::io(path, e))?;
    let mut rows = Vec::new();
    for (i, line) in BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| IoError::io(path, e))?;
        if line.trim().is_empty() {
            continue;
        }
        rows.push(serde_json::from_str(&line).map_err(|source| IoError::Json {
            path: path.to_path_buf(),
            line: i + 1,
            source,
        })?);
    }
    Ok(rows)
}

/// A results file being written; every row is flushed so that a crash loses at most the line
/// being written.
pub struct JsonlWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl JsonlWriter {
    /// Creates (truncates) `path`.
    pub fn create(path: impl AsRef<Path>) -> IoResult<Self> {
        let path = path.as_ref().to_path_buf();
        let f = File::create(&path).map_err(|e| IoError::io(&path, e))?;
        Ok(Self {
            path,
            out: BufWriter::new(f),
        })
    }

    /// Writes and flushes one row.
    pub fn write(&mut self, row: &Row) -> IoResult<()> {
        write_row(&mut self.out, row)
            .and_then(|_| self.out.flush())
            .map_err(|e| IoError::io(&self.path, e))
    }

    /// Flushes buffered output.
    pub fn flush(&mut self) -> IoResult<()> {
        self.out.flush().map_err(|e| IoError::io(&self.path, e))
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
