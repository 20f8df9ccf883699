//! `summary.json` of a run, from the loop's final state: numerics, modes, draws, the vehicle
//! balance, the attack, the detection outcome, the traffic impact and the supervisor's switches.
//!
//! Detection: the alarms after the warm-up; the first at or after the attack's effective time
//! `t_e` (`delay = first - t_e`); the alarms before `t_e` (false alarms); and the first at or
//! after `earliest_visible_s = t_e + L/v*` (the outlet cannot see an inlet change earlier).

use rampguard_attack::AttackKind;
use rampguard_model::{mode_index, time_reached};
use std::collections::BTreeMap;

use rampguard_model::DiagramShape;
use rampguard_schema::{
    AttackSummary, Conservation, DetectionSummary, Impact, MeterSummary, ModeSummary,
    NumericsSummary, RampSummary, RoadSummary, SensorSummary, Summary, SwitchSummary,
    UncertaintySummary,
};

use rampguard_model::{ModeConstants, SensorLayout};

use crate::road::Road;
use crate::scenario::Scenario;
use crate::schedule::ModeSchedule;
use crate::uncertainty::stream;

use super::{Detection, Recorder, Simulation};

/// The summary of `sim` as it stands. `measured_bound`: the causal bound measured against the
/// nominal twin (the first time a sensor's noise-free reading departed from the twin's;
/// `Some(None)` when they never departed), when the caller ran one; otherwise the bound is the
/// transport estimate `t_e + x_s/v*` of the sensor nearest the inlet (`L/v*` for the outlet).
pub fn summary<R: Recorder>(sim: &Simulation<R>, measured_bound: Option<Option<f64>>) -> Summary {
    let sc = &sim.scenario;
    let plant = &sim.plant;
    let b = *plant.balance();
    let conservation = Conservation {
        vehicles_start: b.vehicles_start,
        vehicles_end: plant.vehicles(),
        inflow: b.admitted,
        demanded: b.demanded,
        outflow: b.outflow,
        queue_start: b.queue_start,
        queue_end: plant.queue(),
        source: b.source,
        relative_error: b.relative_error(plant.vehicles(), plant.queue()),
    };
    let mut warnings: Vec<String> = sim
        .prepared
        .warnings
        .iter()
        .map(ToString::to_string)
        .collect();
    let mut modes = Vec::with_capacity(sim.consts.len());
    for (i, c) in sim.consts.iter().enumerate() {
        let kc = sim.prepared.k_crit.get(i).copied().flatten();
        if kc.is_none() {
            warnings.push(format!(
                "modes[{i}]: no critical gain found up to the search bound (k_crit = null)"
            ));
        }
        modes.push(ModeSummary {
            id: i as u32 + 1,
            constants: *c,
            k: sc.control.gains[i],
            k_crit: kc,
        });
    }
    if plant.fallback_steps() > 0 {
        warnings.push(format!(
            "{} second-order steps were redone at first order to keep the density positive",
            plant.fallback_steps()
        ));
    }
    if plant.source_limited_steps() > 0 {
        warnings.push(format!(
            "{} first-order steps limited their sources in some cells (the forcing dropped, or \
             the relaxation taken implicitly) to keep rho >= 0 and v >= 0",
            plant.source_limited_steps()
        ));
    }
    let at = &sc.attack;
    let effective_s = sim.effective_time();
    let bound = CausalBound::of(
        sc,
        sim.sensors.layout(),
        &sim.schedule,
        &sim.consts,
        effective_s,
        measured_bound,
    );
    let detection = sim
        .detection
        .as_ref()
        .map(|d| detection_summary(sc, d, effective_s, &bound));
    let im = sim.impact;
    let impact = Impact {
        vehicle_hours_road: im.road_veh_s / 3600.0,
        vehicle_hours_queue: im.queue_veh_s / 3600.0,
        vehicle_hours_total: (im.road_veh_s + im.queue_veh_s) / 3600.0,
        max_queue_veh: im.max_queue,
        min_spacing_last_cell_m: if im.max_rho_last > 0.0 {
            1.0 / im.max_rho_last
        } else {
            0.0
        },
        vehicles_out: im.outflow_veh,
    };
    let n = &sc.numerics;
    Summary {
        scenario: sc.name.clone(),
        seed: sc.seed,
        numerics: NumericsSummary {
            dx: plant.grid().dx,
            dt: sim.clock.loop_dt,
            order: n.order,
            cfl: n.cfl,
            steps: sim.clock.steps,
            substepped_steps: plant.substepped_steps(),
            substeps: plant.substeps(),
        },
        modes,
        uncertainty: UncertaintySummary {
            enabled: sc.uncertainty.enabled,
            draws: sim.draws.clone(),
        },
        conservation,
        attack: AttackSummary {
            kind: at.kind,
            onset_s: (at.kind != AttackKind::None)
                .then_some(at.onset_s)
                .flatten(),
            effective_s,
        },
        detection,
        impact,
        supervisor_switches: sim
            .supervisor
            .switches()
            .iter()
            .map(|s| SwitchSummary {
                t: s.t,
                from: s.from,
                to: s.to,
            })
            .collect(),
        fallback_steps: plant.fallback_steps(),
        source_limited_steps: plant.source_limited_steps(),
        warnings,
        defaulted_sections: Vec::new(),
        sensors: sensor_summaries(sc, sim.sensors.layout(), true),
        units: units(),
        version: format!("rampguard {}", env!("CARGO_PKG_VERSION")),
        model: Some(model_summary(sc)),
        plant: Some(plant_summary(sc)),
        meter: Some(MeterSummary {
            u_min: sc.control.u_min,
            u_max: sc.control.u_max,
            at_u_min_s: im.at_u_min_s,
            at_u_max_s: im.at_u_max_s,
            inflow_clipped_s: im.inflow_clipped_s,
            metered_s: im.metered_s,
            kind: match sc.control.meter {
                rampguard_control::MeterKind::Paper => "paper",
                rampguard_control::MeterKind::Physical => "physical",
            }
            .to_string(),
            ramp: sim.ramp.as_ref().map(|rq| RampSummary {
                arrived: rq.arrived,
                released: rq.released,
                queue_start: 0.0,
                queue_end: rq.queue,
                max_queue_veh: rq.max_queue,
                vehicle_hours: rq.queue_veh_s / 3600.0,
                at_ramp_min_s: rq.at_r_min_s,
                at_ramp_max_s: rq.at_r_max_s,
            }),
        }),
    }
}

