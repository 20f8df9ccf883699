//! The monitor: the operator's residual generator ([`rampguard_operator::Operator::generator`],
//! any detector kind) and decision rule ([`rampguard_detect::Decision`]), built from what the
//! operator knows ([`Knowledge`]) and fed one record at a time,
//! exactly as the batch loop feeds them ([`rampguard_detect::MonitorSample`]), with a documented
//! answer to every kind of bad input:
//!
//! | input | what the monitor does |
//! |---|---|
//! | a line that is not a JSON object, or a field that breaks its rule | **refuse** the line (error line, counted); state unchanged |
//! | a reading, `q_s` or `u_nominal` outside its plausible range ([`crate::Ranges`]: twice the physical bound, widened by the sensor's noise) | **refuse** (`implausible`) |
//! | `t` less than half a loop period after the previous record's | **refuse** (`early`) |
//! | a gap of `n >= 2` loop periods, at most `max_gap_s` | **hold**: `n - 1` samples repeat the previous record (zero-order hold), then the record |
//! | `t` off the feed's clock: not after the previous record's, or more than `max_gap_s` after it | **wait**: the record is kept aside; when the next record continues the old clock, it is **refused** (`backwards`, `jump`) and the feed goes on; when [`RESET_CONFIRM`] records in a row keep to its new clock, the detector and rule **reset** at the first of them (warm-up again; an alarm is cleared) |
//! | `\|t\|` beyond `2^40` loop periods (the period is no longer resolved) | **refuse** (`jump`) |
//! | a sensor absent or `null` | **hold** its last value (counted per channel); refused if it never had one |
//! | a header after the first record | **refuse** (`header`) |
//! | a header that cannot be read, or whose `dt` or `channels` differ from the scenario's | **refuse and stop** (`header`): the stream's configuration is not the scenario's, or unknown |
//! | the detector breaks down on a record | **refuse** (`detector`) and reset |
//! | the end of the feed with records kept aside | **refuse** them (`backwards`, `jump`): nothing confirmed their clock |
//!
//! Time: the generator and the rule see `t - t0`, `t0` the first record's time (or the reset's),
//! so a feed that starts at 0 (a replay) is fed exactly the batch loop's times and a live feed's
//! warm-up starts with its first record. Decision lines carry the record's own `t`.
//!
//! The monitor is built from a [`Knowledge`] alone: it cannot see a run's seed, draws, plant or
//! attack. The detectors draw no random numbers, so a feed's header `seed` is recorded
//! provenance and changes nothing here.

use rampguard_detect::{Decision, Hypothesis, MonitorSample, ResidualGenerator};
use rampguard_operator::feed::InputsHeader;
use rampguard_operator::feed::{FORMAT, VERSION};
use rampguard_operator::{Knowledge, Operator, OperatorError};

use crate::lines::{DecisionLine, EndLine, Event, Residuals};
use crate::record::{Line, Parser, Record, Refusal, RefusalKind};

/// The default longest gap filled by holding the previous record \[s\].
pub const DEFAULT_MAX_GAP_S: f64 = 5.0;

/// Records in a row that must keep to a new clock before the monitor resets to it: a single
/// record off the feed's clock (`t = 1e9`) is refused when the next one continues the old clock,
/// so one record cannot reset (and blind) the monitor. A reset costs `RESET_CONFIRM - 1` loop
/// periods of delay.
pub const RESET_CONFIRM: usize = 3;

/// Largest `|t|` accepted, in loop periods: beyond `2^40 dt`, `t` is resolved to less than
/// `2^-12 dt` (its last bit is `2^-52 |t|`), so loop periods could not be told apart.
pub const MAX_T_PERIODS: f64 = 1_099_511_627_776.0;

/// How the monitor treats its feed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorSettings {
    /// Longest gap between records filled by holding the previous one \[s\]; a longer gap resets
    /// the detector. At least two loop periods. Default [`DEFAULT_MAX_GAP_S`].
    pub max_gap_s: f64,
    /// Give every sample's residual components in its decision line (`--every`).
    pub residuals: bool,
}

impl Default for MonitorSettings {
    fn default() -> Self {
        Self {
            max_gap_s: DEFAULT_MAX_GAP_S,
            residuals: false,
        }
    }
}

