//! `[demand]`: the traffic that arrives, over the day.
//!
//! - `mainline`: the mainline demand `D(t)` [veh/h] as points `[t_s, veh_h]`, linear between
//!   points and held before the first and after the last. Where given it replaces the mode's
//!   constant set point `q*` as the base of the mainline flow:
//!   `q_s(t) = D(t)/3600 (1 + offset + a sin(2 pi t/P + phi))` with `uncertainty.mainline`'s
//!   perturbation on top, `q_s = D(t)/3600` with that source off.
//! - `ramp`: the on-ramp's arrival rate `A(t)` [veh/h], same form; the arrivals feed the ramp
//!   queue (read by a meter that has one; the paper's meter has none, see
//!   `docs/DEVIATIONS.md`).
//! - `file`: a CSV profile `t_s,mainline_veh_h[,ramp_veh_h]` (a header line, then one row per
//!   point), read when the scenario is loaded (relative to the scenario file's directory, else
//!   the working directory) into `mainline` and `ramp`; a bad file is refused naming its line
//!   and column.
//!
//! The profile is the road's truth: the operator's side sees the demand only as the measured
//! `q_s` it is fed each step, never the profile ([`mod@crate::knowledge`]).

use std::path::Path;

use rampguard_model::field::{FieldError, num};
use serde::{Deserialize, Serialize};

/// Most points of one profile (a day at 1 s is 86 401).
pub const MAX_POINTS: usize = 200_000;

/// Largest demand of a point [veh/h]: four lanes at a generous 2 500 veh/h each.
pub const MAX_VEH_H: f64 = 10_000.0;

/// Largest profile file read \[bytes\].
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// `[demand]`: the mainline demand and the ramp's arrivals over time.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemandSettings {
    /// Mainline demand points `[t_s, veh_h]`, times strictly increasing from >= 0.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mainline: Vec<[f64; 2]>,
    /// Ramp arrival points `[t_s, veh_h]` (empty: no ramp arrivals).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ramp: Vec<[f64; 2]>,
    /// A CSV profile to read into `mainline` and `ramp` when the scenario is loaded (then
    /// cleared, so a resolved scenario holds its points).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
}

impl DemandSettings {
    /// Rules, named `{prefix}.mainline[i]`, ...: `mainline` given (1 to [`MAX_POINTS`] points),
    /// times finite, `>= 0` and strictly increasing, values finite in `[0, MAX_VEH_H]`; `file`
    /// already read (it is cleared on loading).
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut errors = Vec::new();
        let p = |k: &str| rampguard_model::field::join(prefix, k);
        if let Some(f) = &self.file {
            errors.push(FieldError::new(
                p("file"),
                format!("{f:?}"),
                "was not read: a profile file is read when the scenario is loaded from a file \
                 or a preset (Scenario::load); give the points in `mainline` instead",
            ));
        }
        if self.mainline.is_empty() {
            errors.push(FieldError::new(
                p("mainline"),
                "[]",
                "must hold at least one point [t_s, veh_h] when [demand] is given",
            ));
        }
        points_errors(&p("mainline"), &self.mainline, &mut errors);
        points_errors(&p("ramp"), &self.ramp, &mut errors);
        errors
    }

    /// The mainline profile (validated settings).
    pub fn mainline_profile(&self) -> Profile {
        Profile::new(&self.mainline)
    }

    /// The ramp profile, `None` without ramp points.
    pub fn ramp_profile(&self) -> Option<Profile> {
        (!self.ramp.is_empty()).then(|| Profile::new(&self.ramp))
    }

    /// The largest mainline demand of the profile [veh/h] (0 when empty).
    pub fn mainline_peak(&self) -> f64 {
        self.mainline.iter().map(|p| p[1]).fold(0.0, f64::max)
    }

    /// Reads `file` (relative to `base`) into `mainline` and `ramp` and clears it; no file:
    /// nothing. The file's errors name `demand.file`, its line and column.
    pub fn read_file(&mut self, base: &Path) -> Result<(), FieldError> {
        let Some(name) = self.file.clone() else {
            return Ok(());
        };
        let bad = |rule: String| FieldError::new("demand.file", format!("{name:?}"), rule);
        if !self.mainline.is_empty() || !self.ramp.is_empty() {
            return Err(bad(
                "must not be given together with demand.mainline or demand.ramp points".into(),
            ));
        }
        let path = base.join(&name);
        let meta = std::fs::metadata(&path)
            .map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?;
        if meta.len() > MAX_FILE_BYTES {
            return Err(bad(format!(
                "is {} bytes, more than the {MAX_FILE_BYTES} a profile may have",
                meta.len()
            )));
        }
        let text = std::fs::read_to_string(&path)
            .map_err(|e| bad(format!("cannot read {}: {e}", path.display())))?;
        let (mainline, ramp) = parse_csv(&text).map_err(|e| bad(e.to_string()))?;
        self.mainline = mainline;
        self.ramp = ramp;
        self.file = None;
        Ok(())
    }
}

