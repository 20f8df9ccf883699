//! What the commands print: [`Out`], standard output that remembers its first error (a closed
//! pipe, a full disk) for the exit-code table ([`crate::failure`]), and [`warn`] for stderr.

use std::io::{self, Write};
use std::path::Path;

use rampguard_detect::Hypothesis;
use rampguard_sim::schema::{CalibrationReport, CampaignReport, Summary};
use rampguard_sim::{AttackKind, StreamedRun};

use crate::failure::Failure;

/// Standard output, buffered; the first write error is kept and ends the printing
/// ([`Out::finish`] turns it into a [`Failure`]).
pub struct Out {
    w: io::BufWriter<io::Stdout>,
    err: Option<io::Error>,
}

impl Out {
    /// Standard output.
    pub fn stdout() -> Self {
        Self {
            w: io::BufWriter::new(io::stdout()),
            err: None,
        }
    }

    /// Writes `args` and a newline (nothing after a first error).
    pub fn line(&mut self, args: std::fmt::Arguments<'_>) {
        self.text(format_args!("{args}\n"));
    }

    /// Writes `args` as they are.
    pub fn text(&mut self, args: std::fmt::Arguments<'_>) {
        if self.err.is_none()
            && let Err(e) = self.w.write_fmt(args)
        {
            self.err = Some(e);
        }
    }

    /// Flushes; the first error as a failure (a closed pipe: 141, quietly; else exit 3).
    pub fn finish(mut self) -> Result<(), Failure> {
        if self.err.is_none()
            && let Err(e) = self.w.flush()
        {
            self.err = Some(e);
        }
        match self.err.take() {
            Some(e) => Err(Failure::stdout(&e)),
            None => Ok(()),
        }
    }
}

/// Prints a line on `Out` (format arguments as `println!`).
macro_rules! say {
    ($o:expr, $($arg:tt)*) => {
        $o.line(format_args!($($arg)*))
    };
}
pub(crate) use say;

/// A line on stderr (a warning, a note, an error); a stderr that cannot be written is ignored.
pub fn warn(line: &str) {
    let mut e = io::stderr().lock();
    let _ = writeln!(e, "{line}");
}

/// The result of `rampguard calibrate`.
pub fn calibration(o: &mut Out, rep: &CalibrationReport, wall: f64, path: &Path) {
    say!(
        o,
        "scenario        {} ({} nominal runs, {wall:.1} s wall)",
        rep.scenario,
        rep.runs
    );
    say!(
        o,
        "rule            {} (warm-up {} s)",
        rep.rule,
        rep.warmup_s
    );
    let basis = match rep.basis {
        rampguard_detect::RateBasis::Sample => "sample",
        rampguard_detect::RateBasis::Run => "run",
    };
    say!(
        o,
        "threshold       {:.6} for a {basis} false-alarm rate of {}",
        rep.threshold,
        rep.far_target
    );
    say!(
        o,
        "per sample      {:.4} [{:.4}, {:.4}]",
        rep.per_sample_far.value,
        rep.per_sample_far.lo,
        rep.per_sample_far.hi
    );
    say!(
        o,
        "per run         {:.3} [{:.3}, {:.3}] ({} of {})",
        rep.per_run_far.value,
        rep.per_run_far.lo,
        rep.per_run_far.hi,
        rep.per_run_far.count,
        rep.per_run_far.trials
    );
    for n in &rep.notes {
        say!(o, "note            {n}");
    }
    say!(o, "written         {}", path.display());
}

