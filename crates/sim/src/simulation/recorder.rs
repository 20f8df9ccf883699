//! What a run keeps, as a type parameter of the loop: [`crate::Simulation`]`<R: Recorder>` calls
//! [`Recorder::record`] once per loop step with a [`StepView`] of everything the loop used at that
//! time. The call is monomorphized (no virtual call per step); `()` records nothing.
//!
//! - [`RunRecorder`]: the time series (every `output.dt`) and the space-time fields (every
//!   `output.fields_dt`, every `output.fields_dx`), for `rampguard run` and `simulate`;
//! - [`ResidualRecorder`]: the residual statistic `r` of every loop step, for calibration and
//!   campaigns (their false-alarm rates and ROC maxima are computed from it afterwards).

use rampguard_detect::Hypothesis;
use rampguard_model::ArzPlant;
use serde::Serialize;

use crate::Scenario;

/// The detector part of a step.
#[derive(Debug, Clone, Copy)]
pub struct DetectionView<'a> {
    /// The residual statistic `r` (backstepping: `min_j |zeta_j|`).
    pub r: f64,
    /// The statistic the decision rule thresholds.
    pub stat: f64,
    /// The generator's components (`zeta_j`, or one statistic per hypothesis).
    pub components: &'a [f64],
    /// Index of the component that decided `r`.
    pub best: usize,
    /// Its hypothesis (backstepping: the mode of the best-matching observer).
    pub hypothesis: Hypothesis,
    /// Whether that hypothesis names the law the meter applies at this step (isolation).
    pub names_applied_law: bool,
    /// The rule's decision (true while it says "attack").
    pub decision: bool,
}

/// The loop's signals at one sample `t_k` (what a timeseries row holds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Signals {
    /// Time `t_k` \[s\].
    pub t: f64,
    /// True traffic mode.
    pub alpha: u32,
    /// Supervisor's command.
    pub sigma: u32,
    /// Command the meter received.
    pub sigma_applied: u32,
    /// Mainline flow [veh/s].
    pub q_s: f64,
    /// Ramp control of the nominal command [veh/s].
    pub u_nominal: f64,
    /// Ramp control applied [veh/s].
    pub u_applied: f64,
    /// Inlet demand `q_s + u_applied` [veh/s].
    pub q_in: f64,
    /// Outflow `q(L)` [veh/s].
    pub y: f64,
    /// Measured outflow [veh/s].
    pub y_meas: f64,
}

/// Everything the loop used at one sample `t_k`.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// Loop step index `k`.
    pub k: usize,
    /// The loop's period \[s\].
    pub dt: f64,
    /// True for the run's last sample.
    pub last: bool,
    /// The signals.
    pub signals: Signals,
    /// Measured sensor readings, in channel order.
    pub readings: &'a [f64],
    /// Noise-free sensor readings, in channel order.
    pub clean: &'a [f64],
    /// Which channels delivered a reading (false: a dropout; the reading is the last one held).
    pub fresh: &'a [bool],
    /// Detector outputs (runs with detection).
    pub detection: Option<DetectionView<'a>>,
    /// The demand the detectors were fed as `q_s` (the mainline's; with the physical meter
    /// plus `r*_sigma`, what the intended command is added to) [veh/s].
    pub q_s_fed: f64,
    /// With the physical meter, the most the ramp could release over the step, as the
    /// detectors were told [veh/s].
    pub ramp_cap: Option<f64>,
    /// The plant at `t_k` (before the step to `t_{k+1}`).
    pub plant: &'a ArzPlant,
}

/// A consumer of the loop's steps.
pub trait Recorder: Clone {
    /// Called once per loop step, in time order.
    fn record(&mut self, step: &StepView<'_>);
}

/// Records nothing.
impl Recorder for () {
    #[inline]
    fn record(&mut self, _: &StepView<'_>) {}
}

/// The detector part of a recorded sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionSample {
    /// The residual statistic `r` (backstepping: `min_j |zeta_j|`) [veh/s].
    pub r: f64,
    /// The statistic the decision rule thresholds.
    pub r_stat: f64,
    /// The generator's components (`zeta_j` per observer, mode order [veh/s]).
    pub zeta: Vec<f64>,
    /// The hypothesis of the component that decided `r` (backstepping: the minimizing
    /// observer's mode); written as its id or `previous`.
    pub best_detector: Hypothesis,
    /// The rule's decision (1 while it says "attack").
    pub alarm: bool,
}

/// One time-series sample (the values the loop used at time `t`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// The loop's signals.
    #[serde(flatten)]
    pub signals: Signals,
    /// Ramp queue \[veh\].
    pub queue: f64,
    /// Measured sensor readings, in channel order.
    pub readings: Vec<f64>,
    /// Detector outputs (runs with detection).
    pub detection: Option<DetectionSample>,
}

