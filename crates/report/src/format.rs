//! Numbers, rates, distributions and units as the pages print them.

use std::collections::BTreeMap;

use rampguard_detect::Rate;
use rampguard_schema::Distribution;

/// What a page shows for a value that is absent (`None`, not measured): an em dash.
pub const DASH: &str = "\u{2014}";

/// Compact number formatting for labels and tables.
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        DASH.into()
    } else if v.abs() < f64::MIN_POSITIVE {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// [`fmt_num`] of a present value, [`DASH`] otherwise.
pub fn opt(v: Option<f64>) -> String {
    v.map(fmt_num).unwrap_or_else(|| DASH.into())
}

/// `yes` / `no`.
pub fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// A rate with its Wilson interval and counts: `0.9 [0.769, 0.96] (36/40)`; a rate of no
/// trials is a dash with its counts, `— (0/0)` (there is nothing to estimate).
pub fn rate(r: &Rate) -> String {
    if r.trials == 0 {
        return format!("{DASH} (0/0)");
    }
    format!(
        "{} [{}, {}] ({}/{})",
        fmt_num(r.value),
        fmt_num(r.lo),
        fmt_num(r.hi),
        r.count,
        r.trials
    )
}

/// [`rate`] of a present rate, [`DASH`] otherwise.
pub fn opt_rate(r: Option<&Rate>) -> String {
    r.map(rate).unwrap_or_else(|| DASH.into())
}

/// A distribution as its median and 10-90 % range: `120 [95, 150]`.
pub fn dist(d: &Distribution) -> String {
    format!(
        "{} [{}, {}]",
        fmt_num(d.p50),
        fmt_num(d.p10),
        fmt_num(d.p90)
    )
}

/// [`dist`] of a present distribution, [`DASH`] otherwise.
pub fn opt_dist(d: Option<&Distribution>) -> String {
    d.map(dist).unwrap_or_else(|| DASH.into())
}

/// `12` -> "₁₂".
pub fn subscript(n: usize) -> String {
    n.to_string()
        .chars()
        .map(|c| char::from_u32(0x2080 + c.to_digit(10).unwrap_or(0)).unwrap_or(c))
        .collect()
}

/// `label [unit]` with the unit of `path` in a `units` map (`summary.json`'s: path -> unit,
/// `[]` for every element of an array); the label alone when the map has no unit for it.
/// Dimensionless (`1`) prints as `[-]`.
pub fn with_unit(units: &BTreeMap<String, String>, path: &str, label: &str) -> String {
    match units.get(path).map(String::as_str) {
        None | Some("") => label.to_string(),
        Some("1") => format!("{label} [-]"),
        Some(u) => format!("{label} [{u}]"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_units_and_rates_print_compactly() {
        assert_eq!(fmt_num(0.9), "0.9");
        assert_eq!(fmt_num(3.1e-15), "3.100e-15");
        assert_eq!(fmt_num(f64::NAN), DASH);
        assert_eq!(opt(None), DASH);
        let units: BTreeMap<String, String> = [("a", "veh"), ("b", "1")]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        assert_eq!(with_unit(&units, "a", "inflow"), "inflow [veh]");
        assert_eq!(with_unit(&units, "b", "cfl"), "cfl [-]");
        assert_eq!(with_unit(&units, "c", "seed"), "seed");
        assert_eq!(rate(&Rate::wilson(9, 10)), "0.9 [0.5958, 0.9821] (9/10)");
        assert_eq!(rate(&Rate::wilson(0, 0)), "\u{2014} (0/0)");
        assert_eq!(subscript(12), "\u{2081}\u{2082}");
    }
}
