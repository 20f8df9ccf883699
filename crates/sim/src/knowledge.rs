//! The projection of a scenario onto what the operator knows ([`Knowledge`]): the one place
//! where the scenario's operator-side sections are read for the operator's side. Everything
//! else of the scenario is the road's truth and stays on this side of the crate boundary: the
//! attack, the seed and the draws, `[plant]`, the sensors' true noise.
//!
//! | Knowledge | from |
//! |---|---|
//! | `segment`, `modes` | `[segment]`, `[[modes]]` (the model) |
//! | `control`, `supervisor` | `[control]`, `[supervisor]` |
//! | `sensors` | `[[sensors]]` (else the outlet flow sensor) with the stated noise: `noise_level`, else `uncertainty.noise.level`; 0 when `uncertainty` or its noise is off; the kind `uncertainty.noise.kind` |
//! | `inlet` | `detector.nonlinear.inlet`, else `numerics.inlet` (never `plant.inlet`) |
//! | `grid_dx`, `order` | `numerics.dx`, `numerics.order` |
//! | `detector`, `decision` | `[detector]`, `[decision]` |
//! | `loop_dt` | the clock's loop period ([`crate::Clock`]) |
//! | `decision_dt` | `output.dt` |

use rampguard_detect::nonlinear::{ChannelNoise, NoiseKind as DetectorNoiseKind};
pub use rampguard_operator::{Knowledge, Operator, StatedSensor};

use crate::clock::Clock;
use crate::scenario::Scenario;
use crate::simulation::SimError;
use crate::uncertainty::NoiseKind;

/// What the operator of `scenario`'s road knows (the scenario validated, its clock derived).
pub fn knowledge(scenario: &Scenario) -> Result<Knowledge, SimError> {
    scenario.validate().map_err(SimError::Invalid)?;
    let clock = Clock::of(scenario).map_err(SimError::Invalid)?;
    Ok(project(scenario, &clock))
}

/// [`knowledge`] of a validated scenario whose clock is `clock`.
pub(crate) fn project(scenario: &Scenario, clock: &Clock) -> Knowledge {
    let u = &scenario.uncertainty;
    let on = u.enabled && u.noise.enabled;
    let kind = match u.noise.kind {
        NoiseKind::Uniform => DetectorNoiseKind::Uniform,
        NoiseKind::Gaussian => DetectorNoiseKind::Gaussian,
    };
    let sensors = scenario
        .sensor_list()
        .into_iter()
        .map(|s| StatedSensor {
            position_m: s.position_m,
            noise: ChannelNoise {
                kind,
                level: if on {
                    s.noise_level.unwrap_or(u.noise.level)
                } else {
                    0.0
                },
            },
            measures: s.measures,
        })
        .collect();
    Knowledge {
        segment: scenario.segment,
        modes: scenario.modes.clone(),
        control: scenario.control.clone(),
        supervisor: scenario.supervisor,
        sensors,
        inlet: scenario
            .detector
            .nonlinear
            .inlet
            .unwrap_or(scenario.numerics.inlet),
        grid_dx: scenario.numerics.dx,
        order: scenario.numerics.order,
        detector: scenario.detector,
        decision: scenario.decision,
        loop_dt: clock.loop_dt,
        decision_dt: scenario.output.dt,
    }
}

/// The operator's side of `scenario` (validated), built from its [`Knowledge`] alone.
pub(crate) fn operator(scenario: &Scenario, clock: &Clock) -> Result<Operator, SimError> {
    Operator::new(project(scenario, clock)).map_err(|e| SimError::Invalid(e.into()))
}
