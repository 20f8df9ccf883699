//! `summary.json`: what one run did (numerics, modes, draws, vehicle accounting, attack,
//! detection, traffic impact, supervisor switches, warnings).

use std::collections::BTreeMap;

use rampguard_attack::AttackKind;
use rampguard_detect::Hypothesis;
use rampguard_model::{DiagramShape, InletKind, ModeConstants, Quantity};
use serde::{Deserialize, Serialize};

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Master seed.
    pub seed: u64,
    /// Numerics.
    pub numerics: NumericsSummary,
    /// Modes in id order.
    pub modes: Vec<ModeSummary>,
    /// Random draws.
    pub uncertainty: UncertaintySummary,
    /// Vehicle accounting.
    pub conservation: Conservation,
    /// The attack.
    pub attack: AttackSummary,
    /// Detection metrics (runs with detection).
    pub detection: Option<DetectionSummary>,
    /// Traffic impact.
    pub impact: Impact,
    /// The supervisor's switches.
    pub supervisor_switches: Vec<SwitchSummary>,
    /// Second-order steps redone at first order.
    pub fallback_steps: u64,
    /// First-order steps whose sources were limited in some cells (the forcing dropped, or the
    /// relaxation taken implicitly) to keep `rho >= 0` and `v >= 0`.
    #[serde(default)]
    pub source_limited_steps: u64,
    /// Validation warnings.
    pub warnings: Vec<String>,
    /// The sections of the scenario (`numerics`, `uncertainty.noise`, ...) that its file left
    /// out, so that they took their defaults (empty for a complete file or a preset; a scenario
    /// built in memory has none).
    #[serde(default)]
    pub defaulted_sections: Vec<String>,
    /// The sensors the detectors read, with their noise streams.
    #[serde(default)]
    pub sensors: Vec<SensorSummary>,
    /// The unit of every numeric field, by path (`conservation.inflow`: `veh`, ...).
    #[serde(default)]
    pub units: BTreeMap<String, String>,
    /// The software that wrote it (`rampguard <crate version>`).
    #[serde(default)]
    pub version: String,
    /// The model the operator's side used (`[segment]`, `[[modes]]`, the inlet it assumes).
    #[serde(default)]
    pub model: Option<RoadSummary>,
    /// The road the simulation ran (the model with `[plant]` applied).
    #[serde(default)]
    pub plant: Option<RoadSummary>,
    /// The meter: how long its command sat at a bound (older files: absent).
    #[serde(default)]
    pub meter: Option<MeterSummary>,
}

/// `summary.meter`: the time the applied command `U` sat at its bounds, and the time the
/// inflow demand `q_s + U` was negative (clipped to 0 by the plant), each summed over the loop
/// steps the plant advanced (the command held over `[t_k, t_k + dt)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeterSummary {
    /// `control.u_min` \[veh/s\] (`None`: unbounded below).
    pub u_min: Option<f64>,
    /// `control.u_max` \[veh/s\] (`None`: unbounded above).
    pub u_max: Option<f64>,
    /// Time with `U = u_min` \[s\].
    pub at_u_min_s: f64,
    /// Time with `U = u_max` \[s\].
    pub at_u_max_s: f64,
    /// Time with `q_s + U < 0` \[s\].
    pub inflow_clipped_s: f64,
    /// The time those shares are of \[s\].
    pub metered_s: f64,
    /// `control.meter`: `paper` or `physical`.
    #[serde(default)]
    pub kind: String,
    /// The physical meter's ramp queue account (`None` with the paper's meter).
    #[serde(default)]
    pub ramp: Option<RampSummary>,
}

/// `summary.meter.ramp`: the physical meter's ramp queue. `arrived - released = queue_end -
/// queue_start` to round-off; the road's balance (`conservation`) counts `released` in its
/// `demanded`, and `impact.vehicle_hours_queue` includes `vehicle_hours`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RampSummary {
    /// Vehicles that arrived at the ramp.
    pub arrived: f64,
    /// Vehicles the meter released.
    pub released: f64,
    /// Vehicles queued at the start.
    pub queue_start: f64,
    /// Vehicles queued at the end.
    pub queue_end: f64,
    /// The largest queue \[veh\].
    pub max_queue_veh: f64,
    /// Vehicle-hours waited in the ramp queue \[veh h\].
    pub vehicle_hours: f64,
    /// Time the release sat at `control.ramp_min` \[s\] (the meter held shut when 0).
    #[serde(default)]
    pub at_ramp_min_s: f64,
    /// Time the release sat at `control.ramp_max` \[s\].
    #[serde(default)]
    pub at_ramp_max_s: f64,
}

