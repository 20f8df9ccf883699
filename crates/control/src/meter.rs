//! The local ramp meter: one proportional law per mode, selected by the command it receives,
//! and the scenario's `[control]` settings it is built from.

use rampguard_model::field::{Checks, FieldError, num};
use rampguard_model::{FeedbackSign, samples};
use serde::{Deserialize, Serialize};

use crate::{ControlError, ModeId, ProportionalLaw};

/// Largest `|U|` bound accepted [veh/s]: a ramp carries at most about 1 veh/s per lane, so
/// bounds beyond 10 veh/s are not bounds.
pub const MAX_COMMAND_BOUND: f64 = 10.0;

/// Largest ramp gain accepted (the critical gains of the paper's modes are 1.6-5).
pub const MAX_GAIN: f64 = 100.0;

/// `[control]`: the proportional ramp law `U = -k^sigma (y - q*^sigma)` of every mode (one gain
/// per mode, the set points are the modes' `q*`), clamped to `[u_min, u_max]` where given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlSettings {
    /// `k^sigma` per mode, in mode order (default Table II's `[1.8, 2.4, 3.5]`).
    pub gains: Vec<f64>,
    /// Sign convention (default `negative`; `paper` is unstable for `k > 1`, erratum 3).
    pub sign: FeedbackSign,
    /// Accept gains the stability analysis flags as unstable (then only a warning).
    pub allow_unstable: bool,
    /// Lower bound on the ramp command `U` [veh/s] (default: none). `U` is signed: the inflow is
    /// `q_in = q_s + U`, clipped at 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_min: Option<f64>,
    /// Upper bound on `U` [veh/s] (default: none); `>= u_min`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_max: Option<f64>,
    /// What `U` acts on (default `paper`: the mainline inflow `q_s + U`; `physical`: the ramp
    /// release `r = clip(r* + U, ramp_min, ramp_max)` from a queue; [`MeterKind`]).
    #[serde(skip_serializing_if = "MeterKind::is_paper")]
    pub meter: MeterKind,
    /// The physical meter's equilibrium ramp share: `r*^sigma = ramp_share q*^sigma` [-]
    /// (default 0.2; in `[0, 1]`).
    #[serde(skip_serializing_if = "is_default_share")]
    pub ramp_share: f64,
    /// The physical meter's least release `r_min` [veh/s] (default 0).
    #[serde(skip_serializing_if = "is_zero")]
    pub ramp_min: f64,
    /// The physical meter's largest release `r_max` [veh/s] (default 0.25: 900 veh/h, one
    /// vehicle per 4 s green of a one-lane meter); `>= ramp_min`, at most 1 veh/s.
    #[serde(skip_serializing_if = "is_default_ramp_max")]
    pub ramp_max: f64,
}

/// Default `control.ramp_share`.
pub const DEFAULT_RAMP_SHARE: f64 = 0.2;
/// Default `control.ramp_max` [veh/s].
pub const DEFAULT_RAMP_MAX: f64 = 0.25;

fn is_default_share(v: &f64) -> bool {
    *v == DEFAULT_RAMP_SHARE
}
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}
fn is_default_ramp_max(v: &f64) -> bool {
    *v == DEFAULT_RAMP_MAX
}

/// `control.meter`: what the command `U` acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeterKind {
    /// The paper's: the inflow at `x = 0` is `q_s + U`, clipped at 0 (a negative `U` removes
    /// mainline vehicles).
    #[default]
    Paper,
    /// A ramp meter: `U` sets the ramp release `r = clip(r* + U, r_min, r_max)`, never more
    /// than the ramp queue holds; the mainline demand `q_s` is never metered.
    Physical,
}

impl MeterKind {
    /// True for [`MeterKind::Paper`].
    pub fn is_paper(&self) -> bool {
        *self == MeterKind::Paper
    }
}

/// The physical meter's release over one step `dt` \[s\]: `r = clip(r* + U, r_min, r_max)`,
/// then at most the queue `Q` plus the arrivals `a` can give, `r <= Q/dt + a` (and `>= 0`)
/// [veh/s].
#[inline]
pub fn ramp_release(
    r_star: f64,
    u: f64,
    r_min: f64,
    r_max: f64,
    queue: f64,
    a: f64,
    dt: f64,
) -> f64 {
    let r = (r_star + u).max(r_min).min(r_max);
    r.min(queue / dt + a).max(0.0)
}

impl Default for ControlSettings {
    fn default() -> Self {
        Self {
            gains: samples::PAPER_GAINS.to_vec(),
            sign: FeedbackSign::Negative,
            allow_unstable: false,
            u_min: None,
            u_max: None,
            meter: MeterKind::Paper,
            ramp_share: DEFAULT_RAMP_SHARE,
            ramp_min: 0.0,
            ramp_max: DEFAULT_RAMP_MAX,
        }
    }
}