fn points_errors(path: &str, points: &[[f64; 2]], errors: &mut Vec<FieldError>) {
    if points.len() > MAX_POINTS {
        errors.push(FieldError::new(
            path,
            format!("{} points", points.len()),
            format!("must hold at most {MAX_POINTS} points"),
        ));
        return;
    }
    let mut last: Option<f64> = None;
    for (i, &[t, q]) in points.iter().enumerate() {
        let at = format!("{path}[{i}]");
        if !(t.is_finite() && t >= 0.0) {
            errors.push(FieldError::new(
                &at,
                num(t),
                "time must be finite and >= 0 [s]",
            ));
        } else if let Some(prev) = last
            && t <= prev
        {
            errors.push(FieldError::new(
                &at,
                num(t),
                format!("time must be > the previous point's {} s", num(prev)),
            ));
        }
        if t.is_finite() {
            last = Some(t);
        }
        if !(q.is_finite() && (0.0..=MAX_VEH_H).contains(&q)) {
            errors.push(FieldError::new(
                &at,
                num(q),
                format!("demand must be finite in [0, {MAX_VEH_H}] veh/h"),
            ));
        }
        if errors.len() > 20 {
            return;
        }
    }
}

/// Profile points `[t_s, veh_h]`.
pub type Points = Vec<[f64; 2]>;

/// A problem of a profile file, at a line (1-based) and column (1-based, comma-separated).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}, column {column}: {reason}")]
pub struct CsvError {
    /// Line (1-based).
    pub line: usize,
    /// Column (1-based).
    pub column: usize,
    /// What is wrong.
    pub reason: String,
}

