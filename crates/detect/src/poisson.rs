//! Event rates per unit of exposure (false alarms per hour of armed operation) with the exact
//! (Garwood) Poisson 95 % interval.
//!
//! With `n` events in an exposure `T`, the count is modelled as Poisson with mean `lambda T`.
//! The central 95 % interval of the mean is `[mu_lo, mu_hi]` with
//! `P(X >= n | mu_lo) = 0.025` and `P(X <= n | mu_hi) = 0.025` (`mu_lo = 0` for `n = 0`),
//! which equals `[chi2_{0.025}(2n) / 2, chi2_{0.975}(2n + 2) / 2]`. The rate's interval is
//! `[mu_lo, mu_hi] / T`. Both ends are found by bisection on the Poisson CDF, summed exactly
//! in floating point (no normal approximation).

use serde::{Deserialize, Serialize};

/// Counts above this use the Wilson-Hilferty approximation of the chi-square quantile (relative
/// error below 1e-4 there) instead of summing the CDF: the sum costs `O(n)` per evaluation.
const EXACT_MAX: u64 = 100_000;

/// A count of events per hour of exposure, with its exact Poisson 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoissonRate {
    /// Events `n`.
    pub count: u64,
    /// Exposure `T` \[h\].
    pub hours: f64,
    /// `n / T` \[1/h\] (0 when `T = 0`).
    pub per_hour: f64,
    /// Lower end of the 95 % interval \[1/h\].
    pub lo: f64,
    /// Upper end \[1/h\] (infinite when `T = 0`).
    pub hi: f64,
    /// `24 n / T`: the same rate per day of operation \[1/day\].
    pub per_day: f64,
}

impl PoissonRate {
    /// `count` events over `hours` of exposure (`hours >= 0`).
    pub fn garwood(count: u64, hours: f64) -> Self {
        let (mu_lo, mu_hi) = poisson_interval(count);
        if !(hours > 0.0) {
            return Self {
                count,
                hours: hours.max(0.0),
                per_hour: 0.0,
                lo: 0.0,
                hi: f64::INFINITY,
                per_day: 0.0,
            };
        }
        let per_hour = count as f64 / hours;
        Self {
            count,
            hours,
            per_hour,
            lo: mu_lo / hours,
            hi: mu_hi / hours,
            per_day: 24.0 * per_hour,
        }
    }
}

/// `P(X <= n)` for `X ~ Poisson(mu)`: `sum_{k=0}^{n} exp(-mu + k ln mu - ln k!)`.
fn poisson_cdf(n: u64, mu: f64) -> f64 {
    if mu <= 0.0 {
        return 1.0;
    }
    let ln_mu = mu.ln();
    let mut ln_fact = 0.0;
    let mut sum = 0.0;
    for k in 0..=n {
        if k > 0 {
            ln_fact += (k as f64).ln();
        }
        sum += (-mu + k as f64 * ln_mu - ln_fact).exp();
    }
    sum.min(1.0)
}

/// The `p` quantile of chi-square with `k` degrees of freedom by Wilson-Hilferty:
/// `k (1 - 2/(9k) + z_p sqrt(2/(9k)))^3`.
fn chi2_wilson_hilferty(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The largest `mu` in `[lo, hi]` with `f(mu) >= target` for a `f` decreasing in `mu`.
fn bisect_decreasing(f: impl Fn(f64) -> f64, target: f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) >= target { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

/// The exact central 95 % interval `[mu_lo, mu_hi]` of a Poisson mean after observing `n`.
pub fn poisson_interval(n: u64) -> (f64, f64) {
    const Z: f64 = 1.959_963_984_540_054;
    if n > EXACT_MAX {
        let lo = 0.5 * chi2_wilson_hilferty(2.0 * n as f64, -Z);
        let hi = 0.5 * chi2_wilson_hilferty(2.0 * n as f64 + 2.0, Z);
        return (lo, hi);
    }
    let nf = n as f64;
    let span = 10.0 * (nf + 1.0).sqrt() + 10.0;
    // P(X <= n | mu) falls from 1 to 0 as mu grows: mu_hi is where it reaches 0.025
    let hi = bisect_decreasing(|mu| poisson_cdf(n, mu), 0.025, nf, nf + span);
    // P(X >= n | mu_lo) = 0.025, i.e. P(X <= n - 1 | mu_lo) = 0.975
    let lo = if n == 0 {
        0.0
    } else {
        bisect_decreasing(|mu| poisson_cdf(n - 1, mu), 0.975, 0.0, nf)
    };
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-12)
    }

    /// Exact 95 % limits from chi-square tables: `chi2_{0.025}(2n)/2`, `chi2_{0.975}(2n+2)/2`
    /// (e.g. chi2_{0.025}(40) = 24.433, chi2_{0.975}(42) = 61.777 for n = 20).
    #[test]
    fn matches_tabulated_limits() {
        let table = [
            (0u64, 0.0, 3.688_879),
            (1, 0.025_318, 5.571_643),
            (2, 0.242_209, 7.224_688),
            (5, 1.623_486, 11.668_332),
            (10, 4.795_389, 18.390_356),
            (20, 12.216_5, 30.888_6),
        ];
        for (n, lo, hi) in table {
            let (l, h) = poisson_interval(n);
            assert!(
                close(l, lo, 1e-5) || (lo == 0.0 && l == 0.0),
                "n={n}: lo {l} vs {lo}"
            );
            assert!(close(h, hi, 1e-5), "n={n}: hi {h} vs {hi}");
        }
    }

    /// n = 0: `mu_hi = -ln 0.025` exactly (`P(X = 0) = e^-mu`).
    #[test]
    fn zero_count_upper_limit_is_minus_ln_alpha() {
        let (_, h) = poisson_interval(0);
        assert!(close(h, -(0.025f64).ln(), 1e-9));
    }

    /// The approximation above `EXACT_MAX` meets the exact sum there.
    #[test]
    fn approximation_joins_the_exact_limits() {
        let (l, h) = poisson_interval(EXACT_MAX);
        let (la, ha) = (
            0.5 * chi2_wilson_hilferty(2.0 * EXACT_MAX as f64, -1.959_963_984_540_054),
            0.5 * chi2_wilson_hilferty(2.0 * EXACT_MAX as f64 + 2.0, 1.959_963_984_540_054),
        );
        assert!(
            close(l, la, 1e-4) && close(h, ha, 1e-4),
            "{l} {la} {h} {ha}"
        );
    }

    #[test]
    fn rate_scales_by_exposure() {
        let r = PoissonRate::garwood(10, 5.0);
        assert!(close(r.per_hour, 2.0, 1e-12) && close(r.per_day, 48.0, 1e-12));
        assert!(close(r.lo, 4.795_389 / 5.0, 1e-5) && close(r.hi, 18.390_356 / 5.0, 1e-5));
        let none = PoissonRate::garwood(0, 0.0);
        assert!(none.hi.is_infinite() && none.per_hour == 0.0);
    }
}