impl ControlSettings {
    /// Checks the fields for `n_modes` modes, naming them `{prefix}.gains[i]`, ...: one gain per
    /// mode, each in `[0, 100]`; bounds finite with `|U| <= 10 veh/s`; `u_min <= u_max`;
    /// `ramp_share` in `[0, 1]`, `0 <= ramp_min <= ramp_max <= 1 veh/s`.
    pub fn validate(&self, prefix: &str, n_modes: usize) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        if self.gains.len() != n_modes {
            let list = self.gains.iter().map(|k| num(*k)).collect::<Vec<_>>();
            c.err(
                "gains",
                format!("[{}]", list.join(", ")),
                format!(
                    "must have one gain per mode ({n_modes}), has {}",
                    self.gains.len()
                ),
            );
        }
        for (i, &k) in self.gains.iter().enumerate() {
            c.within(&format!("gains[{i}]"), k, 0.0, MAX_GAIN);
        }
        let b = MAX_COMMAND_BOUND;
        let lo_ok = self.u_min.is_none_or(|u| c.within("u_min", u, -b, b));
        let hi_ok = self.u_max.is_none_or(|u| c.within("u_max", u, -b, b));
        if let (Some(lo), Some(hi), true, true) = (self.u_min, self.u_max, lo_ok, hi_ok)
            && lo > hi
        {
            c.err(
                "u_max",
                num(hi),
                format!("must be >= {} = {}", c.path("u_min"), num(lo)),
            );
        }
        c.within("ramp_share", self.ramp_share, 0.0, 1.0);
        let lo_ok = c.within("ramp_min", self.ramp_min, 0.0, 1.0);
        let hi_ok = c.within("ramp_max", self.ramp_max, 0.0, 1.0);
        if lo_ok && hi_ok && self.ramp_min > self.ramp_max {
            c.err(
                "ramp_max",
                num(self.ramp_max),
                format!("must be >= {} = {}", c.path("ramp_min"), num(self.ramp_min)),
            );
        }
        c.into_errors()
    }

    /// The law of each mode, given the modes' set points `q*` in mode order.
    pub fn laws(&self, q_stars: &[f64]) -> Vec<ProportionalLaw> {
        q_stars
            .iter()
            .zip(&self.gains)
            .map(|(&q, &k)| {
                ProportionalLaw::new(k, q)
                    .with_sign(self.sign)
                    .with_bounds(self.u_min, self.u_max)
            })
            .collect()
    }
}

/// What the meter computes in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeterOutput {
    /// `U_sigma(y)`: the control of the nominal command `sigma` (what the supervisor expects;
    /// the detectors use this one).
    pub u_nominal: f64,
    /// `U_sigma~(y)`: the control of the command the meter actually applies.
    pub u_applied: f64,
    /// Inflow demand at `x = 0`: `q_demand = q_s + u_applied` [veh/s]. Not clipped: it may be
    /// negative; the plant clips it at 0 and owns the ramp queue.
    pub q_demand: f64,
}

/// Ramp meter with one [`ProportionalLaw`] per admissible mode `1..=m`.
///
/// It keeps no state: the ramp queue belongs to the plant (demand/supply at the inlet).
#[derive(Debug, Clone, PartialEq)]
pub struct RampMeter {
    laws: Vec<ProportionalLaw>,
}

impl RampMeter {
    /// A meter whose law for mode `j` is `laws[j - 1]`. Each law is validated (fields named
    /// `meter.laws[i]`, 0-based index `i = j - 1`); at least one law is required.
    pub fn new(laws: Vec<ProportionalLaw>) -> Result<Self, ControlError> {
        if laws.is_empty() {
            return Err(ControlError::field(
                "meter.laws",
                0.0,
                "must hold one law per mode (at least one)",
            ));
        }
        let errors = laws
            .iter()
            .enumerate()
            .flat_map(|(i, law)| law.validate(&format!("meter.laws[{i}]")))
            .collect();
        ControlError::check(errors)?;
        Ok(Self { laws })
    }

    /// Number of modes `m`.
    pub fn n_modes(&self) -> u32 {
        self.laws.len() as u32
    }

    /// The law of mode `mode` (1-based), `None` when `mode` is not in `1..=m`.
    pub fn law(&self, mode: ModeId) -> Option<&ProportionalLaw> {
        (mode as usize)
            .checked_sub(1)
            .and_then(|i| self.laws.get(i))
    }

    /// All laws, in mode order.
    pub fn laws(&self) -> &[ProportionalLaw] {
        &self.laws
    }

    /// One metering step: `u_nominal = U_{sigma_nominal}(y_meas)`,
    /// `u_applied = U_{sigma_applied}(y_meas)`, `q_demand = q_s + u_applied`.
    ///
    /// # Panics
    /// When either mode id is not in `1..=m`; see [`RampMeter::try_command`].
    pub fn command(
        &self,
        sigma_nominal: ModeId,
        sigma_applied: ModeId,
        y_meas: f64,
        q_s: f64,
    ) -> MeterOutput {
        match self.try_command(sigma_nominal, sigma_applied, y_meas, q_s) {
            Ok(out) => out,
            Err(e) => panic!("RampMeter::command: {e}"),
        }
    }

