//! The operator's loop around a road that rampguard does not simulate (a microscopic simulator
//! such as SUMO, a test bench): [`ExternalPlantLoop`].
//!
//! Another program owns the road. At every loop step `t_k = k dt` (the scenario's loop period,
//! [`crate::Clock`]) it hands [`ExternalPlantLoop::step`] the [`Measurements`]: the outlet
//! reading `y_meas` the meter's law uses, the mainline demand `q_s` as the operator estimates it
//! (an upstream loop), the `[[sensors]]` channels' readings (each `None` when nothing was
//! delivered this step: it is held and marked not fresh) and the true mode `alpha` (only the
//! supervisor sees it, after its identification delay). The step then runs the operator's side
//! exactly as [`crate::Simulation::step`] does:
//!
//! 1. `sigma = supervisor.step(t_k, alpha)`;
//! 2. `sigma~ = channel.transmit(t_k, sigma)` (the scenario's `[attack]` on the command channel:
//!    the road's side, which this type may see);
//! 3. the meter: `U_sigma(y_meas)` (what the operator expects), `U_sigma~(y_meas)` (what it
//!    applies), `q_in = q_s + U_sigma~`;
//! 4. the residual generator on the [`MonitorSample`] `(t_k, sigma, U_sigma, q_s, readings,
//!    fresh)`, then the decision rule.
//!
//! It returns what the meter applies ([`LoopStep`]: the ramp command `U_sigma~` [veh/s] and the
//! inflow demand `q_in`). The operator's parts are built from
//! [`crate::knowledge()`]`(&scenario)` through [`rampguard_operator::Operator`] only, as in a run.
//!
//! [`ExternalPlantLoop::finish`] writes the records of a run: `summary.json` (the detection
//! outcome against the causal bound the caller measured on its own nominal twin, else the
//! transport estimate), `timeseries.csv` (every `output.dt`; `y` is the measured outlet flow,
//! `queue` 0: the road's own state is the other program's; no `fields.csv`), `scenario.toml` and `inputs.jsonl` (`null` for an undelivered reading), so `rampguard replay
//! DIR | rampguard monitor ...` and `rampguard report DIR` work on it. The vehicle balance and
//! the impact are the other program's to measure: `summary.json` counts only the outflow and the
//! demand integrated from the measurements, and says so in its warnings.
//!
//! Fed the readings a rampguard run of the same scenario recorded, it reproduces that run's
//! commands, residuals and alarms bit for bit (`tests/external_plant.rs`).

use std::path::Path;
use std::sync::Arc;

use rampguard_attack::Channel;
use rampguard_control::{RampMeter, Supervisor};
use rampguard_detect::{Hypothesis, MonitorSample};
use rampguard_model::{FieldError, ModeConstants, SensorLayout, field::num, mode_index};
use rampguard_schema::{
    AttackSummary, Conservation, Draws, Impact, InputsHeader, ModeSummary, NumericsSummary,
    Summary, SwitchSummary, UncertaintySummary,
};

use crate::clock::Clock;
use crate::knowledge;
use crate::output::{RunDir, RunDirError, write_outputs};
use crate::scenario::Scenario;
use crate::schedule::ModeSchedule;
use crate::simulation::Detection;
use crate::simulation::recorder::advance;
use crate::simulation::summary::{
    CausalBound, detection_summary, model_summary, sensor_summaries, units,
};
use crate::simulation::{
    DetectionSample, InputsLog, InputsRecorder, Prepared, RunResult, Sample, Signals, SimError,
    prepare,
};

/// What the road delivered at one loop step (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements<'a> {
    /// The outlet flow the meter's law reads, `y_meas` [veh/s]; `None`: not delivered (the last
    /// one is held; before the first, the initial mode's set point `q*`).
    pub y: Option<f64>,
    /// The mainline demand `q_s` as the operator estimates it [veh/s]; `None`: held (before the
    /// first, `q*` of the initial mode).
    pub q_s: Option<f64>,
    /// Every sensor channel's reading, in channel order ([`ExternalPlantLoop::channels`]);
    /// `None`: not delivered this step (held, not fresh; before the first delivery, 0).
    pub readings: &'a [Option<f64>],
    /// The true traffic mode `alpha` (1-based), which only the supervisor sees, late.
    pub mode: u32,
}

