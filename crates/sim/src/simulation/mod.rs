//! The closed-loop time loop: schedule -> supervisor -> channel -> sensors -> meter -> detector
//! -> plant.
//!
//! [`Simulation`] is the one type that owns the loop; [`Simulation::step`] advances one loop
//! period `dt` ([`crate::clock`]). At `t_k = k dt`:
//! 1. `alpha = alpha(t_k)` (a change sets the plant's diagram, with the mode's drawn `v_f`
//!    offset, and outlet density `rho*`);
//! 2. `sigma = supervisor.step(t_k, alpha)`;
//! 3. the sensors read the plant: `y = q(L)`, `y_meas = y (1 + e)` and every channel;
//! 4. `q_s = b (1 + offset + a sin(2 pi t/P + phi))`, `b` the mode's `q*_alpha` or `[demand]`'s
//!    profile; `sigma~ = channel.transmit(t_k,
//!    sigma)` and the meter gives `q_in = q_s + U` (`U` of the applied command; the nominal one
//!    is what the monitor expects), or with the physical meter `q_in = q_s + r`, `r = clip(r* +
//!    U, r_min, r_max)` from the ramp queue ([`ramp`]; the monitor is fed `q_s + r*_sigma`);
//!    or an external controller's command passes its own channel
//!    ([`external`]);
//! 5. the residual generator takes what the monitor knows (`sigma`, `U_sigma`, `q_s`, the
//!    readings), the decision rule its statistic;
//! 6. the impact accounts and the recorder see the step;
//! 7. the plant advances to `t_{k+1}` with `q_in` held and the forcing.
//!
//! It reads no settings: everything it needs was built once ([`crate::build`]). It is `Clone`,
//! so a run can be forked (an attacked case and its nominal twin share everything before the
//! attack can act).

pub mod external;
pub mod inputs;
pub mod metrics;
pub mod prepare;
pub mod ramp;
pub mod recorder;
pub mod summary;

use std::sync::Arc;

use rampguard_attack::{AgentChannel, AttackSettings, Channel};
use rampguard_control::{RampMeter, Supervisor};
use rampguard_detect::{Decision, DetectError, Hypothesis, MonitorSample, ResidualGenerator};
use rampguard_model::{
    ArzPlant, Forcing, FundamentalDiagram, ModeConstants, StepError, mode_index,
};
use rampguard_schema::{Draws, Summary};

use crate::clock::Clock;
use crate::scenario::{FieldError, Scenario, ScenarioError, Warning};
use crate::schedule::ModeSchedule;
use crate::sensors::SensorSuite;
use crate::uncertainty::{MainlineDemand, SinusoidalForcing};

pub use inputs::{InputsLog, InputsRecorder};
pub use metrics::ImpactAccumulator;
pub use prepare::{Prepared, critical_gains, prepare, prepare_with};
pub use recorder::{
    DetectionSample, DetectionView, FieldSample, Recorder, ResidualRecorder, RunRecorder, Sample,
    Signals, StepView,
};

/// Why a run could not be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The scenario is invalid (every violated rule).
    #[error("{}", ScenarioError::Invalid(.0.clone()))]
    Invalid(Vec<FieldError>),
    /// The plant broke down numerically.
    #[error("numerical breakdown: {0}")]
    Step(#[from] StepError),
    /// The residual generator broke down numerically.
    #[error("detector breakdown: {0}")]
    Detect(DetectError),
}

impl From<rampguard_control::ControlError> for SimError {
    fn from(e: rampguard_control::ControlError) -> Self {
        SimError::Invalid(e.into())
    }
}

impl From<rampguard_attack::AttackError> for SimError {
    fn from(e: rampguard_attack::AttackError) -> Self {
        SimError::Invalid(e.into())
    }
}

