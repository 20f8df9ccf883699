//! The self-contained `report.html` page.

use std::fmt::Write as _;

use serde_json::Value;

use crate::Plot;
use crate::data::Summary;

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

pub(crate) fn val(v: Option<&Value>) -> String {
    match v {
        None | Some(Value::Null) => "\u{2014}".into(),
        Some(Value::String(s)) => s.clone(),
        Some(Value::Number(n)) => n
            .as_f64()
            .map(crate::fmt_num)
            .unwrap_or_else(|| n.to_string()),
        Some(Value::Bool(b)) => if *b { "yes" } else { "no" }.into(),
        Some(other) => other.to_string(),
    }
}

pub(crate) fn row(out: &mut String, k: &str, v: &str) {
    let _ = writeln!(out, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(v));
}

fn object_rows(out: &mut String, s: &Summary, ptr: &str, prefix: &str) {
    if let Some(Value::Object(m)) = s.get(ptr) {
        for (k, v) in m {
            row(out, &format!("{prefix}{k}"), &val(Some(v)));
        }
    }
}

pub(crate) const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;max-width:1240px;margin:1em auto;padding:0 1em;color:#222}\
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:.5em 0;display:block;overflow-x:auto;max-width:100%}th,td{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:.92em}\
th{background:#f3f3f3;font-weight:normal;color:#444}img{max-width:100%;border:1px solid #ddd;margin:.4em 0}\
.warn{color:#8a4b00}.holds{background:#e3f4e1}.fails{background:#fbe3e0}.inconclusive{background:#fff5d6}\
td.num{text-align:right;font-variant-numeric:tabular-nums}.note{background:#f7f7f2;border-left:4px solid #bbb;padding:.5em 1em}";

/// Builds the page.
pub fn page(s: &Summary, plots: &[Plot], skipped: &[(String, String)], notes: &[String]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>rampguard report: {}</title>\n<style>{STYLE}</style>\n</head>\n<body>",
        esc(&s.scenario)
    );
    let _ = writeln!(o, "<h1>rampguard run: {}</h1>", esc(&s.scenario));

    o.push_str("<h2>Summary</h2>\n<table>\n");
    row(&mut o, "scenario", &s.scenario);
    row(&mut o, "seed", &val(s.get("/seed")));
    for k in ["dx", "dt", "order", "cfl"] {
        let unit = match k {
            "dx" => " [m]",
            "dt" => " [s]",
            _ => "",
        };
        row(
            &mut o,
            &format!("numerics.{k}{unit}"),
            &val(s.get(&format!("/numerics/{k}"))),
        );
    }
    row(
        &mut o,
        "conservation relative error",
        &val(s.get("/conservation/relative_error")),
    );
    row(&mut o, "attack kind", &val(s.get("/attack/kind")));
    row(&mut o, "attack onset [s]", &val(s.get("/attack/onset_s")));
    row(
        &mut o,
        "attack effective [s]",
        &val(s.get("/attack/effective_s")),
    );
    if s.get("/detection").is_some() {
        for (k, label) in [
            ("rule", "detection rule"),
            ("threshold", "threshold J"),
            ("first_alarm_s", "first alarm [s]"),
            ("delay_s", "detection delay [s]"),
            ("alarms_before_effective", "alarms before effective"),
            ("detected", "detected"),
        ] {
            row(&mut o, label, &val(s.get(&format!("/detection/{k}"))));
        }
    } else {
        row(
            &mut o,
            "detection",
            "not run (no detection section in summary.json)",
        );
    }
    o.push_str("</table>\n");

    if let Some(Value::Array(modes)) = s.get("/modes") {
        let cols = [
            "id",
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
        o.push_str("<h2>Modes</h2>\n<table>\n<tr>");
        for c in cols {
            let _ = write!(o, "<th>{}</th>", esc(c));
        }
        o.push_str("</tr>\n");
        for m in modes {
            o.push_str("<tr>");
            for c in cols {
                let _ = write!(o, "<td>{}</td>", esc(&val(m.get(c))));
            }
            o.push_str("</tr>\n");
        }
        o.push_str("</table>\n<p>SI units: v [m/s], \u{3c1} [veh/m], q [veh/s].</p>\n");
    }

    if s.get("/conservation").is_some() {
        o.push_str("<h2>Conservation [veh]</h2>\n<table>\n");
        object_rows(&mut o, s, "/conservation", "");
        o.push_str("</table>\n");
    }
    if s.get("/impact").is_some() {
        o.push_str("<h2>Impact</h2>\n<table>\n");
        object_rows(&mut o, s, "/impact", "");
        o.push_str("</table>\n");
    }
    if let Some(Value::Array(sw)) = s.get("/supervisor_switches") {
        o.push_str("<h2>Supervisor switches</h2>\n<table>\n<tr><th>t [s]</th><th>from</th><th>to</th></tr>\n");
        for w in sw {
            let _ = writeln!(
                o,
                "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&val(w.get("t"))),
                esc(&val(w.get("from"))),
                esc(&val(w.get("to")))
            );
        }
        o.push_str("</table>\n");
    }

    let warnings = s.warnings();
    o.push_str("<h2>Warnings</h2>\n");
    if warnings.is_empty() && notes.is_empty() {
        o.push_str("<p>None.</p>\n");
    } else {
        o.push_str("<ul>\n");
        for w in warnings.iter().chain(notes) {
            let _ = writeln!(o, "<li class=\"warn\">{}</li>", esc(w));
        }
        o.push_str("</ul>\n");
    }

    o.push_str("<h2>Plots</h2>\n<p>Units: time [s], position [m], density [veh/km], flow [veh/h], speed [m/s], spacing [m], queue [veh]. Vertical lines: traffic mode change (\u{3b1}), supervisor switch (\u{3c3}), attack effective time, and (residual plot) the earliest time the outlet sensor could see the attack, effective + L/v*.</p>\n");
    figures(&mut o, plots, skipped);

    o.push_str(
        "<h2>Deviations from the paper</h2>\n<p class=\"note\">This run is a reproduction, not the paper's own code. \
Departures that apply to the runs shown here: free-flow speeds v<sub>f</sub> = 24/28/32 m/s instead of Table II's 25/30/35, \
so that Table II's (\u{3c1}*, v*) are exact equilibria (the <code>equilibrium_gap</code> column above is V(\u{3c1}*) \u{2212} v*); \
the ramp law U = \u{2212}k (y \u{2212} q*) with the stabilizing sign; ramp gains capped below the critical gain k<sub>crit</sub> \
where Table II's gain is unstable; Lyapunov conditions with e<sup>\u{b1}L</sup> evaluated in nondimensional x/L. \
Each departure, its reason and the evidence are listed in <code>docs/DEVIATIONS.md</code> of the rampguard repository.</p>\n",
    );
    o.push_str("</body>\n</html>\n");
    o
}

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
