//! `--set path=value` overrides, applied to the TOML tree before it is deserialized.
//!
//! - The path is dot-separated keys, each optionally followed by 0-based indices:
//!   `modes[1].v_f`, `schedule.changes[0].t`, `control.gains[2]`, or by a selector
//!   `[key=value]` that picks the one element of an array of tables whose `key` is `value`:
//!   `modes[id=2].v_f` is the mode with id 2 (`modes[1]`: indices are 0-based, mode ids 1-based),
//!   `sensors[position_m=100].noise_level`. Keys are bare (no quoting, no dots inside a key).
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
    /// `[key=value]`: the one table of an array whose `key` equals `value` (an integer or float
    /// key compared as a number, a string key as text).
    Select {
        /// The key looked up in each element.
        key: String,
        /// The value it must have, as written.
        value: String,
    },
}

/// The note that a path into `modes[i]` gets in messages: `modes[i]` is the mode with id
/// `i + 1` (modes are listed sorted by id, ids exactly `1..=m`; indices are 0-based). `None`
/// for any other path.
pub fn mode_index_note(path: &str) -> Option<String> {
    let rest = path.strip_prefix("modes[")?;
    let i: usize = rest[..rest.find(']')?].parse().ok()?;
    Some(format!(
        "modes[{i}] is the mode with id {}: indices are 0-based, modes[id={}] selects by id",
        i + 1,
        i + 1
    ))
}

/// Splits `path=value` (at the first `=` outside brackets) and applies it to `root` (a table).
/// Returns the path part.
pub fn apply_override(root: &mut Value, assignment: &str) -> Result<String, ScenarioError> {
    // The first `=` outside a selector's brackets (`modes[id=2].v_f=30`).
    let mut depth = 0i32;
    let eq = assignment.char_indices().find_map(|(i, c)| {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            '=' if depth == 0 => return Some(i),
            _ => {}
        }
        None
    });
    let (path, text) = eq
        .map(|i| (&assignment[..i], &assignment[i + 1..]))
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
            let inner = &rest[1..close];
            if let Some((k, v)) = inner.split_once('=') {
                let (k, v) = (k.trim(), v.trim());
                let k_ok = !k.is_empty()
                    && k.chars()
                        .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-');
                if !k_ok || v.is_empty() {
                    return Err(format!(
                        "`{path}`: bad selector `[{inner}]` (expected `[key=value]`, e.g. `modes[id=2]`)"
                    ));
                }
                out.push(PathSegment::Select {
                    key: k.to_string(),
                    value: v.trim_matches('"').to_string(),
                });
            } else {
                let idx = inner.parse::<usize>().map_err(|_| {
                    format!(
                        "`{path}`: index `{inner}` is not a number >= 0 (or a selector such as `[id=2]`)"
                    )
                })?;
                out.push(PathSegment::Index(idx));
            }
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
            PathSegment::Select { key, value } => s.push_str(&format!("[{key}={value}]")),
        }
    }
    s
}

/// Whether `v` (an element's `key`) is the selector's `want`.
fn selects(v: Option<&Value>, want: &str) -> bool {
    match v {
        Some(Value::Integer(n)) => want.parse::<i64>().is_ok_and(|w| w == *n),
        Some(Value::Float(x)) => want
            .parse::<f64>()
            .is_ok_and(|w| (w - x).abs() <= 1e-12 * x.abs().max(1.0)),
        Some(Value::String(t)) => t == want,
        _ => false,
    }
}

/// The `key` values of the tables of `arr`, for messages (`1, 2, 3`).
fn key_values(arr: &[Value], key: &str) -> String {
    let v: Vec<String> = arr
        .iter()
        .filter_map(|e| e.as_table()?.get(key).map(|v| v.to_string()))
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

/// The value at `segments` below `root` (`None`: not set), with selectors resolved as
/// [`set_path`] resolves them (exactly one element must match).
pub fn get_path<'a>(root: &'a Value, segments: &[PathSegment]) -> Option<&'a Value> {
    segments.iter().try_fold(root, |cur, seg| match seg {
        PathSegment::Key(k) => cur.get(k.as_str()),
        PathSegment::Index(i) => cur.get(*i),
        PathSegment::Select { key, value } => {
            let mut hits = cur
                .as_array()?
                .iter()
                .filter(|e| selects(e.as_table().and_then(|t| t.get(key)), value));
            match (hits.next(), hits.next()) {
                (Some(one), None) => Some(one),
                _ => None,
            }
        }
    })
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
                let Some(next) = table.get_mut(k) else {
                    return Err(format!(
                        "`{}` could not be created",
                        show(&segments[..=depth])
                    ));
                };
                cur = next;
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
                // Indices are 0-based; an array of tables with ids says which id each index is.
                let ids = if arr
                    .iter()
                    .any(|e| e.as_table().is_some_and(|t| t.contains_key("id")))
                {
                    format!(
                        " (0-based; their ids: {}; `{here}[id=N]` selects by id)",
                        key_values(arr, "id")
                    )
                } else {
                    String::new()
                };
                let Some(slot) = arr.get_mut(*i) else {
                    return Err(format!(
                        "index {i} is out of range in `{}`: `{here}` has {len} element{}{ids}",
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
            PathSegment::Select { key, value: want } => {
                let Value::Array(arr) = cur else {
                    return Err(format!(
                        "`{here}` is {}, not an array: cannot select `[{key}={want}]` in it",
                        describe(cur)
                    ));
                };
                let hits: Vec<usize> = (0..arr.len())
                    .filter(|&k| selects(arr[k].as_table().and_then(|t| t.get(key)), want))
                    .collect();
                let k = match hits.as_slice() {
                    [k] => *k,
                    [] => {
                        return Err(format!(
                            "no element of `{here}` has {key} = {want} (its {key} values: {})",
                            key_values(arr, key)
                        ));
                    }
                    many => {
                        return Err(format!(
                            "{} elements of `{here}` have {key} = {want}: select by index",
                            many.len()
                        ));
                    }
                };
                if last {
                    arr[k] = value;
                    return Ok(());
                }
                cur = &mut arr[k];
            }
        }
    }
    Err("empty path".into())
}