/// The attack's visibility at the sensors: the earliest time an alarm can be causal, how it was
/// obtained (`measured` against the twin, else `transport`), and the transport estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CausalBound {
    pub(crate) earliest_visible_s: Option<f64>,
    pub(crate) kind: &'static str,
    pub(crate) nominal_transport_s: Option<f64>,
}

impl CausalBound {
    /// The measured bound when there is one and the attack was effective, else
    /// `t_e + x_s/v*` of the scheduled mode at `t_e`, for the sensor nearest the inlet.
    pub(crate) fn of(
        sc: &Scenario,
        layout: &SensorLayout,
        schedule: &ModeSchedule,
        consts: &[ModeConstants],
        effective_s: Option<f64>,
        measured_bound: Option<Option<f64>>,
    ) -> Self {
        let x_s = layout
            .channels()
            .iter()
            .map(|c| c.position_m)
            .fold(sc.segment.length, f64::min);
        let nominal_transport_s = effective_s.map(|te| {
            let m = schedule.mode_at_any(te);
            x_s / consts[mode_index(m)].v_star
        });
        let (earliest_visible_s, kind) = match (measured_bound, effective_s) {
            (Some(b), Some(_)) => (b, "measured"),
            _ => (
                effective_s.zip(nominal_transport_s).map(|(te, tt)| te + tt),
                "transport",
            ),
        };
        Self {
            earliest_visible_s,
            kind,
            nominal_transport_s,
        }
    }
}