/// The detection part of a run: the generator, the rule and the alarms so far.
#[derive(Debug, Clone)]
pub(crate) struct Detection {
    pub(crate) generator: Box<dyn ResidualGenerator>,
    pub(crate) decision: Decision,
    pub(crate) alarms: Vec<f64>,
    /// at each alarm: the generator's most likely hypothesis, and whether it names the law the
    /// meter applied then ([`Hypothesis::Previous`] resolved to the command before the
    /// supervisor's last switch)
    pub(crate) alarm_hypotheses: Vec<(Hypothesis, bool)>,
    /// the hypothesis of component `best` of the last step (`None` before the first)
    pub(crate) hypothesis: Option<(usize, Hypothesis)>,
}

impl Detection {
    /// The generator fed `sample`, then the decision rule: `(r, stat, decision, correct)`, where
    /// `correct` says whether the most likely hypothesis names the law the meter applies
    /// (`sigma_applied`; [`Hypothesis::Previous`] resolved to `before_switch`, the command
    /// before the supervisor's last switch). An alarm is kept with its hypothesis.
    #[inline]
    pub(crate) fn observe(
        &mut self,
        sample: &MonitorSample<'_>,
        before_switch: u32,
        sigma_applied: u32,
    ) -> Result<(f64, f64, bool, bool), SimError> {
        let res = self.generator.step(sample).map_err(SimError::Detect)?;
        let (r, best) = (res.r, res.best);
        let t = sample.t;
        let o = self.decision.update(t, r);
        let h = match self.hypothesis {
            Some((b, h)) if b == best => h,
            _ => {
                let h = self.generator.hypothesis(best);
                self.hypothesis = Some((best, h));
                h
            }
        };
        // does the most likely hypothesis name the law the meter applies now?
        let correct = h.law(before_switch) == sigma_applied;
        if o.alarm {
            self.alarms.push(t);
            self.alarm_hypotheses.push((h, correct));
        }
        Ok((r, o.stat, o.decision, correct))
    }
}

/// Everything a finished run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// The resolved scenario.
    pub scenario: Scenario,
    /// Summary.
    pub summary: Summary,
    /// Time series.
    pub timeseries: Vec<Sample>,
    /// Sampled fields.
    pub fields: Vec<FieldSample>,
    /// The residual generator's component names (timeseries columns), empty without detection.
    pub components: Vec<String>,
    /// The sensor channels' column names (`flow_1000m`, ...).
    pub channels: Vec<String>,
}

/// The closed loop of one scenario and seed, with recorder `R`.
#[derive(Debug, Clone)]
pub struct Simulation<R: Recorder = ()> {
    pub(crate) scenario: Arc<Scenario>,
    pub(crate) prepared: Arc<Prepared>,
    pub(crate) clock: Clock,
    pub(crate) k: usize,
    pub(crate) alpha: u32,
    /// the model's constants (the operator's set points; the demand `q_s` follows them)
    pub(crate) consts: Arc<Vec<ModeConstants>>,
    /// the road's constants at the nominal `v_f` (its equilibria: the forcing follows them)
    pub(crate) road_consts: Arc<Vec<ModeConstants>>,
    /// each mode's diagram with its drawn `v_f` offset
    pub(crate) diagrams: Arc<Vec<FundamentalDiagram>>,
    pub(crate) draws: Draws,
    pub(crate) schedule: ModeSchedule,
    pub(crate) mainline: MainlineDemand,
    /// The physical meter's ramp queue (`None`: the paper's meter).
    pub(crate) ramp: Option<ramp::RampQueue>,
    pub(crate) plant: ArzPlant,
    pub(crate) meter: RampMeter,
    pub(crate) supervisor: Supervisor,
    pub(crate) channel: Channel,
    pub(crate) sensors: SensorSuite,
    pub(crate) forcing: Option<SinusoidalForcing>,
    pub(crate) detection: Option<Detection>,
    pub(crate) impact: ImpactAccumulator,
    pub(crate) recorder: R,
    /// An external controller's channel, when one drives the meter ([`Simulation::set_ramp_rate`]).
    pub(crate) agent: Option<AgentChannel>,
    /// `(k, y, y_meas)` of a sensor read taken ahead of step `k` ([`Simulation::sense`]).
    pub(crate) sensed: Option<(usize, f64, f64)>,
}

