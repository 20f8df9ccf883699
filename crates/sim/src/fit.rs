//! `rampguard fit`: the fundamental diagram of one traffic mode from nominal loop-detector data.
//!
//! Input: CSV with the header `t,sensor,flow,speed` (an optional fifth column `occupancy` is
//! read and ignored), one row per sensor and interval: `t` the interval's end \[s\], `sensor` a
//! name, `flow` the interval's flow over all lanes \[veh/s\], `speed` its mean speed \[m/s\].
//! A row with `speed <= 0` or `flow <= 0` (no vehicle in the interval) carries no point of the
//! diagram: it is skipped and counted.
//!
//! Each kept row gives a point `(rho_i, v_i)`, `rho_i = flow_i / speed_i` \[veh/m\] (the
//! fundamental relation `q = rho v`). The power-law diagram
//! `V(rho) = v_f (1 - (rho/rho_m)^gamma)` is fitted by least squares on the speeds,
//! `min sum_i (v_i - V(rho_i))^2` over `(v_f, rho_m, gamma)`: for fixed `(rho_m, gamma)` the
//! optimal `v_f = sum v_i b_i / sum b_i^2` (`b_i = 1 - (rho_i/rho_m)^gamma`) is closed-form, so
//! the search is over `(ln rho_m, gamma)` on a grid zoomed in eight times around the best node
//! (bounded work: 8 x 41 x 41 evaluations of the `n` points), with `rho_m > max rho_i`.
//!
//! Confidence: the Gauss-Newton covariance `s^2 (J^T J)^-1` at the optimum, `s^2 = RSS/(n-3)`,
//! `J` the Jacobian of `V` in `(v_f, rho_m, gamma)`; intervals are `+- 1.96` standard errors (a
//! normal approximation). Data in free flow only (`rho_i << rho_m`) leaves `rho_m` and `gamma`
//! weakly identified: their intervals say so.

use serde::Serialize;

/// One point of the diagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Density `flow/speed` \[veh/m\].
    pub rho: f64,
    /// Speed \[m/s\].
    pub v: f64,
}

/// Why a CSV cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// The file breaks its format (the line, the column, the reason).
    #[error("line {line}: {field}: {reason}")]
    Format {
        /// 1-based line.
        line: usize,
        /// The column (or `header`).
        field: String,
        /// Why.
        reason: String,
    },
    /// Too few points (the count, the minimum).
    #[error("{points} usable rows (flow > 0 and speed > 0){filter}: at least {min} are needed")]
    TooFew {
        /// Rows kept.
        points: usize,
        /// The minimum.
        min: usize,
        /// ` of sensor NAME` when one was chosen.
        filter: String,
    },
    /// The points do not determine a decreasing diagram.
    #[error("no decreasing speed-density relation in the data: {0}")]
    Degenerate(String),
}

/// The points of a CSV (see the module documentation): `(points, skipped rows, sensors seen)`,
/// only `sensor`'s rows when given.
pub fn read_csv(
    text: &str,
    sensor: Option<&str>,
) -> Result<(Vec<Point>, usize, Vec<String>), FitError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let bad = |line: usize, field: &str, reason: String| FitError::Format {
        line: line + 1,
        field: field.to_string(),
        reason,
    };
    let (hl, header) = lines
        .next()
        .ok_or_else(|| bad(0, "header", "the file is empty".into()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let want = ["t", "sensor", "flow", "speed"];
    if cols.len() < 4
        || cols[..4] != want
        || (cols.len() == 5 && cols[4] != "occupancy")
        || cols.len() > 5
    {
        return Err(bad(
            hl,
            "header",
            format!(
                "is `{header}`: expected `t,sensor,flow,speed` or `t,sensor,flow,speed,occupancy`"
            ),
        ));
    }
    let (mut points, mut skipped, mut sensors) = (Vec::new(), 0, Vec::<String>::new());
    for (i, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(bad(
                i,
                "row",
                format!("has {} fields, the header {}", f.len(), cols.len()),
            ));
        }
        let num = |k: usize| -> Result<f64, FitError> {
            let v: f64 = f[k]
                .parse()
                .map_err(|_| bad(i, cols[k], format!("`{}` is not a number", f[k])))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(bad(i, cols[k], format!("`{}` is not finite", f[k])))
            }
        };
        num(0)?;
        let (q, v) = (num(2)?, num(3)?);
        if q < 0.0 {
            return Err(bad(i, "flow", format!("{q} < 0")));
        }
        if !sensors.iter().any(|s| s == f[1]) {
            sensors.push(f[1].to_string());
        }
        if sensor.is_some_and(|s| s != f[1]) {
            continue;
        }
        if q > 0.0 && v > 0.0 {
            points.push(Point { rho: q / v, v });
        } else {
            skipped += 1;
        }
    }
    Ok((points, skipped, sensors))
}

