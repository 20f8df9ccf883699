//! A campaign directory: `campaign.json` (the typed [`CampaignReport`]) and, when present,
//! `cases.csv` -> the ROC, delay histograms with the transport bound per group, false-alarm and
//! detection rates per group, and `report.html` ([`render_campaign`]).
//!
//! The page headlines the causal figures the campaign recorded per group (`causal_detection`,
//! `isolation`, `causal_bound_s`, `operating_point`; a dash where a field is
//! absent) and keeps the paper's reading (detection at or after the effective time) as a
//! labelled comparison.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use rampguard_detect::Rate;
use rampguard_schema::{CampaignReport, GroupStats};

use crate::data::{TextTable, finite_range};
use crate::format::{DASH, fmt_num, opt, opt_dist, opt_rate, rate};
use crate::html::{self, esc};
use crate::output::{Output, PlotFormat, RenderedReport};
use crate::plots::{Panel, Series};
use crate::{ReportError, read_json};

/// What a campaign directory holds, as read.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// `campaign.json`.
    pub report: CampaignReport,
    /// Detection delays \[s\] per group name from `cases.csv` (only cases with a delay), in the
    /// order of `report.groups` (then any group `campaign.json` does not list).
    pub delays: Vec<(String, Vec<f64>)>,
    /// Things the reader should know (missing files or columns).
    pub notes: Vec<String>,
}

impl Campaign {
    /// The group of `campaign.json` named `name`.
    pub fn group(&self, name: &str) -> Option<&GroupStats> {
        self.report.groups.iter().find(|g| g.name == name)
    }
}

/// Reads `dir/campaign.json` as a [`CampaignReport`] and, if present, the `group` and `delay_s`
/// columns of `dir/cases.csv`.
pub fn read_campaign(dir: &Path) -> Result<Campaign, ReportError> {
    let report: CampaignReport = read_json(&dir.join("campaign.json"))?;
    let mut c = Campaign {
        report,
        delays: Vec::new(),
        notes: Vec::new(),
    };
    let cpath = dir.join("cases.csv");
    if !cpath.exists() {
        c.notes
            .push("cases.csv not found: delay histograms skipped".into());
        return Ok(c);
    }
    let t = TextTable::read(&cpath)?;
    match (t.strings("group"), t.numbers("delay_s")?) {
        (Some(groups), Some(delays)) => {
            for (g, d) in groups.into_iter().zip(delays) {
                let slot = match c.delays.iter().position(|(n, _)| *n == g) {
                    Some(i) => i,
                    None => {
                        c.delays.push((g, Vec::new()));
                        c.delays.len() - 1
                    }
                };
                if let Some(d) = d {
                    c.delays[slot].1.push(d);
                }
            }
            // Report order: the groups of campaign.json first.
            let order = |n: &str| {
                c.report
                    .groups
                    .iter()
                    .position(|g| g.name == n)
                    .unwrap_or(usize::MAX)
            };
            let mut d = std::mem::take(&mut c.delays);
            d.sort_by_key(|(n, _)| order(n));
            c.delays = d;
        }
        (g, d) => {
            let missing: Vec<String> = [("group", g.is_none()), ("delay_s", d.is_none())]
                .into_iter()
                .filter(|(_, m)| *m)
                .map(|(n, _)| format!("`{n}`"))
                .collect();
            c.notes.push(format!(
                "{}: no column {}; delay histograms skipped",
                cpath.display(),
                missing.join(" or ")
            ));
        }
    }
    Ok(c)
}

/// Reads the campaign in `dir`, writes `dir/plots/{roc,delay_histogram,rates}.svg` and
/// `dir/report.html`.
///
/// Required: `campaign.json` (a [`CampaignReport`]). `cases.csv` is optional; plots without
/// data are skipped and listed in [`RenderedReport::skipped`].
pub fn render_campaign(dir: &Path) -> Result<RenderedReport, ReportError> {
    crate::register_font();
    let c = read_campaign(dir)?;
    let mut out = Output::new(dir)?;
    roc(&c, &mut out)?;
    delay_histogram(&c, &mut out)?;
    rates(&c, &mut out)?;
    let page = page(&c, &out);
    out.finish(dir.join("report.html"), &page)
}

