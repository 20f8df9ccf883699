//! What the commands print on stdout.

use std::path::Path;

use rampguard_sim::schema::{CalibrationReport, CampaignReport, Summary};
use rampguard_sim::{AttackKind, RunResult};

/// The result of `rampguard calibrate`.
pub fn calibration(rep: &CalibrationReport, wall: f64, path: &Path) {
    println!(
        "scenario        {} ({} nominal runs, {wall:.1} s wall)",
        rep.scenario, rep.runs
    );
    println!("rule            {} (warm-up {} s)", rep.rule, rep.warmup_s);
    let basis = match rep.basis {
        rampguard_detect::RateBasis::Sample => "sample",
        rampguard_detect::RateBasis::Run => "run",
    };
    println!(
        "threshold       {:.6} for a {basis} false-alarm rate of {}",
        rep.threshold, rep.far_target
    );
    println!(
        "per sample      {:.4} [{:.4}, {:.4}]",
        rep.per_sample_far.value, rep.per_sample_far.lo, rep.per_sample_far.hi
    );
    println!(
        "per run         {:.3} [{:.3}, {:.3}] ({} of {})",
        rep.per_run_far.value,
        rep.per_run_far.lo,
        rep.per_run_far.hi,
        rep.per_run_far.count,
        rep.per_run_far.trials
    );
    for n in &rep.notes {
        println!("note            {n}");
    }
    println!("written         {}", path.display());
}