/// Why a monitor could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MonitorError {
    /// The operator's side cannot be built from the knowledge (every problem, naming its path).
    #[error(transparent)]
    Operator(#[from] OperatorError),
    /// A setting of the monitor is out of range.
    #[error("{name} = {value}: {rule}")]
    Setting {
        /// The option (`max_gap_s`).
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        rule: String,
    },
}

/// The detector and its rule, running.
#[derive(Debug, Clone)]
struct Running {
    generator: Box<dyn ResidualGenerator>,
    decision: Decision,
}

/// The values of the last accepted record (what a held sample repeats).
#[derive(Debug, Clone)]
struct Last {
    t: f64,
    sigma: u32,
    u_nominal: f64,
    q_s: f64,
    ramp_cap: Option<f64>,
}

/// The online monitor of one road, built from what its operator knows.
#[derive(Debug, Clone)]
pub struct Monitor {
    operator: Operator,
    settings: MonitorSettings,
    dt: f64,
    columns: Vec<String>,
    labels: Vec<String>,
    parser: Parser,
    running: Option<Running>,
    /// the event of the next sample when the detector (re)starts
    next_event: Event,
    last: Option<Last>,
    /// every channel's current value and whether it ever had one
    readings: Vec<f64>,
    has_reading: Vec<bool>,
    /// which channels the sample being fed delivered (false: held over a `null` or a gap)
    fresh: Vec<bool>,
    origin: f64,
    alarm: bool,
    best: Option<(usize, Hypothesis)>,
    /// sensors the running detector has isolated
    faulty: usize,
    alarms: Vec<f64>,
    header_seen: bool,
    counts: EndLine,
    /// records off the feed's clock, waiting for confirmation (record, input line)
    pending: Vec<(Record, u64)>,
    /// refusals of kept-aside records decided by a later line (input line, refusal)
    late: Vec<(u64, Refusal)>,
}

impl Monitor {
    /// The monitor of the road `knowledge` describes (its detector is built once here to
    /// refuse a bad one at once).
    pub fn new(knowledge: Knowledge, settings: MonitorSettings) -> Result<Self, MonitorError> {
        let operator = Operator::new(knowledge)?;
        let dt = operator.knowledge().loop_dt;
        if !(settings.max_gap_s.is_finite() && settings.max_gap_s >= 2.0 * dt) {
            return Err(MonitorError::Setting {
                name: "max_gap_s",
                value: settings.max_gap_s,
                rule: format!("must be finite and at least two loop periods (2 x {dt} s)"),
            });
        }
        let columns = operator.columns();
        let n_modes = operator.constants().len() as u32;
        let mut counts = EndLine::new();
        counts.held_sensors = columns.iter().map(|c| (c.clone(), 0)).collect();
        let mut m = Self {
            parser: Parser::new(&columns, n_modes)
                .with_ranges(plausible_ranges(operator.knowledge())),
            readings: vec![0.0; columns.len()],
            has_reading: vec![false; columns.len()],
            fresh: vec![true; columns.len()],
            operator,
            settings,
            dt,
            columns,
            labels: Vec::new(),
            running: None,
            next_event: Event::Start,
            last: None,
            origin: 0.0,
            alarm: false,
            best: None,
            faulty: 0,
            alarms: Vec::new(),
            header_seen: false,
            counts,
            pending: Vec::new(),
            late: Vec::new(),
        };
        let running = m.build()?;
        m.labels = running.generator.labels();
        Ok(m)
    }

    fn build(&self) -> Result<Running, OperatorError> {
        let generator = self.operator.generator()?;
        let decision = self.operator.decision()?;
        Ok(Running {
            generator,
            decision,
        })
    }

    /// The loop period the records must come at \[s\].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The sensor channels a record carries (keys), in channel order.
    pub fn channels(&self) -> &[String] {
        &self.columns
    }

    /// The generator's component names (`zeta_1`, ...).
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// What the monitor knows.
    pub fn knowledge(&self) -> &Knowledge {
        self.operator.knowledge()
    }

    /// The decision state.
    pub fn alarm(&self) -> bool {
        self.alarm
    }

    /// The times \[s\] of every alarm raised so far.
    pub fn alarms(&self) -> &[f64] {
        &self.alarms
    }