const BLUE: RGBColor = RGBColor(30, 100, 230);
const ORANGE: RGBColor = RGBColor(230, 110, 0);
const GREEN: RGBColor = RGBColor(0, 140, 100);
const GREY: RGBColor = RGBColor(140, 140, 140);
const BOUND: RGBColor = RGBColor(200, 0, 90);
const MEASURED: RGBColor = RGBColor(130, 60, 210);

fn auc_label(name: &str, auc: Option<f64>) -> String {
    match auc {
        Some(a) => format!("{name} (AUC = {a:.3})"),
        None => format!("{name} (AUC not in campaign.json)"),
    }
}

/// `roc.svg`: the ROC (with the window-matched ROC and the chance diagonal, each with its AUC),
/// then the causal operating characteristic in a panel of its own: over the twins' false-alarm
/// rate, the share of attacked runs detected after the causal bound with no alarm before it,
/// and the share that alarmed before the bound (counted as missed). It is not a ROC (it falls as
/// the threshold falls and early alarms grow) and carries no area.
fn roc(c: &Campaign, out: &mut Output) -> Result<(), ReportError> {
    let r = &c.report;
    if r.roc.is_empty() {
        out.skip("roc", "campaign.json has no ROC points");
        return Ok(());
    }
    let sorted = |f: fn(&rampguard_schema::RocPoint) -> (f64, f64)| {
        let mut v: Vec<(f64, f64)> = r
            .roc
            .iter()
            .map(f)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        v
    };
    let main = sorted(|p| (p.fpr, p.tpr));
    let window = sorted(|p| (p.fpr_window, p.tpr));
    // In threshold order (decreasing J, so increasing false alarms): the characteristic is a
    // path in J, and sorting it by (x, y) would zigzag where it falls.
    let path = |f: fn(&rampguard_schema::RocPoint) -> (f64, f64)| -> Vec<(f64, f64)> {
        let mut v: Vec<&rampguard_schema::RocPoint> = r.roc.iter().collect();
        v.sort_by(|a, b| b.threshold.total_cmp(&a.threshold));
        v.into_iter()
            .map(f)
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    };
    let causal = path(|p| (p.fpr, p.causal_detection));
    let early = path(|p| (p.fpr, p.early_alarm));
    let detected = path(|p| (p.fpr, p.tpr));
    let roc_panel = Panel {
        name: "roc".into(),
        caption: "ROC over the detection threshold J (threshold rule on r)".into(),
        x_desc: "false-positive rate (runs without attack that alarm)".into(),
        y_desc: "true-positive rate (attacks detected)".into(),
        x_range: (-0.02, 1.02),
        y_range: (-0.02, 1.02),
        series: vec![
            Series::line("chance (diagonal)", vec![(0.0, 0.0), (1.0, 1.0)], GREY, 1).dashed(),
            Series::line(auc_label("ROC", r.auc), main.clone(), BLUE, 3),
            Series::line("", main, BLUE, 1).points_only(),
            Series::line(
                auc_label("window-matched ROC", r.auc_window),
                window,
                GREEN,
                2,
            ),
        ],
        ..Default::default()
    };
    let oc_panel = Panel {
        name: "causal_oc".into(),
        caption: "Causal operating characteristic: early alarms counted as misses (no area)".into(),
        x_desc: "false-positive rate at J (runs without attack that alarm)".into(),
        y_desc: "share of the attacked runs at J".into(),
        x_range: (-0.02, 1.02),
        y_range: (-0.02, 1.02),
        series: vec![
            Series::line(
                "detected (any alarm after the effective time)",
                detected,
                BLUE,
                1,
            )
            .dashed(),
            Series::line(
                "detected causally (after the causal bound, no alarm before it)",
                causal,
                ORANGE,
                3,
            ),
            Series::line(
                "alarmed before the causal bound (counted as missed)",
                early,
                BOUND,
                2,
            ),
        ],
        ..Default::default()
    };
    let title = "ROC and causal operating characteristic of the campaign";
    out.write("roc", title, PlotFormat::Svg, (1000, 1700), |tg| {
        tg.line_chart(title, &[roc_panel, oc_panel], &[900])
    })
}

