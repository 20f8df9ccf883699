//! A design directory: `design.json` -> rightmost eigenvalue vs gain per mode (k_crit marked),
//! and `report.html` with the modes, the Theorem 1 verdicts (condition x pair) and the measured
//! detector indices.
//!
//! `modes[i].root_locus` (`[{k, re}]`, Re of the rightmost root against the gain) is optional:
//! without it only the examined gain's eigenvalue is known and the plot says so.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use serde_json::Value;

use crate::data::{At, finite_range, read_json};
use crate::html::{self, esc};
use crate::plots::{Panel, Series, padded};
use crate::{Output, PlotFormat, RenderedReport, ReportError, fmt_num};

/// One mode of `design.json`.
#[derive(Debug, Clone, Default)]
pub struct DesignMode {
    /// Mode id (`i + 1` if missing).
    pub id: String,
    /// Mode name.
    pub name: Option<String>,
    /// Examined gain.
    pub k: Option<f64>,
    /// `"Negative"` (U = -k (y - q*)) or `"Paper"` (U = +k (y - q*)); default Negative.
    pub sign: String,
    /// Critical gains: nominal, at v_f - dv_f, at v_f + dv_f, for [`Self::sign`].
    pub k_crit: [Option<f64>; 3],
    /// Critical gains of the other sign (for the table): nominal, low, high.
    pub k_crit_other: [Option<f64>; 3],
    /// Rightmost eigenvalue at k.
    pub re: Option<f64>,
    /// Its imaginary part.
    pub im: Option<f64>,
    /// Spectral abscissa at k.
    pub spectral_abscissa: Option<f64>,
    /// Stable at k.
    pub stable: Option<bool>,
    /// `root_locus` points (k, Re s*), sorted by k.
    pub root_locus: Vec<(f64, f64)>,
    /// Notes of the design crate.
    pub notes: Vec<String>,
}

/// The parsed design report.
#[derive(Debug, Clone, Default)]
pub struct Design {
    /// Modes.
    pub modes: Vec<DesignMode>,
    /// `theorem` entries: (alpha, j, condition, verdict, reason, margin).
    pub theorem: Vec<[String; 6]>,
    /// `indices`: column names, then rows of values.
    pub indices: (Vec<String>, Vec<Vec<Value>>),
    /// Top-level and `inputs` scalars.
    pub scalars: Vec<(String, Value)>,
    /// `docs`.
    pub docs: Option<String>,
}

const INDEX_ORDER: [&str; 10] = [
    "j",
    "cells",
    "settling_time_s",
    "discrete_abscissa",
    "robustness_gain",
    "robustness_peak_omega",
    "sensitivity_index",
    "sensitivity_omega",
    "dc_attack_gain",
    "dc_attack_gain_expected",
];

/// A readable column header with units for an `indices` field.
fn index_header(name: &str) -> String {
    match name {
        "j" => "detector j".into(),
        "settling_time_s" => "settling time [s]".into(),
        "discrete_abscissa" => "grid spectral abscissa [1/s]".into(),
        "robustness_gain" => "robustness gain [s]".into(),
        "robustness_peak_omega" => "at \u{3c9} [rad/s]".into(),
        "sensitivity_index" => "sensitivity index min |G\u{3b4}| [-]".into(),
        "sensitivity_omega" => "at \u{3c9} [rad/s]".into(),
        "dc_attack_gain" => "DC attack gain G\u{3b4}(0) [-]".into(),
        "dc_attack_gain_expected" => "expected c/(1 + h\u{3bb}) [-]".into(),
        other => other.replace('_', " "),
    }
}

fn scalar_text(a: Option<At<'_>>) -> String {
    html::val(a.map(|a| a.v))
}