/// Parses `t_s,mainline_veh_h[,ramp_veh_h]`: a header line naming the columns (`t_s`,
/// `mainline_veh_h`, optionally `ramp_veh_h`), then rows with as many numbers; blank lines and
/// lines starting with `#` are skipped. Times strictly increasing from >= 0, demands finite in
/// `[0, MAX_VEH_H]`, at most [`MAX_POINTS`] rows.
pub fn parse_csv(text: &str) -> Result<(Points, Points), CsvError> {
    let err = |line: usize, column: usize, reason: String| CsvError {
        line,
        column,
        reason,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = rows.next() else {
        return Err(err(
            1,
            1,
            "empty file: expected the header t_s,mainline_veh_h[,ramp_veh_h]".into(),
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let expected = ["t_s", "mainline_veh_h", "ramp_veh_h"];
    if names.len() < 2 || names.len() > 3 {
        return Err(err(
            hline,
            1,
            format!(
                "header has {} columns, expected t_s,mainline_veh_h[,ramp_veh_h]",
                names.len()
            ),
        ));
    }
    for (c, (got, want)) in names.iter().zip(expected).enumerate() {
        if *got != want {
            return Err(err(
                hline,
                c + 1,
                format!("header `{got}`, expected `{want}`"),
            ));
        }
    }
    let width = names.len();
    let (mut mainline, mut ramp) = (Vec::new(), Vec::new());
    let mut last_t: Option<f64> = None;
    for (line, row) in rows {
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        if cells.len() != width {
            return Err(err(
                line,
                cells.len().min(width) + 1,
                format!("{} values, expected {width}", cells.len()),
            ));
        }
        let mut v = [0.0; 3];
        for (c, cell) in cells.iter().enumerate() {
            let x: f64 = cell
                .parse()
                .map_err(|_| err(line, c + 1, format!("`{cell}` is not a number")))?;
            if !x.is_finite() {
                return Err(err(line, c + 1, format!("`{cell}` is not finite")));
            }
            v[c] = x;
        }
        if v[0] < 0.0 {
            return Err(err(line, 1, format!("time {} s must be >= 0", num(v[0]))));
        }
        if let Some(prev) = last_t
            && v[0] <= prev
        {
            return Err(err(
                line,
                1,
                format!(
                    "time {} s must be > the previous row's {} s",
                    num(v[0]),
                    num(prev)
                ),
            ));
        }
        for (c, &q) in v.iter().enumerate().take(width).skip(1) {
            if !(0.0..=MAX_VEH_H).contains(&q) {
                return Err(err(
                    line,
                    c + 1,
                    format!("demand {} veh/h must be in [0, {MAX_VEH_H}]", num(q)),
                ));
            }
        }
        if mainline.len() == MAX_POINTS {
            return Err(err(line, 1, format!("more than {MAX_POINTS} rows")));
        }
        last_t = Some(v[0]);
        mainline.push([v[0], v[1]]);
        if width == 3 {
            ramp.push([v[0], v[2]]);
        }
    }
    if mainline.is_empty() {
        return Err(err(hline + 1, 1, "no data rows after the header".into()));
    }
    Ok((mainline, ramp))
}

/// A piecewise-linear profile: `f(t)` linear between points, held before the first and after
/// the last; evaluated in veh/s.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    t: Vec<f64>,
    /// values [veh/s]
    q: Vec<f64>,
}

impl Profile {
    /// The profile of validated points `[t_s, veh_h]` (at least one).
    pub fn new(points: &[[f64; 2]]) -> Self {
        Self {
            t: points.iter().map(|p| p[0]).collect(),
            q: points.iter().map(|p| p[1] / 3600.0).collect(),
        }
    }

    /// `f(t)` [veh/s]: `q_i + (q_{i+1} - q_i) (t - t_i)/(t_{i+1} - t_i)` on `[t_i, t_{i+1}]`.
    pub fn at(&self, t: f64) -> f64 {
        let n = self.t.len();
        if n == 0 {
            return 0.0;
        }
        // first index with t_j > t
        let j = self.t.partition_point(|&tj| tj <= t);
        if j == 0 {
            return self.q[0];
        }
        if j == n {
            return self.q[n - 1];
        }
        let (t0, t1, q0, q1) = (self.t[j - 1], self.t[j], self.q[j - 1], self.q[j]);
        q0 + (q1 - q0) * (t - t0) / (t1 - t0)
    }

    /// `integral_a^b f(t) dt` \[veh\] (exact for the piecewise-linear profile; `a <= b`).
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        // the integrand is linear between the breakpoints inside [a, b]: trapezoids are exact
        let mut knots = vec![a];
        knots.extend(self.t.iter().copied().filter(|&t| t > a && t < b));
        knots.push(b);
        knots
            .windows(2)
            .map(|w| 0.5 * (self.at(w[0]) + self.at(w[1])) * (w[1] - w[0]))
            .sum()
    }
}

#[cfg(test)]
// held and interpolated values at the knots are exact by construction
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn profile_interpolates_and_holds() {
        let p = Profile::new(&[[100.0, 360.0], [200.0, 720.0]]);
        assert_eq!(p.at(0.0), 0.1);
        assert_eq!(p.at(100.0), 0.1);
        assert!((p.at(150.0) - 0.15).abs() < 1e-15);
        assert_eq!(p.at(200.0), 0.2);
        assert_eq!(p.at(1e6), 0.2);
        // hand-computed: 0.1 * 100 + (0.1 + 0.2)/2 * 100 + 0.2 * 50 = 10 + 15 + 10
        assert!((p.integral(0.0, 250.0) - 35.0).abs() < 1e-12);
    }

    #[test]
    fn csv_reads_two_and_three_columns() {
        let (m, r) = parse_csv("# a day\nt_s,mainline_veh_h\n0,300\n\n3600,1800\n").unwrap();
        assert_eq!(m, vec![[0.0, 300.0], [3600.0, 1800.0]]);
        assert!(r.is_empty());
        let (m, r) = parse_csv("t_s,mainline_veh_h,ramp_veh_h\n0,300,50\n10,400,60\n").unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(r, vec![[0.0, 50.0], [10.0, 60.0]]);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let e = parse_csv("t_s,mainline_veh_h\n0,300\n10,abc\n").unwrap_err();
        assert_eq!((e.line, e.column), (3, 2));
        let e = parse_csv("t_s,mainline_veh_h\n0,300\n0,400\n").unwrap_err();
        assert_eq!((e.line, e.column), (3, 1));
        let e = parse_csv("t_s,mainline_veh_h\n0,-5\n").unwrap_err();
        assert_eq!((e.line, e.column), (2, 2));
        let e = parse_csv("t_s,mainline_veh_h\n0,300,7\n").unwrap_err();
        assert_eq!(e.line, 2);
        let e = parse_csv("time,mainline_veh_h\n0,300\n").unwrap_err();
        assert_eq!((e.line, e.column), (1, 1));
        assert!(e.to_string().contains("expected `t_s`"), "{e}");
        let e = parse_csv("t_s,mainline_veh_h\n").unwrap_err();
        assert!(e.reason.contains("no data rows"), "{e}");
        let e = parse_csv("t_s,mainline_veh_h\n0,inf\n").unwrap_err();
        assert_eq!((e.line, e.column), (2, 2));
    }

    #[test]
    fn validate_names_the_point() {
        let d = DemandSettings {
            mainline: vec![[0.0, 100.0], [0.0, 200.0], [5.0, f64::NAN]],
            ramp: vec![[-1.0, 10.0]],
            file: None,
        };
        let e = d.validate("demand");
        let paths: Vec<_> = e.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(
            paths,
            ["demand.mainline[1]", "demand.mainline[2]", "demand.ramp[0]"]
        );
        assert!(
            DemandSettings::default().validate("demand")[0]
                .rule
                .contains("at least one")
        );
    }
}
