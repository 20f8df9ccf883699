//! `--set path=value` overrides, applied to the TOML tree before it is deserialized.
//!
//! - The path is dot-separated keys, each optionally followed by 0-based indices:
//!   `modes[1].v_f`, `schedule.changes[0].t`, `control.gains[2]`. Keys are bare (no quoting, no
//!   dots inside a key).
//! - The value is parsed as a TOML value (`30`, `2.5e-3`, `true`, `"x"`, `[1, 2]`,
//!   `{ t = 1.0, mode = 2 }`, `nan`, `inf`); text that is not a TOML value is taken as a bare
//!   string (`attack.kind=none`). Surrounding whitespace is trimmed.
//! - Missing intermediate tables are created (`attack.onset_s=250` works without `[attack]`).
//!   Arrays are never created or grown: an index must address an existing element; except the
//!   lists whose entries are all optional ([`PADDED_ARRAYS`]: `plant.modes`, `plant.sensors`),
//!   which are created and padded with empty entries up to the index, so
//!   `plant.modes[2].v_f=29` works without `[plant]` (the scenario then checks the list's
//!   length against the modes).
//! - Unknown keys are accepted here and rejected when the tree is deserialized
//!   (`deny_unknown_fields`); [`crate::Scenario::load_with_overrides`] then names the path.

use toml::Value;

use super::ScenarioError;

/// The lists of tables whose entries are all optional: an index past their end pads them with
/// empty tables (created when missing).
pub const PADDED_ARRAYS: [&str; 2] = ["plant.modes", "plant.sensors"];

/// Largest index a padded list may be grown to (a scenario has at most this many modes or
/// sensors in any useful study; the bound keeps a typo from allocating).
const MAX_PADDED_INDEX: usize = 1024;

/// One step of an override path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PathSegment {
    /// A table key.
    Key(String),
    /// A 0-based array index.
    Index(usize),
}

/// Splits `path=value` and applies it to `root` (a table). Returns the path part.
pub fn apply_override(root: &mut Value, assignment: &str) -> Result<String, ScenarioError> {
    let (path, text) = assignment
        .split_once('=')
        .ok_or_else(|| ScenarioError::Override {
            assignment: assignment.to_string(),
            path: assignment.trim().to_string(),
            message: format!(
                "expected path=value, e.g. modes[1].v_f=30 (no `=` in `{}`)",
                assignment.trim()
            ),
        })?;
    let path = path.trim();
    let fail = |message: String| ScenarioError::Override {
        assignment: assignment.to_string(),
        path: path.to_string(),
        message,
    };
    let segments = parse_path(path).map_err(fail)?;
    set_path(root, &segments, parse_value(text)).map_err(fail)?;
    Ok(path.to_string())
}

/// Parses `modes[1].v_f` into `[Key("modes"), Index(1), Key("v_f")]`.
pub fn parse_path(path: &str) -> Result<Vec<PathSegment>, String> {
    if path.is_empty() {
        return Err("empty path".into());
    }
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        let key_ok = !key.is_empty()
            && key
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-');
        if !key_ok {
            return Err(format!(
                "`{path}`: bad key `{key}` (keys are bare: letters, digits, `_`, `-`)"
            ));
        }
        out.push(PathSegment::Key(key.to_string()));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .filter(|_| rest.starts_with('['))
                .ok_or_else(|| format!("`{path}`: malformed index in `{part}`"))?;
            let idx = rest[1..close].parse::<usize>().map_err(|_| {
                format!("`{path}`: index `{}` is not a number >= 0", &rest[1..close])
            })?;
            out.push(PathSegment::Index(idx));
            rest = &rest[close + 1..];
        }
    }
    Ok(out)
}

/// Parses the right-hand side: a TOML value if it is one, else a bare string.
pub fn parse_value(text: &str) -> Value {
    let text = text.trim();
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) if t.len() == 1 => t.remove("v").unwrap_or_else(|| Value::String(text.into())),
        _ => Value::String(text.to_string()),
    }
}

fn describe(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

fn show(segments: &[PathSegment]) -> String {
    let mut s = String::new();
    for seg in segments {
        match seg {
            PathSegment::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            PathSegment::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Sets `value` at `segments` below `root`, creating missing tables.
pub fn set_path(root: &mut Value, segments: &[PathSegment], value: Value) -> Result<(), String> {
    let mut cur = root;
    for (depth, seg) in segments.iter().enumerate() {
        let here = show(&segments[..depth]);
        let last = depth + 1 == segments.len();
        match seg {
            PathSegment::Key(k) => {
                let Value::Table(table) = cur else {
                    return Err(format!(
                        "`{here}` is {}, not a table: cannot set `{}`",
                        describe(cur),
                        show(segments)
                    ));
                };
                if last {
                    table.insert(k.clone(), value);
                    return Ok(());
                }
                let padded = PADDED_ARRAYS.contains(&show(&segments[..=depth]).as_str());
                if !table.contains_key(k) && padded {
                    table.insert(k.clone(), Value::Array(Vec::new()));
                }
                if !table.contains_key(k) {
                    if matches!(segments[depth + 1], PathSegment::Index(_)) {
                        return Err(format!(
                            "`{}` does not exist: cannot index it (arrays are not created)",
                            show(&segments[..=depth])
                        ));
                    }
                    table.insert(k.clone(), Value::Table(toml::Table::new()));
                }
                cur = table.get_mut(k).expect("just checked or inserted");
                if padded
                    && let (Value::Array(arr), Some(PathSegment::Index(i))) =
                        (&mut *cur, segments.get(depth + 1))
                    && *i >= arr.len()
                {
                    if *i > MAX_PADDED_INDEX {
                        return Err(format!(
                            "index {i} of `{}` is beyond {MAX_PADDED_INDEX}",
                            show(&segments[..=depth])
                        ));
                    }
                    arr.resize(*i + 1, Value::Table(toml::Table::new()));
                }
            }
            PathSegment::Index(i) => {
                let Value::Array(arr) = cur else {
                    return Err(format!(
                        "`{here}` is {}, not an array: cannot index it",
                        describe(cur)
                    ));
                };
                let len = arr.len();
                let Some(slot) = arr.get_mut(*i) else {
                    return Err(format!(
                        "index {i} is out of range in `{}`: `{here}` has {len} element{}",
                        show(&segments[..=depth]),
                        if len == 1 { "" } else { "s" }
                    ));
                };
                if last {
                    *slot = value;
                    return Ok(());
                }
                cur = slot;
            }
        }
    }
    Err("empty path".into())
}
