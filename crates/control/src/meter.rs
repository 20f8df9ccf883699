//! The local ramp meter: one proportional law per mode, selected by the command it receives.

use crate::{ControlError, ModeId, ProportionalLaw};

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
        for (i, law) in laws.iter().enumerate() {
            law.validate_at(&format!("meter.laws[{i}]"))?;
        }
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
