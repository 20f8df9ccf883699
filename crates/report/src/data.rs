//! The CSV tables of the output: `timeseries.csv`, `fields.csv` (numeric, [`Table`], [`Field`])
//! and `cases.csv` ([`TextTable`]). Columns are looked up by header name, so a table with more
//! or fewer columns than a plot needs still renders what it can. (The JSON files are typed
//! serde data, read with [`crate::read_json`].)

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::ReportError;

/// Columns of `timeseries.csv` that hold text, not numbers (`best_detector`: a mode id or
/// `previous`); [`Table::read`] skips them.
pub const TEXT_COLUMNS: &[&str] = &["best_detector"];

/// Data rows of a CSV file (its lines but the header), counted without parsing; `None` when it
/// cannot be read (the reader then says why).
fn count_rows(path: &Path) -> Option<usize> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).ok()?;
    let mut buf = vec![0u8; 1 << 16];
    let mut lines = 0usize;
    loop {
        let n = f.read(&mut buf).ok()?;
        if n == 0 {
            break;
        }
        lines += buf[..n].iter().filter(|&&c| c == b'\n').count();
    }
    Some(lines.saturating_sub(1))
}

/// A numeric CSV table with columns addressed by header name.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// The file it came from (for error messages).
    pub path: PathBuf,
    /// Header names in file order.
    pub headers: Vec<String>,
    columns: HashMap<String, Vec<f64>>,
    /// Number of data rows.
    pub rows: usize,
}

/// Opens a CSV file with a non-empty header row (trimmed cells, no ragged rows).
fn open_csv(
    path: &Path,
) -> Result<(csv::Reader<std::io::BufReader<std::fs::File>>, Vec<String>), ReportError> {
    let file = std::fs::File::open(path).map_err(|e| ReportError::Read {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(std::io::BufReader::new(file));
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| ReportError::Csv {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?
        .iter()
        .map(str::to_string)
        .collect();
    if headers.is_empty() || headers.iter().all(String::is_empty) {
        return Err(ReportError::Csv {
            path: path.to_path_buf(),
            reason: "empty file or header row".into(),
        });
    }
    Ok((rdr, headers))
}

impl Table {
    /// Reads a CSV file with a header row; every cell must be a number (`NaN`, empty -> NaN),
    /// but in the [`TEXT_COLUMNS`], which are left out.
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        Self::read_bounded(path, usize::MAX)
    }

    /// [`Table::read`] keeping at most about `max_rows` rows of a long file: with `n` data rows
    /// (counted first), every `ceil(n / max_rows)`-th block of consecutive rows with the same
    /// first cell (a time `t`: one row of `timeseries.csv`, one time's cells of `fields.csv`),
    /// starting with the first. A file of at most `max_rows` rows is read whole. (A plain
    /// decimation: a one-sample spike between kept rows is not drawn.)
    pub fn read_bounded(path: &Path, max_rows: usize) -> Result<Self, ReportError> {
        let stride = match count_rows(path) {
            Some(n) if n > max_rows => n.div_ceil(max_rows.max(1)),
            _ => 1,
        };
        let (mut rdr, headers) = open_csv(path)?;
        let csv_err = |e: csv::Error| ReportError::Csv {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
        let text: Vec<bool> = headers
            .iter()
            .map(|h| TEXT_COLUMNS.contains(&h.as_str()))
            .collect();
        let mut rows = 0;
        // the block (first cell) of the row, its index, and whether it is kept
        let mut block: Option<(String, usize, bool)> = None;
        for (i, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(csv_err)?;
            if stride > 1 {
                let first = rec.get(0).unwrap_or("");
                let b = match block.take() {
                    Some((cell, k, keep)) if cell == first => (cell, k, keep),
                    Some((_, k, _)) => (first.to_string(), k + 1, (k + 1).is_multiple_of(stride)),
                    None => (first.to_string(), 0, true),
                };
                let keep = b.2;
                block = Some(b);
                if !keep {
                    continue;
                }
            }
            for (j, cell) in rec.iter().enumerate() {
                if text[j] {
                    continue;
                }
                let v = if cell.is_empty() {
                    f64::NAN
                } else {
                    cell.parse::<f64>().map_err(|_| ReportError::Csv {
                        path: path.to_path_buf(),
                        reason: format!(
                            "row {} column `{}`: `{}` is not a number",
                            i + 2,
                            headers[j],
                            cell
                        ),
                    })?
                };
                cols[j].push(v);
            }
            rows += 1;
        }
        let columns = headers
            .iter()
            .cloned()
            .zip(cols)
            .zip(&text)
            .filter(|(_, t)| !**t)
            .map(|(c, _)| c)
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            headers,
            columns,
            rows,
        })
    }

    /// An optional column.
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.columns.get(name).map(Vec::as_slice)
    }

    /// A required column, or an error naming the file and the column.
    pub fn require(&self, name: &str) -> Result<&[f64], ReportError> {
        self.col(name).ok_or_else(|| ReportError::MissingColumn {
            path: self.path.clone(),
            column: name.to_string(),
        })
    }

    /// The columns whose header starts with `prefix`, in file order, each with the rest of its
    /// header (`zeta_` gives `("1", zeta_1)`, ...; `llr_` gives `("mode1", llr_mode1)`, ...).
    pub fn prefixed(&self, prefix: &str) -> Vec<(&str, &[f64])> {
        self.headers
            .iter()
            .filter_map(|h| {
                let rest = h.strip_prefix(prefix)?;
                Some((rest, self.columns.get(h)?.as_slice()))
            })
            .collect()
    }
}