    /// The counts so far (the end line).
    pub fn counts(&self) -> &EndLine {
        &self.counts
    }

    /// True when a header stopped the monitor (`counts().stopped` says why).
    pub fn stopped(&self) -> bool {
        self.counts.stopped.is_some()
    }

    /// Counts a decision line as written.
    pub fn count_written(&mut self) {
        self.counts.decisions += 1;
    }

    /// The record builder, for feeds that are not JSON text (Python dicts): `begin`, `field`
    /// each key, then [`Monitor::push_built`].
    pub fn parser(&mut self) -> &mut Parser {
        &mut self.parser
    }

    /// Takes input line `line` (1-based; blank lines are skipped): a header or a record.
    /// Returns the decision line of every sample it fed (one, or more after a held gap), or why
    /// the line was refused (counted).
    pub fn push_line(&mut self, line: u64, text: &str) -> Result<Vec<DecisionLine>, Refusal> {
        self.counts.lines += 1;
        self.late.clear();
        if text.trim().is_empty() {
            return Ok(Vec::new());
        }
        let result = self.check_running().and_then(|()| self.parser.parse(text));
        let result = match result {
            Ok(Line::Header(h)) => self.header(&h).map(|()| Vec::new()),
            Ok(Line::Record) => self.accept(line),
            Err(r) if r.kind == RefusalKind::Header && !self.header_seen && self.last.is_none() => {
                // a first-line header that cannot be read: the feed's dt and sensors cannot be
                // checked, so the feed is not read without them
                self.header_seen = true;
                self.counts.stopped = Some(r.message.clone());
                Err(r)
            }
            Err(r) => Err(r),
        };
        self.tally(result)
    }

    /// Takes the record built with [`Monitor::parser`] (`finish` is checked here) as input line
    /// `line`.
    pub fn push_built(&mut self, line: u64) -> Result<Vec<DecisionLine>, Refusal> {
        self.counts.lines += 1;
        self.late.clear();
        let result = self
            .check_running()
            .and_then(|()| self.parser.finish().map(|_| ()))
            .and_then(|()| self.accept(line));
        self.tally(result)
    }

    /// Counts a line that was refused before it could be read (too long, not UTF-8).
    pub fn refuse(&mut self, refusal: Refusal) -> Refusal {
        self.counts.lines += 1;
        self.late.clear();
        self.counts.refused += 1;
        *self.counts.errors.entry(refusal.kind.name()).or_default() += 1;
        refusal
    }

    fn tally(
        &mut self,
        result: Result<Vec<DecisionLine>, Refusal>,
    ) -> Result<Vec<DecisionLine>, Refusal> {
        if let Err(r) = &result {
            self.counts.refused += 1;
            *self.counts.errors.entry(r.kind.name()).or_default() += 1;
        }
        result
    }

    fn check_running(&self) -> Result<(), Refusal> {
        match &self.counts.stopped {
            Some(why) => Err(Refusal {
                kind: RefusalKind::Header,
                field: None,
                message: format!("the monitor has stopped: {why}"),
            }),
            None => Ok(()),
        }
    }

    /// A header: only before the first record; its `dt` and `channels` must be the knowledge's
    /// (else the monitor stops).
    fn header(&mut self, h: &InputsHeader) -> Result<(), Refusal> {
        let refuse =
            |field: &str, message: String| Refusal::field(RefusalKind::Header, field, message);
        if self.header_seen || self.counts.records > 0 {
            return Err(refuse(
                "rampguard",
                "a header is only accepted as the first record of a feed (refused)".into(),
            ));
        }
        self.header_seen = true;
        let fatal = |this: &mut Self, r: Refusal| {
            this.counts.stopped = Some(r.message.clone());
            r
        };
        if h.rampguard != FORMAT || h.version != VERSION {
            let r = refuse(
                if h.rampguard == FORMAT {
                    "version"
                } else {
                    "rampguard"
                },
                format!(
                    "header {{\"rampguard\": \"{}\", \"version\": {}}}: this monitor reads \
                     {{\"rampguard\": \"{FORMAT}\", \"version\": {VERSION}}}",
                    h.rampguard, h.version
                ),
            );
            return Err(fatal(self, r));
        }
        if !((h.dt - self.dt).abs() <= 1e-9 * self.dt) {
            let r = refuse(
                "dt",
                format!(
                    "the feed was recorded every {} s, the scenario's loop runs every {} s \
                     (check numerics.dx, numerics.dt, numerics.sample_dt): stopped",
                    h.dt, self.dt
                ),
            );
            return Err(fatal(self, r));
        }
        let mut a = h.channels.clone();
        let mut b = self.columns.clone();
        a.sort();
        b.sort();
        if a != b {
            let r = refuse(
                "channels",
                format!(
                    "the feed carries the sensors [{}], the scenario has [{}] (check \
                     [[sensors]]): stopped",
                    h.channels.join(", "),
                    self.columns.join(", ")
                ),
            );
            return Err(fatal(self, r));
        }
        Ok(())
    }