    /// As [`RampMeter::command`], with an error naming `sigma_nominal` or `sigma_applied` when
    /// a mode id is not admissible.
    pub fn try_command(
        &self,
        sigma_nominal: ModeId,
        sigma_applied: ModeId,
        y_meas: f64,
        q_s: f64,
    ) -> Result<MeterOutput, ControlError> {
        let pick = |name: &str, mode: ModeId| {
            self.law(mode).ok_or_else(|| {
                ControlError::field(
                    name,
                    f64::from(mode),
                    format!("must be an admissible mode id in 1..={}", self.laws.len()),
                )
            })
        };
        let nominal = pick("sigma_nominal", sigma_nominal)?;
        let applied = pick("sigma_applied", sigma_applied)?;
        let u_applied = applied.u(y_meas);
        Ok(MeterOutput {
            u_nominal: nominal.u(y_meas),
            u_applied,
            q_demand: q_s + u_applied,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    fn meter() -> RampMeter {
        RampMeter::new(vec![
            ProportionalLaw::new(0.5, 0.6),
            ProportionalLaw::new(0.8, 0.7),
            ProportionalLaw::new(0.2, 0.8),
        ])
        .unwrap()
    }

    #[test]
    fn picks_the_applied_law_and_reports_the_nominal_one() {
        let m = meter();
        let out = m.command(1, 2, 1.0, 0.6);
        assert!(close(out.u_nominal, -0.5 * (1.0 - 0.6)));
        assert!(close(out.u_applied, -0.8 * (1.0 - 0.7)));
        assert!(close(out.q_demand, 0.6 - 0.24));
        let same = m.command(3, 3, 1.0, 0.6);
        assert!(close(same.u_nominal, same.u_applied));
    }

    #[test]
    fn demand_is_not_clipped() {
        let m = RampMeter::new(vec![ProportionalLaw::new(2.0, 0.5)]).unwrap();
        let out = m.command(1, 1, 1.0, 0.3);
        assert!(close(out.q_demand, 0.3 - 1.0));
        assert!(out.q_demand < 0.0);
    }

    #[test]
    fn bad_modes_and_laws_are_named() {
        let m = meter();
        assert_eq!(m.n_modes(), 3);
        assert!(m.law(0).is_none() && m.law(4).is_none());
        let e = m.try_command(0, 1, 1.0, 0.6).unwrap_err();
        assert_eq!(e.field_name(), "sigma_nominal");
        let e = m.try_command(1, 4, 1.0, 0.6).unwrap_err();
        assert_eq!(e.field_name(), "sigma_applied");
        let e = RampMeter::new(vec![]).unwrap_err();
        assert_eq!(e.field_name(), "meter.laws");
        let e = RampMeter::new(vec![
            ProportionalLaw::new(0.5, 0.6),
            ProportionalLaw::new(f64::INFINITY, 0.6),
        ])
        .unwrap_err();
        assert_eq!(e.field_name(), "meter.laws[1].k");
    }

    #[test]
    #[should_panic(expected = "sigma_applied")]
    fn command_panics_on_unknown_mode() {
        let _ = meter().command(1, 9, 1.0, 0.6);
    }
}

#[cfg(test)]
// the clamps return their bounds exactly
#[allow(clippy::float_cmp)]
mod physical_tests {
    use super::*;

    #[test]
    fn the_release_is_clipped_and_never_more_than_queued() {
        // r* + U inside the bounds, plenty queued: r = r* + U
        assert_eq!(
            ramp_release(0.2, -0.05, 0.0, 0.25, 10.0, 0.1, 1.0),
            0.2 - 0.05
        );
        // above r_max / below r_min
        assert_eq!(ramp_release(0.2, 0.5, 0.0, 0.25, 10.0, 0.1, 1.0), 0.25);
        assert_eq!(ramp_release(0.2, -1.0, 0.05, 0.25, 10.0, 0.1, 1.0), 0.05);
        // U = -1 on a zero minimum: nothing released, never negative
        assert_eq!(ramp_release(0.2, -1.0, 0.0, 0.25, 10.0, 0.1, 1.0), 0.0);
        // an empty queue releases at most the arrivals, a short one its content over dt
        assert_eq!(ramp_release(0.2, 0.0, 0.0, 0.25, 0.0, 0.1, 1.0), 0.1);
        assert_eq!(ramp_release(0.2, 0.0, 0.0, 0.25, 0.05, 0.0, 0.5), 0.1);
    }

    #[test]
    fn ramp_bounds_are_validated() {
        let c = ControlSettings {
            ramp_min: 0.3,
            ramp_max: 0.2,
            ramp_share: 1.5,
            ..ControlSettings::default()
        };
        let e = c.validate("control", 3);
        let paths: Vec<_> = e.iter().map(|e| e.path.as_str()).collect();
        assert_eq!(paths, ["control.ramp_share", "control.ramp_max"]);
    }
}