/// Reads `dir/design.json`.
pub fn read_design(dir: &Path) -> Result<Design, ReportError> {
    let path = dir.join("design.json");
    let raw = read_json(&path)?;
    let root = At::root(&path, &raw);
    root.require_object()?;
    let mut d = Design::default();
    for (i, m) in root.arr("modes")?.unwrap_or_default().iter().enumerate() {
        m.require_object()?;
        let sign = m.str("sign")?.unwrap_or_else(|| "Negative".into());
        let paper = sign.eq_ignore_ascii_case("paper") || sign.eq_ignore_ascii_case("positive");
        let get3 = |s: &str| -> Result<[Option<f64>; 3], ReportError> {
            Ok([
                m.num(&format!("k_crit_{s}"))?,
                m.num(&format!("k_crit_{s}_vf_low"))?,
                m.num(&format!("k_crit_{s}_vf_high"))?,
            ])
        };
        let (neg, pos) = (get3("negative")?, get3("positive")?);
        let (re, im) = match m.obj("rightmost_eigenvalue")? {
            Some(e) => (e.num("re")?, e.num("im")?),
            None => (None, None),
        };
        let mut root_locus = Vec::new();
        for p in m.arr("root_locus")?.unwrap_or_default() {
            p.require_object()?;
            if let (Some(k), Some(re)) = (p.num("k")?, p.num("re")?) {
                root_locus.push((k, re));
            }
        }
        root_locus.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut notes = Vec::new();
        for n in m.arr("notes")?.unwrap_or_default() {
            notes.push(match n.v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            });
        }
        d.modes.push(DesignMode {
            id: m
                .get("id")
                .map(|a| html::val(Some(a.v)))
                .unwrap_or_else(|| (i + 1).to_string()),
            name: m.str("name")?,
            k: m.num("k")?,
            sign,
            k_crit: if paper { pos } else { neg },
            k_crit_other: if paper { neg } else { pos },
            re,
            im,
            spectral_abscissa: m.num("spectral_abscissa")?,
            stable: m.bool("stable")?,
            root_locus,
            notes,
        });
    }
    for t in root.arr("theorem")?.unwrap_or_default() {
        t.require_object()?;
        d.theorem.push([
            scalar_text(t.get("alpha")),
            scalar_text(t.get("j")),
            t.str("condition")?.unwrap_or_else(|| "?".into()),
            t.str("verdict")?.unwrap_or_else(|| "\u{2014}".into()),
            t.str("reason")?.unwrap_or_default(),
            t.num("margin")?.map(fmt_num).unwrap_or_default(),
        ]);
    }
    let idx = root.arr("indices")?.unwrap_or_default();
    let mut cols: Vec<String> = Vec::new();
    for e in &idx {
        e.require_object()?;
        if let Some(m) = e.v.as_object() {
            for k in m.keys() {
                if !cols.contains(k) {
                    cols.push(k.clone());
                }
            }
        }
    }
    cols.sort_by_key(|c| {
        INDEX_ORDER
            .iter()
            .position(|o| o == c)
            .unwrap_or(usize::MAX)
    });
    let rows = idx
        .iter()
        .map(|e| {
            cols.iter()
                .map(|c| e.v.get(c).cloned().unwrap_or(Value::Null))
                .collect()
        })
        .collect();
    d.indices = (cols, rows);
    for (prefix, obj) in [
        ("", Some(raw.clone())),
        ("inputs.", raw.get("inputs").cloned()),
    ] {
        if let Some(Value::Object(m)) = obj {
            for (k, v) in m {
                if matches!(v, Value::String(_) | Value::Number(_) | Value::Bool(_)) && k != "docs"
                {
                    d.scalars.push((format!("{prefix}{k}"), v));
                }
            }
        }
    }
    d.docs = root.str("docs")?;
    Ok(d)
}

/// Reads `dir/design.json`, writes `dir/plots/root_locus.svg` and `dir/report.html`.
pub fn render_design(dir: &Path) -> Result<RenderedReport, ReportError> {
    crate::register_font();
    let d = read_design(dir)?;
    let mut out = Output::new(dir)?;
    root_locus(&d, &mut out)?;
    let html_path = dir.join("report.html");
    crate::write_file(&html_path, &page(&d, &out))?;
    Ok(out.finish(html_path))
}

const LOCUS: RGBColor = RGBColor(30, 100, 230);
const POINT: RGBColor = RGBColor(20, 20, 20);
const KCRIT: RGBColor = RGBColor(213, 0, 0);
const KCRIT_LOW: RGBColor = RGBColor(240, 140, 40);
const KCRIT_HIGH: RGBColor = RGBColor(0, 150, 150);
const ZERO: RGBColor = RGBColor(120, 120, 120);