/// A space-time field sampled on a regular (t, x) grid.
#[derive(Debug, Clone)]
pub struct Field {
    /// Sorted distinct sample times \[s\].
    pub t: Vec<f64>,
    /// Sorted distinct positions \[m\].
    pub x: Vec<f64>,
    /// Values, `values[i_t * x.len() + i_x]`; NaN where the file had no sample.
    pub values: Vec<f64>,
}

impl Field {
    /// Builds the field of column `name` from a long-format table with `t` and `x` columns.
    pub fn from_long(table: &Table, name: &str) -> Result<Self, ReportError> {
        let t = table.require("t")?;
        let x = table.require("x")?;
        let v = table.require(name)?;
        let ts = distinct_sorted(t);
        let xs = distinct_sorted(x);
        if ts.is_empty() || xs.is_empty() {
            return Err(ReportError::Csv {
                path: table.path.clone(),
                reason: "no finite (t, x) samples".into(),
            });
        }
        let mut values = vec![f64::NAN; ts.len() * xs.len()];
        for k in 0..table.rows {
            let (Some(i), Some(j)) = (index_of(&ts, t[k]), index_of(&xs, x[k])) else {
                continue;
            };
            values[i * xs.len() + j] = v[k];
        }
        Ok(Self {
            t: ts,
            x: xs,
            values,
        })
    }

    /// Nearest-sample value at (t, x).
    pub fn at(&self, t: f64, x: f64) -> f64 {
        let i = nearest(&self.t, t);
        let j = nearest(&self.x, x);
        self.values[i * self.x.len() + j]
    }

    /// The time series at the largest x.
    pub fn last_x_series(&self) -> Vec<(f64, f64)> {
        let j = self.x.len() - 1;
        self.t
            .iter()
            .enumerate()
            .map(|(i, &t)| (t, self.values[i * self.x.len() + j]))
            .collect()
    }

    /// Finite (min, max) of the values, if any.
    pub fn range(&self) -> Option<(f64, f64)> {
        finite_range(self.values.iter().copied())
    }
}

fn distinct_sorted(v: &[f64]) -> Vec<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    let span = s.last().copied().unwrap_or(0.0) - s.first().copied().unwrap_or(0.0);
    let tol = 1e-9 * span.abs().max(1.0);
    s.dedup_by(|a, b| (*a - *b).abs() <= tol);
    s
}

fn index_of(sorted: &[f64], v: f64) -> Option<usize> {
    if !v.is_finite() {
        return None;
    }
    Some(nearest(sorted, v))
}

/// Index of the element of `sorted` nearest to `v` (sorted non-empty).
pub fn nearest(sorted: &[f64], v: f64) -> usize {
    let p = sorted.partition_point(|&s| s < v);
    if p == 0 {
        0
    } else if p >= sorted.len() {
        sorted.len() - 1
    } else if (v - sorted[p - 1]) <= (sorted[p] - v) {
        p - 1
    } else {
        p
    }
}