/// Histogram bins over [lo, hi]: (centre, count) per bin and the bin width.
pub fn histogram(values: &[f64], lo: f64, hi: f64, bins: usize) -> (Vec<(f64, f64)>, f64) {
    let bins = bins.max(1);
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &v in values.iter().filter(|v| v.is_finite()) {
        let i = (((v - lo) / w).floor().max(0.0) as usize).min(bins - 1);
        counts[i] += 1;
    }
    let pts = counts
        .iter()
        .enumerate()
        .map(|(i, &n)| (lo + (i as f64 + 0.5) * w, n as f64))
        .collect();
    (pts, w)
}

/// The nearest of 1, 2, 2.5, 5 x 10^k at or above `raw`.
pub fn nice_step(raw: f64) -> f64 {
    let e = raw.log10().floor();
    let base = 10f64.powf(e);
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * base)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * base)
}

fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

fn delay_histogram(c: &Campaign, out: &mut Output) -> Result<(), ReportError> {
    let with: Vec<&(String, Vec<f64>)> = c.delays.iter().filter(|(_, d)| !d.is_empty()).collect();
    if with.is_empty() {
        out.skip(
            "delay_histogram",
            if c.delays.is_empty() {
                "no per-case delays (cases.csv missing or without `group`/`delay_s`)"
            } else {
                "no case in cases.csv has a detection delay"
            },
        );
        return Ok(());
    }
    for (g, _) in c.delays.iter().filter(|(_, d)| d.is_empty()) {
        out.skip(
            &format!("delay_histogram[{g}]"),
            format!("group `{g}`: no case with a detection delay"),
        );
    }
    // The bounds each group recorded: the transport references x_s/v* (L/v* for the outlet)
    // and the median of the causal bound (`causal_bound_s`), both after the effective time.
    let transport = |name: &str| -> Vec<f64> {
        c.group(name)
            .map(|g| g.transport_time_s.clone())
            .unwrap_or_default()
    };
    let recorded = |name: &str| -> Option<f64> {
        c.group(name)
            .and_then(|g| g.causal_bound_s.as_ref())
            .map(|d| d.p50)
            .filter(|v| v.is_finite())
    };
    let data = finite_range(with.iter().flat_map(|(_, d)| d.iter().copied()));
    let span = finite_range(
        with.iter()
            .flat_map(|(n, d)| d.iter().copied().chain(transport(n)).chain(recorded(n))),
    );
    let (Some((dmin, _)), Some((smin, smax))) = (data, span) else {
        out.skip("delay_histogram", "no finite delay in cases.csv");
        return Ok(());
    };
    let n_max = with.iter().map(|(_, d)| d.len()).max().unwrap_or(1);
    let target = ((n_max as f64).sqrt().ceil() as usize * 2).clamp(8, 40);
    let w = nice_step((smax - smin).max(1e-9) / target as f64);
    let mut lo = (smin / w).floor() * w;
    if lo < 0.0 && dmin >= 0.0 {
        lo = 0.0;
    }
    let bins = (((smax - lo) / w).floor() as usize + 1).max(1);
    let hi = lo + bins as f64 * w;
    let pad = 0.015 * (hi - lo);
    let mut panels = Vec::new();
    for (name, d) in &with {
        let (pts, _) = histogram(d, lo, hi, bins);
        let ymax = pts.iter().map(|p| p.1).fold(0.0, f64::max).max(1.0);
        let yr = (0.0, (ymax * 1.12).ceil());
        let mut series =
            vec![Series::line(format!("cases per {} s bin", fmt_num(w)), pts, BLUE, 1).bars(w)];
        for tt in transport(name) {
            series.push(
                Series::line(
                    format!("transport bound L/v* = {tt:.1} s"),
                    vec![(tt, yr.0), (tt, yr.1)],
                    BOUND,
                    3,
                )
                .dashed(),
            );
        }
        if let Some(tb) = recorded(name) {
            series.push(
                Series::line(
                    format!("causal bound (earliest visible), median = {tb:.1} s"),
                    vec![(tb, yr.0), (tb, yr.1)],
                    MEASURED,
                    2,
                )
                .dashed(),
            );
        }
        let med = median(d)
            .map(|m| format!(", median {m:.1} s"))
            .unwrap_or_default();
        panels.push(Panel {
            name: format!("delay_{name}"),
            caption: format!(
                "group {name}: {} detected cases (paper's delays: first alarm at or after the effective time){med}",
                d.len()
            ),
            x_desc: "detection delay after the attack is effective [s]".into(),
            y_desc: "cases".into(),
            x_range: (lo - pad, hi + pad),
            y_range: yr,
            series,
            markers: Vec::new(),
            integer_y: true,
            x_categories: Vec::new(),
            ..Default::default()
        });
    }
    let ph = 400;
    let size = (1200, 50 + ph * panels.len() as u32);
    let heights = vec![ph; panels.len()];
    let title = "Detection delay per group";
    out.write("delay_histogram", title, PlotFormat::Svg, size, |tg| {
        tg.line_chart(title, &panels, &heights)
    })
}

