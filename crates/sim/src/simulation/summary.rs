//! `summary.json` of a run, from the loop's final state: numerics, modes, draws, the vehicle
//! balance, the attack, the detection outcome, the traffic impact and the supervisor's switches.
//!
//! Detection: the alarms after the warm-up; the first at or after the attack's effective time
//! `t_e` (`delay = first - t_e`); the alarms before `t_e` (false alarms); and the first at or
//! after `earliest_visible_s = t_e + L/v*` (the outlet cannot see an inlet change earlier).

use rampguard_control::AttackKind;
use rampguard_model::{mode_index, time_reached};
use rampguard_schema::{
    AttackSummary, Conservation, DetectionSummary, Impact, ModeSummary, NumericsSummary, Summary,
    SwitchSummary, UncertaintySummary,
};

use super::{Recorder, Simulation};

/// The summary of `sim` as it stands.
pub fn summary<R: Recorder>(sim: &Simulation<R>) -> Summary {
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
    let at = &sc.attack;
    let effective_s = sim.effective_time();
    // the earliest time the outlet sensor can see an inlet change: effective + L / v*
    let earliest_visible_s = effective_s.map(|te| {
        let m = sim.schedule.mode_at_any(te);
        te + sc.segment.length / sim.consts[mode_index(m)].v_star
    });
    let detection = sim.detection.as_ref().map(|d| {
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
        DetectionSummary {
            rule: s.rule.name().to_string(),
            threshold: s.active_threshold(),
            warmup_s: warm,
            first_alarm_s,
            delay_s: first_alarm_s.zip(effective_s).map(|(a, e)| a - e),
            detected: first_alarm_s.is_some(),
            alarms_before_effective: before,
            first_causal_alarm_s: earliest_visible_s
                .and_then(|tv| after_warm.iter().copied().find(|&t| time_reached(t, tv))),
            alarms: after_warm,
            earliest_visible_s,
        }
    });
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
        warnings,
    }
}