/// What one step decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopStep {
    /// The step's time `t_k` \[s\].
    pub t: f64,
    /// The supervisor's intended mode `sigma`.
    pub sigma: u32,
    /// The mode whose law the meter applies, `sigma~` (the channel's output).
    pub sigma_applied: u32,
    /// `U_sigma(y_meas)`: the command the operator expects [veh/s].
    pub u_nominal: f64,
    /// `U_sigma~(y_meas)`: the ramp command the meter applies [veh/s] (signed; clamped to the
    /// meter's bounds).
    pub u_applied: f64,
    /// The inflow demand at `x = 0`, `q_s + u_applied` [veh/s] (not clipped).
    pub q_in: f64,
    /// The residual statistic `r` (`None` without a detector).
    pub r: Option<f64>,
    /// The decision rule's verdict (true while it says "attack").
    pub alarm: bool,
}

/// The operator's loop around an external road (see the module documentation).
#[derive(Debug, Clone)]
pub struct ExternalPlantLoop {
    scenario: Arc<Scenario>,
    prepared: Prepared,
    clock: Clock,
    k: usize,
    consts: Vec<ModeConstants>,
    layout: SensorLayout,
    /// the cell size sensor positions are resolved on \[m\]
    grid_dx: f64,
    columns: Vec<String>,
    schedule: ModeSchedule,
    meter: RampMeter,
    supervisor: Supervisor,
    channel: Channel,
    detection: Option<Detection>,
    y: f64,
    q_s: f64,
    readings: Vec<f64>,
    fresh: Vec<bool>,
    inputs: InputsRecorder,
    timeseries: Vec<Sample>,
    next_ts: f64,
    outflow: f64,
    demanded: f64,
}

fn refused(path: impl Into<String>, value: impl Into<String>, rule: impl Into<String>) -> SimError {
    SimError::Invalid(vec![FieldError::new(path, value, rule)])
}

/// A delivered reading must be finite and non-negative (flows, speeds, densities).
fn check(path: &str, v: Option<f64>) -> Result<Option<f64>, SimError> {
    match v {
        Some(x) if !(x.is_finite() && x >= 0.0) => Err(refused(
            path,
            num(x),
            "must be a finite reading >= 0 (or None: not delivered)",
        )),
        v => Ok(v),
    }
}

impl ExternalPlantLoop {
    /// The operator's loop of `scenario` (validated as for a run), with its detector when
    /// `detect`.
    pub fn new(scenario: &Scenario, detect: bool) -> Result<Self, SimError> {
        let prepared = prepare(scenario)?;
        let clock = Clock::of(scenario).map_err(SimError::Invalid)?;
        let knowledge = knowledge(scenario)?;
        let grid_dx = knowledge.grid().dx;
        let operator = rampguard_operator::Operator::new(knowledge)
            .map_err(|e| SimError::Invalid(e.into()))?;
        let consts = operator.constants().to_vec();
        let alpha = scenario.schedule.initial_mode;
        let meter = operator.meter().map_err(|e| SimError::Invalid(e.into()))?;
        let supervisor = operator
            .supervisor(alpha)
            .map_err(|e| SimError::Invalid(e.into()))?;
        let channel = Channel::new(scenario.attack, consts.len() as u32)?;
        let detection = if detect {
            Some(Detection {
                generator: operator
                    .generator()
                    .map_err(|e| SimError::Invalid(e.into()))?,
                decision: operator
                    .decision()
                    .map_err(|e| SimError::Invalid(e.into()))?,
                alarms: Vec::new(),
                alarm_hypotheses: Vec::new(),
                hypothesis: None,
            })
        } else {
            None
        };
        let layout = operator.layout().clone();
        let columns = operator.columns();
        let m = columns.len();
        let q0 = consts[mode_index(alpha)].q_star;
        Ok(Self {
            scenario: Arc::new(scenario.clone()),
            prepared,
            clock,
            k: 0,
            consts,
            layout,
            grid_dx,
            columns,
            schedule: ModeSchedule::new(&scenario.schedule),
            meter,
            supervisor,
            channel,
            detection,
            y: q0,
            q_s: q0,
            readings: vec![0.0; m],
            fresh: vec![false; m],
            inputs: InputsRecorder {
                channels: m,
                ..Default::default()
            },
            timeseries: Vec::new(),
            next_ts: 0.0,
            outflow: 0.0,
            demanded: 0.0,
        })
    }

