//! [`Road`]: the road as the simulation runs it, the model (`[segment]`, `[[modes]]`, the stated
//! sensor noise) with `[plant]`'s overrides applied. This is the road's truth: the plant, its
//! clock and the sensors' noise come from here; the operator's side never sees it
//! ([`crate::knowledge()`]). Without `[plant]` the road is the model, bit for bit.

use rampguard_model::{
    DiagramShape, FundamentalDiagram, InletKind, ModeConstants, ModelError, Segment, TrafficMode,
};

use crate::scenario::Scenario;

/// The road's resolved parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    /// The segment with the road's `tau`, `gamma` and `rho_max`.
    pub segment: Segment,
    /// The road's modes: the model's, with the road's free-flow speeds; `v_star` is left to the
    /// road's equilibrium when `[plant]` sets anything.
    pub modes: Vec<TrafficMode>,
    /// The road's diagram shape.
    pub shape: DiagramShape,
    /// The road's inlet condition.
    pub inlet: InletKind,
    /// The true noise level of each sensor of the list in effect (before the `uncertainty`
    /// switches), in `[[sensors]]` order.
    pub noise_levels: Vec<f64>,
    /// True when `[plant]` sets anything (the road differs from the model).
    pub overridden: bool,
}

impl Road {
    /// The road of `scenario` (its `[plant]` section already validated).
    pub fn of(scenario: &Scenario) -> Self {
        let p = &scenario.plant;
        let mut segment = scenario.segment;
        segment.tau = p.tau.unwrap_or(segment.tau);
        segment.gamma = p.gamma.unwrap_or(segment.gamma);
        segment.rho_max = p.rho_max.unwrap_or(segment.rho_max);
        let overridden = !p.is_default();
        let modes = scenario
            .modes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let mut m = m.clone();
                if let Some(v_f) = p.modes.get(i).and_then(|pm| pm.v_f) {
                    m.v_f = v_f;
                }
                if overridden {
                    m.v_star = None;
                }
                m
            })
            .collect();
        let u = &scenario.uncertainty;
        let noise_levels = scenario
            .sensor_list()
            .iter()
            .enumerate()
            .map(|(k, s)| {
                p.sensors
                    .get(k)
                    .and_then(|ps| ps.noise_level)
                    .or(s.noise_level)
                    .unwrap_or(u.noise.level)
            })
            .collect();
        Self {
            segment,
            modes,
            shape: p.pressure.unwrap_or_default(),
            inlet: p.inlet.unwrap_or(scenario.numerics.inlet),
            noise_levels,
            overridden,
        }
    }

    /// Mode `i`'s (0-based) diagram with its free-flow speed shifted by `dv_f`.
    pub fn diagram(&self, i: usize, dv_f: f64) -> FundamentalDiagram {
        let m = &self.modes[i];
        FundamentalDiagram {
            shape: self.shape,
            ..m.diagram(&self.segment, dv_f)
        }
    }

    /// Mode `i`'s constants on the road (at the road's equilibrium `rho* V(rho*)` when `[plant]`
    /// sets anything, else the model's, `v_star` included), with the `v_f` offset `dv_f`.
    pub fn constants(&self, i: usize, dv_f: f64) -> Result<ModeConstants, ModelError> {
        self.modes[i].constants_of(&self.segment, self.diagram(i, dv_f), dv_f)
    }
}
