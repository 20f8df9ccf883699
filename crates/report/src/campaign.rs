//! A campaign directory: `campaign.json` (+ optional `cases.csv`) -> ROC, delay histograms,
//! false-alarm and detection rates per group, and `report.html`.
//!
//! Every field is optional: a plot whose data are missing is skipped and listed. A field of the
//! wrong type is an error naming the file and the field.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use serde_json::Value;

use crate::data::{At, TextTable, finite_range, read_json};
use crate::html::{self, esc};
use crate::plots::{Panel, Series};
use crate::{Output, PlotFormat, RenderedReport, ReportError, fmt_num};

/// `{value, lo, hi}` of a rate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rate {
    /// Point estimate.
    pub value: Option<f64>,
    /// Lower end of the interval.
    pub lo: Option<f64>,
    /// Upper end of the interval.
    pub hi: Option<f64>,
}

impl Rate {
    fn read(parent: &At<'_>, key: &str) -> Result<Option<Self>, ReportError> {
        let Some(o) = parent.obj(key)? else {
            return Ok(None);
        };
        Ok(Some(Self {
            value: o.num("value")?,
            lo: o.num("lo")?,
            hi: o.num("hi")?,
        }))
    }
    fn text(r: Option<Self>) -> String {
        match r {
            None | Some(Self { value: None, .. }) => "\u{2014}".into(),
            Some(Self {
                value: Some(v),
                lo,
                hi,
            }) => match (lo, hi) {
                (Some(l), Some(h)) => format!("{} [{}, {}]", fmt_num(v), fmt_num(l), fmt_num(h)),
                _ => fmt_num(v),
            },
        }
    }
}

/// One group of `campaign.json`.
#[derive(Debug, Clone, Default)]
pub struct Group {
    /// Name (`group N` if the file has none).
    pub name: String,
    /// Number of cases.
    pub cases: Option<f64>,
    /// Detection rate.
    pub detection_rate: Option<Rate>,
    /// False alarms per run.
    pub per_run_far: Option<Rate>,
    /// Delay quantiles min, p10, p50, p90, max [s].
    pub delay_s: [Option<f64>; 5],
    /// `misses` as found (a count, or a list of case ids).
    pub misses: Option<Value>,
    /// Physical bounds L/v* [s] (one per mode of the group, usually one).
    pub transport_time_s: Vec<f64>,
}

/// One ROC point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RocPoint {
    /// Threshold J.
    pub threshold: Option<f64>,
    /// False-positive rate.
    pub fpr: Option<f64>,
    /// True-positive rate.
    pub tpr: Option<f64>,
    /// True-positive rate counting only causally possible detections.
    pub tpr_causal: Option<f64>,
}

/// The parsed campaign.
#[derive(Debug, Clone, Default)]
pub struct Campaign {
    /// Groups in file order.
    pub groups: Vec<Group>,
    /// ROC points in file order.
    pub roc: Vec<RocPoint>,
    /// AUC.
    pub auc: Option<f64>,
    /// Causal AUC.
    pub auc_causal: Option<f64>,
    /// `timings` as (key, value) in a fixed order, then any other keys.
    pub timings: Vec<(String, Value)>,
    /// Top-level scalar fields (name, seed, ...), for the page.
    pub scalars: Vec<(String, Value)>,
    /// Detection delays [s] per group name from `cases.csv` (only cases with a delay).
    pub delays: Vec<(String, Vec<f64>)>,
    /// Things the reader should know (missing files, unnamed groups).
    pub notes: Vec<String>,
}

const DELAY_KEYS: [&str; 5] = ["min", "p10", "p50", "p90", "max"];
const TIMING_KEYS: [&str; 5] = [
    "cases",
    "simulations",
    "wall_s",
    "cases_per_second",
    "threads",
];