    /// The loop period `dt` \[s\]: the other program steps its road by `dt` between calls.
    pub fn dt(&self) -> f64 {
        self.clock.loop_dt
    }

    /// The time of the next step, `k dt` \[s\].
    pub fn time(&self) -> f64 {
        self.clock.time(self.k)
    }

    /// The number of loop steps of the scenario (`t_end / dt`; the loop takes `steps + 1`).
    pub fn steps(&self) -> usize {
        self.clock.steps
    }

    /// True once the step at `t_end` was taken.
    pub fn done(&self) -> bool {
        self.k > self.clock.steps
    }

    /// The sensor channels' names (`flow_1000m`, ...), the order of
    /// [`Measurements::readings`].
    pub fn channels(&self) -> &[String] {
        &self.columns
    }

    /// The sensors resolved into channels (positions, quantities).
    pub fn layout(&self) -> &SensorLayout {
        &self.layout
    }

    /// The meter's bounds on the ramp command `(u_min, u_max)` [veh/s].
    pub fn ramp_bounds(&self) -> (Option<f64>, Option<f64>) {
        let law = self.meter.laws().first();
        (law.and_then(|l| l.u_min), law.and_then(|l| l.u_max))
    }

    /// The first time the meter applied another law than the supervisor's (`None`: never).
    pub fn effective_time(&self) -> Option<f64> {
        self.channel.effective_time()
    }

