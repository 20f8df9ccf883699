//! The `report.html` pages (no network, no scripts; the plots are `plots/*` by relative path):
//! shared pieces (escaping, rows, head, figures) and the run page, which headlines the causal
//! truth and keeps the paper's figures as a comparison.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rampguard_detect::Hypothesis;
use rampguard_schema::{DetectionSummary, Summary};

use crate::format::{DASH, fmt_num, opt, with_unit, yes_no};
use crate::output::Plot;
use crate::statistic::Statistic;

/// Escapes text for HTML element content and double-quoted attributes.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A `<tr>` of a key-value table.
pub(crate) fn row(out: &mut String, k: &str, v: &str) {
    let _ = writeln!(out, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(v));
}

/// A `<tr>` of a key-value table whose value cell has class `class`.
fn row_class(out: &mut String, k: &str, v: &str, class: &str) {
    let _ = writeln!(
        out,
        "<tr><th>{}</th><td class=\"{class}\">{}</td></tr>",
        esc(k),
        esc(v)
    );
}

/// A key-value row whose key carries the unit of `path` in `units`.
fn unit_row(out: &mut String, units: &BTreeMap<String, String>, path: &str, k: &str, v: &str) {
    row(out, &with_unit(units, path, k), v);
}

pub(crate) const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;max-width:1240px;margin:1em auto;padding:0 1em;color:#222}\
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #ccc}h3{font-size:1.05em;margin-top:1.2em}\
table{border-collapse:collapse;margin:.5em 0;display:block;overflow-x:auto;max-width:100%}th,td{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:.92em}\
th{background:#f3f3f3;font-weight:normal;color:#444}img{max-width:100%;border:1px solid #ddd;margin:.4em 0}\
.warn{color:#8a4b00}.holds{background:#e3f4e1}.fails{background:#fbe3e0}.inconclusive{background:#fff5d6}\
.false-alarm{background:#fbe3e0;color:#8a1b00}.headline{font-size:1.08em}.paper{color:#555}\
td.num{text-align:right;font-variant-numeric:tabular-nums}.note{background:#f7f7f2;border-left:4px solid #bbb;padding:.5em 1em}";

/// Start of a page: doctype, head with the inline style, `<h1>`.
pub(crate) fn head(title: &str, h1: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        esc(title),
        esc(h1)
    )
}

/// The plots as `<figure>`s, then the list of plots not drawn.
pub(crate) fn figures(o: &mut String, plots: &[Plot], skipped: &[(String, String)]) {
    for p in plots {
        let _ = writeln!(
            o,
            "<figure>\n<img src=\"{}\" alt=\"{}\" width=\"{}\">\n<figcaption>{}</figcaption>\n</figure>",
            esc(&p.rel),
            esc(&p.title),
            p.size.0,
            esc(&p.title)
        );
    }
    if !skipped.is_empty() {
        o.push_str("<p>Not drawn:</p>\n<ul>\n");
        for (n, why) in skipped {
            let _ = writeln!(o, "<li>{}: {}</li>", esc(n), esc(why));
        }
        o.push_str("</ul>\n");
    }
}

/// A table with a header row (units in the header cells) and numeric rows.
fn grid(o: &mut String, headers: &[String], rows: &[Vec<String>]) {
    o.push_str("<table>\n<tr>");
    for h in headers {
        let _ = write!(o, "<th>{}</th>", esc(h));
    }
    o.push_str("</tr>\n");
    for r in rows {
        o.push_str("<tr>");
        for c in r {
            let _ = write!(o, "<td class=\"num\">{}</td>", esc(c));
        }
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n");
}

/// What `detection.causal_bound` means, for the page.
fn bound_origin(d: &DetectionSummary) -> &'static str {
    match d.causal_bound.as_str() {
        "measured" => {
            "measured: the first time a sensor's noise-free reading departed from the nominal twin's by more than 0.1 %"
        }
        "transport" => {
            "transport estimate: effective time + x_s/v* (no nominal twin was simulated)"
        }
        _ => "origin not recorded in summary.json",
    }
}

/// `detection.hypothesis` for the page: a mode id as `mode 2`, anything else (`previous`: a
/// blocked switch) as written.
fn hypothesis(d: &DetectionSummary) -> String {
    match d.hypothesis {
        None => DASH.into(),
        Some(Hypothesis::Mode(m)) => format!("mode {m}"),
        Some(h @ Hypothesis::Previous) => h.to_string(),
    }
}

/// The headline: what the detector could causally claim, from the fields the simulation
/// recorded (nothing recomputed here).
fn causal_section(o: &mut String, s: &Summary, d: &DetectionSummary) {
    let u = &s.units;
    let te = s.attack.effective_s;
    o.push_str("<h2>Detection: the causal reading</h2>\n");
    let sentence = match (d.first_causal_alarm_s, d.causal_delay_s) {
        (Some(a), Some(dl)) => format!(
            "First causal alarm at {} s, {} s after the attack took effect; {} false alarm{} before the causal bound; hypothesis at that alarm: {}.",
            fmt_num(a),
            fmt_num(dl),
            d.alarms_before_bound,
            if d.alarms_before_bound == 1 { "" } else { "s" },
            hypothesis(d)
        ),
        (Some(a), None) => format!(
            "First causal alarm at {} s; {} false alarms before the causal bound.",
            fmt_num(a),
            d.alarms_before_bound
        ),
        (None, _) if te.is_none() => format!(
            "No attack took effect; {} alarms after the warm-up (all false alarms).",
            d.alarms_before_effective
        ),
        (None, _) => format!(
            "No causal alarm: the attack was not detected after the causal bound; {} false alarms before it.",
            d.alarms_before_bound
        ),
    };
    let _ = writeln!(o, "<p class=\"headline\">{}</p>", esc(&sentence));
    o.push_str("<table>\n");
    unit_row(
        o,
        u,
        "detection.first_causal_alarm_s",
        "first causal alarm",
        &opt(d.first_causal_alarm_s),
    );
    unit_row(
        o,
        u,
        "detection.causal_delay_s",
        "causal delay (first causal alarm \u{2212} effective time)",
        &opt(d.causal_delay_s),
    );
    let fa = format!(
        "{} (false alarms: before the bound the attack could not be seen)",
        d.alarms_before_bound
    );
    let label = "alarms before the causal bound";
    if d.alarms_before_bound > 0 {
        row_class(o, label, &fa, "false-alarm");
    } else {
        row(o, label, &fa);
    }
    row(o, "hypothesis at the first causal alarm", &hypothesis(d));
    unit_row(
        o,
        u,
        "detection.earliest_visible_s",
        "causal bound (earliest visible at a sensor)",
        &opt(d.earliest_visible_s),
    );
    row(o, "causal bound from", bound_origin(d));
    unit_row(
        o,
        u,
        "detection.nominal_transport_s",
        "nominal transport x_s/v* (a reference, not a bound)",
        &opt(d.nominal_transport_s),
    );
    unit_row(
        o,
        u,
        "attack.effective_s",
        "attack effective",
        &opt(s.attack.effective_s),
    );
    row(
        o,
        "detector",
        if d.detector.is_empty() {
            DASH
        } else {
            &d.detector
        },
    );
    row(o, "detection rule", &d.rule);
    // The threshold is in the unit of the detector's statistic (the units map can only say
    // "as the residual", for every kind at once).
    let threshold = match Statistic::of(&d.detector) {
        Statistic(Some(_)) => format!("threshold J [{}]", Statistic::of(&d.detector).unit()),
        Statistic(None) => with_unit(u, "detection.threshold", "threshold J"),
    };
    row(o, &threshold, &fmt_num(d.threshold));
    unit_row(o, u, "detection.warmup_s", "warm-up", &fmt_num(d.warmup_s));
    o.push_str("</table>\n");

    o.push_str("<h3>Paper's reading (for comparison)</h3>\n<p class=\"paper\">paper's reading: first alarm at or after the effective time, whatever could be seen. An alarm between the effective time and the causal bound counts as a detection here, although the sensors had not seen the attack yet.</p>\n<table class=\"paper\">\n");
    // The paper's first alarm, flagged when it came before the recorded bound.
    let first = with_unit(u, "detection.first_alarm_s", "first alarm (paper)");
    match (d.first_alarm_s, d.earliest_visible_s) {
        (Some(a), Some(b)) if a < b => row_class(
            o,
            &first,
            &format!(
                "{} (before the causal bound {}: not caused by the attack)",
                fmt_num(a),
                fmt_num(b)
            ),
            "false-alarm",
        ),
        (a, _) => row(o, &first, &opt(a)),
    }
    unit_row(
        o,
        u,
        "detection.delay_s",
        "detection delay (paper)",
        &opt(d.delay_s),
    );
    row(
        o,
        "alarms before effective (paper)",
        &d.alarms_before_effective.to_string(),
    );
    row(o, "detected (paper)", yes_no(d.detected));
    row(o, "alarms after the warm-up", &d.alarms.len().to_string());
    o.push_str("</table>\n");
}

/// Builds the run page.
pub fn run_page(
    s: &Summary,
    plots: &[Plot],
    skipped: &[(String, String)],
    notes: &[String],
) -> String {
    let u = &s.units;
    let mut o = head(
        &format!("rampguard report: {}", s.scenario),
        &format!("rampguard run: {}", s.scenario),
    );
    match &s.detection {
        Some(d) => causal_section(&mut o, s, d),
        None => o.push_str(
            "<h2>Detection</h2>\n<p>detection: not run (no detection section in summary.json).</p>\n",
        ),
    }

    o.push_str("<h2>Run</h2>\n<table>\n");
    row(&mut o, "scenario", &s.scenario);
    row(&mut o, "seed", &s.seed.to_string());
    if !s.version.is_empty() {
        row(&mut o, "written by", &s.version);
    }
    let n = &s.numerics;
    unit_row(&mut o, u, "numerics.dx", "numerics.dx", &fmt_num(n.dx));
    unit_row(&mut o, u, "numerics.dt", "numerics.dt", &fmt_num(n.dt));
    row(&mut o, "numerics.order", &n.order.to_string());
    unit_row(&mut o, u, "numerics.cfl", "numerics.cfl", &fmt_num(n.cfl));
    row(&mut o, "numerics.steps", &n.steps.to_string());
    row(
        &mut o,
        "substepped steps (substeps)",
        &format!("{} ({})", n.substepped_steps, n.substeps),
    );
    row(
        &mut o,
        "second-order steps redone at first order",
        &s.fallback_steps.to_string(),
    );
    row(
        &mut o,
        "first-order steps with limited sources",
        &s.source_limited_steps.to_string(),
    );
    row(&mut o, "attack kind", s.attack.kind.name());
    unit_row(
        &mut o,
        u,
        "attack.onset_s",
        "attack onset",
        &opt(s.attack.onset_s),
    );
    unit_row(
        &mut o,
        u,
        "attack.effective_s",
        "attack effective",
        &opt(s.attack.effective_s),
    );
    unit_row(
        &mut o,
        u,
        "conservation.relative_error",
        "conservation relative error",
        &fmt_num(s.conservation.relative_error),
    );
    let dr = &s.uncertainty.draws;
    row(
        &mut o,
        "uncertainty",
        &format!(
            "{} ({}, seed {})",
            if s.uncertainty.enabled { "on" } else { "off" },
            dr.rng,
            dr.seed
        ),
    );
    o.push_str("</table>\n");

    if !s.sensors.is_empty() {
        o.push_str("<h2>Sensors</h2>\n");
        let headers = vec![
            with_unit(u, "sensors[].position_m", "position"),
            "measures".to_string(),
            with_unit(u, "sensors[].noise_level", "noise level"),
            "noise stream".to_string(),
            "timeseries columns".to_string(),
        ];
        let rows: Vec<Vec<String>> = s
            .sensors
            .iter()
            .map(|x| {
                vec![
                    fmt_num(x.position_m),
                    x.measures
                        .iter()
                        .map(|q| q.name())
                        .collect::<Vec<_>>()
                        .join(", "),
                    fmt_num(x.noise_level),
                    x.stream.map_or_else(
                        || "3 (the meter's measurement y)".to_string(),
                        |k| k.to_string(),
                    ),
                    x.columns.join(", "),
                ]
            })
            .collect();
        grid(&mut o, &headers, &rows);
    }

    if !s.modes.is_empty() {
        o.push_str("<h2>Modes</h2>\n");
        let cols = [
            "v_f",
            "rho_star",
            "v_star",
            "q_star",
            "p_star",
            "h",
            "l",
            "c",
            "lambda1",
            "lambda2",
            "equilibrium_gap",
            "k",
            "k_crit",
        ];
        let mut headers = vec!["id".to_string()];
        headers.extend(
            cols.iter()
                .map(|c| with_unit(u, &format!("modes[].{c}"), c)),
        );
        let rows: Vec<Vec<String>> = s
            .modes
            .iter()
            .map(|m| {
                let c = &m.constants;
                let mut r = vec![m.id.to_string()];
                r.extend(
                    [
                        c.v_f,
                        c.rho_star,
                        c.v_star,
                        c.q_star,
                        c.p_star,
                        c.h,
                        c.l,
                        c.c,
                        c.lambda1,
                        c.lambda2,
                        c.equilibrium_gap,
                        m.k,
                    ]
                    .map(fmt_num),
                );
                r.push(opt(m.k_crit));
                r
            })
            .collect();
        grid(&mut o, &headers, &rows);
    }

    let c = &s.conservation;
    o.push_str("<h2>Conservation</h2>\n<table>\n");
    for (k, v) in [
        ("vehicles_start", c.vehicles_start),
        ("vehicles_end", c.vehicles_end),
        ("inflow", c.inflow),
        ("demanded", c.demanded),
        ("outflow", c.outflow),
        ("queue_start", c.queue_start),
        ("queue_end", c.queue_end),
        ("source", c.source),
        ("relative_error", c.relative_error),
    ] {
        unit_row(&mut o, u, &format!("conservation.{k}"), k, &fmt_num(v));
    }
    o.push_str("</table>\n");

    let im = &s.impact;
    o.push_str("<h2>Impact</h2>\n<table>\n");
    for (k, v) in [
        ("vehicle_hours_road", im.vehicle_hours_road),
        ("vehicle_hours_queue", im.vehicle_hours_queue),
        ("vehicle_hours_total", im.vehicle_hours_total),
        ("max_queue_veh", im.max_queue_veh),
        ("min_spacing_last_cell_m", im.min_spacing_last_cell_m),
        ("vehicles_out", im.vehicles_out),
    ] {
        unit_row(&mut o, u, &format!("impact.{k}"), k, &fmt_num(v));
    }
    o.push_str("</table>\n");

    if !s.supervisor_switches.is_empty() {
        o.push_str("<h2>Supervisor switches</h2>\n");
        let headers = vec![
            with_unit(u, "supervisor_switches[].t", "t"),
            "from".to_string(),
            "to".to_string(),
        ];
        let rows: Vec<Vec<String>> = s
            .supervisor_switches
            .iter()
            .map(|w| vec![fmt_num(w.t), w.from.to_string(), w.to.to_string()])
            .collect();
        grid(&mut o, &headers, &rows);
    }

    o.push_str("<h2>Warnings</h2>\n");
    if s.warnings.is_empty() && notes.is_empty() {
        o.push_str("<p>None.</p>\n");
    } else {
        o.push_str("<ul>\n");
        for w in s.warnings.iter().chain(notes) {
            let _ = writeln!(o, "<li class=\"warn\">{}</li>", esc(w));
        }
        o.push_str("</ul>\n");
    }

    o.push_str("<h2>Plots</h2>\n<p>Units: time [s], position [m], density [veh/km], flow [veh/h], speed [m/s], spacing [m], queue [veh]. Vertical lines: traffic mode change (\u{3b1}), supervisor switch (\u{3c3}), attack effective time, and (residual plot) the causal bound <code>detection.earliest_visible_s</code> the simulation recorded: before it no sensor could see the attack, so an alarm there is a false alarm; the grey triangle on the top edge is the reference <code>effective + x_s/v*</code>. The residual plot shows the detector's own statistic (the backstepping bank's <code>min_j |zeta_j|</code> in veh/s, the nonlinear bank's GLR log-likelihood ratio), on a log axis when it grows past ten thresholds; shaded: the warm-up and the intervals in which the alarm was raised.</p>\n");
    figures(&mut o, plots, skipped);

    o.push_str(
        "<h2>Deviations from the paper</h2>\n<p class=\"note\">This run is a reproduction, not the paper's own code. \
Departures that apply to the runs shown here: free-flow speeds v<sub>f</sub> = 24/28/32 m/s instead of Table II's 25/30/35, \
so that Table II's (\u{3c1}*, v*) are exact equilibria (the <code>equilibrium_gap</code> column above is V(\u{3c1}*) \u{2212} v*); \
the ramp law U = \u{2212}k (y \u{2212} q*) with the stabilizing sign; ramp gains capped below the critical gain k<sub>crit</sub> \
where Table II's gain is unstable; Lyapunov conditions with e<sup>\u{b1}L</sup> evaluated in nondimensional x/L; \
detection delays read causally (from the causal bound, not from the effective time). \
Each departure, its reason and the evidence are listed in <code>docs/DEVIATIONS.md</code> of the rampguard repository.</p>\n",
    );
    o.push_str("</body>\n</html>\n");
    o
}