/// The one-screen summary of `rampguard run`.
pub fn run_summary(r: &RunResult, out: &Path, wall: f64) {
    let s = &r.summary;
    let (ymin, ymax) = r
        .timeseries
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x.signals.y), hi.max(x.signals.y))
        });
    println!("scenario      {} (seed {})", s.scenario, s.seed);
    println!(
        "numerics      dx = {} m, dt = {:.4} s, order {}, {} steps",
        s.numerics.dx, s.numerics.dt, s.numerics.order, s.numerics.steps
    );
    println!(
        "conservation  relative error {:.3e} (in {:.2}, out {:.2}, queue {:.2} veh)",
        s.conservation.relative_error,
        s.conservation.inflow,
        s.conservation.outflow,
        s.conservation.queue_end
    );
    match s.attack.effective_s {
        _ if s.attack.kind == AttackKind::None => println!("attack        none"),
        Some(t) => println!("attack        {}, effective at {t:.2} s", s.attack.kind),
        None => println!(
            "attack        {}, never effective: {}",
            s.attack.kind,
            never_effective(s)
        ),
    }
    println!("outflow y     [{ymin:.4}, {ymax:.4}] veh/s");
    match &s.detection {
        Some(d) => {
            println!(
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
            println!("causal bound  {bound}");
            match (d.first_causal_alarm_s, d.causal_delay_s) {
                (Some(a), Some(dl)) => println!(
                    "detected      at {a:.1} s, {dl:.1} s after the effective time{}",
                    d.hypothesis
                        .as_deref()
                        .map_or_else(String::new, |h| format!(
                            "; most likely law applied: {}",
                            hypothesis_text(h)
                        ))
                ),
                _ => println!("detected      no (no alarm at or after the causal bound)"),
            }
            println!(
                "false alarms  {} after the warm-up and before the causal bound",
                d.alarms_before_bound
            );
            if let Some(n) = d.nominal_transport_s {
                println!("reference     x_s/v* = {n:.1} s for the sensor nearest the inlet");
            }
            match (d.first_alarm_s, d.delay_s) {
                (Some(a), Some(dl)) => println!(
                    "paper's view  first alarm at or after the effective time {a:.1} s (delay \
                     {dl:.1} s), {} alarms before it: an alarm before the causal bound is a false \
                     alarm",
                    d.alarms_before_effective
                ),
                _ => println!(
                    "paper's view  no alarm at or after the effective time ({} before it)",
                    d.alarms_before_effective
                ),
            }
        }
        None => println!("detection     off"),
    }
    let im = &s.impact;
    println!(
        "impact        {:.2} veh-h on the road, {:.2} veh-h queued (max queue {:.1} veh), min spacing at the outlet {:.2} m",
        im.vehicle_hours_road, im.vehicle_hours_queue, im.max_queue_veh, im.min_spacing_last_cell_m
    );
    println!(
        "steps         {} redone as {} plant substeps (CFL); {} redone at first order (positivity)",
        s.numerics.substepped_steps, s.numerics.substeps, s.fallback_steps
    );
    println!("wall time     {wall:.2} s");
    println!(
        "outputs       {} ({})",
        out.display(),
        written(out, &rampguard_sim::output::RUN_ENTRIES)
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
pub fn campaign(rep: &CampaignReport, out: &Path) {
    let t = &rep.timings;
    println!(
        "campaign      {} ({} of {} cases recorded, {} failed)",
        rep.name, rep.cases, rep.cases_total, rep.failed
    );
    if rep.partial {
        println!(
            "partial       merged without every shard or case: {} of {} cases",
            rep.cases, rep.cases_total
        );
    }
    println!(
        "timings       {} cases ({} simulations) in {:.2} s on {} threads: {:.1} cases/s",
        t.cases, t.simulations, t.wall_s, t.threads, t.cases_per_second
    );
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
        let d = &g.detection;
        println!("group         {name} (at the scenario's own decision rule and threshold)");
        println!(
            "  detection   {:.3} [{:.3}, {:.3}] ({} of {}, {} missed)",
            d.value, d.lo, d.hi, d.count, d.trials, g.misses
        );
        if let Some(dl) = &g.delay_s {
            println!(
                "  delay       p10 {:.1} / median {:.1} / p90 {:.1} s (min {:.1}, max {:.1})",
                dl.p10, dl.p50, dl.p90, dl.min, dl.max
            );
        }
        let f = &g.false_alarm_per_run;
        println!(
            "  FAR run     {:.3} [{:.3}, {:.3}] ({} of {} twins)",
            f.value, f.lo, f.hi, f.count, f.trials
        );
        let s = &g.false_alarm_per_sample;
        println!("  FAR sample  {:.4} [{:.4}, {:.4}]", s.value, s.lo, s.hi);
        if let Some(a) = g.auc {
            println!("  AUC         {a:.3}");
        }
        if let Some(op) = &g.operating_point {
            operating_point(op);
        }
    }
    if let (Some(a), Some(w)) = (rep.auc, rep.auc_window) {
        println!("ROC           AUC {a:.3}, window-matched AUC {w:.3} (threshold rule on r)");
    }
    // The causal operating characteristic has no area: its best point says what it can.
    // (the highest threshold among equal rates: the fewest twin alarms)
    if let Some(p) = rep
        .roc
        .iter()
        .rev()
        .max_by(|a, b| a.causal_detection.total_cmp(&b.causal_detection))
    {
        println!(
            "causal OC     at most {:.3} of the attacks detected after the causal bound with no alarm before it (threshold {}, twins alarmed {:.3}, attacked runs alarmed early {:.3}; early alarms count as misses, roc.csv)",
            p.causal_detection,
            rampguard_report::fmt_num(p.threshold),
            p.fpr,
            p.early_alarm
        );
    }
    for (i, e) in rep.failures.iter().take(5) {
        println!("failed        case {i}: {e}");
    }
    let mut names = rampguard_sim::campaign::OUTPUT_FILES.to_vec();
    names.extend([
        "spec.json",
        rampguard_sim::campaign::engine::OPERATING_POINT_FILE,
        "plots",
        "report.html",
    ]);
    println!("outputs       {} ({})", out.display(), written(out, &names));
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
fn hypothesis_text(h: &str) -> String {
    match h {
        "previous" => "the previous mode's (a blocked switch)".into(),
        m => format!("mode {m}'s"),
    }
}

/// A group's operating point: the threshold calibrated on held-out nominal twins, and what it
/// gives on the evaluated runs (the honest detection figures of a campaign).
fn operating_point(op: &rampguard_sim::schema::OperatingPoint) {
    let rate = |r: &rampguard_detect::Rate| {
        format!(
            "{:.3} [{:.3}, {:.3}] ({} of {})",
            r.value, r.lo, r.hi, r.count, r.trials
        )
    };
    println!(
        "  operating point: threshold {:.6} on r, calibrated on held-out nominal twins for a \
         per-run false-alarm rate of {:.1} %",
        op.threshold,
        100.0 * op.far_target
    );
    println!("    detection {}", rate(&op.detection));
    println!(
        "    twins     {} alarmed (the evaluated runs' nominal twins)",
        rate(&op.false_alarm_per_run)
    );
    if let (Some(d), Some(b)) = (&op.delay_s, &op.delay_after_bound_s) {
        println!(
            "    delay     median {:.1} s after the effective time (p10 {:.1}, p90 {:.1}), median \
             {:.1} s after the measured causal bound",
            d.p50, d.p10, d.p90, b.p50
        );
    }
    if let Some(i) = &op.isolation {
        println!("    isolation {} named the law the meter applied", rate(i));
    }
}