    /// Every alarm (rising edge of the decision) so far \[s\].
    pub fn alarms(&self) -> &[f64] {
        self.detection.as_ref().map_or(&[], |d| d.alarms.as_slice())
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// One loop step at `t_k` (see the module documentation). Refused, naming the field: a
    /// reading count other than the channels', a negative or non-finite reading, a mode outside
    /// `1..=m`, a step after `t_end`.
    pub fn step(&mut self, m: &Measurements<'_>) -> Result<LoopStep, SimError> {
        if self.done() {
            return Err(refused(
                "t",
                num(self.time()),
                format!(
                    "the loop ended at numerics.t_end = {}",
                    num(self.scenario.numerics.t_end)
                ),
            ));
        }
        if m.readings.len() != self.columns.len() {
            return Err(refused(
                "readings",
                m.readings.len().to_string(),
                format!(
                    "must hold one value per channel ({}: {})",
                    self.columns.len(),
                    self.columns.join(", ")
                ),
            ));
        }
        let n_modes = self.consts.len() as u32;
        if !(1..=n_modes).contains(&m.mode) {
            return Err(refused(
                "mode",
                m.mode.to_string(),
                format!("must be a mode id in 1..={n_modes}"),
            ));
        }
        let y = check("y", m.y)?;
        let q_s = check("q_s", m.q_s)?;
        for (i, r) in m.readings.iter().enumerate() {
            check(&format!("readings[{i}] ({})", self.columns[i]), *r)?;
        }
        if let Some(y) = y {
            self.y = y;
        }
        if let Some(q) = q_s {
            self.q_s = q;
        }
        for (i, r) in m.readings.iter().enumerate() {
            self.fresh[i] = r.is_some();
            if let Some(v) = r {
                self.readings[i] = *v;
            }
        }
        let dt = self.clock.loop_dt;
        let k = self.k;
        let t = self.clock.time(k);
        let sigma = self.supervisor.step(t, m.mode);
        let sigma_applied = self.channel.transmit(t, sigma);
        let (y_meas, q_s) = (self.y, self.q_s);
        let out = self.meter.command(sigma, sigma_applied, y_meas, q_s);
        let before_switch = self.supervisor.switches().last().map_or(sigma, |s| s.from);
        let det = match self.detection.as_mut() {
            Some(d) => Some(d.observe(
                &MonitorSample {
                    t,
                    sigma,
                    u_intended: out.u_nominal,
                    q_s,
                    readings: &self.readings,
                    fresh: Some(&self.fresh),
                    ramp_cap: None,
                },
                before_switch,
                sigma_applied,
            )?),
            None => None,
        };
        // the detector's inputs (inputs.jsonl)
        let rec = &mut self.inputs;
        rec.t.push(t);
        rec.sigma.push(sigma);
        rec.u_nominal.push(out.u_nominal);
        rec.q_s.push(q_s);
        rec.ramp_cap.push(None);
        rec.readings.extend_from_slice(&self.readings);
        rec.fresh.extend_from_slice(&self.fresh);
        // the time series, every output.dt (as a run's recorder samples it)
        let last = k == self.clock.steps;
        let half = 0.5 * dt;
        if t + half >= self.next_ts || last {
            let detection = match (&self.detection, det) {
                (Some(d), Some((r, stat, decision, _))) => Some(DetectionSample {
                    r,
                    r_stat: stat,
                    zeta: d.generator.last().components.clone(),
                    best_detector: d.hypothesis.map_or(Hypothesis::Mode(1), |(_, h)| h),
                    alarm: decision,
                }),
                _ => None,
            };
            self.timeseries.push(Sample {
                signals: Signals {
                    t,
                    alpha: m.mode,
                    sigma,
                    sigma_applied,
                    q_s,
                    u_nominal: out.u_nominal,
                    u_applied: out.u_applied,
                    q_in: out.q_demand,
                    y: y_meas,
                    y_meas,
                },
                queue: 0.0,
                readings: self.readings.clone(),
                detection,
            });
            advance(&mut self.next_ts, self.scenario.output.dt, t + half);
        }
        if !last {
            self.outflow += y_meas * dt;
            self.demanded += out.q_demand.max(0.0) * dt;
        }
        self.k += 1;
        Ok(LoopStep {
            t,
            sigma,
            sigma_applied,
            u_nominal: out.u_nominal,
            u_applied: out.u_applied,
            q_in: out.q_demand,
            r: det.map(|d| d.0),
            alarm: det.is_some_and(|d| d.2),
        })
    }

    /// The summary (the causal bound measured by the caller against its nominal twin when
    /// `measured_bound` is `Some`: `Some(None)` when the sensors never departed), the time
    /// series and the detector's inputs.
    pub fn into_result(self, measured_bound: Option<Option<f64>>) -> (RunResult, InputsLog) {
        let sc = &*self.scenario;
        let effective_s = self.channel.effective_time();
        let bound = CausalBound::of(
            sc,
            &self.layout,
            &self.schedule,
            &self.consts,
            effective_s,
            measured_bound,
        );
        let detection = self
            .detection
            .as_ref()
            .map(|d| detection_summary(sc, d, effective_s, &bound));
        let mut warnings: Vec<String> = self
            .prepared
            .warnings
            .iter()
            .map(ToString::to_string)
            .collect();
        warnings.push(
            "external plant: the road was simulated by another program; conservation and \
             impact hold only the outflow and the demand integrated from the measurements"
                .to_string(),
        );
        let modes = self
            .consts
            .iter()
            .enumerate()
            .map(|(i, c)| ModeSummary {
                id: i as u32 + 1,
                constants: *c,
                k: sc.control.gains[i],
                k_crit: self.prepared.k_crit.get(i).copied().flatten(),
            })
            .collect();
        let at = &sc.attack;
        let steps_taken = self.k.saturating_sub(1);
        let summary = Summary {
            // the meter's bound times are the other program's to report (not counted here)
            meter: None,
            scenario: sc.name.clone(),
            seed: sc.seed,
            numerics: NumericsSummary {
                dx: self.grid_dx,
                dt: self.clock.loop_dt,
                order: sc.numerics.order,
                cfl: sc.numerics.cfl,
                steps: steps_taken,
                substepped_steps: 0,
                substeps: 0,
            },
            modes,
            uncertainty: UncertaintySummary {
                enabled: false,
                draws: Draws {
                    rng: "external plant".to_string(),
                    seed: sc.seed,
                    mainline_phase: None,
                    v_f_offsets: vec![0.0; self.consts.len()],
                    forcing_phase: None,
                },
            },
            conservation: Conservation {
                vehicles_start: 0.0,
                vehicles_end: 0.0,
                inflow: self.demanded,
                demanded: self.demanded,
                outflow: self.outflow,
                queue_start: 0.0,
                queue_end: 0.0,
                source: 0.0,
                relative_error: 0.0,
            },
            attack: AttackSummary {
                kind: at.kind,
                onset_s: (at.kind != rampguard_attack::AttackKind::None)
                    .then_some(at.onset_s)
                    .flatten(),
                effective_s,
            },
            detection,
            impact: Impact {
                vehicle_hours_road: 0.0,
                vehicle_hours_queue: 0.0,
                vehicle_hours_total: 0.0,
                max_queue_veh: 0.0,
                min_spacing_last_cell_m: 0.0,
                vehicles_out: self.outflow,
            },
            supervisor_switches: self
                .supervisor
                .switches()
                .iter()
                .map(|s| SwitchSummary {
                    t: s.t,
                    from: s.from,
                    to: s.to,
                })
                .collect(),
            fallback_steps: 0,
            source_limited_steps: 0,
            warnings,
            defaulted_sections: Vec::new(),
            sensors: sensor_summaries(sc, &self.layout, false),
            units: units(),
            version: format!("rampguard {}", env!("CARGO_PKG_VERSION")),
            model: Some(model_summary(sc)),
            plant: None,
        };
        let components = self
            .detection
            .as_ref()
            .map(|d| d.generator.labels())
            .unwrap_or_default();
        let header = InputsHeader::new(&sc.name, sc.seed, self.clock.loop_dt, self.columns.clone())
            .with_periods(crate::build::channel_periods(sc));
        let result = RunResult {
            scenario: sc.clone(),
            summary,
            timeseries: self.timeseries,
            fields: Vec::new(),
            components,
            channels: self.columns,
        };
        (
            result,
            InputsLog {
                header,
                inputs: self.inputs,
            },
        )
    }

    /// Writes the run directory `dir` (see the module documentation; locked and staged as a
    /// run's, [`RunDir`]; another scenario's directory refused unless `force`) and returns the
    /// summary.
    pub fn finish(
        self,
        dir: &Path,
        measured_bound: Option<Option<f64>>,
        force: bool,
    ) -> Result<Summary, RunDirError> {
        let mut run_dir = RunDir::open(dir, &self.scenario, force)?;
        let (result, inputs) = self.into_result(measured_bound);
        let io = |what, source| RunDirError::Io {
            what,
            path: dir.display().to_string(),
            source,
        };
        write_outputs(run_dir.staging(), &result).map_err(|e| io("write into", e))?;
        // no space-time fields: the road's state is the other program's (the report skips
        // the heatmaps when fields.csv is absent)
        std::fs::remove_file(run_dir.staging().join("fields.csv"))
            .map_err(|e| io("remove fields.csv from", e))?;
        inputs
            .write_file(&run_dir.staging().join("inputs.jsonl"))
            .map_err(|e| io("write inputs.jsonl into", e))?;
        run_dir.commit()?;
        Ok(result.summary)
    }
}