/// A fitted parameter with its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Its standard error (`None` when the covariance is singular).
    pub std_error: Option<f64>,
}

impl Estimate {
    /// The 95 % interval `value +- 1.96 se`.
    pub fn interval(&self) -> Option<(f64, f64)> {
        self.std_error
            .map(|s| (self.value - 1.96 * s, self.value + 1.96 * s))
    }
}

/// The fit of one diagram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fit {
    /// Free-flow speed \[m/s\].
    pub v_f: Estimate,
    /// Jam density \[veh/m\].
    pub rho_max: Estimate,
    /// Exponent.
    pub gamma: Estimate,
    /// Points used.
    pub points: usize,
    /// RMS speed residual \[m/s\].
    pub rms_residual: f64,
    /// Largest absolute speed residual \[m/s\].
    pub max_residual: f64,
    /// Share of the speeds' variance explained, `1 - RSS/TSS`.
    pub r_squared: f64,
    /// Densest point \[veh/m\] (where the data stops: `rho_max` beyond it is extrapolated).
    pub max_density: f64,
}

fn vf_and_rss(p: &[Point], rho_m: f64, gamma: f64) -> (f64, f64) {
    let (mut vb, mut bb) = (0.0, 0.0);
    for q in p {
        let b = 1.0 - (q.rho / rho_m).powf(gamma);
        vb += q.v * b;
        bb += b * b;
    }
    let vf = if bb > 0.0 { vb / bb } else { 0.0 };
    let rss = p
        .iter()
        .map(|q| (q.v - vf * (1.0 - (q.rho / rho_m).powf(gamma))).powi(2))
        .sum();
    (vf, rss)
}

/// The inverse of a symmetric 3x3 matrix (`None` when singular).
fn inverse3(a: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0]
    };
    let det = a[0][0] * c(0, 0) + a[0][1] * c(0, 1) + a[0][2] * c(0, 2);
    if !(det.abs() > 1e-300) || !det.is_finite() {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = c(j, i) / det;
        }
    }
    Some(inv)
}