    /// The refusals of records kept aside (off the feed's clock) that the last line pushed
    /// decided (or [`Monitor::finish`]): `(input line, refusal)`, counted already. A stream
    /// writes them as error lines after each line; the next push clears them.
    pub fn take_late_refusals(&mut self) -> Vec<(u64, Refusal)> {
        std::mem::take(&mut self.late)
    }

    /// The end of the feed: records still kept aside are refused (nothing confirmed their
    /// clock); their refusals are then in [`Monitor::take_late_refusals`].
    pub fn finish(&mut self) {
        self.refuse_pending();
    }

    /// Refuses every record kept aside: `backwards` if it was not after the last accepted
    /// record, `jump` if it was too far after it.
    fn refuse_pending(&mut self) {
        let last_t = self.last.as_ref().map_or(f64::NEG_INFINITY, |l| l.t);
        for (rec, line) in std::mem::take(&mut self.pending) {
            let (kind, how) = if rec.t <= last_t {
                (RefusalKind::Backwards, "is not after")
            } else {
                (RefusalKind::Jump, "jumps more than --max-gap ahead of")
            };
            let r = Refusal::field(
                kind,
                "t",
                format!(
                    "t = {} s {how} the previous record's {last_t} s, and the records after it \
                     kept to the feed's clock: refused",
                    rec.t
                ),
            );
            self.refuse_late(line, r);
        }
    }

    /// Counts `refusal` of input line `line`, decided by a later line.
    fn refuse_late(&mut self, line: u64, refusal: Refusal) {
        self.counts.refused += 1;
        *self.counts.errors.entry(refusal.kind.name()).or_default() += 1;
        self.late.push((line, refusal));
    }

    /// Accepts the record in the parser: checks (no state changes before they pass), then the
    /// held samples of a gap, then the record; a record off the feed's clock is kept aside
    /// until the next records decide (see the module doc).
    fn accept(&mut self, line: u64) -> Result<Vec<DecisionLine>, Refusal> {
        let rec: &Record = self.parser.record();
        for (c, v) in rec.readings.iter().enumerate() {
            if v.is_none() && !self.has_reading[c] {
                let name = &self.columns[c];
                return Err(Refusal::field(
                    RefusalKind::Field,
                    name,
                    format!("{name} is missing and there is no earlier value to hold"),
                ));
            }
        }
        let max_t = MAX_T_PERIODS * self.dt;
        if !(rec.t.abs() <= max_t) {
            return Err(Refusal::field(
                RefusalKind::Jump,
                "t",
                format!(
                    "|t| = {} s exceeds 2^40 loop periods ({max_t} s): the loop period {} s \
                     is not resolved there",
                    rec.t.abs(),
                    self.dt
                ),
            ));
        }
        let rec = rec.clone();
        let Some(last_t) = self.last.as_ref().map(|l| l.t) else {
            // the first record of the feed, or the first after a breakdown: a new clock
            return self.feed_record(&rec, line).map(|d| vec![d]);
        };
        let on_clock = |t0: f64, t: f64| t - t0 > 0.0 && t - t0 <= self.settings.max_gap_s;
        if on_clock(last_t, rec.t) {
            // the feed's clock goes on: what was kept aside was off it
            self.refuse_pending();
            return self.in_clock(rec, line);
        }
        match self.pending.last() {
            Some((p, _)) if on_clock(p.t, rec.t) && rec.t - p.t >= 0.5 * self.dt => {}
            Some(_) => self.refuse_pending(),
            None => {}
        }
        self.pending.push((rec, line));
        if self.pending.len() < RESET_CONFIRM {
            return Ok(Vec::new());
        }
        // confirmed: the detector and rule restart at the first of them
        let pending = std::mem::take(&mut self.pending);
        self.restart(Event::Reset);
        self.counts.resets += 1;
        self.last = None;
        let mut out = Vec::with_capacity(pending.len());
        for (i, (r, l)) in pending.into_iter().enumerate() {
            let fed = if i == 0 {
                let gap = r.t - last_t;
                self.feed_record(&r, l).map(|mut d| {
                    d.gap_s = Some(gap);
                    vec![d]
                })
            } else {
                self.in_clock(r, l)
            };
            // a record the detector broke down on is refused under its own line; the next one
            // starts the detector again
            match fed {
                Ok(d) => out.extend(d),
                Err(refusal) => self.refuse_late(l, refusal),
            }
        }
        Ok(out)
    }