/// Reads `dir/campaign.json` and, if present, `dir/cases.csv`.
pub fn read_campaign(dir: &Path) -> Result<Campaign, ReportError> {
    let path = dir.join("campaign.json");
    let raw = read_json(&path)?;
    let root = At::root(&path, &raw);
    root.require_object()?;
    let mut c = Campaign::default();
    for (i, g) in root.arr("groups")?.unwrap_or_default().iter().enumerate() {
        g.require_object()?;
        let name = match g.str("name")? {
            Some(n) => n,
            None => {
                c.notes
                    .push(format!("{}: groups[{i}] has no name", path.display()));
                format!("group {}", i + 1)
            }
        };
        let mut delay_s = [None; 5];
        if let Some(d) = g.obj("delay_s")? {
            for (slot, k) in delay_s.iter_mut().zip(DELAY_KEYS) {
                *slot = d.num(k)?;
            }
        }
        let transport_time_s = match g.get("transport_time_s") {
            None => Vec::new(),
            Some(t) if t.v.is_array() => {
                let mut v = Vec::new();
                for e in g.arr("transport_time_s")?.unwrap_or_default() {
                    v.extend(e.as_num()?);
                }
                v
            }
            Some(t) => t.as_num()?.into_iter().collect(),
        };
        c.groups.push(Group {
            name,
            cases: g.num("cases")?,
            // the campaign writes `detection` and `false_alarm_per_run`; older names accepted
            detection_rate: match g.get("detection") {
                Some(_) => Rate::read(g, "detection")?,
                None => Rate::read(g, "detection_rate")?,
            },
            per_run_far: match g.get("false_alarm_per_run") {
                Some(_) => Rate::read(g, "false_alarm_per_run")?,
                None => Rate::read(g, "per_run_far")?,
            },
            delay_s,
            misses: g.get("misses").map(|m| m.v.clone()),
            transport_time_s,
        });
    }
    for p in root.arr("roc")?.unwrap_or_default() {
        p.require_object()?;
        c.roc.push(RocPoint {
            threshold: p.num("threshold")?,
            fpr: p.num("fpr")?,
            tpr: p.num("tpr")?,
            tpr_causal: p.num("tpr_causal")?,
        });
    }
    c.auc = root.num("auc")?;
    c.auc_causal = root.num("auc_causal")?;
    if let Some(t) = root.obj("timings")?
        && let Some(m) = t.v.as_object()
    {
        for k in TIMING_KEYS {
            if let Some(v) = m.get(k) {
                c.timings.push((k.to_string(), v.clone()));
            }
        }
        for (k, v) in m {
            if !TIMING_KEYS.contains(&k.as_str()) {
                c.timings.push((k.clone(), v.clone()));
            }
        }
    }
    if let Some(m) = raw.as_object() {
        for (k, v) in m {
            if matches!(v, Value::String(_) | Value::Number(_) | Value::Bool(_))
                && !matches!(k.as_str(), "auc" | "auc_causal")
            {
                c.scalars.push((k.clone(), v.clone()));
            }
        }
    }
    let cpath = dir.join("cases.csv");
    if cpath.exists() {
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
                    c.groups
                        .iter()
                        .position(|g| g.name == n)
                        .unwrap_or(usize::MAX)
                };
                let mut d = std::mem::take(&mut c.delays);
                d.sort_by_key(|(n, _)| order(n));
                c.delays = d;
            }
            (g, d) => {
                let missing: Vec<&str> = [("group", g.is_none()), ("delay_s", d.is_none())]
                    .into_iter()
                    .filter(|(_, m)| *m)
                    .map(|(n, _)| n)
                    .collect();
                c.notes.push(format!(
                    "{}: no column {}; delay histograms skipped",
                    cpath.display(),
                    missing
                        .iter()
                        .map(|m| format!("`{m}`"))
                        .collect::<Vec<_>>()
                        .join(" or ")
                ));
            }
        }
    } else {
        c.notes
            .push("cases.csv not found: delay histograms skipped".into());
    }
    Ok(c)
}

/// Reads the campaign in `dir`, writes `dir/plots/{roc,delay_histogram,rates}.svg` and
/// `dir/report.html`.
///
/// Required: `campaign.json` (a JSON object). Everything else is optional; plots without data are
/// skipped and listed in [`RenderedReport::skipped`].
pub fn render_campaign(dir: &Path) -> Result<RenderedReport, ReportError> {
    crate::register_font();
    let c = read_campaign(dir)?;
    let mut out = Output::new(dir)?;
    roc(&c, &mut out)?;
    delay_histogram(&c, &mut out)?;
    rates(&c, &mut out)?;
    let html_path = dir.join("report.html");
    let page = page(&c, &out);
    crate::write_file(&html_path, &page)?;
    Ok(out.finish(html_path))
}

const BLUE: RGBColor = RGBColor(30, 100, 230);
const ORANGE: RGBColor = RGBColor(230, 110, 0);
const GREY: RGBColor = RGBColor(140, 140, 140);
const BOUND: RGBColor = RGBColor(200, 0, 90);

fn auc_label(name: &str, auc: Option<f64>, auc_name: &str) -> String {
    match auc {
        Some(a) => format!("{name} ({auc_name} = {a:.3})"),
        None => format!("{name} ({auc_name} not in campaign.json)"),
    }
}