/// `summary.detection`: the alarms after the warm-up, the first at or after the effective time
/// `t_e` and the first at or after the causal bound, the alarms before each, the hypothesis of
/// the first causal alarm.
pub(crate) fn detection_summary(
    sc: &Scenario,
    d: &Detection,
    effective_s: Option<f64>,
    bound: &CausalBound,
) -> DetectionSummary {
    let earliest_visible_s = bound.earliest_visible_s;
    let s = d.decision.settings();
    let warm = s.warmup_s;
    let after_warm: Vec<f64> = d.alarms.iter().copied().filter(|&t| t >= warm).collect();
    let (first_alarm_s, before) = match effective_s {
        Some(te) => (
            after_warm.iter().copied().find(|&t| time_reached(t, te)),
            after_warm.iter().filter(|&&t| !time_reached(t, te)).count(),
        ),
        None => (None, after_warm.len()),
    };
    let first_causal_alarm_s =
        earliest_visible_s.and_then(|tv| after_warm.iter().copied().find(|&t| time_reached(t, tv)));
    let alarms_before_bound = earliest_visible_s.map_or(0, |tv| {
        after_warm.iter().filter(|&&t| !time_reached(t, tv)).count()
    });
    let hypothesis = first_causal_alarm_s.and_then(|tc| {
        let i = d.alarms.iter().position(|&t| t.to_bits() == tc.to_bits())?;
        d.alarm_hypotheses.get(i).map(|h| h.0)
    });
    let faults = d.generator.isolations().to_vec();
    DetectionSummary {
        diagnosis: rampguard_detect::Diagnosis::of_alarms(&after_warm, &faults),
        faulty_sensors: faults.iter().map(|f| f.sensor).collect(),
        sensor_faults: faults,
        detector: sc.detector.kind.name().to_string(),
        causal_bound: bound.kind.to_string(),
        nominal_transport_s: bound.nominal_transport_s,
        causal_delay_s: first_causal_alarm_s.zip(effective_s).map(|(a, e)| a - e),
        alarms_before_bound,
        hypothesis,
        rule: s.rule.name().to_string(),
        threshold: s.active_threshold(),
        warmup_s: warm,
        first_alarm_s,
        delay_s: first_alarm_s.zip(effective_s).map(|(a, e)| a - e),
        detected: first_alarm_s.is_some(),
        alarms_before_effective: before,
        first_causal_alarm_s,
        alarms: after_warm,
        earliest_visible_s,
    }
}

/// `summary.model`: what the operator's side used.
pub(crate) fn model_summary(sc: &Scenario) -> RoadSummary {
    let seg = sc.segment;
    let u = &sc.uncertainty;
    RoadSummary {
        length: seg.length,
        rho_max: seg.rho_max,
        gamma: seg.gamma,
        tau: seg.tau,
        pressure: DiagramShape::Power,
        v_f: sc.modes.iter().map(|m| m.v_f).collect(),
        inlet: sc.detector.nonlinear.inlet.unwrap_or(sc.numerics.inlet),
        noise_levels: sc
            .sensor_list()
            .iter()
            .map(|s| s.noise_level.unwrap_or(u.noise.level))
            .collect(),
    }
}

/// `summary.plant`: the road the simulation ran.
fn plant_summary(sc: &Scenario) -> RoadSummary {
    let road = Road::of(sc);
    let seg = road.segment;
    RoadSummary {
        length: seg.length,
        rho_max: seg.rho_max,
        gamma: seg.gamma,
        tau: seg.tau,
        pressure: road.shape,
        v_f: road.modes.iter().map(|m| m.v_f).collect(),
        inlet: road.inlet,
        noise_levels: road.noise_levels,
    }
}