fn sign_law(sign: &str) -> &'static str {
    if sign.eq_ignore_ascii_case("paper") || sign.eq_ignore_ascii_case("positive") {
        "U = +k (y \u{2212} q*), the paper's printed sign"
    } else {
        "U = \u{2212}k (y \u{2212} q*)"
    }
}

fn root_locus(d: &Design, out: &mut Output) -> Result<(), ReportError> {
    let drawable: Vec<&DesignMode> = d
        .modes
        .iter()
        .filter(|m| !m.root_locus.is_empty() || (m.k.is_some() && m.re.is_some()))
        .collect();
    if drawable.is_empty() {
        out.skip(
            "root_locus",
            if d.modes.is_empty() {
                "design.json has no modes"
            } else {
                "no mode has root_locus or (k, rightmost_eigenvalue.re)"
            },
        );
        return Ok(());
    }
    // One shared gain axis so the modes can be compared.
    let ks = drawable.iter().flat_map(|m| {
        m.root_locus
            .iter()
            .map(|p| p.0)
            .chain(m.k)
            .chain(m.k_crit.iter().flatten().copied())
    });
    let (_, kmax) = finite_range(ks.chain([0.0])).unwrap_or((0.0, 1.0));
    let kmin = drawable
        .iter()
        .flat_map(|m| m.root_locus.iter().map(|p| p.0))
        .fold(0.0, f64::min);
    let xr = padded(Some((kmin, kmax.max(kmin + 1e-6))), 0.04);
    // Small real parts read better in 10^-3 1/s than as 0.0005 next to 5.0e-4.
    let ymag = drawable
        .iter()
        .flat_map(|m| m.root_locus.iter().map(|p| p.1).chain(m.re))
        .filter(|v| v.is_finite())
        .fold(0.0, |a: f64, v| a.max(v.abs()));
    let (ys_scale, y_unit) = if ymag > 0.0 && ymag < 0.05 {
        (1e3, "10\u{207b}\u{b3} 1/s")
    } else {
        (1.0, "1/s")
    };
    let y_desc = format!("Re s* [{y_unit}]");
    let mut panels = Vec::new();
    for m in drawable {
        let locus: Vec<(f64, f64)> = m
            .root_locus
            .iter()
            .map(|&(k, re)| (k, re * ys_scale))
            .collect();
        let ys = locus
            .iter()
            .map(|p| p.1)
            .chain(m.re.map(|r| r * ys_scale))
            .chain([0.0]);
        let yr = padded(finite_range(ys), 0.12);
        let mut series = vec![Series::line(
            "Re s = 0: stability boundary",
            vec![(xr.0, 0.0), (xr.1, 0.0)],
            ZERO,
            1,
        )];
        let labels = [
            "k_crit (nominal v_f)",
            "k_crit at v_f \u{2212} \u{394}v_f",
            "k_crit at v_f + \u{394}v_f",
        ];
        for (i, (kc, lab)) in m.k_crit.iter().zip(labels).enumerate() {
            if let Some(kc) = kc {
                let (c, w) = [(KCRIT, 3), (KCRIT_LOW, 2), (KCRIT_HIGH, 2)][i];
                series.push(
                    Series::line(
                        format!("{lab} = {}", fmt_num(*kc)),
                        vec![(*kc, yr.0), (*kc, yr.1)],
                        c,
                        w,
                    )
                    .dashed(),
                );
            }
        }
        let have_locus = !m.root_locus.is_empty();
        if have_locus {
            series.push(Series::line("Re s*(k): rightmost root", locus, LOCUS, 3));
        }
        if let (Some(k), Some(re)) = (m.k, m.re) {
            let st = match m.stable {
                Some(true) => ", stable",
                Some(false) => ", UNSTABLE",
                None => "",
            };
            series.push(
                Series::line(
                    format!(
                        "examined gain k = {}: Re s* = {} {}{st}",
                        fmt_num(k),
                        fmt_num(re * ys_scale),
                        y_unit
                    ),
                    vec![(k, re * ys_scale)],
                    if m.stable == Some(false) {
                        KCRIT
                    } else {
                        POINT
                    },
                    2,
                )
                .points_only(),
            );
        }
        let missing: Vec<&str> = labels
            .iter()
            .zip(&m.k_crit)
            .filter(|(_, v)| v.is_none())
            .map(|(l, _)| *l)
            .collect();
        let mut caption = format!(
            "mode {}{}: {}",
            m.id,
            m.name
                .as_ref()
                .map(|n| format!(" ({n})"))
                .unwrap_or_default(),
            sign_law(&m.sign)
        );
        if !have_locus {
            caption.push_str(" \u{2014} curve not in design.json: only the examined gain is known");
        }
        if !missing.is_empty() && missing.len() < 3 {
            let _ = write!(caption, "; no {} found", missing.join(", "));
        } else if missing.len() == 3 {
            caption.push_str("; no k_crit found (stable for every scanned k)");
        }
        panels.push(Panel {
            name: format!("mode_{}", m.id),
            caption,
            x_desc: "ramp gain k [-]".into(),
            y_desc: y_desc.clone(),
            x_range: xr,
            y_range: yr,
            series,
            markers: Vec::new(),
            integer_y: false,
            x_categories: Vec::new(),
        });
    }
    let ph = 420;
    let size = (1200, 50 + ph * panels.len() as u32);
    let heights = vec![ph; panels.len()];
    let title = "Rightmost eigenvalue vs ramp gain per mode";
    out.write("root_locus", title, PlotFormat::Svg, size, |tg| {
        tg.line_chart(title, &panels, &heights)
    })
}