impl<R: Recorder> Simulation<R> {
    /// Current time `k dt` \[s\].
    pub fn time(&self) -> f64 {
        self.clock.time(self.k)
    }

    /// The loop period \[s\].
    pub fn dt(&self) -> f64 {
        self.clock.loop_dt
    }

    /// Number of loop steps of the run.
    pub fn steps(&self) -> usize {
        self.clock.steps
    }

    /// True when the run has reached `t_end`.
    pub fn done(&self) -> bool {
        self.k > self.clock.steps
    }

    /// The recorder.
    pub fn recorder(&self) -> &R {
        &self.recorder
    }

    /// The recorder, to take out what it holds during a run (a streamed run's rows).
    pub fn recorder_mut(&mut self) -> &mut R {
        &mut self.recorder
    }

    /// The plant.
    pub fn plant(&self) -> &ArzPlant {
        &self.plant
    }

    /// The validation warnings of the scenario.
    pub fn warnings(&self) -> &[Warning] {
        &self.prepared.warnings
    }

    /// Replaces the channel's attack (to fork a run into attacked cases before the onset).
    pub fn set_attack(&mut self, attack: &AttackSettings) -> Result<(), SimError> {
        self.channel = Channel::new(*attack, self.consts.len() as u32)?;
        Arc::make_mut(&mut self.scenario).attack = *attack;
        Ok(())
    }

    /// Advances one loop step (the recorder sees the sample at the current time first).
    pub fn step(&mut self) -> Result<(), SimError> {
        if self.done() {
            return Ok(());
        }
        let dt = self.clock.loop_dt;
        let k = self.k;
        let t = self.clock.time(k);
        let mode = self.schedule.mode_at(t);
        if mode != self.alpha {
            self.alpha = mode;
            let i = mode_index(mode);
            let eq = self.road_consts[i];
            self.plant.set_diagram(self.diagrams[i], eq.rho_star);
            if let Some(f) = self.forcing.as_mut() {
                f.set_equilibrium(eq.q_star, eq.v_star);
            }
        }
        let alpha = self.alpha;
        let i = mode_index(alpha);
        let sigma = self.supervisor.step(t, alpha);
        let (y, y_meas) = self.read_sensors();
        let q_total = self.mainline.at(t, self.consts[i].q_star);
        let (q_s, arrivals) = match &self.ramp {
            Some(rq) => rq.split(t, q_total),
            None => (q_total, 0.0),
        };
        let (sigma_applied, mut out) = self.command(t, sigma, y_meas, q_s);
        // the physical meter: U sets the ramp's release; the monitor expects q_s + r* + U
        // and the operator's ramp loops (entrance and passage counts) tell the monitor what the
        // ramp holds: its queue over the step plus its arrivals
        let (release, q_s_monitor, ramp_cap) = match &self.ramp {
            Some(rq) => {
                let r = rq.release(mode_index(sigma_applied), out.u_applied, arrivals, dt);
                out.q_demand = q_s + r;
                (
                    r,
                    q_s + rq.r_star(mode_index(sigma)),
                    Some(rq.cap(arrivals, dt)),
                )
            }
            None => (0.0, q_s, None),
        };
        // detection: what the monitor knows, nothing else
        let before_switch = self.supervisor.switches().last().map_or(sigma, |s| s.from);
        let det = match self.detection.as_mut() {
            Some(d) => Some(d.observe(
                &MonitorSample {
                    t,
                    sigma,
                    u_intended: out.u_nominal,
                    q_s: q_s_monitor,
                    readings: self.sensors.measured(),
                    fresh: Some(self.sensors.fresh()),
                    ramp_cap,
                },
                before_switch,
                sigma_applied,
            )?),
            None => None,
        };
        self.impact.observe(&self.plant, dt);
        let last = k == self.clock.steps;
        let detection = match (&self.detection, det) {
            (Some(d), Some((r, stat, decision, correct))) => Some(DetectionView {
                r,
                stat,
                components: &d.generator.last().components,
                best: d.hypothesis.map_or(0, |(b, _)| b),
                hypothesis: d.hypothesis.map_or(Hypothesis::Mode(1), |(_, h)| h),
                names_applied_law: correct,
                decision,
            }),
            _ => None,
        };
        self.recorder.record(&StepView {
            k,
            dt,
            last,
            signals: Signals {
                t,
                alpha,
                sigma,
                sigma_applied,
                q_s,
                u_nominal: out.u_nominal,
                u_applied: out.u_applied,
                q_in: out.q_demand,
                y,
                y_meas,
            },
            readings: self.sensors.measured(),
            clean: self.sensors.clean(),
            fresh: self.sensors.fresh(),
            detection,
            q_s_fed: q_s_monitor,
            ramp_cap,
            plant: &self.plant,
        });
        self.k += 1;
        if last {
            return Ok(());
        }
        let c = &self.scenario.control;
        self.impact
            .observe_meter(out.u_applied, out.q_demand, (c.u_min, c.u_max), dt);
        if let Some(rq) = self.ramp.as_mut() {
            // the delay counts both queues
            self.impact.queue_veh_s += rq.queue * dt;
            rq.advance(arrivals, release, dt);
        }
        let forcing = self.forcing.as_ref().map(|f| f as &dyn Forcing);
        let report = self.plant.step(out.q_demand, forcing)?;
        self.impact.outflow_veh += report.outflow;
        Ok(())
    }