/// The rate `f` of each group at category `i + dx`, with its interval; `None` when no group
/// has it.
fn rate_series(
    groups: &[GroupStats],
    f: fn(&GroupStats) -> Option<&Rate>,
    dx: f64,
    label: &str,
    color: RGBColor,
) -> Option<Series> {
    let mut pts = Vec::new();
    let mut iv = Vec::new();
    for (i, g) in groups.iter().enumerate() {
        if let Some(r) = f(g) {
            pts.push((i as f64 + dx, r.value));
            iv.push((r.lo, r.hi));
        }
    }
    if pts.is_empty() {
        return None;
    }
    Some(Series::line(label, pts, color, 2).intervals(iv))
}

fn rates(c: &Campaign, out: &mut Output) -> Result<(), ReportError> {
    let groups = &c.report.groups;
    if groups.is_empty() {
        out.skip("rates", "campaign.json has no groups");
        return Ok(());
    }
    let cats: Vec<String> = groups.iter().map(|g| g.name.clone()).collect();
    let xr = (-0.5, cats.len() as f64 - 0.5);
    let far: Vec<Series> = rate_series(
        groups,
        |g| Some(&g.false_alarm_per_run),
        0.0,
        "per-run false-alarm rate of the twins with its Wilson interval",
        BOUND,
    )
    .into_iter()
    .collect();
    let mut det: Vec<Series> = Vec::new();
    det.extend(rate_series(
        groups,
        |g| g.causal_detection.as_ref(),
        -0.08,
        "causal detection rate (no alarm before the bound) with its Wilson interval",
        ORANGE,
    ));
    det.extend(rate_series(
        groups,
        |g| Some(&g.detection),
        0.08,
        "paper's detection rate (an alarm at or after the effective time)",
        BLUE,
    ));
    let top = far
        .iter()
        .flat_map(|s| {
            s.points
                .iter()
                .map(|p| p.1)
                .chain(s.intervals.iter().map(|i| i.1))
        })
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let mut panels = Vec::new();
    for (name, caption, ydesc, series, y1) in [
        (
            "per_run_far",
            "False alarms: fraction of attack-free runs with an alarm",
            "per-run false-alarm rate",
            far,
            (top * 1.25).clamp(0.05, 1.05),
        ),
        (
            "detection_rate",
            "Detection: fraction of effective attacks detected",
            "detection rate",
            det,
            1.05,
        ),
    ] {
        panels.push(Panel {
            name: name.into(),
            caption: caption.into(),
            x_desc: "group".into(),
            y_desc: ydesc.into(),
            x_range: xr,
            y_range: (0.0, y1),
            series,
            markers: Vec::new(),
            integer_y: false,
            x_categories: cats.clone(),
            ..Default::default()
        });
    }
    let ph = 420;
    let size = (1200, 50 + ph * panels.len() as u32);
    let heights = vec![ph; panels.len()];
    let title = "False-alarm and detection rates per group";
    out.write("rates", title, PlotFormat::Svg, size, |tg| {
        tg.line_chart(title, &panels, &heights)
    })
}

/// A `<td class="num">`.
fn td(o: &mut String, v: &str) {
    let _ = write!(o, "<td class=\"num\">{}</td>", esc(v));
}

/// A header row.
fn header(o: &mut String, cols: &[&str]) {
    o.push_str("<table>\n<tr><th>group</th>");
    for c in cols {
        let _ = write!(o, "<th>{}</th>", esc(c));
    }
    o.push_str("</tr>\n");
}