/// Finite (min, max) of an iterator, if any.
pub fn finite_range(it: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    it.filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Times `t[i]` where `col[i]` differs from `col[i-1]` (mode changes, switches).
pub fn change_times(t: &[f64], col: &[f64]) -> Vec<f64> {
    (1..t.len().min(col.len()))
        .filter(|&i| {
            col[i].is_finite() && col[i - 1].is_finite() && (col[i] - col[i - 1]).abs() > 1e-9
        })
        .map(|i| t[i])
        .collect()
}

/// A CSV file read as text cells, columns by header name.
#[derive(Debug, Clone, Default)]
pub struct TextTable {
    /// The file it came from.
    pub path: PathBuf,
    /// Header names.
    pub headers: Vec<String>,
    /// Rows of cells (trimmed).
    pub rows: Vec<Vec<String>>,
}

impl TextTable {
    /// Reads a CSV file with a header row; rows may not be ragged.
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        let (mut rdr, headers) = open_csv(path)?;
        let csv_err = |e: csv::Error| ReportError::Csv {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let mut rows = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(csv_err)?;
            rows.push(rec.iter().map(str::to_string).collect());
        }
        Ok(Self {
            path: path.to_path_buf(),
            headers,
            rows,
        })
    }

    /// Index of column `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }

    /// Column `name` as optional numbers (empty, `NaN`, `null` -> None); a cell that is not a
    /// number is an error naming the file, row and column.
    pub fn numbers(&self, name: &str) -> Result<Option<Vec<Option<f64>>>, ReportError> {
        let Some(j) = self.index(name) else {
            return Ok(None);
        };
        let mut out = Vec::with_capacity(self.rows.len());
        for (i, r) in self.rows.iter().enumerate() {
            let cell = r.get(j).map(String::as_str).unwrap_or("");
            let v = if cell.is_empty() || cell.eq_ignore_ascii_case("null") {
                None
            } else {
                let x = cell.parse::<f64>().map_err(|_| ReportError::Csv {
                    path: self.path.clone(),
                    reason: format!("row {} column `{name}`: `{cell}` is not a number", i + 2),
                })?;
                x.is_finite().then_some(x)
            };
            out.push(v);
        }
        Ok(Some(out))
    }

    /// Column `name` as strings.
    pub fn strings(&self, name: &str) -> Option<Vec<String>> {
        let j = self.index(name)?;
        Some(
            self.rows
                .iter()
                .map(|r| r.get(j).cloned().unwrap_or_default())
                .collect(),
        )
    }
}

#[cfg(test)]
mod text_column_tests {
    use super::*;

    #[test]
    fn a_timeseries_whose_best_detector_is_previous_is_read() {
        let p = std::env::temp_dir().join(format!("rampguard-data-{}.csv", std::process::id()));
        std::fs::write(
            &p,
            "t,r,best_detector,alarm\n0,0.5,2,0\n1,0.25,previous,1\n",
        )
        .unwrap();
        let t = Table::read(&p).unwrap();
        let _ = std::fs::remove_file(&p);
        assert_eq!(t.rows, 2);
        assert_eq!(t.col("r"), Some(&[0.5, 0.25][..]));
        assert_eq!(t.col("alarm"), Some(&[0.0, 1.0][..]));
        assert!(t.col("best_detector").is_none());
        // a text cell in a numeric column is still refused, naming row and column
        std::fs::write(&p, "t,r\n0,previous\n").unwrap();
        let e = Table::read(&p).unwrap_err().to_string();
        let _ = std::fs::remove_file(&p);
        assert!(e.contains("row 2 column `r`"), "{e}");
    }

    #[test]
    fn a_long_file_is_read_by_whole_time_blocks_within_the_bound() {
        let p = std::env::temp_dir().join(format!("rampguard-long-{}.csv", std::process::id()));
        let mut text = String::from("t,x,rho\n");
        for t in 0..100 {
            for x in 0..3 {
                text.push_str(&format!("{t},{x},{}\n", t * 10 + x));
            }
        }
        std::fs::write(&p, &text).unwrap();
        let whole = Table::read(&p).unwrap();
        let cut = Table::read_bounded(&p, 30).unwrap();
        let _ = std::fs::remove_file(&p);
        assert_eq!(whole.rows, 300);
        // 300 rows, at most 30: every 10th time, all three cells of each
        assert_eq!(cut.rows, 30);
        let t = cut.col("t").unwrap();
        assert_eq!(&t[..6], &[0.0, 0.0, 0.0, 10.0, 10.0, 10.0]);
        assert_eq!(cut.col("rho").unwrap()[4].to_bits(), 101f64.to_bits());
        assert!(Table::read_bounded(&p.with_extension("none"), 30).is_err());
    }
}
