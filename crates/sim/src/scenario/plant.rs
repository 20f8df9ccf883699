//! `[plant]`: the road as it really is, where it differs from the model the operator's side
//! uses (`[segment]`, `[[modes]]`, the stated sensor noise). Everything here is the road's truth:
//! the controller, the supervisor and the detectors never read it (they are built from
//! [`crate::knowledge()`]), and absent `[plant]` the road is the model.
//!
//! ```toml
//! [plant]
//! tau = 90.0                                       # relaxation time [s]
//! gamma = 1.2                                      # pressure exponent (power law)
//! rho_max = 0.17                                   # jam density [veh/m]
//! inlet = "lebacque"                               # the road's inlet condition
//! pressure = { kind = "triangular", wave_speed = 6.0 }
//! modes = [{}, {}, { v_f = 29.0 }]                 # per mode, in mode order
//! sensors = [{ noise_level = 0.04 }, {}]           # true noise per [[sensors]] entry
//! ```
//! Every key is optional; an entry of `modes` or `sensors` may be empty, and either list has at
//! most one entry per mode (per `[[sensors]]` entry): modes and sensors past its end are as the
//! model says. `--set plant.modes[2].v_f=29` works without the list (it is padded with empty
//! entries). The resolved road is
//! [`crate::road::Road`].

use rampguard_model::field::{Checks, FieldError, join};
use rampguard_model::mode::MAX_SPEED;
use rampguard_model::{DiagramShape, InletKind};
use serde::{Deserialize, Serialize};

/// `[plant]`: the road's true parameters (see the module documentation).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantSettings {
    /// Relaxation time `tau` \[s\], in `[1, 3600]`; absent: `segment.tau`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// Pressure exponent `gamma` of the power law, in `[0.1, 10]`; absent: `segment.gamma`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Jam density `rho_m` [veh/m], in `(0, 1]`, above every mode's `rho_star`; absent:
    /// `segment.rho_max`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rho_max: Option<f64>,
    /// The road's inlet condition; absent: `numerics.inlet` (the model's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inlet: Option<InletKind>,
    /// The road's fundamental diagram ([`DiagramShape`]); absent: the power law of the model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pressure: Option<DiagramShape>,
    /// Per mode (mode order), where the road differs: at most one entry per mode.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub modes: Vec<PlantMode>,
    /// Per `[[sensors]]` entry (in order), the sensor's true noise: at most one entry per sensor
    /// of the list in effect.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub sensors: Vec<PlantSensor>,
}

/// `plant.modes[i]`: one mode of the road.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantMode {
    /// The road's free-flow speed in this mode [m/s], in `[1, 80]`; absent: `modes[i].v_f`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v_f: Option<f64>,
}

/// `plant.sensors[k]`: one sensor's true behaviour.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantSensor {
    /// The true relative noise level, in `[0, 1)` (of `uncertainty.noise.kind`); absent: the
    /// stated one (`sensors[k].noise_level`, else `uncertainty.noise.level`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_level: Option<f64>,
}

impl PlantSettings {
    /// True when nothing is set (the road is the model).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The section's own rules, named `{prefix}.tau`, ...: the same ranges as the model's
    /// (`segment.*`, `modes[i].v_f`, `sensors[k].noise_level`) and the shape's. The lengths of
    /// the lists and the rules against the model are the scenario's.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        if let Some(tau) = self.tau {
            c.within("tau", tau, 1.0, 3600.0);
        }
        if let Some(g) = self.gamma {
            c.within("gamma", g, 0.1, 10.0);
        }
        if let Some(r) = self.rho_max {
            c.above_within("rho_max", r, 0.0, 1.0);
        }
        if let Some(shape) = &self.pressure {
            c.extend(shape.validate(&join(prefix, "pressure")));
        }
        for (i, m) in self.modes.iter().enumerate() {
            if let Some(v) = m.v_f {
                c.within(&format!("modes[{i}].v_f"), v, 1.0, MAX_SPEED);
            }
        }
        for (k, s) in self.sensors.iter().enumerate() {
            if let Some(l) = s.noise_level {
                c.fraction(&format!("sensors[{k}].noise_level"), l);
            }
        }
        c.into_errors()
    }
}