/// `summary.model` or `summary.plant`: a road's parameters (`model.tau`, `plant.tau`, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoadSummary {
    /// Length `L` \[m\].
    pub length: f64,
    /// Jam density `rho_m` [veh/m].
    pub rho_max: f64,
    /// Pressure exponent `gamma` (of the power law).
    pub gamma: f64,
    /// Relaxation time `tau` \[s\].
    pub tau: f64,
    /// The diagram's shape (`{"kind": "power"}`, `{"kind": "triangular", "wave_speed": w}`).
    pub pressure: DiagramShape,
    /// Each mode's free-flow speed [m/s], in mode order (before a run's drawn offsets).
    pub v_f: Vec<f64>,
    /// The inlet condition.
    pub inlet: InletKind,
    /// Each sensor's noise level (the model: as stated; the plant: the true one), in
    /// `[[sensors]]` order, before the `uncertainty` switches.
    pub noise_levels: Vec<f64>,
}

/// One sensor of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorSummary {
    /// Position \[m\].
    pub position_m: f64,
    /// What it reads.
    pub measures: Vec<Quantity>,
    /// Its relative noise level.
    pub noise_level: f64,
    /// Its `ChaCha8Rng` stream (`None`: the outlet flow is the meter's measurement `y`, stream
    /// 3).
    pub stream: Option<u64>,
    /// Its timeseries columns (`flow_75m`, ...).
    pub columns: Vec<String>,
}

impl Summary {
    /// `v*` of mode `id` [m/s], if the run has that mode.
    pub fn v_star_of(&self, id: u32) -> Option<f64> {
        self.modes
            .iter()
            .find(|m| m.id == id)
            .map(|m| m.constants.v_star)
    }

    /// The segment length `L` \[m\] (every mode carries it).
    pub fn segment_length(&self) -> Option<f64> {
        self.modes.first().map(|m| m.constants.length)
    }
}

/// `summary.numerics`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NumericsSummary {
    /// Cell size actually used \[m\].
    pub dx: f64,
    /// Time step of the loop \[s\].
    pub dt: f64,
    /// Spatial order.
    pub order: u32,
    /// CFL number.
    pub cfl: f64,
    /// Number of loop steps.
    pub steps: usize,
    /// Loop steps the plant redid as substeps (the traffic outran the CFL limit of `dt`).
    pub substepped_steps: u64,
    /// Plant substeps taken by those steps in all.
    pub substeps: u64,
}

/// One mode: its linearization constants, its ramp gain and its critical gain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeSummary {
    /// Mode id.
    pub id: u32,
    /// The constants at the nominal `v_f` (SI units: `v_f`, `v_star` in m/s, `rho_star` in
    /// veh/m, `q_star` in veh/s, ...).
    #[serde(flatten)]
    pub constants: ModeConstants,
    /// Ramp gain.
    pub k: f64,
    /// Critical gain at the worst `v_f` (`None`: none found up to the search bound).
    pub k_crit: Option<f64>,
}

/// `summary.conservation`: vehicle accounting over the run \[veh\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Conservation {
    /// On the road at the start.
    pub vehicles_start: f64,
    /// On the road at the end.
    pub vehicles_end: f64,
    /// Admitted at the inlet.
    pub inflow: f64,
    /// Demanded at the inlet.
    pub demanded: f64,
    /// Left at the outlet.
    pub outflow: f64,
    /// Queue at the start.
    pub queue_start: f64,
    /// Queue at the end.
    pub queue_end: f64,
    /// Net in-domain source (forcing).
    pub source: f64,
    /// Relative balance error.
    pub relative_error: f64,
}

/// `summary.attack`: the attack and when it first changed the command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttackSummary {
    /// Attack kind.
    pub kind: AttackKind,
    /// Onset \[s\].
    pub onset_s: Option<f64>,
    /// First time the delivered command differed from the nominal one \[s\].
    pub effective_s: Option<f64>,
}