/// One sampled cell of the space-time fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FieldSample {
    /// Time \[s\].
    pub t: f64,
    /// Cell centre \[m\].
    pub x: f64,
    /// Density [veh/m].
    pub rho: f64,
    /// Flux [veh/s].
    pub q: f64,
    /// Velocity [m/s].
    pub v: f64,
}

/// The time series and the fields of a run.
#[derive(Debug, Clone, Default)]
pub struct RunRecorder {
    ts_dt: f64,
    fields_dt: f64,
    stride: usize,
    next_ts: f64,
    next_fields: f64,
    /// The samples, every `output.dt`.
    pub timeseries: Vec<Sample>,
    /// The field samples, every `output.fields_dt` and every `stride`-th cell.
    pub fields: Vec<FieldSample>,
}

impl RunRecorder {
    /// The recorder of `scenario`'s `[output]` (on the plant's grid). A sample is taken at the
    /// first loop step with `t + dt/2 >= next`, then `next` moves on by the interval (so the
    /// recorded times are the loop's, within half a step of the grid).
    pub fn new(scenario: &Scenario) -> Self {
        let n = (scenario.numerics.t_end / scenario.output.dt).min(1e6) as usize + 2;
        Self {
            timeseries: Vec::with_capacity(n),
            ..Self::new_sized(scenario)
        }
    }

    /// [`RunRecorder::new`] for a run whose samples are taken out as it goes
    /// ([`crate::output::RunStream::drain`]): nothing preallocated for the whole run.
    pub fn streaming(scenario: &Scenario) -> Self {
        Self::new_sized(scenario)
    }

    /// The sampling state of `scenario`'s recorder, with empty buffers.
    fn new_sized(scenario: &Scenario) -> Self {
        let o = &scenario.output;
        let dx = rampguard_model::Grid::with_dx(scenario.segment.length, scenario.numerics.dx).dx;
        Self {
            ts_dt: o.dt,
            fields_dt: o.fields_dt,
            stride: ((o.fields_dx / dx).round() as usize).max(1),
            next_ts: 0.0,
            next_fields: 0.0,
            timeseries: Vec::new(),
            fields: Vec::new(),
        }
    }
}

impl Recorder for RunRecorder {
    fn record(&mut self, s: &StepView<'_>) {
        let half = 0.5 * s.dt;
        let t = s.signals.t;
        if t + half >= self.next_ts || s.last {
            self.timeseries.push(Sample {
                signals: s.signals,
                queue: s.plant.queue(),
                readings: s.readings.to_vec(),
                detection: s.detection.map(|d| DetectionSample {
                    r: d.r,
                    r_stat: d.stat,
                    zeta: d.components.to_vec(),
                    best_detector: d.hypothesis,
                    alarm: d.decision,
                }),
            });
            advance(&mut self.next_ts, self.ts_dt, t + half);
        }
        if t + half >= self.next_fields || s.last {
            let p = s.plant;
            let rho = p.rho();
            let v = p.velocity();
            let x = p.centres();
            for j in (0..rho.len()).step_by(self.stride) {
                self.fields.push(FieldSample {
                    t,
                    x: x[j],
                    rho: rho[j],
                    q: rho[j] * v[j],
                    v: v[j],
                });
            }
            advance(&mut self.next_fields, self.fields_dt, t + half);
        }
    }
}

/// Moves the next sampling time `next` past `t` by whole `interval`s: the accumulated sum
/// `next += interval` while that takes at most 64 additions (every interval of at least a
/// 64th of the loop step, which is what the recorded times have always been), else one jump to
/// `(floor(t/interval) + 1) interval`, so that an interval far below the loop step costs O(1)
/// per step, never O(dt/interval).
pub(crate) fn advance(next: &mut f64, interval: f64, t: f64) {
    for _ in 0..64 {
        if *next > t {
            return;
        }
        *next += interval;
    }
    if *next <= t {
        *next = ((t / interval).floor() + 1.0) * interval;
        if *next <= t {
            *next += interval;
        }
    }
}

/// The residual statistic `r` of every loop step (empty without detection).
#[derive(Debug, Clone, Default)]
pub struct ResidualRecorder {
    /// `r(t_k)`, `k = 0..=steps`.
    pub r: Vec<f64>,
    /// Whether the most likely hypothesis at `t_k` names the law applied then.
    pub isolated: Vec<bool>,
}

impl Recorder for ResidualRecorder {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        if let Some(d) = s.detection {
            self.r.push(d.r);
            self.isolated.push(d.names_applied_law);
        }
    }
}

/// Two recorders side by side: both see every step, `A` first.
impl<A: Recorder, B: Recorder> Recorder for (A, B) {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        self.0.record(s);
        self.1.record(s);
    }
}