/// Fits `V(rho) = v_f (1 - (rho/rho_m)^gamma)` to `points` (see the module documentation).
pub fn fit(points: &[Point]) -> Result<Fit, FitError> {
    let n = points.len();
    if n < 4 {
        return Err(FitError::TooFew {
            points: n,
            min: 4,
            filter: String::new(),
        });
    }
    let max_rho = points.iter().map(|p| p.rho).fold(0.0, f64::max);
    // the search box: rho_m in (max_rho, 50 max_rho], gamma in [0.1, 6]
    let (mut lo_l, mut hi_l) = ((max_rho * 1.001).ln(), (max_rho * 50.0).ln());
    let (mut lo_g, mut hi_g) = (0.1f64, 6.0f64);
    let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
    const N: usize = 41;
    for _ in 0..8 {
        for i in 0..N {
            let l = lo_l + (hi_l - lo_l) * i as f64 / (N - 1) as f64;
            for j in 0..N {
                let g = lo_g + (hi_g - lo_g) * j as f64 / (N - 1) as f64;
                let (vf, rss) = vf_and_rss(points, l.exp(), g);
                if rss < best.0 {
                    best = (rss, vf, l, g);
                }
            }
        }
        let (wl, wg) = ((hi_l - lo_l) / 8.0, (hi_g - lo_g) / 8.0);
        lo_l = (best.2 - wl).max((max_rho * 1.001).ln());
        hi_l = best.2 + wl;
        lo_g = (best.3 - wg).max(0.05);
        hi_g = best.3 + wg;
    }
    let (rss, v_f, l, gamma) = best;
    let rho_m = l.exp();
    if !(v_f > 0.0) {
        return Err(FitError::Degenerate(format!(
            "the best v_f is {v_f} m/s (the speeds do not fall with density)"
        )));
    }
    // Gauss-Newton covariance
    let mut jtj = [[0.0; 3]; 3];
    for p in points {
        let x = p.rho / rho_m;
        let xg = x.powf(gamma);
        let d = [
            1.0 - xg,
            v_f * gamma * xg / rho_m,
            if x > 0.0 { -v_f * xg * x.ln() } else { 0.0 },
        ];
        for a in 0..3 {
            for b in 0..3 {
                jtj[a][b] += d[a] * d[b];
            }
        }
    }
    let s2 = if n > 3 {
        rss / (n - 3) as f64
    } else {
        f64::NAN
    };
    let cov = inverse3(jtj);
    let se = |k: usize| {
        cov.and_then(|c| {
            let v = s2 * c[k][k];
            (v.is_finite() && v >= 0.0).then(|| v.sqrt())
        })
    };
    let mean = points.iter().map(|p| p.v).sum::<f64>() / n as f64;
    let tss: f64 = points.iter().map(|p| (p.v - mean).powi(2)).sum();
    let max_residual = points
        .iter()
        .map(|p| (p.v - v_f * (1.0 - (p.rho / rho_m).powf(gamma))).abs())
        .fold(0.0, f64::max);
    Ok(Fit {
        v_f: Estimate {
            value: v_f,
            std_error: se(0),
        },
        rho_max: Estimate {
            value: rho_m,
            std_error: se(1),
        },
        gamma: Estimate {
            value: gamma,
            std_error: se(2),
        },
        points: n,
        rms_residual: (rss / n as f64).sqrt(),
        max_residual,
        r_squared: if tss > 0.0 { 1.0 - rss / tss } else { 0.0 },
        max_density: max_rho,
    })
}

/// The `[segment]` / `[[modes]]` TOML fragment of `fit` for mode `mode`, its residuals and
/// confidence as comments (`source`: what was fitted, for the first comment line).
pub fn fragment(fit: &Fit, mode: u32, source: &str) -> String {
    let ci = |e: &Estimate| match e.interval() {
        Some((a, b)) => format!(
            "95 % interval [{a:.6}, {b:.6}] (se {:.3e})",
            e.std_error.unwrap_or(0.0)
        ),
        None => "interval unknown (singular covariance)".to_string(),
    };
    format!(
        "# rampguard fit: V(rho) = v_f (1 - (rho/rho_max)^gamma), least squares on the speeds\n\
         # source: {source}\n\
         # {n} points; densest {md:.6} veh/m; RMS residual {rms:.4} m/s, max {mx:.4} m/s, \
         R^2 {r2:.4}\n\
         # v_f: {cv}\n\
         # rho_max: {cr}\n\
         # gamma: {cg}\n\
         # rho_max beyond the densest point is an extrapolation. The other keys of [segment]\n\
         # and [[modes]] (length, tau, rho_star, ...) are the scenario's.\n\
         [segment]\n\
         rho_max = {rm}\n\
         gamma = {g}\n\
         \n\
         [[modes]]\n\
         id = {mode}\n\
         v_f = {vf}\n",
        n = fit.points,
        md = fit.max_density,
        rms = fit.rms_residual,
        mx = fit.max_residual,
        r2 = fit.r_squared,
        cv = ci(&fit.v_f),
        cr = ci(&fit.rho_max),
        cg = ci(&fit.gamma),
        rm = fit.rho_max.value,
        g = fit.gamma.value,
        vf = fit.v_f.value,
    )
}