/// `summary.detection`: the decision rule and its outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionSummary {
    /// Rule name.
    pub rule: String,
    /// Threshold the rule used (`J`, or `h` for CUSUM).
    pub threshold: f64,
    /// Warm-up \[s\].
    pub warmup_s: f64,
    /// First alarm at or after the attack's effective time \[s\].
    pub first_alarm_s: Option<f64>,
    /// `first_alarm_s - effective_s` \[s\].
    pub delay_s: Option<f64>,
    /// An alarm at or after the effective time exists.
    pub detected: bool,
    /// Alarms in `[warmup_s, effective_s)` (every alarm after warm-up when no attack took
    /// effect): false alarms.
    pub alarms_before_effective: usize,
    /// Every alarm time after the warm-up \[s\].
    pub alarms: Vec<f64>,
    /// Effective time + `L/v*`: no causal detector can see an inlet change at the outlet earlier.
    pub earliest_visible_s: Option<f64>,
    /// First alarm at or after `earliest_visible_s` (an alarm between the effective time and
    /// this one cannot have been caused by the attack: the outlet had not seen it yet).
    pub first_causal_alarm_s: Option<f64>,
    /// The residual generator (`backstepping`, ...).
    #[serde(default)]
    pub detector: String,
    /// How `earliest_visible_s` was obtained: `measured` (the first time a sensor's noise-free
    /// reading departed from the nominal twin's by more than 0.1 %) or `transport`
    /// (effective + L/v*, when no twin was simulated).
    #[serde(default)]
    pub causal_bound: String,
    /// `x_s/v*` of the scheduled mode at the effective time, for the sensor nearest the inlet
    /// (a reference, not a bound) \[s\].
    #[serde(default)]
    pub nominal_transport_s: Option<f64>,
    /// `first_causal_alarm_s - effective_s` \[s\].
    #[serde(default)]
    pub causal_delay_s: Option<f64>,
    /// Alarms after the warm-up and before `earliest_visible_s` (false alarms: the attack could
    /// not have caused them).
    #[serde(default)]
    pub alarms_before_bound: usize,
    /// The generator's most likely component at the first causal alarm (the law most likely
    /// applied: a mode id, or `previous` for a blocked switch).
    #[serde(default)]
    pub hypothesis: Option<Hypothesis>,
    /// What the detector concludes: `attack` (an alarm after the warm-up), else `sensor_fault`
    /// (a sensor isolated, [`rampguard_detect::health`]), else `none`.
    #[serde(default)]
    pub diagnosis: rampguard_detect::Diagnosis,
    /// The isolated sensors' indices (`[[sensors]]` order), in the order isolated.
    #[serde(default)]
    pub faulty_sensors: Vec<usize>,
    /// When and why each was isolated.
    #[serde(default)]
    pub sensor_faults: Vec<rampguard_detect::Isolation>,
}

/// `summary.impact`: the traffic outcome.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Impact {
    /// Vehicle-hours travelled on the segment.
    pub vehicle_hours_road: f64,
    /// Vehicle-hours waited in the queues: the inlet's (the paper's ramp queue; with the physical meter
    /// the mainline's upstream queue) and the physical meter's ramp queue.
    pub vehicle_hours_queue: f64,
    /// Their sum.
    pub vehicle_hours_total: f64,
    /// Largest ramp queue \[veh\].
    pub max_queue_veh: f64,
    /// Smallest spacing `1/rho` in the last cell before the outlet \[m\].
    pub min_spacing_last_cell_m: f64,
    /// Vehicles that left the segment.
    pub vehicles_out: f64,
}

/// One supervisor switch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwitchSummary {
    /// Time \[s\].
    pub t: f64,
    /// From mode.
    pub from: u32,
    /// To mode.
    pub to: u32,
}

/// `summary.uncertainty`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UncertaintySummary {
    /// Master switch.
    pub enabled: bool,
    /// The draws.
    pub draws: Draws,
}

/// The per-run random draws and the generator they came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Draws {
    /// Generator name.
    pub rng: String,
    /// Master seed.
    pub seed: u64,
    /// Mainline phase `phi` in `[0, 2 pi)`; `None` when the source is off.
    pub mainline_phase: Option<f64>,
    /// `v_f` offset per mode (id order) [m/s]; zeros when the source is off.
    pub v_f_offsets: Vec<f64>,
    /// Forcing phase `phi_eta` in `[0, 2 pi)`; `None` when the source is off.
    pub forcing_phase: Option<f64>,
}
