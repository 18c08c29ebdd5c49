//! A CSV file read as text rows with a case-insensitive header lookup, and line numbers in
//! errors counted as an editor counts them (CRLF files too).

use orchard_core::{Error, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// A CSV file read as text rows, with a case-insensitive header lookup.
pub(super) struct Table {
    pub(super) path: PathBuf,
    pub(super) header: Vec<String>,
    pub(super) rows: Vec<(u64, csv::StringRecord)>,
}

impl Table {
    pub(super) fn read(path: &Path) -> Result<Table> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(false)
            .from_reader(bytes.as_slice());
        let mut lines = LineCounter::new(&bytes);
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| csv_error(path, e, &mut lines))?
            .iter()
            .map(|h| h.trim().to_ascii_lowercase())
            .collect();
        if let [only] = header.as_slice() {
            if only.contains(';') {
                return Err(Error::bad_input(
                    path,
                    format!("the header `{only}` is one column: the file separates its columns with `;` (a spreadsheet's CSV export in a locale with decimal commas); export it with `,` separators and `.` decimal points"),
                ));
            }
        }
        let mut seen = BTreeSet::new();
        for h in &header {
            if !seen.insert(h) {
                return Err(Error::bad_input(
                    path,
                    format!("column `{h}` appears twice"),
                ));
            }
        }
        let mut rows = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| csv_error(path, e, &mut lines))?;
            if rec.iter().all(|f| f.is_empty()) {
                continue;
            }
            let line = rec.position().map(|p| lines.line_at(p.byte())).unwrap_or(0);
            rows.push((line, rec));
        }
        Ok(Table {
            path: path.to_path_buf(),
            header,
            rows,
        })
    }

    pub(super) fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    pub(super) fn require(&self, name: &str) -> Result<usize> {
        self.col(name).ok_or_else(|| {
            Error::bad_input(
                &self.path,
                format!("no `{name}` column (columns: {})", self.header.join(", ")),
            )
        })
    }

    pub(super) fn text(&self, rec: &csv::StringRecord, col: usize) -> String {
        rec.get(col).unwrap_or("").trim().to_string()
    }

    /// A non-negative finite number (what masses and counts are).
    pub(super) fn amount(&self, line: u64, rec: &csv::StringRecord, col: usize) -> Result<f64> {
        let v = self.number(line, rec, col)?;
        if v < 0.0 {
            return Err(Error::bad_input(
                &self.path,
                format!(
                    "line {line}: `{}` is negative ({v}); masses and counts must be ≥ 0",
                    self.header[col]
                ),
            ));
        }
        Ok(v)
    }

    pub(super) fn number(&self, line: u64, rec: &csv::StringRecord, col: usize) -> Result<f64> {
        let raw = rec.get(col).unwrap_or("").trim();
        let name = &self.header[col];
        if raw.is_empty() {
            return Err(Error::bad_input(
                &self.path,
                format!("line {line}: `{name}` is empty"),
            ));
        }
        match raw.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(Error::bad_input(
                &self.path,
                format!("line {line}: `{name}` is not a finite number ({raw:?})"),
            )),
            Err(_) if raw.replace(',', ".").parse::<f64>().is_ok() => Err(Error::bad_input(
                &self.path,
                format!("line {line}: `{name}` is not a number ({raw:?}): decimal commas are not read; export the sheet with `.` decimal points"),
            )),
            Err(_) => Err(Error::bad_input(
                &self.path,
                format!("line {line}: `{name}` is not a number ({raw:?})"),
            )),
        }
    }
}

/// Line numbers from byte offsets, counting `\n` only, so a CRLF file numbers its lines as an
/// editor does (the csv crate's own line count is off by one there).
pub(super) struct LineCounter<'a> {
    pub(super) bytes: &'a [u8],
    pub(super) at: usize,
    pub(super) line: u64,
}

impl<'a> LineCounter<'a> {
    pub(super) fn new(bytes: &'a [u8]) -> Self {
        LineCounter {
            bytes,
            at: 0,
            line: 1,
        }
    }

    /// The 1-based line of byte `offset` (offsets asked for in increasing order are counted
    /// on from the last one).
    pub(super) fn line_at(&mut self, offset: u64) -> u64 {
        let mut offset = (offset as usize).min(self.bytes.len());
        // After a CRLF the csv crate's record offset points at the `\n` of the previous line.
        while offset < self.bytes.len() && matches!(self.bytes[offset], b'\r' | b'\n') {
            offset += 1;
        }
        if offset < self.at {
            self.at = 0;
            self.line = 1;
        }
        self.line += self.bytes[self.at..offset]
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64;
        self.at = offset;
        self.line
    }
}

pub(super) fn csv_error(path: &Path, e: csv::Error, lines: &mut LineCounter) -> Error {
    match e.into_kind() {
        csv::ErrorKind::Io(io) => Error::io(path, io),
        csv::ErrorKind::UnequalLengths {
            pos,
            expected_len,
            len,
        } => Error::bad_input(
            path,
            format!(
                "line {}: {len} fields where the header has {expected_len}",
                pos.map(|p| lines.line_at(p.byte())).unwrap_or(0)
            ),
        ),
        csv::ErrorKind::Utf8 { pos, .. } => Error::bad_input(
            path,
            format!(
                "line {}: not valid UTF-8 text",
                pos.map(|p| lines.line_at(p.byte())).unwrap_or(0)
            ),
        ),
        other => Error::bad_input(path, format!("not a readable CSV file: {other:?}")),
    }
}

pub(super) fn opt_text(s: String) -> Option<String> {
    (!s.is_empty()).then_some(s)
}