fn opt(v: Option<f64>) -> String {
    v.map(fmt_num).unwrap_or_else(|| "\u{2014}".into())
}

fn page(d: &Design, out: &Output) -> String {
    let mut o = html::head("rampguard design report", "rampguard design report");
    if !d.scalars.is_empty() {
        o.push_str("<h2>Inputs</h2>\n<table>\n");
        for (k, v) in &d.scalars {
            html::row(&mut o, k, &html::val(Some(v)));
        }
        o.push_str("</table>\n");
    }
    o.push_str("<h2>Modes</h2>\n");
    if d.modes.is_empty() {
        o.push_str("<p>design.json has no modes.</p>\n");
    } else {
        o.push_str("<table>\n<tr><th>mode</th><th>name</th><th>feedback</th><th>k</th><th>k_crit</th><th>k_crit at v_f \u{2212} \u{394}v_f</th><th>k_crit at v_f + \u{394}v_f</th><th>k_crit, other sign</th><th>Re s* [1/s]</th><th>Im s* [1/s]</th><th>spectral abscissa [1/s]</th><th>stable</th></tr>\n");
        for m in &d.modes {
            let _ = write!(
                o,
                "<tr><th>{}</th><td>{}</td><td>{}</td>",
                esc(&m.id),
                esc(m.name.as_deref().unwrap_or("\u{2014}")),
                esc(sign_law(&m.sign))
            );
            for v in [
                m.k,
                m.k_crit[0],
                m.k_crit[1],
                m.k_crit[2],
                m.k_crit_other[0],
                m.re,
                m.im,
                m.spectral_abscissa,
            ] {
                let _ = write!(o, "<td class=\"num\">{}</td>", esc(&opt(v)));
            }
            let (cls, st) = match m.stable {
                Some(true) => ("holds", "yes"),
                Some(false) => ("fails", "no"),
                None => ("", "\u{2014}"),
            };
            let _ = writeln!(o, "<td class=\"{cls}\">{st}</td></tr>");
        }
        o.push_str("</table>\n<p>k_crit: the smallest gain at which the rightmost root crosses Re s = 0 (\u{2014}: none found in the scanned range).</p>\n");
        let notes: Vec<String> = d
            .modes
            .iter()
            .flat_map(|m| m.notes.iter().map(move |n| format!("mode {}: {n}", m.id)))
            .collect();
        if !notes.is_empty() {
            o.push_str("<ul>\n");
            for n in notes {
                let _ = writeln!(o, "<li class=\"warn\">{}</li>", esc(&n));
            }
            o.push_str("</ul>\n");
        }
    }
    o.push_str("<h2>Theorem 1 verdicts</h2>\n");
    if d.theorem.is_empty() {
        o.push_str("<p>design.json has no theorem verdicts.</p>\n");
    } else {
        let mut pairs: Vec<(String, String)> = Vec::new();
        let mut conds: Vec<String> = Vec::new();
        for t in &d.theorem {
            let p = (t[0].clone(), t[1].clone());
            if !pairs.contains(&p) {
                pairs.push(p);
            }
            if !conds.contains(&t[2]) {
                conds.push(t[2].clone());
            }
        }
        o.push_str("<p>Rows: condition; columns: plant mode \u{3b1} and detector j. Hover a cell for the reason; all reasons are listed below.</p>\n<table>\n<tr><th>condition</th>");
        for (a, j) in &pairs {
            let _ = write!(o, "<th>\u{3b1} = {}, j = {}</th>", esc(a), esc(j));
        }
        o.push_str("</tr>\n");
        for c in &conds {
            let _ = write!(o, "<tr><th>{}</th>", esc(c));
            for (a, j) in &pairs {
                match d
                    .theorem
                    .iter()
                    .find(|t| &t[0] == a && &t[1] == j && &t[2] == c)
                {
                    Some(t) => {
                        let cls = match t[3].as_str() {
                            "holds" | "fails" | "inconclusive" => t[3].as_str(),
                            _ => "",
                        };
                        let margin = if t[5].is_empty() {
                            String::new()
                        } else {
                            format!(" (margin {})", t[5])
                        };
                        let _ = write!(
                            o,
                            "<td class=\"{cls}\" title=\"{}\">{}{}</td>",
                            esc(&t[4]),
                            esc(&t[3]),
                            esc(&margin)
                        );
                    }
                    None => o.push_str("<td>\u{2014}</td>"),
                }
            }
            o.push_str("</tr>\n");
        }
        o.push_str("</table>\n<details>\n<summary>Reasons</summary>\n<table>\n<tr><th>\u{3b1}</th><th>j</th><th>condition</th><th>verdict</th><th>reason</th></tr>\n");
        for t in &d.theorem {
            let _ = writeln!(
                o,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&t[0]),
                esc(&t[1]),
                esc(&t[2]),
                esc(&t[3]),
                esc(&t[4])
            );
        }
        o.push_str("</table>\n</details>\n");
    }
    o.push_str("<h2>Measured detector indices</h2>\n");
    let (cols, rows) = &d.indices;
    if rows.is_empty() {
        o.push_str("<p>design.json has no indices.</p>\n");
    } else {
        o.push_str("<table>\n<tr>");
        for c in cols {
            let _ = write!(o, "<th title=\"{}\">{}</th>", esc(c), esc(&index_header(c)));
        }
        o.push_str("</tr>\n");
        for r in rows {
            o.push_str("<tr>");
            for v in r {
                let _ = write!(o, "<td class=\"num\">{}</td>", esc(&html::val(Some(v))));
            }
            o.push_str("</tr>\n");
        }
        o.push_str("</table>\n<p>Measured on the matched pair \u{3b1} = j (field names of design.json in each header's tooltip).</p>\n");
    }
    o.push_str("<h2>Plots</h2>\n");
    html::figures(&mut o, &out.plots, &out.skipped);
    if d.modes.iter().any(|m| m.root_locus.is_empty()) {
        o.push_str("<p class=\"note\">design.json carries no <code>root_locus</code> for some modes: their panel shows only the rightmost eigenvalue at the examined gain and the critical gains, not the curve Re s*(k).</p>\n");
    }
    if let Some(docs) = &d.docs {
        let _ = writeln!(
            o,
            "<h2>Choices made</h2>\n<details>\n<summary>How Theorem 1 was implemented</summary>\n<pre style=\"white-space:pre-wrap\">{}</pre>\n</details>",
            esc(docs)
        );
    }
    o.push_str("</body>\n</html>\n");
    o
}