/// The sensors in effect, their noise level and stream (`streams`: rampguard drew their
/// noise), and their columns.
pub(crate) fn sensor_summaries(
    sc: &Scenario,
    layout: &SensorLayout,
    streams: bool,
) -> Vec<SensorSummary> {
    let u = &sc.uncertainty;
    let n = layout.cells();
    sc.sensor_list()
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let channels: Vec<_> = layout.channels().iter().filter(|c| c.sensor == k).collect();
            let only_meter = channels.iter().all(|c| c.is_outlet_flow(n));
            SensorSummary {
                position_m: s.position_m,
                measures: s.measures.clone(),
                noise_level: s.noise_level.unwrap_or(u.noise.level),
                stream: (streams && !only_meter).then_some(stream::SENSOR_BASE + k as u64),
                columns: channels.iter().map(|c| c.column()).collect(),
            }
        })
        .collect()
}

/// The unit of every numeric field of `summary.json`, by path (`[]` for every element).
pub fn units() -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let mut put = |unit: &str, paths: &[&str]| {
        for p in paths {
            m.insert((*p).to_string(), unit.to_string());
        }
    };
    put(
        "m",
        &[
            "numerics.dx",
            "modes[].length",
            "sensors[].position_m",
            "impact.min_spacing_last_cell_m",
        ],
    );
    put(
        "s",
        &[
            "numerics.dt",
            "modes[].tau",
            "attack.onset_s",
            "attack.effective_s",
            "detection.warmup_s",
            "detection.first_alarm_s",
            "detection.delay_s",
            "detection.alarms[]",
            "detection.earliest_visible_s",
            "detection.first_causal_alarm_s",
            "detection.nominal_transport_s",
            "detection.causal_delay_s",
            "supervisor_switches[].t",
            "meter.at_u_min_s",
            "meter.at_u_max_s",
            "meter.inflow_clipped_s",
            "meter.metered_s",
            "meter.ramp.at_ramp_min_s",
            "meter.ramp.at_ramp_max_s",
        ],
    );
    put(
        "m/s",
        &[
            "modes[].v_f",
            "modes[].v_star",
            "modes[].p_star",
            "modes[].lambda1",
            "modes[].lambda2",
            "modes[].equilibrium_gap",
            "uncertainty.draws.v_f_offsets[]",
        ],
    );
    put("veh/m", &["modes[].rho_star"]);
    put("veh/s", &["modes[].q_star", "meter.u_min", "meter.u_max"]);
    put(
        "veh",
        &[
            "conservation.vehicles_start",
            "conservation.vehicles_end",
            "conservation.inflow",
            "conservation.demanded",
            "conservation.outflow",
            "conservation.queue_start",
            "conservation.queue_end",
            "conservation.source",
            "impact.max_queue_veh",
            "impact.vehicles_out",
            "meter.ramp.arrived",
            "meter.ramp.released",
            "meter.ramp.queue_start",
            "meter.ramp.queue_end",
            "meter.ramp.max_queue_veh",
        ],
    );
    put(
        "veh h",
        &[
            "impact.vehicle_hours_road",
            "impact.vehicle_hours_queue",
            "impact.vehicle_hours_total",
            "meter.ramp.vehicle_hours",
        ],
    );
    put(
        "rad",
        &[
            "uncertainty.draws.mainline_phase",
            "uncertainty.draws.forcing_phase",
        ],
    );
    put(
        "1",
        &[
            "numerics.cfl",
            "modes[].gamma",
            "modes[].h",
            "modes[].l",
            "modes[].c",
            "modes[].k",
            "modes[].k_crit",
            "conservation.relative_error",
            "sensors[].noise_level",
        ],
    );
    put(
        "as the residual (backstepping: veh/s; nonlinear: log-likelihood ratio)",
        &["detection.threshold"],
    );
    m
}
