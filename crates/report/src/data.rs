//! Reading a run directory: `summary.json`, `timeseries.csv`, `fields.csv`.
//!
//! Everything here is tolerant: every summary field except `scenario` is optional, and CSV
//! columns are looked up by header name, so runs written by older versions still render.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::ReportError;

/// The parsed `summary.json`, kept as JSON so that unknown or missing fields never fail.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Scenario name (the only required field).
    pub scenario: String,
    /// The whole document.
    pub raw: Value,
}

impl Summary {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        let text = read_text(path)?;
        let raw: Value = serde_json::from_str(&text).map_err(|e| ReportError::Json {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let scenario = raw
            .get("scenario")
            .and_then(Value::as_str)
            .ok_or_else(|| ReportError::Json {
                path: path.to_path_buf(),
                reason: "missing string field `scenario`".into(),
            })?
            .to_string();
        Ok(Self { scenario, raw })
    }

    /// The value at a `/`-separated JSON pointer (e.g. `"/attack/effective_s"`).
    pub fn get(&self, pointer: &str) -> Option<&Value> {
        self.raw.pointer(pointer).filter(|v| !v.is_null())
    }

    /// A finite number at `pointer`.
    pub fn num(&self, pointer: &str) -> Option<f64> {
        self.get(pointer)
            .and_then(Value::as_f64)
            .filter(|v| v.is_finite())
    }

    /// Attack effective time [s], if the run has one.
    pub fn effective_s(&self) -> Option<f64> {
        self.num("/attack/effective_s")
    }

    /// Detection threshold J, if the run had detectors.
    pub fn threshold(&self) -> Option<f64> {
        self.num("/detection/threshold")
    }

    /// Segment length [m]: `segment.length` if present, else 1000 m.
    pub fn segment_length(&self) -> f64 {
        self.num("/segment/length")
            .filter(|l| *l > 0.0)
            .unwrap_or(1000.0)
    }

    /// `v_star` [m/s] of the mode whose `id` equals `mode_id`.
    pub fn v_star_of(&self, mode_id: f64) -> Option<f64> {
        self.get("/modes")?
            .as_array()?
            .iter()
            .find(|m| {
                m.get("id")
                    .and_then(Value::as_f64)
                    .is_some_and(|id| (id - mode_id).abs() < 1e-9)
            })
            .and_then(|m| m.get("v_star"))
            .and_then(Value::as_f64)
            .filter(|v| v.is_finite() && *v > 0.0)
    }

    /// `warnings` as strings.
    pub fn warnings(&self) -> Vec<String> {
        self.get("/warnings")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .map(|w| match w {
                        Value::String(s) => s.clone(),
                        other => other.to_string(),
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Supervisor switch times from `supervisor_switches[].t`.
    pub fn switch_times(&self) -> Vec<f64> {
        self.get("/supervisor_switches")
            .and_then(Value::as_array)
            .map(|a| {
                a.iter()
                    .filter_map(|s| s.get("t").and_then(Value::as_f64))
                    .collect()
            })
            .unwrap_or_default()
    }
}

fn read_text(path: &Path) -> Result<String, ReportError> {
    std::fs::read_to_string(path).map_err(|e| ReportError::Read {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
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
    /// Reads a CSV file with a header row; every cell must be a number (`NaN`, empty -> NaN).
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        let (mut rdr, headers) = open_csv(path)?;
        let csv_err = |e: csv::Error| ReportError::Csv {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
        let mut rows = 0;
        for (i, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(csv_err)?;
            for (j, cell) in rec.iter().enumerate() {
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
        let columns = headers.iter().cloned().zip(cols).collect();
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

    /// The `zeta_1..zeta_m` columns in order of j.
    pub fn zetas(&self) -> Vec<(usize, &[f64])> {
        let mut z: Vec<(usize, &[f64])> = self
            .headers
            .iter()
            .filter_map(|h| {
                let j = h.strip_prefix("zeta_")?.parse::<usize>().ok()?;
                Some((j, self.columns[h].as_slice()))
            })
            .collect();
        z.sort_by_key(|(j, _)| *j);
        z
    }
}

/// A space-time field sampled on a regular (t, x) grid.
#[derive(Debug, Clone)]
pub struct Field {
    /// Sorted distinct sample times [s].
    pub t: Vec<f64>,
    /// Sorted distinct positions [m].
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

/// A JSON value read from `file` at `field` (e.g. `groups[1].delay_s`), with typed optional
/// accessors: a missing or `null` field is `Ok(None)`, a field of the wrong type is an error
/// naming the file and the field.
#[derive(Debug, Clone)]
pub struct At<'a> {
    /// The file it came from.
    pub file: &'a Path,
    /// JSON path of this value (empty at the root).
    pub field: String,
    /// The value.
    pub v: &'a Value,
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

impl<'a> At<'a> {
    /// The root of a document.
    pub fn root(file: &'a Path, v: &'a Value) -> Self {
        Self {
            file,
            field: String::new(),
            v,
        }
    }

    fn child_name(&self, key: &str) -> String {
        if self.field.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.field)
        }
    }

    /// An error about this value.
    pub fn err(&self, reason: impl Into<String>) -> ReportError {
        ReportError::Field {
            path: self.file.to_path_buf(),
            field: if self.field.is_empty() {
                "(top level)".into()
            } else {
                self.field.clone()
            },
            reason: reason.into(),
        }
    }

    /// The child `key` of an object (None: missing or null; also None if this is not an object).
    pub fn get(&self, key: &str) -> Option<At<'a>> {
        let v = self.v.as_object()?.get(key)?;
        (!v.is_null()).then(|| At {
            file: self.file,
            field: self.child_name(key),
            v,
        })
    }

    /// This value as a number (null -> None; a non-finite or non-number value is an error).
    pub fn as_num(&self) -> Result<Option<f64>, ReportError> {
        match self.v {
            Value::Null => Ok(None),
            Value::Number(n) => match n.as_f64() {
                Some(x) if x.is_finite() => Ok(Some(x)),
                _ => Err(self.err(format!("`{n}` is not a finite number"))),
            },
            other => Err(self.err(format!("expected a number, found {}", kind(other)))),
        }
    }

    /// Optional number child.
    pub fn num(&self, key: &str) -> Result<Option<f64>, ReportError> {
        match self.get(key) {
            None => Ok(None),
            Some(c) => c.as_num(),
        }
    }

    /// Optional string child (numbers are accepted and printed).
    pub fn str(&self, key: &str) -> Result<Option<String>, ReportError> {
        match self.get(key) {
            None => Ok(None),
            Some(c) => match c.v {
                Value::String(s) => Ok(Some(s.clone())),
                Value::Number(n) => Ok(Some(n.to_string())),
                other => Err(c.err(format!("expected a string, found {}", kind(other)))),
            },
        }
    }

    /// Optional boolean child.
    pub fn bool(&self, key: &str) -> Result<Option<bool>, ReportError> {
        match self.get(key) {
            None => Ok(None),
            Some(c) => match c.v {
                Value::Bool(b) => Ok(Some(*b)),
                other => Err(c.err(format!("expected true or false, found {}", kind(other)))),
            },
        }
    }

    /// Optional object child.
    pub fn obj(&self, key: &str) -> Result<Option<At<'a>>, ReportError> {
        match self.get(key) {
            None => Ok(None),
            Some(c) if c.v.is_object() => Ok(Some(c)),
            Some(c) => Err(c.err(format!("expected an object, found {}", kind(c.v)))),
        }
    }

    /// Optional array child, as its elements (`field[i]`).
    pub fn arr(&self, key: &str) -> Result<Option<Vec<At<'a>>>, ReportError> {
        match self.get(key) {
            None => Ok(None),
            Some(c) => match c.v {
                Value::Array(a) => Ok(Some(
                    a.iter()
                        .enumerate()
                        .map(|(i, v)| At {
                            file: self.file,
                            field: format!("{}[{i}]", c.field),
                            v,
                        })
                        .collect(),
                )),
                other => Err(c.err(format!("expected an array, found {}", kind(other)))),
            },
        }
    }

    /// Requires this value to be an object.
    pub fn require_object(&self) -> Result<(), ReportError> {
        if self.v.is_object() {
            Ok(())
        } else {
            Err(self.err(format!("expected an object, found {}", kind(self.v))))
        }
    }
}

/// Reads and parses a JSON file (errors name the file).
pub fn read_json(path: &Path) -> Result<Value, ReportError> {
    let text = read_text(path)?;
    serde_json::from_str(&text).map_err(|e| ReportError::Json {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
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