    /// A record on the feed's clock (`0 < t - last.t <= max_gap_s`): refused when early, else
    /// fed after the held samples of its gap.
    fn in_clock(&mut self, rec: Record, line: u64) -> Result<Vec<DecisionLine>, Refusal> {
        let Some(last) = self.last.clone() else {
            return self.feed_record(&rec, line).map(|d| vec![d]);
        };
        let t = rec.t;
        let gap = t - last.t;
        let n = (gap / self.dt).round();
        if n < 1.0 {
            return Err(Refusal::field(
                RefusalKind::Early,
                "t",
                format!(
                    "t = {t} s comes {gap} s after the previous record, less than half the loop \
                     period {} s",
                    self.dt
                ),
            ));
        }
        let fill = n as u64 - 1;
        let mut out = Vec::with_capacity(fill as usize + 1);
        if fill > 0 {
            // a held sample repeats the previous record: nothing new to assimilate
            self.fresh.iter_mut().for_each(|f| *f = false);
        }
        for i in 1..=fill {
            let ti = last.t + i as f64 * self.dt;
            let readings = std::mem::take(&mut self.readings);
            let r = self.feed(
                ti,
                last.sigma,
                last.u_nominal,
                (last.q_s, last.ramp_cap),
                &readings,
                line,
                true,
            );
            self.readings = readings;
            out.push(r?);
            self.counts.held_samples += 1;
        }
        out.push(self.feed_record(&rec, line)?);
        Ok(out)
    }

    /// Applies the record's readings (holding absent ones) and feeds it.
    fn feed_record(&mut self, rec: &Record, line: u64) -> Result<DecisionLine, Refusal> {
        for (c, v) in rec.readings.iter().enumerate() {
            self.fresh[c] = v.is_some();
            match v {
                Some(v) => {
                    self.readings[c] = *v;
                    self.has_reading[c] = true;
                }
                None => {
                    if let Some(n) = self.counts.held_sensors.get_mut(&self.columns[c]) {
                        *n += 1;
                    }
                }
            }
        }
        let readings = std::mem::take(&mut self.readings);
        let result = self.feed(
            rec.t,
            rec.sigma,
            rec.u_nominal,
            (rec.q_s, rec.ramp_cap),
            &readings,
            line,
            false,
        );
        self.readings = readings;
        let d = result?;
        self.counts.records += 1;
        self.last = Some(Last {
            t: rec.t,
            sigma: rec.sigma,
            u_nominal: rec.u_nominal,
            q_s: rec.q_s,
            ramp_cap: rec.ramp_cap,
        });
        Ok(d)
    }

    /// The detector and rule start again at the next sample.
    fn restart(&mut self, event: Event) {
        self.running = None;
        self.faulty = 0;
        self.next_event = event;
    }

