//! A design directory: `design.json` (the typed [`DesignReport`]) -> rightmost eigenvalue vs
//! gain per mode (k_crit marked), and `report.html` with the inputs, the modes, the Theorem 1
//! verdicts (condition x pair) and the measured detector indices ([`render_design`]).
//!
//! A mode's `root_locus` may be empty: then only the examined gain's eigenvalue is known and
//! the plot says so. A number the design could not measure is NaN (`null` in the file) and
//! prints as a dash.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use rampguard_design::{DesignReport, Indices, ModeEntry, Verdict};
use rampguard_model::FeedbackSign;

use crate::data::finite_range;
use crate::format::{DASH, fmt_num, opt, yes_no};
use crate::html::{self, esc};
use crate::output::{Output, PlotFormat, RenderedReport};
use crate::plots::{Panel, Series, padded};
use crate::{ReportError, read_json};

/// Reads `dir/design.json` as a [`DesignReport`].
pub fn read_design(dir: &Path) -> Result<DesignReport, ReportError> {
    read_json(&dir.join("design.json"))
}

/// Reads `dir/design.json`, writes `dir/plots/root_locus.svg` and `dir/report.html`.
pub fn render_design(dir: &Path) -> Result<RenderedReport, ReportError> {
    crate::register_font();
    let d = read_design(dir)?;
    let mut out = Output::new(dir)?;
    root_locus(&d, &mut out)?;
    let page = page(&d, &out);
    out.finish(dir.join("report.html"), &page)
}

const LOCUS: RGBColor = RGBColor(30, 100, 230);
const POINT: RGBColor = RGBColor(20, 20, 20);
const KCRIT: RGBColor = RGBColor(213, 0, 0);
const KCRIT_LOW: RGBColor = RGBColor(240, 140, 40);
const KCRIT_HIGH: RGBColor = RGBColor(0, 150, 150);
const ZERO: RGBColor = RGBColor(120, 120, 120);

/// A finite value, or `None`.
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The ramp law of a feedback sign.
fn sign_law(sign: FeedbackSign) -> &'static str {
    match sign {
        FeedbackSign::Paper => "U = +k (y \u{2212} q*), the paper's printed sign",
        FeedbackSign::Negative => "U = \u{2212}k (y \u{2212} q*)",
    }
}

/// Critical gains of the mode's own sign: nominal, at `v_f - dv_f`, at `v_f + dv_f`.
fn k_crit(m: &ModeEntry) -> [Option<f64>; 3] {
    match m.sign {
        FeedbackSign::Negative => [
            m.k_crit_negative,
            m.k_crit_negative_vf_low,
            m.k_crit_negative_vf_high,
        ],
        FeedbackSign::Paper => [
            m.k_crit_positive,
            m.k_crit_positive_vf_low,
            m.k_crit_positive_vf_high,
        ],
    }
}

/// The nominal critical gain of the other sign.
fn k_crit_other(m: &ModeEntry) -> Option<f64> {
    match m.sign {
        FeedbackSign::Negative => m.k_crit_positive,
        FeedbackSign::Paper => m.k_crit_negative,
    }
}

/// The mode's root locus `(k, Re s*)`, finite points sorted by `k`.
fn locus(m: &ModeEntry) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = m
        .root_locus
        .iter()
        .map(|p| (p.k, p.re))
        .filter(|(k, re)| k.is_finite() && re.is_finite())
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

