//! [`Knowledge`]: what the operator's side knows of its road.
//!
//! An operator knows the model it fitted to its road, not the road: the modes' free-flow speeds
//! and set points, the segment's parameters, the laws it programmed into the meter, where its
//! sensors are and how noisy their makers say they are, the supervisor's identification delay
//! and dwell rule, the inlet condition its model assumes, its detector and its decision rule,
//! and the period its loop runs at. It does not know the road's true parameters (`[plant]`),
//! the random draws of a run (the `v_f` offsets, the phases, the noise streams, the seed), the
//! sensors' true noise or faults, or the attack.
//!
//! `Knowledge` is the whole input of every operator-side builder ([`crate::Operator`]); it is
//! projected once from a scenario (the simulation crate (`rampguard-sim`, its `knowledge` module)), and it serializes, so a
//! calibration can record what it was calibrated for.

use rampguard_control::{ControlSettings, SupervisorSettings};
use rampguard_detect::nonlinear::ChannelNoise;
use rampguard_detect::{DecisionSettings, DetectorSettings};
use rampguard_model::{Grid, InletKind, Quantity, Segment, SensorLayout, TrafficMode};
use serde::{Deserialize, Serialize};

/// One sensor as the operator knows it: where it is, what it reads, and its stated noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatedSensor {
    /// Position `x` \[m\], `0 < x <= L`.
    pub position_m: f64,
    /// The quantities it reads, in channel order.
    pub measures: Vec<Quantity>,
    /// The noise its maker states (the road's true noise may differ: `plant.sensors`).
    pub noise: ChannelNoise,
}

/// What the operator's side knows (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Knowledge {
    /// The model's segment (`[segment]`).
    pub segment: Segment,
    /// The model's modes (`[[modes]]`, sorted by id, ids `1..=m`).
    pub modes: Vec<TrafficMode>,
    /// The meter's laws (`[control]`).
    pub control: ControlSettings,
    /// The supervisor's identification delay and dwell rule (`[supervisor]`).
    pub supervisor: SupervisorSettings,
    /// The sensors with their stated noise (`[[sensors]]`, or the outlet flow sensor).
    pub sensors: Vec<StatedSensor>,
    /// The inlet boundary condition the model assumes (`detector.nonlinear.inlet`, else
    /// `numerics.inlet`).
    pub inlet: InletKind,
    /// The cell size \[m\] sensor positions are resolved on and the detectors' own cell sizes
    /// default from (`numerics.dx`).
    pub grid_dx: f64,
    /// The scheme order the observers default to (`numerics.order`).
    pub order: u32,
    /// The residual generator (`[detector]`).
    pub detector: DetectorSettings,
    /// The decision rule (`[decision]`).
    pub decision: DecisionSettings,
    /// The loop's sample period \[s\]: the supervisor, the meter and the detector act every
    /// `loop_dt`.
    pub loop_dt: f64,
    /// The period the decision rule's persistence counts in \[s\] (`output.dt`).
    pub decision_dt: f64,
}

impl Knowledge {
    /// The grid sensor positions are resolved on: the cell size closest to `grid_dx` that
    /// divides the segment.
    pub fn grid(&self) -> Grid {
        Grid::with_dx(self.segment.length, self.grid_dx)
    }

    /// The sensors resolved into channels on [`Knowledge::grid`].
    pub fn layout(&self) -> SensorLayout {
        SensorLayout::resolve(
            self.sensors
                .iter()
                .map(|s| (s.position_m, s.measures.as_slice())),
            self.grid(),
        )
    }

    /// The observers' cell size: `detector.dx`, else `max(grid_dx, 10 m)`.
    pub fn detector_dx(&self) -> f64 {
        self.detector.resolved_dx(self.grid_dx)
    }

    /// The observers' scheme order: `detector.order`, else [`Knowledge::order`].
    pub fn detector_order(&self) -> u32 {
        self.detector.resolved_order(self.order)
    }
}