/// The distinct transport references of a group, `166.7, 142.9`.
fn transport_text(g: &GroupStats) -> String {
    if g.transport_time_s.is_empty() {
        DASH.into()
    } else {
        g.transport_time_s
            .iter()
            .map(|t| format!("{t:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn causal_table(o: &mut String, groups: &[GroupStats]) {
    o.push_str("<h2>Causal detection per group</h2>\n");
    header(
        o,
        &[
            "cases",
            "effective attacks",
            "causal detection [lo, hi] (n/N)",
            "isolation [lo, hi] (n/N)",
            "causal bound after effective [s]: median [p10, p90]",
            "causal delay [s]: median [p10, p90]",
            "L/v* [s]",
        ],
    );
    for g in groups {
        let _ = write!(o, "<tr><th>{}</th>", esc(&g.name));
        td(o, &g.cases.to_string());
        td(
            o,
            &g.cases
                .saturating_sub(g.failed + g.not_effective)
                .to_string(),
        );
        td(o, &opt_rate(g.causal_detection.as_ref()));
        td(o, &opt_rate(g.isolation.as_ref()));
        td(o, &opt_dist(g.causal_bound_s.as_ref()));
        td(o, &opt_dist(g.causal_delay_s.as_ref()));
        td(o, &transport_text(g));
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n<p>Causal detection: a first alarm at or after the causal bound (the first time a sensor could see the attack) and no alarm after the warm-up before it; an alarm before the bound is a false alarm. Isolation: of those, the runs whose hypothesis names the law the meter applied. The causal bound is each case's <code>earliest_visible_s</code> after its effective time, as the simulation recorded it (measured against the nominal twin, or the transport estimate where it was not measured); L/v* (x<sub>s</sub>/v*) is the transport reference. Rates with their Wilson 95 % interval and counts; \u{2014}: not in campaign.json.</p>\n");
}

fn operating_table(o: &mut String, c: &CampaignReport) {
    let any = c.groups.iter().any(|g| g.operating_point.is_some());
    if !any && c.calibration.is_empty() {
        return;
    }
    o.push_str("<h2>Operating point: detection at a calibrated false-alarm rate</h2>\n");
    for cal in &c.calibration {
        let shape = if cal.shape.is_empty() {
            String::new()
        } else {
            format!(" ({})", esc(&cal.shape))
        };
        let _ = writeln!(
            o,
            "<p>Threshold J = {} on r{shape}, calibrated on {} held-out nominal twins for a per-run false-alarm rate of at most {} (achieved there: {}).</p>",
            esc(&fmt_num(cal.threshold)),
            cal.runs,
            esc(&fmt_num(cal.far_target)),
            esc(&rate(&cal.false_alarm_per_run))
        );
    }
    header(
        o,
        &[
            "target per-run FAR",
            "threshold J",
            "per-run FAR [lo, hi] (n/N)",
            "causal detection [lo, hi] (n/N)",
            "isolation [lo, hi] (n/N)",
            "delay after the bound [s]: median [p10, p90]",
            "delay after effective [s]: median [p10, p90]",
        ],
    );
    for g in &c.groups {
        let _ = write!(o, "<tr><th>{}</th>", esc(&g.name));
        match &g.operating_point {
            Some(op) => {
                td(o, &fmt_num(op.far_target));
                td(o, &fmt_num(op.threshold));
                td(o, &rate(&op.false_alarm_per_run));
                td(o, &rate(&op.detection));
                td(
                    o,
                    &op.isolation.as_ref().map_or_else(|| DASH.to_string(), rate),
                );
                td(o, &opt_dist(op.delay_after_bound_s.as_ref()));
                td(o, &opt_dist(op.delay_s.as_ref()));
            }
            None => {
                for _ in 0..7 {
                    td(o, DASH);
                }
            }
        }
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n<p>Threshold rule on r at J; an alarm before the causal bound counts as a false alarm and the run as not detected.</p>\n");
}

/// `0.12 [0.05, 0.25] (3/24.5 h)`: episodes per hour with the exact Poisson interval.
fn per_hour(r: &rampguard_detect::PoissonRate) -> String {
    format!(
        "{} [{}, {}] ({}/{} h)",
        fmt_num(r.per_hour),
        fmt_num(r.lo),
        fmt_num(r.hi),
        r.count,
        fmt_num(r.hours)
    )
}

/// False alarms per hour of armed operation (the scenario's rule, and the operating point's),
/// overall and per regime; detection by the regime at the onset.
fn hourly_table(o: &mut String, groups: &[GroupStats]) {
    let rows: Vec<(&GroupStats, &str, &rampguard_schema::HourlyFalseAlarms)> = groups
        .iter()
        .flat_map(|g| {
            let rule = g
                .false_alarms_per_hour
                .as_ref()
                .map(|h| (g, "scenario's rule", h));
            let op = g
                .operating_point
                .as_ref()
                .and_then(|op| op.false_alarms_per_hour.as_ref())
                .map(|h| (g, "operating point", h));
            rule.into_iter().chain(op)
        })
        .collect();
    if !rows.is_empty() {
        o.push_str("<h2>False alarms per hour of armed operation</h2>\n");
        let regimes: Vec<String> = {
            let mut v: Vec<String> = Vec::new();
            for (_, _, h) in &rows {
                for r in h.by_mode.iter().chain(&h.by_since_switch) {
                    if !v.contains(&r.regime) {
                        v.push(r.regime.clone());
                    }
                }
            }
            v
        };
        let mut cols: Vec<&str> = vec![
            "rule",
            "twins",
            "all regimes /h [lo, hi] (episodes/hours)",
            "per day",
        ];
        cols.extend(regimes.iter().map(String::as_str));
        header(o, &cols);
        for (g, which, h) in &rows {
            let _ = write!(o, "<tr><th>{}</th>", esc(&g.name));
            td(o, &format!("{which}: {}", h.rule));
            td(o, &h.twins.to_string());
            td(o, &per_hour(&h.all));
            td(o, &fmt_num(h.all.per_day));
            for name in &regimes {
                let r = h
                    .by_mode
                    .iter()
                    .chain(&h.by_since_switch)
                    .find(|r| &r.regime == name);
                td(
                    o,
                    &r.map_or_else(|| DASH.to_string(), |r| per_hour(&r.rate)),
                );
            }
            o.push_str("</tr>\n");
        }
        let gap = rows[0].2.episode_gap_s;
        let _ = writeln!(
            o,
            "</table>\n<p>Episodes of the distinct nominal twins after the warm-up: alarm onsets each within {} s of the previous one count as one episode, in the regime of its first alarm (the supervisor's mode, and the time since its last switch or the start). Rates are episodes per hour spent in the regime, with the exact (Garwood) Poisson 95 % interval.</p>",
            fmt_num(gap)
        );
    }
    if groups
        .iter()
        .all(|g| g.detection_by_onset_regime.is_empty())
    {
        return;
    }
    o.push_str("<h2>Detection by the regime at the onset</h2>\n");
    header(
        o,
        &[
            "regime at the effective time",
            "attacks",
            "causal detection [lo, hi] (n/N)",
            "delay after the bound [s]: median [p10, p90]",
            "operating point: causal detection",
            "operating point: delay after the bound [s]",
        ],
    );
    for g in groups {
        for r in &g.detection_by_onset_regime {
            let _ = write!(o, "<tr><th>{}</th>", esc(&g.name));
            td(o, &r.regime);
            td(o, &r.cases.to_string());
            td(o, &rate(&r.causal_detection));
            td(o, &opt_dist(r.delay_after_bound_s.as_ref()));
            td(o, &opt_rate(r.op_detection.as_ref()));
            td(o, &opt_dist(r.op_delay_after_bound_s.as_ref()));
            o.push_str("</tr>\n");
        }
    }
    o.push_str("</table>\n<p>Each effective attack appears once per kind of regime: under the supervisor's mode at its effective time, and under the time since that mode's switch.</p>\n");
}

fn paper_table(o: &mut String, groups: &[GroupStats]) {
    o.push_str("<h2>Paper's reading per group (for comparison)</h2>\n<p class=\"paper\">paper's reading: first alarm at or after the effective time, whatever could be seen (an alarm before the causal bound counts as a detection here).</p>\n");
    header(
        o,
        &[
            "detection rate [lo, hi] (n/N)",
            "per-run false-alarm rate [lo, hi] (n/N)",
            "per-sample false-alarm rate",
            "attacked runs alarming before effective",
            "delay min [s]",
            "p10",
            "p50",
            "p90",
            "max",
            "misses",
            "AUC",
        ],
    );
    for g in groups {
        let _ = write!(o, "<tr><th>{}</th>", esc(&g.name));
        td(o, &rate(&g.detection));
        td(o, &rate(&g.false_alarm_per_run));
        td(o, &rate(&g.false_alarm_per_sample));
        td(o, &rate(&g.attacked_early_alarm));
        match &g.delay_s {
            Some(d) => {
                for v in [d.min, d.p10, d.p50, d.p90, d.max] {
                    td(o, &fmt_num(v));
                }
            }
            None => {
                for _ in 0..5 {
                    td(o, DASH);
                }
            }
        }
        td(o, &g.misses.to_string());
        td(o, &opt(g.auc));
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n<p>Delays from the attack's effective time to the first alarm, over detected cases. Rates are fractions (0 to 1) with the Wilson interval in campaign.json.</p>\n");
}

fn page(c: &Campaign, out: &Output) -> String {
    let r = &c.report;
    let mut o = html::head(
        &format!("rampguard report: {}", r.name),
        &format!("rampguard campaign: {}", r.name),
    );
    o.push_str("<h2>Campaign</h2>\n<table>\n");
    html::row(&mut o, "name", &r.name);
    html::row(&mut o, "base", &r.base);
    html::row(&mut o, "seed", &r.seed.to_string());
    if !r.detector.is_empty() {
        html::row(&mut o, "detector", &r.detector);
    }
    html::row(
        &mut o,
        "cases (with a record / in the campaign)",
        &format!("{} / {}", r.cases, r.cases_total),
    );
    html::row(&mut o, "failed", &r.failed.to_string());
    html::row(
        &mut o,
        "grouped by",
        &if r.group_by.is_empty() {
            DASH.to_string()
        } else {
            r.group_by.join(", ")
        },
    );
    o.push_str("</table>\n");
    if r.groups.is_empty() {
        o.push_str("<p>campaign.json has no groups.</p>\n");
    } else {
        causal_table(&mut o, &r.groups);
        operating_table(&mut o, r);
        hourly_table(&mut o, &r.groups);
        paper_table(&mut o, &r.groups);
    }
    o.push_str("<h2>ROC and causal operating characteristic</h2>\n<p>The causal operating characteristic is not a ROC: at each threshold it counts an attacked run as detected only when the alarm comes after the causal bound with none before it, so an early alarm is a miss. As the threshold falls, more attacked runs alarm early and the causal detection falls while the false-positive rate rises; it has no AUC.</p>\n<table>\n");
    html::row(&mut o, "rule", &r.roc_rule);
    html::row(&mut o, "AUC", &opt(r.auc));
    html::row(&mut o, "AUC (window-matched)", &opt(r.auc_window));
    html::row(&mut o, "ROC points", &r.roc.len().to_string());
    o.push_str("</table>\n");
    if !r.failures.is_empty() {
        o.push_str("<h2>Failed cases</h2>\n<ul>\n");
        for (i, e) in &r.failures {
            let _ = writeln!(o, "<li class=\"warn\">case {i}: {}</li>", esc(e));
        }
        o.push_str("</ul>\n");
    }
    let t = &r.timings;
    o.push_str("<h2>Timings</h2>\n<table>\n");
    html::row(&mut o, "cases", &t.cases.to_string());
    html::row(&mut o, "simulations", &t.simulations.to_string());
    html::row(&mut o, "wall time [s]", &fmt_num(t.wall_s));
    html::row(&mut o, "cases per second", &fmt_num(t.cases_per_second));
    html::row(&mut o, "threads", &t.threads.to_string());
    o.push_str("</table>\n");
    if !c.notes.is_empty() {
        o.push_str("<h2>Notes</h2>\n<ul>\n");
        for n in &c.notes {
            let _ = writeln!(o, "<li class=\"warn\">{}</li>", esc(n));
        }
        o.push_str("</ul>\n");
    }
    o.push_str("<h2>Plots</h2>\n");
    html::figures(&mut o, &out.plots, &out.skipped);
    o.push_str("</body>\n</html>\n");
    o
}