fn root_locus(d: &DesignReport, out: &mut Output) -> Result<(), ReportError> {
    let drawable: Vec<(&ModeEntry, Vec<(f64, f64)>)> = d
        .modes
        .iter()
        .map(|m| (m, locus(m)))
        .filter(|(m, l)| !l.is_empty() || finite(m.rightmost_eigenvalue.re).is_some())
        .collect();
    if drawable.is_empty() {
        out.skip(
            "root_locus",
            if d.modes.is_empty() {
                "design.json has no modes"
            } else {
                "no mode has a root_locus or a finite rightmost_eigenvalue.re"
            },
        );
        return Ok(());
    }
    // One shared gain axis so the modes can be compared.
    let ks = drawable.iter().flat_map(|(m, l)| {
        l.iter()
            .map(|p| p.0)
            .chain([m.k])
            .chain(k_crit(m).into_iter().flatten())
    });
    let (_, kmax) = finite_range(ks.chain([0.0])).unwrap_or((0.0, 1.0));
    let kmin = drawable
        .iter()
        .flat_map(|(_, l)| l.iter().map(|p| p.0))
        .fold(0.0, f64::min);
    let xr = padded(Some((kmin, kmax.max(kmin + 1e-6))), 0.04);
    // Small real parts read better in 10^-3 1/s than as 0.0005 next to 5.0e-4.
    let ymag = drawable
        .iter()
        .flat_map(|(m, l)| {
            l.iter()
                .map(|p| p.1)
                .chain(finite(m.rightmost_eigenvalue.re))
        })
        .fold(0.0, |a: f64, v| a.max(v.abs()));
    let (ys_scale, y_unit) = if ymag > 0.0 && ymag < 0.05 {
        (1e3, "10\u{207b}\u{b3} 1/s")
    } else {
        (1.0, "1/s")
    };
    let y_desc = format!("Re s* [{y_unit}]");
    let mut panels = Vec::new();
    for (m, l) in drawable {
        let re = finite(m.rightmost_eigenvalue.re);
        let kc = k_crit(m);
        let locus: Vec<(f64, f64)> = l.iter().map(|&(k, re)| (k, re * ys_scale)).collect();
        let ys = locus
            .iter()
            .map(|p| p.1)
            .chain(re.map(|r| r * ys_scale))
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
        for (i, (kc, lab)) in kc.iter().zip(labels).enumerate() {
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
        let have_locus = !locus.is_empty();
        if have_locus {
            series.push(Series::line("Re s*(k): rightmost root", locus, LOCUS, 3));
        }
        if let Some(re) = re {
            let st = if m.stable { ", stable" } else { ", UNSTABLE" };
            series.push(
                Series::line(
                    format!(
                        "examined gain k = {}: Re s* = {} {}{st}",
                        fmt_num(m.k),
                        fmt_num(re * ys_scale),
                        y_unit
                    ),
                    vec![(m.k, re * ys_scale)],
                    if m.stable { POINT } else { KCRIT },
                    2,
                )
                .points_only(),
            );
        }
        let missing: Vec<&str> = labels
            .iter()
            .zip(&kc)
            .filter(|(_, v)| v.is_none())
            .map(|(l, _)| *l)
            .collect();
        let mut caption = format!("mode {} ({}): {}", m.id, m.name, sign_law(m.sign));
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
            ..Default::default()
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

/// The indices table: field name (the header's tooltip), readable header with units, value.
type IndexColumn = (&'static str, &'static str, fn(&Indices) -> f64);

const INDEX_COLUMNS: [IndexColumn; 8] = [
    ("settling_time_s", "settling time [s]", |i| {
        i.settling_time_s
    }),
    ("discrete_abscissa", "grid spectral abscissa [1/s]", |i| {
        i.discrete_abscissa
    }),
    ("robustness_gain", "robustness gain [s]", |i| {
        i.robustness_gain
    }),
    ("robustness_peak_omega", "at \u{3c9} [rad/s]", |i| {
        i.robustness_peak_omega
    }),
    (
        "sensitivity_index",
        "sensitivity index min |G\u{3b4}| [-]",
        |i| i.sensitivity_index,
    ),
    ("sensitivity_omega", "at \u{3c9} [rad/s]", |i| {
        i.sensitivity_omega
    }),
    ("dc_attack_gain", "DC attack gain G\u{3b4}(0) [-]", |i| {
        i.dc_attack_gain
    }),
    (
        "dc_attack_gain_expected",
        "expected c/(1 + h\u{3bb}) [-]",
        |i| i.dc_attack_gain_expected,
    ),
];

fn verdicts(o: &mut String, theorem: &[Verdict]) {
    o.push_str("<h2>Theorem 1 verdicts</h2>\n");
    if theorem.is_empty() {
        o.push_str("<p>design.json has no theorem verdicts.</p>\n");
        return;
    }
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    let mut conds: Vec<&str> = Vec::new();
    for t in theorem {
        if !pairs.contains(&(t.alpha, t.j)) {
            pairs.push((t.alpha, t.j));
        }
        if !conds.contains(&t.condition.as_str()) {
            conds.push(&t.condition);
        }
    }
    o.push_str("<p>Rows: condition; columns: plant mode \u{3b1} and detector j. Hover a cell for the reason; all reasons are listed below.</p>\n<table>\n<tr><th>condition</th>");
    for (a, j) in &pairs {
        let _ = write!(o, "<th>\u{3b1} = {a}, j = {j}</th>");
    }
    o.push_str("</tr>\n");
    for c in &conds {
        let _ = write!(o, "<tr><th>{}</th>", esc(c));
        for &(a, j) in &pairs {
            match theorem
                .iter()
                .find(|t| t.alpha == a && t.j == j && t.condition == *c)
            {
                Some(t) => {
                    let cls = match t.verdict.as_str() {
                        v @ ("holds" | "fails" | "inconclusive") => v,
                        _ => "",
                    };
                    let margin = t
                        .margin
                        .map(|m| format!(" (margin {})", fmt_num(m)))
                        .unwrap_or_default();
                    let _ = write!(
                        o,
                        "<td class=\"{cls}\" title=\"{}\">{}{}</td>",
                        esc(&t.reason),
                        esc(&t.verdict),
                        esc(&margin)
                    );
                }
                None => {
                    let _ = write!(o, "<td>{DASH}</td>");
                }
            }
        }
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n<details>\n<summary>Reasons</summary>\n<table>\n<tr><th>\u{3b1}</th><th>j</th><th>condition</th><th>verdict</th><th>reason</th></tr>\n");
    for t in theorem {
        let _ = writeln!(
            o,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            t.alpha,
            t.j,
            esc(&t.condition),
            esc(&t.verdict),
            esc(&t.reason)
        );
    }
    o.push_str("</table>\n</details>\n");
}

fn page(d: &DesignReport, out: &Output) -> String {
    let mut o = html::head("rampguard design report", "rampguard design report");
    let inp = &d.inputs;
    o.push_str("<h2>Inputs</h2>\n<table>\n");
    html::row(
        &mut o,
        "feedback sign",
        &format!("{}: {}", inp.sign.name(), sign_law(inp.sign)),
    );
    html::row(&mut o, "observer gains", inp.kind.name());
    html::row(&mut o, "target \u{3bb}", &fmt_num(inp.lambda));
    html::row(
        &mut o,
        "free-flow speed uncertainty \u{394}v_f [m/s]",
        &fmt_num(inp.vf_half_width),
    );
    html::row(&mut o, "detector grid dx [m]", &fmt_num(inp.detector_dx));
    html::row(&mut o, "segment length L [m]", &fmt_num(inp.segment.length));
    html::row(&mut o, "SDP search compiled in", yes_no(d.sdp_enabled));
    o.push_str("</table>\n");

    o.push_str("<h2>Modes</h2>\n");
    if d.modes.is_empty() {
        o.push_str("<p>design.json has no modes.</p>\n");
    } else {
        o.push_str("<table>\n<tr><th>mode</th><th>name</th><th>feedback</th><th>k</th><th>k_crit</th><th>k_crit at v_f \u{2212} \u{394}v_f</th><th>k_crit at v_f + \u{394}v_f</th><th>k_crit, other sign</th><th>Re s* [1/s]</th><th>Im s* [1/s]</th><th>spectral abscissa [1/s]</th><th>stable</th></tr>\n");
        for m in &d.modes {
            let _ = write!(
                o,
                "<tr><th>{}</th><td>{}</td><td>{}</td>",
                m.id,
                esc(&m.name),
                esc(sign_law(m.sign))
            );
            let kc = k_crit(m);
            for v in [
                Some(m.k),
                kc[0],
                kc[1],
                kc[2],
                k_crit_other(m),
                finite(m.rightmost_eigenvalue.re),
                finite(m.rightmost_eigenvalue.im),
                finite(m.spectral_abscissa),
            ] {
                let _ = write!(o, "<td class=\"num\">{}</td>", esc(&opt(v)));
            }
            let (cls, st) = if m.stable {
                ("holds", "yes")
            } else {
                ("fails", "no")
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

    verdicts(&mut o, &d.theorem);

    o.push_str("<h2>Measured detector indices</h2>\n");
    if d.indices.is_empty() {
        o.push_str("<p>design.json has no indices.</p>\n");
    } else {
        o.push_str("<table>\n<tr><th title=\"j\">detector j</th><th title=\"cells\">cells</th>");
        for (field, header, _) in INDEX_COLUMNS {
            let _ = write!(o, "<th title=\"{}\">{}</th>", esc(field), esc(header));
        }
        o.push_str("</tr>\n");
        for i in &d.indices {
            let _ = write!(
                o,
                "<tr><td class=\"num\">{}</td><td class=\"num\">{}</td>",
                i.j, i.cells
            );
            for (_, _, get) in INDEX_COLUMNS {
                let _ = write!(o, "<td class=\"num\">{}</td>", esc(&fmt_num(get(i))));
            }
            o.push_str("</tr>\n");
        }
        o.push_str("</table>\n<p>Measured on the matched pair \u{3b1} = j (field names of design.json in each header's tooltip; \u{2014}: not measurable, null in the file).</p>\n");
    }
    o.push_str("<h2>Plots</h2>\n");
    html::figures(&mut o, &out.plots, &out.skipped);
    if d.modes.iter().any(|m| m.root_locus.is_empty()) {
        o.push_str("<p class=\"note\">design.json carries no <code>root_locus</code> for some modes: their panel shows only the rightmost eigenvalue at the examined gain and the critical gains, not the curve Re s*(k).</p>\n");
    }
    if !d.docs.is_empty() {
        let _ = writeln!(
            o,
            "<h2>Choices made</h2>\n<details>\n<summary>How Theorem 1 was implemented</summary>\n<pre style=\"white-space:pre-wrap\">{}</pre>\n</details>",
            esc(&d.docs)
        );
    }
    o.push_str("</body>\n</html>\n");
    o
}