    /// Runs to `t_end`; `progress(step, steps)` is called now and then.
    pub fn run_to_end(
        &mut self,
        progress: Option<&mut dyn FnMut(usize, usize)>,
    ) -> Result<(), SimError> {
        let mut progress = progress;
        let report_every = (self.clock.steps / 200).max(1);
        while !self.done() {
            self.step()?;
            if let Some(p) = progress.as_mut()
                && self.k.is_multiple_of(report_every)
            {
                p(self.k, self.clock.steps);
            }
        }
        Ok(())
    }

    /// Runs until the time reaches `t` (a fork point) or the end.
    pub fn run_until(&mut self, t: f64) -> Result<(), SimError> {
        while !self.done() && self.time() + 0.5 * self.dt() < t {
            self.step()?;
        }
        Ok(())
    }

    /// The summary of the run so far (causal bound: the transport estimate) and its recorder.
    pub fn finish(self) -> (Summary, R, Scenario) {
        self.finish_with_bound(None)
    }

    /// [`Simulation::finish`] with the causal bound measured against a nominal twin
    /// (`Some(None)`: measured, and the sensors never departed from the twin's).
    pub fn finish_with_bound(self, measured_bound: Option<Option<f64>>) -> (Summary, R, Scenario) {
        let summary = summary::summary(&self, measured_bound);
        let scenario = Arc::unwrap_or_clone(self.scenario);
        (summary, self.recorder, scenario)
    }
}

impl<R: Recorder> Simulation<R> {
    /// The summary and the recorded series of the [`RunRecorder`] that `split` takes out of the
    /// recorder, with whatever else `split` returns; the causal bound measured against a twin
    /// when there was one (`Some(None)`: measured, never departed).
    pub fn into_result_with<X>(
        self,
        measured_bound: Option<Option<f64>>,
        split: impl FnOnce(R) -> (RunRecorder, X),
    ) -> (RunResult, X) {
        let components = self.component_labels();
        let channels = self.sensor_columns();
        let (summary, rec, scenario) = self.finish_with_bound(measured_bound);
        let (rec, rest) = split(rec);
        let result = RunResult {
            scenario,
            summary,
            timeseries: rec.timeseries,
            fields: rec.fields,
            components,
            channels,
        };
        (result, rest)
    }

    /// [`Simulation::into_result_with`] keeping only the run recorder that `series` takes out.
    pub fn into_result(
        self,
        measured_bound: Option<Option<f64>>,
        series: impl FnOnce(R) -> RunRecorder,
    ) -> RunResult {
        self.into_result_with(measured_bound, |r| (series(r), ())).0
    }
}