fn roc(c: &Campaign, out: &mut Output) -> Result<(), ReportError> {
    let sorted = |f: fn(&RocPoint) -> Option<f64>| {
        let mut v: Vec<(f64, f64)> = c.roc.iter().filter_map(|p| Some((p.fpr?, f(p)?))).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        v
    };
    let main = sorted(|p| p.tpr);
    let causal = sorted(|p| p.tpr_causal);
    if main.is_empty() && causal.is_empty() {
        out.skip(
            "roc",
            if c.roc.is_empty() {
                "campaign.json has no `roc`"
            } else {
                "campaign.json `roc` has no point with both fpr and tpr"
            },
        );
        return Ok(());
    }
    let mut series =
        vec![Series::line("chance (diagonal)", vec![(0.0, 0.0), (1.0, 1.0)], GREY, 1).dashed()];
    if !main.is_empty() {
        series.push(Series::line(
            auc_label("ROC", c.auc, "AUC"),
            main.clone(),
            BLUE,
            3,
        ));
        series.push(Series::line("", main, BLUE, 1).points_only());
    }
    if !causal.is_empty() {
        series.push(
            Series::line(
                auc_label("causal ROC", c.auc_causal, "AUC"),
                causal,
                ORANGE,
                3,
            )
            .dashed(),
        );
    }
    let panel = Panel {
        name: "roc".into(),
        caption: "Receiver operating characteristic over the detection threshold J".into(),
        x_desc: "false-positive rate (runs without attack that alarm)".into(),
        y_desc: "true-positive rate (attacks detected)".into(),
        x_range: (-0.02, 1.02),
        y_range: (-0.02, 1.02),
        series,
        markers: Vec::new(),
        integer_y: false,
        x_categories: Vec::new(),
    };
    let title = "ROC of the campaign";
    out.write("roc", title, PlotFormat::Svg, (1000, 1000), |tg| {
        tg.line_chart(title, &[panel], &[1000])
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
    let bound = |name: &str| -> Vec<f64> {
        c.groups
            .iter()
            .find(|g| g.name == name)
            .map(|g| g.transport_time_s.clone())
            .unwrap_or_default()
    };
    let data = finite_range(with.iter().flat_map(|(_, d)| d.iter().copied()));
    let span = finite_range(
        with.iter()
            .flat_map(|(n, d)| d.iter().copied().chain(bound(n))),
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
        for tt in bound(name) {
            series.push(
                Series::line(
                    format!("physical bound L/v* = {tt:.1} s"),
                    vec![(tt, yr.0), (tt, yr.1)],
                    BOUND,
                    3,
                )
                .dashed(),
            );
        }
        let med = median(d)
            .map(|m| format!(", median {m:.1} s"))
            .unwrap_or_default();
        panels.push(Panel {
            name: format!("delay_{name}"),
            caption: format!("group {name}: {} detected cases{med}", d.len()),
            x_desc: "detection delay after the attack is effective [s]".into(),
            y_desc: "cases".into(),
            x_range: (lo - pad, hi + pad),
            y_range: yr,
            series,
            markers: Vec::new(),
            integer_y: true,
            x_categories: Vec::new(),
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

fn rate_series(
    groups: &[Group],
    f: fn(&Group) -> Option<Rate>,
    label: &str,
    color: RGBColor,
) -> Option<Series> {
    let mut pts = Vec::new();
    let mut iv = Vec::new();
    for (i, g) in groups.iter().enumerate() {
        if let Some(r) = f(g)
            && let Some(v) = r.value
        {
            pts.push((i as f64, v));
            iv.push((r.lo.unwrap_or(f64::NAN), r.hi.unwrap_or(f64::NAN)));
        }
    }
    if pts.is_empty() {
        return None;
    }
    Some(Series::line(label, pts, color, 2).intervals(iv))
}

fn rates(c: &Campaign, out: &mut Output) -> Result<(), ReportError> {
    let cats: Vec<String> = c.groups.iter().map(|g| g.name.clone()).collect();
    let xr = (-0.5, cats.len() as f64 - 0.5);
    let mut panels = Vec::new();
    type Spec = (
        &'static str,
        &'static str,
        &'static str,
        fn(&Group) -> Option<Rate>,
        RGBColor,
    );
    let specs: [Spec; 2] = [
        (
            "per_run_far",
            "False alarms: fraction of attack-free runs with an alarm",
            "per-run false-alarm rate",
            |g| g.per_run_far,
            BOUND,
        ),
        (
            "detection_rate",
            "Detection: fraction of attacked runs detected",
            "detection rate",
            |g| g.detection_rate,
            BLUE,
        ),
    ];
    for (name, caption, ydesc, f, color) in specs {
        let Some(s) = rate_series(
            &c.groups,
            f,
            &format!("{ydesc} with its interval [lo, hi]"),
            color,
        ) else {
            out.skip(
                &format!("rates[{name}]"),
                format!("no group has `{name}.value`"),
            );
            continue;
        };
        let top = s
            .points
            .iter()
            .map(|p| p.1)
            .chain(s.intervals.iter().map(|i| i.1))
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let y1 = if name == "detection_rate" {
            1.05
        } else {
            (top * 1.25).clamp(0.05, 1.05)
        };
        panels.push(Panel {
            name: name.into(),
            caption: caption.into(),
            x_desc: "group".into(),
            y_desc: ydesc.into(),
            x_range: xr,
            y_range: (0.0, y1),
            series: vec![s],
            markers: Vec::new(),
            integer_y: false,
            x_categories: cats.clone(),
        });
    }
    if panels.is_empty() {
        out.skip("rates", "no group with per_run_far or detection_rate");
        return Ok(());
    }
    let ph = 420;
    let size = (1200, 50 + ph * panels.len() as u32);
    let heights = vec![ph; panels.len()];
    let title = "False-alarm and detection rates per group";
    out.write("rates", title, PlotFormat::Svg, size, |tg| {
        tg.line_chart(title, &panels, &heights)
    })
}

fn misses_text(v: Option<&Value>) -> String {
    match v {
        Some(Value::Array(a)) => {
            let shown: Vec<String> = a.iter().take(8).map(|x| html::val(Some(x))).collect();
            let more = if a.len() > 8 { ", \u{2026}" } else { "" };
            if a.is_empty() {
                "0".into()
            } else {
                format!("{}: {}{more}", a.len(), shown.join(", "))
            }
        }
        other => html::val(other),
    }
}

fn page(c: &Campaign, out: &Output) -> String {
    let name = c
        .scalars
        .iter()
        .find(|(k, _)| k == "name" || k == "campaign" || k == "preset")
        .map(|(_, v)| html::val(Some(v)))
        .unwrap_or_else(|| "campaign".into());
    let mut o = html::head(
        &format!("rampguard report: {name}"),
        &format!("rampguard campaign: {name}"),
    );
    if !c.scalars.is_empty() {
        o.push_str("<h2>Campaign</h2>\n<table>\n");
        for (k, v) in &c.scalars {
            html::row(&mut o, k, &html::val(Some(v)));
        }
        o.push_str("</table>\n");
    }
    o.push_str("<h2>Summary per group</h2>\n");
    if c.groups.is_empty() {
        o.push_str("<p>campaign.json has no groups.</p>\n");
    } else {
        o.push_str("<table>\n<tr><th>group</th><th>cases</th><th>detection rate [lo, hi]</th><th>per-run false-alarm rate [lo, hi]</th><th>delay min [s]</th><th>p10</th><th>p50</th><th>p90</th><th>max</th><th>misses</th><th>L/v* [s]</th></tr>\n");
        for g in &c.groups {
            let _ = write!(
                o,
                "<tr><th>{}</th><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>",
                esc(&g.name),
                g.cases.map(fmt_num).unwrap_or_else(|| "\u{2014}".into()),
                esc(&Rate::text(g.detection_rate)),
                esc(&Rate::text(g.per_run_far)),
            );
            for d in g.delay_s {
                let _ = write!(
                    o,
                    "<td class=\"num\">{}</td>",
                    d.map(fmt_num).unwrap_or_else(|| "\u{2014}".into())
                );
            }
            let tt = if g.transport_time_s.is_empty() {
                "\u{2014}".to_string()
            } else {
                g.transport_time_s
                    .iter()
                    .map(|t| format!("{t:.1}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let _ = writeln!(
                o,
                "<td>{}</td><td class=\"num\">{}</td></tr>",
                esc(&misses_text(g.misses.as_ref())),
                esc(&tt)
            );
        }
        o.push_str("</table>\n<p>Rates are fractions (0 to 1) with the interval given in campaign.json. Delays are from the attack's effective time to the first alarm, over detected cases; L/v* is the transport time from the ramp to the outlet sensor, a lower bound on any causal detection delay.</p>\n");
    }
    o.push_str("<h2>ROC</h2>\n<table>\n");
    html::row(
        &mut o,
        "AUC",
        &c.auc.map(fmt_num).unwrap_or_else(|| "\u{2014}".into()),
    );
    html::row(
        &mut o,
        "AUC (causal)",
        &c.auc_causal
            .map(fmt_num)
            .unwrap_or_else(|| "\u{2014}".into()),
    );
    html::row(&mut o, "ROC points", &c.roc.len().to_string());
    o.push_str("</table>\n");
    o.push_str("<h2>Timings</h2>\n");
    if c.timings.is_empty() {
        o.push_str("<p>campaign.json has no timings.</p>\n");
    } else {
        o.push_str("<table>\n");
        for (k, v) in &c.timings {
            let label = match k.as_str() {
                "wall_s" => "wall time [s]",
                "cases_per_second" => "cases per second",
                other => other,
            };
            html::row(&mut o, label, &html::val(Some(v)));
        }
        o.push_str("</table>\n");
    }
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