    /// Feeds one sample at time `t` [s] to the detector and the rule (`demand`: `q_s` and the
    /// ramp's cap).
    #[allow(clippy::too_many_arguments)]
    fn feed(
        &mut self,
        t: f64,
        sigma: u32,
        u_nominal: f64,
        (q_s, ramp_cap): (f64, Option<f64>),
        readings: &[f64],
        line: u64,
        held: bool,
    ) -> Result<DecisionLine, Refusal> {
        let (mut running, event) = match self.running.take() {
            Some(running) => (running, None),
            None => {
                let running = self.build().map_err(|e| Refusal {
                    kind: RefusalKind::Detector,
                    field: None,
                    message: format!("the detector cannot be built: {e}"),
                })?;
                self.origin = t;
                self.best = None;
                (running, Some(self.next_event))
            }
        };
        let tr = t - self.origin;
        let step = running.generator.step(&MonitorSample {
            t: tr,
            sigma,
            u_intended: u_nominal,
            q_s,
            readings,
            fresh: Some(&self.fresh),
            ramp_cap,
        });
        let (r, best, components) = match step {
            Ok(res) => (
                res.r,
                res.best,
                self.settings.residuals.then(|| res.components.clone()),
            ),
            Err(e) => {
                self.restart(Event::Reset);
                self.counts.resets += 1;
                self.last = None;
                let was = std::mem::replace(&mut self.alarm, false);
                let cleared = if was { " (the alarm is cleared)" } else { "" };
                return Err(Refusal {
                    kind: RefusalKind::Detector,
                    field: None,
                    message: format!(
                        "the detector broke down at t = {t} s: {e}; it restarts at the next record{cleared}"
                    ),
                });
            }
        };
        let o = running.decision.update(tr, r);
        let hypothesis_changed = self.best.is_none_or(|(b, _)| b != best);
        let hypothesis = match self.best {
            Some((b, h)) if b == best => h,
            _ => {
                let h = running.generator.hypothesis(best);
                self.best = Some((best, h));
                h
            }
        };
        let faulty: Vec<usize> = running
            .generator
            .isolations()
            .iter()
            .map(|i| i.sensor)
            .collect();
        let newly_faulty = faulty.len() > self.faulty;
        self.faulty = faulty.len();
        self.running = Some(running);
        let was = self.alarm;
        self.alarm = o.decision;
        if o.alarm {
            self.alarms.push(t);
            self.counts.alarms += 1;
        }
        let event = match (o.decision, was, event) {
            (true, false, _) => Event::Raised,
            (_, _, Some(e)) => e,
            (false, true, None) => Event::Cleared,
            _ if newly_faulty => Event::SensorFault,
            _ if hypothesis_changed => Event::Hypothesis,
            _ => Event::Sample,
        };
        self.counts.samples += 1;
        self.counts.alarm = self.alarm;
        self.counts.last_t = Some(t);
        Ok(DecisionLine {
            t,
            alarm: self.alarm,
            hypothesis,
            diagnosis: rampguard_detect::Diagnosis::of(usize::from(self.alarm), faulty.len()),
            faulty_sensors: faulty,
            r,
            stat: o.stat,
            event,
            line,
            held,
            gap_s: None,
            residuals: components.map(|c| Residuals(self.labels.iter().cloned().zip(c).collect())),
        })
    }
}

/// How far above the model's largest `v_f` a speed is still plausible: the operator does not
/// know the road's true `v_f` (its draws, `[plant]`), only its model's, so the bound is
/// generous ([`crate::Ranges::new`] adds a factor 2 on top).
pub const PLAUSIBLE_SPEED_OVER_VF: f64 = 1.5;

/// The plausible ranges of a feed of the road `k` describes ([`crate::Ranges::new`]): the jam
/// density, [`PLAUSIBLE_SPEED_OVER_VF`] times the largest model `v_f`, each channel's stated
/// noise level, the largest gain and the meter's command bounds.
fn plausible_ranges(k: &Knowledge) -> crate::Ranges {
    let v_max = PLAUSIBLE_SPEED_OVER_VF * k.modes.iter().map(|m| m.v_f).fold(0.0, f64::max);
    let layout = k.layout();
    let channels: Vec<(rampguard_model::Quantity, f64)> = layout
        .channels()
        .iter()
        .map(|c| {
            (
                c.quantity,
                k.sensors.get(c.sensor).map_or(0.0, |s| s.noise.level),
            )
        })
        .collect();
    let k_max = k.control.gains.iter().copied().fold(0.0, f64::max);
    let bounds = (k.control.u_min, k.control.u_max);
    crate::Ranges::new(k.segment.rho_max, v_max, &channels, k_max, bounds)
}