/// The one-screen summary of `rampguard run`.
pub fn run_summary(o: &mut Out, r: &StreamedRun, out: &Path, written: &[String], wall: f64) {
    let s = &r.summary;
    let (ymin, ymax) = r.stats.outflow_range;
    say!(o, "scenario      {} (seed {})", s.scenario, s.seed);
    say!(
        o,
        "numerics      dx = {} m, dt = {:.4} s, order {}, {} steps",
        s.numerics.dx,
        s.numerics.dt,
        s.numerics.order,
        s.numerics.steps
    );
    say!(
        o,
        "conservation  relative error {:.3e} (in {:.2}, out {:.2}, queue {:.2} veh)",
        s.conservation.relative_error,
        s.conservation.inflow,
        s.conservation.outflow,
        s.conservation.queue_end
    );
    match s.attack.effective_s {
        _ if s.attack.kind == AttackKind::None => say!(o, "attack        none"),
        Some(t) => say!(o, "attack        {}, effective at {t:.2} s", s.attack.kind),
        None => say!(
            o,
            "attack        {}, never effective: {}",
            s.attack.kind,
            never_effective(s)
        ),
    }
    say!(o, "outflow y     [{ymin:.4}, {ymax:.4}] veh/s");
    match &s.detection {
        Some(d) => {
            say!(
                o,
                "detection     {} detector, rule {}, threshold {}, warm-up {} s",
                d.detector,
                d.rule,
                fmt_threshold(d.threshold),
                d.warmup_s
            );
            let bound = match (d.earliest_visible_s, d.causal_bound.as_str()) {
                (Some(b), "measured") => format!(
                    "{b:.1} s (measured: the first time a sensor's noise-free reading left the \
                     nominal twin's by 0.1 %)"
                ),
                (Some(b), _) => format!("{b:.1} s (estimated: effective + x_s/v*)"),
                (None, _) => "never (no sensor reading ever departed from the twin's)".into(),
            };
            say!(o, "causal bound  {bound}");
            match (d.first_causal_alarm_s, d.causal_delay_s) {
                (Some(a), Some(dl)) => say!(
                    o,
                    "detected      at {a:.1} s, {dl:.1} s after the effective time{}",
                    d.hypothesis.map_or_else(String::new, |h| format!(
                        "; most likely law applied: {}",
                        hypothesis_text(h)
                    ))
                ),
                _ => say!(
                    o,
                    "detected      no (no alarm at or after the causal bound)"
                ),
            }
            say!(
                o,
                "false alarms  {} after the warm-up and before the causal bound",
                d.alarms_before_bound
            );
            if let Some(n) = d.nominal_transport_s {
                say!(
                    o,
                    "reference     x_s/v* = {n:.1} s for the sensor nearest the inlet"
                );
            }
            match (d.first_alarm_s, d.delay_s) {
                (Some(a), Some(dl)) => say!(
                    o,
                    "paper's view  first alarm at or after the effective time {a:.1} s (delay \
                     {dl:.1} s), {} alarms before it: an alarm before the causal bound is a false \
                     alarm",
                    d.alarms_before_effective
                ),
                _ => say!(
                    o,
                    "paper's view  no alarm at or after the effective time ({} before it)",
                    d.alarms_before_effective
                ),
            }
        }
        None => say!(o, "detection     off"),
    }
    let im = &s.impact;
    say!(
        o,
        "impact        {:.2} veh-h on the road, {:.2} veh-h queued (max queue {:.1} veh), min spacing at the outlet {:.2} m",
        im.vehicle_hours_road,
        im.vehicle_hours_queue,
        im.max_queue_veh,
        im.min_spacing_last_cell_m
    );
    say!(
        o,
        "steps         {} redone as {} plant substeps (CFL); {} redone at first order (positivity)",
        s.numerics.substepped_steps,
        s.numerics.substeps,
        s.fallback_steps
    );
    say!(o, "wall time     {wall:.2} s");
    say!(
        o,
        "outputs       {} ({})",
        out.display(),
        written
            .iter()
            .map(|n| if out.join(n).is_dir() {
                format!("{n}/")
            } else {
                n.clone()
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// Why an attack never changed the command the meter applied, from what the summary records.
fn never_effective(s: &Summary) -> String {
    let end = s.numerics.steps as f64 * s.numerics.dt;
    match (s.attack.kind, s.attack.onset_s) {
        (_, Some(on)) if on >= end => {
            format!("its onset {on:.1} s is at or after the end of the run ({end:.1} s)")
        }
        (AttackKind::Dos, on) => {
            let on = on.unwrap_or(0.0);
            match s.supervisor_switches.iter().find(|w| w.t >= on) {
                None => format!(
                    "a DoS holds the last command received, which stays the intended one until \
                     the supervisor switches, and it made no switch after the onset at {on:.1} s{}",
                    s.supervisor_switches
                        .last()
                        .map_or_else(String::new, |w| format!(" (its last: {:.1} s)", w.t))
                ),
                Some(w) => format!(
                    "the supervisor's first switch after the onset ({:.1} s) came when the DoS was \
                     no longer holding the command (attack.end_s)",
                    w.t
                ),
            }
        }
        (AttackKind::Fdi, _) => "the injected mode's law gave the intended command throughout \
                                 (the supervisor commanded the target mode whenever the \
                                 injection was on)"
            .into(),
        (AttackKind::Replay, _) => "the replayed commands equal the intended ones throughout \
                                    (the supervisor's mode did not change between the \
                                    recording and the replay)"
            .into(),
        (AttackKind::None, _) => "there is no attack".into(),
    }
}

/// The entries of `names` that `dir` holds (a directory with a trailing `/`), comma-separated.
fn written(dir: &Path, names: &[&str]) -> String {
    names
        .iter()
        .filter_map(|n| {
            let p = dir.join(n);
            p.exists().then(|| {
                if p.is_dir() {
                    format!("{n}/")
                } else {
                    n.to_string()
                }
            })
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The per-group statistics of a campaign.
pub fn campaign(o: &mut Out, rep: &CampaignReport, out: &Path) {
    let t = &rep.timings;
    say!(
        o,
        "campaign      {} ({} of {} cases recorded, {} failed)",
        rep.name,
        rep.cases,
        rep.cases_total,
        rep.failed
    );
    if rep.partial {
        say!(
            o,
            "partial       merged without every shard or case: {} of {} cases",
            rep.cases,
            rep.cases_total
        );
    }
    say!(
        o,
        "timings       {} cases ({} simulations) in {:.2} s on {} threads: {:.1} cases/s",
        t.cases,
        t.simulations,
        t.wall_s,
        t.threads,
        t.cases_per_second
    );
    if t.calibration_simulated + t.calibration_cached > 0 {
        say!(
            o,
            "calibration   {} held-out twins simulated, {} from the calibration cache",
            t.calibration_simulated,
            t.calibration_cached
        );
    }
    for g in &rep.groups {
        let name = if g.group.is_empty() {
            "all".to_string()
        } else {
            g.group
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let rate = |r: &rampguard_detect::Rate| {
            format!(
                "{:.3} [{:.3}, {:.3}] ({} of {})",
                r.value, r.lo, r.hi, r.count, r.trials
            )
        };
        let dist = |d: &rampguard_sim::campaign::Distribution| {
            format!(
                "p10 {:.1} / median {:.1} / p90 {:.1} s (min {:.1}, max {:.1})",
                d.p10, d.p50, d.p90, d.min, d.max
            )
        };
        say!(
            o,
            "group         {name} (at the scenario's own decision rule and threshold)"
        );
        match &g.causal_detection {
            Some(c) => say!(
                o,
                "  detection   {} causal: the first alarm at or after the measured causal \
                 bound, none after the warm-up before it",
                rate(c)
            ),
            None => say!(
                o,
                "  detection   causal figures not recorded (an older campaign)"
            ),
        }
        if let Some(dl) = &g.causal_delay_s {
            say!(o, "  delay       {} after the effective time", dist(dl));
        }
        if let Some(b) = &g.causal_bound_s {
            say!(
                o,
                "  bound       median {:.1} s after the effective time (p10 {:.1}, p90 {:.1})",
                b.p50,
                b.p10,
                b.p90
            );
        }
        if let Some(i) = &g.isolation {
            say!(
                o,
                "  isolation   {} named the law the meter applied",
                rate(i)
            );
        }
        let f = &g.false_alarm_per_run;
        say!(o, "  FAR run     {} twins", rate(f));
        let s = &g.false_alarm_per_sample;
        say!(o, "  FAR sample  {:.4} [{:.4}, {:.4}]", s.value, s.lo, s.hi);
        if let Some(h) = &g.false_alarms_per_hour {
            hourly(o, "  FA/hour    ", h);
        }
        if let Some(op) = &g.operating_point {
            operating_point(o, op);
        }
        onset_regimes(o, &g.detection_by_onset_regime);
        let d = &g.detection;
        say!(
            o,
            "  paper's view detection {} ({} missed) counting the first alarm at or after the \
             effective time, earlier ones ignored{}",
            rate(d),
            g.misses,
            g.delay_s
                .as_ref()
                .map_or_else(String::new, |dl| format!("; delay median {:.1} s", dl.p50))
        );
        if let Some(a) = g.auc {
            say!(
                o,
                "  paper's AUC {a:.3} (any alarm after the effective time)"
            );
        }
    }
    if let (Some(a), Some(w)) = (rep.auc, rep.auc_window) {
        say!(
            o,
            "ROC           paper's AUC {a:.3}, window-matched AUC {w:.3} (threshold rule on r)"
        );
    }
    // The causal operating characteristic has no area: its best point says what it can.
    // (the highest threshold among equal rates: the fewest twin alarms)
    if let Some(p) = rep
        .roc
        .iter()
        .rev()
        .max_by(|a, b| a.causal_detection.total_cmp(&b.causal_detection))
    {
        say!(
            o,
            "causal OC     at most {:.3} of the attacks detected after the causal bound with no \
             alarm before it (threshold {}, twins alarmed {:.3}, attacked runs alarmed early \
             {:.3}; early alarms count as misses, roc.csv)",
            p.causal_detection,
            rampguard_report::fmt_num(p.threshold),
            p.fpr,
            p.early_alarm
        );
    }
    for (i, e) in rep.failures.iter().take(5) {
        say!(o, "failed        case {i}: {e}");
    }
    let mut names = rampguard_sim::campaign::OUTPUT_FILES.to_vec();
    names.extend([
        "spec.json",
        rampguard_sim::campaign::engine::OPERATING_POINT_FILE,
        "plots",
        "report.html",
    ]);
    say!(
        o,
        "outputs       {} ({})",
        out.display(),
        written(out, &names)
    );
}

/// A threshold in a readable form (the backstepping residual is in veh/s, the nonlinear
/// statistic a log-likelihood ratio of order 10-1000).
fn fmt_threshold(j: f64) -> String {
    if j.abs() >= 10.0 {
        format!("{j:.1}")
    } else {
        format!("{j:.4}")
    }
}

/// `2` -> `mode 2`, `previous` -> `previous mode's (blocked switch)`.
fn hypothesis_text(h: Hypothesis) -> String {
    match h {
        Hypothesis::Previous => "the previous mode's (a blocked switch)".into(),
        Hypothesis::Mode(m) => format!("mode {m}'s"),
    }
}

/// A group's operating point: the threshold calibrated on held-out nominal twins, and what it
/// gives on the evaluated runs (the honest detection figures of a campaign).
fn operating_point(o: &mut Out, op: &rampguard_sim::schema::OperatingPoint) {
    let rate = |r: &rampguard_detect::Rate| {
        format!(
            "{:.3} [{:.3}, {:.3}] ({} of {})",
            r.value, r.lo, r.hi, r.count, r.trials
        )
    };
    say!(
        o,
        "  operating point: threshold {:.6} on r, calibrated on held-out nominal twins for a \
         per-run false-alarm rate of {:.1} %",
        op.threshold,
        100.0 * op.far_target
    );
    say!(o, "    detection {}", rate(&op.detection));
    say!(
        o,
        "    twins     {} alarmed (the evaluated runs' nominal twins)",
        rate(&op.false_alarm_per_run)
    );
    if let (Some(d), Some(b)) = (&op.delay_s, &op.delay_after_bound_s) {
        say!(
            o,
            "    delay     median {:.1} s after the effective time (p10 {:.1}, p90 {:.1}), median \
             {:.1} s after the measured causal bound",
            d.p50,
            d.p10,
            d.p90,
            b.p50
        );
    }
    if let Some(i) = &op.isolation {
        say!(
            o,
            "    isolation {} named the law the meter applied",
            rate(i)
        );
    }
    if let Some(h) = &op.false_alarms_per_hour {
        hourly(o, "    FA/hour   ", h);
    }
}

/// `0.123 /h [0.050, 0.250] (3.0 /day; 5 episodes in 40.6 h)`.
fn poisson_text(r: &rampguard_detect::PoissonRate) -> String {
    format!(
        "{:.3} /h [{:.3}, {:.3}] ({:.1} /day; {} episodes in {:.1} h)",
        r.per_hour, r.lo, r.hi, r.per_day, r.count, r.hours
    )
}

/// False alarms per hour of armed operation, overall and per regime.
fn hourly(o: &mut Out, head: &str, h: &rampguard_sim::schema::HourlyFalseAlarms) {
    say!(
        o,
        "{head}{} over {} twins, exact Poisson 95 %; alarms within {:.0} s form one \
         episode ({})",
        poisson_text(&h.all),
        h.twins,
        h.episode_gap_s,
        h.rule
    );
    let pad = " ".repeat(head.len());
    for r in h.by_mode.iter().chain(&h.by_since_switch) {
        say!(o, "{pad}  {:<22} {}", r.regime, poisson_text(&r.rate));
    }
}

/// Detection grouped by the regime at the attack's onset.
fn onset_regimes(o: &mut Out, rows: &[rampguard_sim::schema::OnsetRegimeRow]) {
    for r in rows {
        let c = &r.causal_detection;
        let op = r.op_detection.as_ref().map_or_else(String::new, |d| {
            format!(
                "; operating point {:.3} [{:.3}, {:.3}]{}",
                d.value,
                d.lo,
                d.hi,
                r.op_delay_after_bound_s
                    .as_ref()
                    .map_or_else(String::new, |x| format!(
                        ", median {:.1} s after the bound",
                        x.p50
                    ))
            )
        });
        say!(
            o,
            "  onset in {:<22} {} attacks: causal detection {:.3} [{:.3}, {:.3}]{}{}",
            r.regime,
            r.cases,
            c.value,
            c.lo,
            c.hi,
            r.delay_after_bound_s
                .as_ref()
                .map_or_else(String::new, |x| format!(
                    ", median {:.1} s after the bound",
                    x.p50
                )),
            op
        );
    }
}
