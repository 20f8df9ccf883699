//! Renders synthetic run directories and checks the files that come out.

mod common;

use common::*;
use rampguard_report::plots::MarkerKind;
use rampguard_report::{PlotFormat, ReportError, render_run};

#[test]
fn full_run_writes_every_plot_as_a_valid_file() {
    let dir = fresh_dir("full");
    write_run(&dir, true, true);
    let rep = render_run(&dir).expect("render");
    let names: Vec<&str> = rep.plots.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "heatmap_rho",
            "heatmap_q",
            "heatmap_v",
            "control",
            "residual",
            "outlet"
        ]
    );
    assert!(rep.skipped.is_empty(), "{:?}", rep.skipped);
    for p in &rep.plots {
        let bytes = std::fs::read(&p.path).unwrap_or_else(|e| panic!("{}: {e}", p.path.display()));
        match p.format {
            PlotFormat::Png => {
                assert_eq!(p.path.extension().unwrap(), "png");
                assert_eq!(png_size(&bytes), Some(p.size), "{}", p.name);
            }
            PlotFormat::Svg => {
                assert_eq!(p.path.extension().unwrap(), "svg");
                let s = String::from_utf8(bytes).unwrap();
                let head = s.trim_start();
                assert!(
                    head.starts_with("<svg") || head.starts_with("<?xml"),
                    "{}",
                    p.name
                );
                assert!(s.contains("</svg>"), "{}", p.name);
                assert!(s.contains(&format!("width=\"{}\"", p.size.0)), "{}", p.name);
            }
        }
    }
    assert_eq!(rep.files().len(), 7);
    assert!(rep.files().iter().all(|f| f.exists()));
}

#[test]
fn html_references_exist_and_page_is_self_contained() {
    let dir = fresh_dir("html");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let html = std::fs::read_to_string(&rep.html).unwrap();
    let srcs = img_srcs(&html);
    assert_eq!(srcs.len(), rep.plots.len());
    for s in &srcs {
        assert!(s.starts_with("plots/"), "{s}");
        assert!(rep.html.parent().unwrap().join(s).is_file(), "missing {s}");
    }
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "external resource"
    );
    assert!(!html.contains("<link") && !html.contains("<script"));
    // Summary table content and escaping of the warning.
    for needle in [
        "dos-synthetic",
        "<td>42</td>",
        "3.100e-15",
        "<td>dos</td>",
        "persistence(3)",
        "docs/DEVIATIONS.md",
    ] {
        assert!(html.contains(needle), "page lacks {needle}");
    }
    assert!(html.contains("&lt;not&gt; from a simulation &amp; only"));
}

#[test]
fn residual_threshold_line_is_drawn_at_j() {
    let dir = fresh_dir("thr");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let plot = rep.plot("residual").unwrap();
    let panel = plot.panels.iter().find(|p| p.name == "residual").unwrap();
    assert!(panel.y_range.0 <= J && J <= panel.y_range.1);
    let svg = std::fs::read_to_string(&plot.path).unwrap();
    let lines: Vec<_> = polylines(&svg)
        .into_iter()
        .filter(|(stroke, pts)| stroke.eq_ignore_ascii_case("#D50000") && pts.len() == 2)
        // The line across the plot area (the legend's short sample has the same colour).
        .filter(|(_, pts)| {
            (pts[0].0 - panel.pixel_x.0 as f64).abs() <= 1.5
                && (pts[1].0 - panel.pixel_x.1 as f64).abs() <= 1.5
        })
        .collect();
    assert_eq!(
        lines.len(),
        1,
        "exactly one threshold line across the residual panel"
    );
    let pts = &lines[0].1;
    assert!((pts[0].1 - pts[1].1).abs() < 0.5, "horizontal");
    // It maps back to J within about one pixel.
    let j_back = panel.y_at_pixel(pts[0].1);
    let px = (panel.y_range.1 - panel.y_range.0) / (panel.pixel_y.1 - panel.pixel_y.0) as f64;
    assert!(
        (j_back - J).abs() <= 1.5 * px,
        "J drawn at {j_back}, expected {J} (1 px = {px})"
    );
    // The time axis is the run's.
    assert_eq!(panel.x_range, (0.0, T_END as f64));
}

#[test]
fn heatmap_colour_range_matches_the_field() {
    let dir = fresh_dir("heat");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let rho = rep.plot("heatmap_rho").unwrap();
    let bar = rho.panels.iter().find(|p| p.name == "colorbar").unwrap();
    let heat = rho.panels.iter().find(|p| p.name == "heatmap").unwrap();
    // Density drawn in veh/km: 0.12 +- 0.003 veh/m plus a bump of up to 0.04.
    assert!((bar.y_range.0 - 117.0).abs() < 0.5, "{:?}", bar.y_range);
    assert!(
        bar.y_range.1 > 155.0 && bar.y_range.1 < 163.5,
        "{:?}",
        bar.y_range
    );
    assert_eq!(heat.x_range, (0.0, T_END as f64));
    assert_eq!(heat.y_range, (0.0, L));
}

#[test]
fn run_without_detection_renders_without_residual() {
    let dir = fresh_dir("nodet");
    write_run(&dir, false, true);
    let rep = render_run(&dir).expect("render without detection columns");
    assert!(rep.plot("residual").is_none());
    assert!(rep.skipped.iter().any(|(n, _)| n == "residual"));
    assert!(!dir.join("plots/residual.svg").exists());
    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert!(!html.contains("residual.svg"));
    assert!(html.contains("not run"));
    for s in img_srcs(&html) {
        assert!(dir.join(&s).is_file(), "{s}");
    }
}

#[test]
fn run_without_fields_skips_heatmaps() {
    let dir = fresh_dir("nofields");
    write_run(&dir, true, false);
    let rep = render_run(&dir).unwrap();
    assert!(rep.plot("heatmap_rho").is_none());
    assert!(rep.plot("outlet").is_some());
    assert!(rep.plot("residual").is_some());
}

#[test]
fn missing_timeseries_is_an_error_naming_the_file() {
    let dir = fresh_dir("nots");
    write_run(&dir, true, true);
    std::fs::remove_file(dir.join("timeseries.csv")).unwrap();
    let err = render_run(&dir).unwrap_err();
    assert!(matches!(err, ReportError::Read { .. }), "{err:?}");
    assert!(err.to_string().contains("timeseries.csv"), "{err}");
}

#[test]
fn bad_csv_cell_is_an_error_naming_file_and_column() {
    let dir = fresh_dir("badcsv");
    write_run(&dir, true, true);
    let ts = timeseries(true).replacen("0.6,", "zero-point-six,", 1);
    std::fs::write(dir.join("timeseries.csv"), ts).unwrap();
    let err = render_run(&dir).unwrap_err().to_string();
    assert!(
        err.contains("timeseries.csv") && err.contains("q_s"),
        "{err}"
    );
}

#[test]
fn fields_without_x_column_is_an_error_naming_the_column() {
    let dir = fresh_dir("nox");
    write_run(&dir, true, false);
    std::fs::write(dir.join("fields.csv"), "t,pos,rho,q,v\n0,0,0.1,0.7,7\n").unwrap();
    let err = render_run(&dir).unwrap_err();
    assert!(
        matches!(&err, ReportError::MissingColumn { column, .. } if column == "x"),
        "{err:?}"
    );
    assert!(err.to_string().contains("fields.csv"));
}

#[test]
fn summary_without_scenario_or_invalid_json_is_an_error() {
    let dir = fresh_dir("badjson");
    write_run(&dir, true, true);
    let mut v: serde_json::Value = serde_json::from_str(&summary(true)).unwrap();
    v.as_object_mut().unwrap().remove("scenario");
    std::fs::write(dir.join("summary.json"), v.to_string()).unwrap();
    let err = render_run(&dir).unwrap_err();
    assert!(matches!(err, ReportError::Field { .. }), "{err:?}");
    let err = err.to_string();
    assert!(
        err.contains("summary.json") && err.contains("missing field `scenario`"),
        "{err}"
    );
    std::fs::write(dir.join("summary.json"), "{not json").unwrap();
    let err = render_run(&dir).unwrap_err();
    assert!(matches!(err, ReportError::Json { .. }), "{err:?}");
    assert!(err.to_string().contains("summary.json"), "{err}");
}

#[test]
fn mistyped_summary_is_an_error_naming_the_file_and_the_field() {
    let dir = fresh_dir("mistyped");
    write_run(&dir, true, true);
    let text = summary(true);
    assert!(text.contains("\"seed\": 42,"));
    std::fs::write(
        dir.join("summary.json"),
        text.replacen("\"seed\": 42,", "\"seed\": \"x\",", 1),
    )
    .unwrap();
    let err = render_run(&dir).unwrap_err();
    match &err {
        ReportError::Field {
            path,
            field,
            reason,
        } => {
            assert!(path.ends_with("summary.json"), "{path:?}");
            assert_eq!(field, "seed");
            assert!(
                reason.contains("expected u64") && reason.contains("line 3"),
                "{reason}"
            );
        }
        other => panic!("expected a field error, got {other:?}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("summary.json") && msg.contains("`seed`"),
        "{msg}"
    );

    // A nested field is named by its path.
    let bad = text.replacen("\"threshold\": 0.04", "\"threshold\": \"high\"", 1);
    std::fs::write(dir.join("summary.json"), bad).unwrap();
    let err = render_run(&dir).unwrap_err();
    assert!(
        matches!(&err, ReportError::Field { field, .. } if field == "detection.threshold"),
        "{err:?}"
    );
}

#[test]
fn summary_without_the_newer_optional_fields_renders() {
    // A summary.json written before sensors, units, version and the causal detection fields
    // (all `#[serde(default)]` in the contract) still renders, with dashes for the missing.
    let dir = fresh_dir("older");
    write_run(&dir, true, true);
    let mut v: serde_json::Value = serde_json::from_str(&summary(true)).unwrap();
    let o = v.as_object_mut().unwrap();
    for k in ["sensors", "units", "version"] {
        assert!(o.remove(k).is_some(), "{k}");
    }
    let d = o["detection"].as_object_mut().unwrap();
    for k in [
        "detector",
        "causal_bound",
        "nominal_transport_s",
        "causal_delay_s",
        "alarms_before_bound",
        "hypothesis",
    ] {
        assert!(d.remove(k).is_some(), "{k}");
    }
    std::fs::write(dir.join("summary.json"), v.to_string()).unwrap();
    let rep = render_run(&dir).unwrap();
    assert!(rep.plot("residual").is_some());
    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert!(
        html.contains("<tr><th>hypothesis at the first causal alarm</th><td>\u{2014}</td></tr>")
    );
    assert!(html.contains("origin not recorded"));
    assert!(!html.contains("numerics.dx [m]"), "no units map, no units");
}

#[test]
fn run_page_headlines_the_causal_truth_and_labels_the_paper_figures() {
    let dir = fresh_dir("causal");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let html = std::fs::read_to_string(&rep.html).unwrap();
    let at = |needle: &str| {
        html.find(needle)
            .unwrap_or_else(|| panic!("page lacks {needle}"))
    };
    // The causal figures, with their units, come first.
    let causal = at("<tr><th>first causal alarm [s]</th><td>322</td></tr>");
    at(
        "<tr><th>causal delay (first causal alarm \u{2212} effective time) [s]</th><td>172</td></tr>",
    );
    let fa =
        at("<tr><th>alarms before the causal bound</th><td class=\"false-alarm\">1 (false alarms");
    at("<tr><th>hypothesis at the first causal alarm</th><td>mode 2</td></tr>");
    at("<tr><th>causal bound (earliest visible at a sensor) [s]</th><td>290</td></tr>");
    at("measured: the first time a sensor");
    at(
        "<tr><th>nominal transport x_s/v* (a reference, not a bound) [s]</th><td>166.6667</td></tr>",
    );
    at(
        "First causal alarm at 322 s, 172 s after the attack took effect; 1 false alarm before the causal bound; hypothesis at that alarm: mode 2.",
    );
    // The paper's figures follow, labelled as its reading.
    let paper =
        at("paper's reading: first alarm at or after the effective time, whatever could be seen");
    let first = at(
        "<tr><th>first alarm (paper) [s]</th><td class=\"false-alarm\">200 (before the causal bound 290: not caused by the attack)</td></tr>",
    );
    at("<tr><th>detection delay (paper) [s]</th><td>50</td></tr>");
    at("<tr><th>alarms before effective (paper)</th><td>0</td></tr>");
    assert!(
        causal < fa && fa < paper && paper < first,
        "causal first, then the paper's"
    );
    assert!(first < at("<h2>Run</h2>"), "detection is the headline");
}

#[test]
fn run_page_tables_show_the_units_of_the_units_map() {
    let dir = fresh_dir("units");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let html = std::fs::read_to_string(&rep.html).unwrap();
    for needle in [
        "<tr><th>numerics.dx [m]</th><td>20</td></tr>",
        "<tr><th>numerics.cfl [-]</th><td>0.8</td></tr>",
        "<tr><th>inflow [veh]</th><td>340.2</td></tr>",
        "<tr><th>threshold J [veh/s]</th><td>0.04</td></tr>",
        "<th>v_star [m/s]</th>",
        "<th>rho_star [veh/m]</th>",
        "<th>t [s]</th>",
        "<th>position [m]</th>",
        "<tr><th>vehicles_start</th>",
    ] {
        assert!(html.contains(needle), "page lacks {needle}");
    }
}

#[test]
fn residual_plot_draws_the_recorded_causal_bound() {
    let dir = fresh_dir("bound");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let plot = rep.plot("residual").unwrap();
    let panel = plot.panels.iter().find(|p| p.name == "residual").unwrap();
    let svg = std::fs::read_to_string(&plot.path).unwrap();
    assert!(svg.contains(MarkerKind::CausalBound.label()), "legend");
    assert!(svg.contains(MarkerKind::NominalTransport.label()), "legend");
    assert!(svg.contains("causal bound measured against the nominal twin"));
    // Dashed vertical lines (drawn as segments) across the residual panel, in each marker's
    // colour: the recorded bound at T_BOUND (not effective + L/v*) and the transport reference
    // at effective + x_s/v*.
    let px = (panel.x_range.1 - panel.x_range.0) / (panel.pixel_x.1 - panel.pixel_x.0) as f64;
    let (top, bottom) = (panel.pixel_y.0 as f64, panel.pixel_y.1 as f64);
    let lines = polylines(&svg);
    for (colour, t) in [("#823CD2", T_BOUND)] {
        let mut length = 0.0;
        for (_, pts) in lines.iter().filter(|(stroke, pts)| {
            stroke.eq_ignore_ascii_case(colour)
                && pts.len() >= 2
                && pts.iter().all(|q| (q.0 - pts[0].0).abs() < 0.5)
                && pts.iter().all(|q| q.1 >= top - 2.0 && q.1 <= bottom + 2.0)
        }) {
            let x = panel.x_at_pixel(pts[0].0);
            assert!(
                (x - t).abs() <= 1.5 * px,
                "{colour} line at {x}, expected {t}"
            );
            length += (pts[pts.len() - 1].1 - pts[0].1).abs();
        }
        assert!(
            length > 0.4 * (bottom - top),
            "{colour}: dashes at {t} cover {length} of {} px",
            bottom - top
        );
    }
    // The transport reference is a downward triangle hanging from the top edge at effective +
    // x_s/v* (never a full-height line, which would hide a bound at the same time), in every
    // panel of the plot.
    let ticks: Vec<(f64, f64)> = polygons(&svg)
        .into_iter()
        .filter(|(fill, pts)| fill.eq_ignore_ascii_case("#969696") && pts.len() == 3)
        .map(|(_, pts)| (pts[2].0, pts[0].1))
        .filter(|&(_, y)| (y - top).abs() <= 1.5)
        .collect();
    assert_eq!(ticks.len(), 1, "one reference tick on the residual panel");
    let x = panel.x_at_pixel(ticks[0].0);
    assert!((x - (T_EFF + T_TRANSPORT)).abs() <= 1.5 * px, "tick at {x}");
    assert!(
        !lines
            .iter()
            .any(|(stroke, pts)| stroke.eq_ignore_ascii_case("#969696")
                && pts.len() >= 2
                && pts.iter().all(|q| (q.0 - ticks[0].0).abs() < 0.5)
                && (pts[pts.len() - 1].1 - pts[0].1).abs() > 20.0),
        "no vertical line at the transport reference"
    );
}

#[test]
fn residual_of_the_backstepping_bank_is_labelled_as_a_flow_on_a_linear_axis() {
    let dir = fresh_dir("bs-label");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let plot = rep.plot("residual").unwrap();
    let svg = std::fs::read_to_string(&plot.path).unwrap();
    assert!(
        svg.contains("residual r = min\u{2c7c} |\u{3b6}\u{2c7c}|"),
        "legend"
    );
    assert!(svg.contains("residual r [veh/s]"), "axis");
    assert!(!svg.contains("GLR") && !svg.contains("log scale"));
    let panel = plot.panels.iter().find(|p| p.name == "residual").unwrap();
    assert!(!panel.y_log, "the synthetic residual stays below 10 J");
    // persistence(3) thresholds its own statistic: both r and r_stat are drawn.
    assert!(svg.contains("decision statistic r_stat (persistence(3) rule)"));
    let comps = plot.panels.iter().find(|p| p.name == "components").unwrap();
    assert!(!comps.y_log);
    assert!(svg.contains("(detector 2)"));
}

#[test]
fn residual_of_the_nonlinear_bank_is_a_glr_statistic_on_a_log_axis_showing_the_threshold_and_the_pre_alarm_statistic()
 {
    let dir = fresh_dir("glr");
    write_nonlinear_run(&dir);
    let rep = render_run(&dir).unwrap();
    let plot = rep.plot("residual").unwrap();
    let svg = std::fs::read_to_string(&plot.path).unwrap();
    // Labelled by its kind: a log-likelihood ratio, not the observers' min |zeta_j| in veh/s.
    assert!(svg.contains("GLR statistic r = max"), "legend");
    assert!(
        svg.contains("GLR statistic r [log-likelihood ratio]"),
        "axis"
    );
    assert!(svg.contains("S(mode 1)") && svg.contains("S(previous)"));
    assert!(
        !svg.contains('\u{3b6}') && !svg.contains("veh/s"),
        "no observer labels"
    );
    assert!(
        !svg.contains("r_stat"),
        "r_stat equals r under the threshold rule"
    );
    let panel = plot.panels.iter().find(|p| p.name == "residual").unwrap();
    assert!(
        panel.y_log,
        "a statistic 70x its threshold goes on a log axis"
    );
    assert!(svg.contains("log scale, values below 0.1 on the floor"));
    let (top, bottom) = (panel.pixel_y.0 as f64, panel.pixel_y.1 as f64);
    let height = bottom - top;
    // The threshold line maps back to J within a pixel.
    let thr: Vec<_> = polylines(&svg)
        .into_iter()
        .filter(|(stroke, pts)| {
            stroke.eq_ignore_ascii_case("#D50000")
                && pts.len() == 2
                && (pts[0].0 - panel.pixel_x.0 as f64).abs() <= 1.5
                && pts[0].1 >= top
                && pts[0].1 <= bottom
        })
        .collect();
    assert_eq!(thr.len(), 1);
    let y_thr = thr[0].1[0].1;
    let decades_per_px = (panel.y_range.1 / panel.y_range.0).log10() / height;
    let j_back = panel.y_at_pixel(y_thr);
    assert!(
        (j_back / J_GLR).log10().abs() <= 1.5 * decades_per_px,
        "J drawn at {j_back}"
    );
    assert!(
        y_thr - top > 0.15 * height && bottom - y_thr > 0.3 * height,
        "J mid-axis"
    );
    // The statistic before the causal bound (at most 1.8) is drawn at its value, well clear of
    // both the floor and the threshold: on a linear axis to 2e4 it would lie on the axis.
    let stat = polylines(&svg)
        .into_iter()
        .filter(|(stroke, _)| stroke.eq_ignore_ascii_case("#006EC8"))
        .flat_map(|(_, pts)| pts)
        .filter(|&(x, y)| {
            let t = panel.x_at_pixel(x);
            t > 60.0 && t < T_BOUND - 5.0 && y >= top && y <= bottom
        })
        .fold(f64::INFINITY, |m, (_, y)| m.min(y));
    let pre_max = (0..T_BOUND as usize - 5)
        .map(|i| common::glr_at(i as f64).0)
        .fold(0.0, f64::max);
    let shown = panel.y_at_pixel(stat);
    assert!(
        (shown / pre_max).log10().abs() <= 2.0 * decades_per_px,
        "pre-alarm peak drawn at {shown}, is {pre_max}"
    );
    assert!(
        bottom - stat > 0.2 * height && stat - y_thr > 0.15 * height,
        "pre-alarm peak {stat} px: floor {bottom}, threshold {y_thr}"
    );
    // The components panel is on its own log axis, with the threshold (any S_a above it is the
    // alarm).
    let comps = plot.panels.iter().find(|p| p.name == "components").unwrap();
    assert!(comps.y_log);
}

#[test]
fn alarms_are_shaded_intervals_that_never_cover_the_curve() {
    let dir = fresh_dir("alarm-bands");
    write_nonlinear_run(&dir);
    let rep = render_run(&dir).unwrap();
    let plot = rep.plot("residual").unwrap();
    let panel = plot.panels.iter().find(|p| p.name == "residual").unwrap();
    let svg = std::fs::read_to_string(&plot.path).unwrap();
    assert!(!svg.contains("<circle"), "no dots on the curve");
    // One light band per alarm interval, across the plot area, where the alarm column is 1.
    let (top, bottom) = (panel.pixel_y.0 as f64, panel.pixel_y.1 as f64);
    let bands: Vec<[f64; 4]> = rects(&svg)
        .into_iter()
        .filter(|(fill, r)| {
            fill.eq_ignore_ascii_case("#FF7800") && (r[1] - top).abs() <= 1.5 && r[3] > 20.0
        })
        .map(|(_, r)| r)
        .collect();
    assert_eq!(bands.len(), 1, "{bands:?}");
    let b = bands[0];
    assert!((b[1] + b[3] - bottom).abs() <= 1.5, "full height");
    let first = (0..=T_END)
        .find(|&i| common::glr_at(i as f64).0 > J_GLR)
        .unwrap() as f64;
    let px = (panel.x_range.1 - panel.x_range.0) / (panel.pixel_x.1 - panel.pixel_x.0) as f64;
    assert!((panel.x_at_pixel(b[0]) - first).abs() <= 1.5 * px);
    assert!((panel.x_at_pixel(b[0] + b[2]) - T_END as f64).abs() <= 1.5 * px);
    assert!(
        svg.find("fill=\"#FF7800\"").unwrap() < svg.find("stroke=\"#006EC8\"").unwrap(),
        "the band is drawn before (under) the statistic"
    );
}

#[test]
fn mode_plot_draws_the_true_mode_widest_and_first_so_it_shows_under_the_others() {
    let dir = fresh_dir("modes");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    let plot = rep.plot("control").unwrap();
    let svg = std::fs::read_to_string(&plot.path).unwrap();
    let modes = plot.panels.iter().find(|p| p.name == "modes").unwrap();
    let (top, bottom) = (modes.pixel_y.0 as f64, modes.pixel_y.1 as f64);
    // (position in the file, stroke width) of each mode line across the panel.
    let line = |colour: &str| {
        let els = elements(&svg, "polyline", &["stroke", "stroke-width", "points"]);
        let (i, a) = els
            .iter()
            .enumerate()
            .find(|(_, a)| {
                a[0].eq_ignore_ascii_case(colour)
                    && a[2].split_whitespace().count() > 100
                    && a[2].split_whitespace().all(|p| {
                        let y: f64 = p.split_once(',').unwrap().1.parse().unwrap();
                        y >= top && y <= bottom
                    })
            })
            .unwrap_or_else(|| panic!("no mode line in {colour}"));
        (i, a[1].parse::<u32>().unwrap())
    };
    let (alpha, sigma_applied, sigma) = (line("#AFAFAF"), line("#F07828"), line("#1E50C8"));
    assert!(
        alpha.0 < sigma_applied.0 && sigma_applied.0 < sigma.0,
        "drawing order"
    );
    assert!(
        alpha.1 >= sigma_applied.1 + 6 && sigma_applied.1 >= sigma.1 + 4,
        "nested widths"
    );
}

#[test]
fn causal_markers_are_the_recorded_bound_and_the_transport_reference() {
    let mut s = common::summary_value(true);
    let m = rampguard_report::run::causal_markers(&s);
    let kinds: Vec<(MarkerKind, f64)> = m.iter().map(|m| (m.kind, m.t)).collect();
    assert_eq!(
        kinds,
        [
            (MarkerKind::CausalBound, T_BOUND),
            (MarkerKind::NominalTransport, T_EFF + T_TRANSPORT)
        ]
    );
    // A transport bound is the reference itself: one marker.
    let d = s.detection.as_mut().unwrap();
    d.causal_bound = "transport".into();
    d.earliest_visible_s = Some(T_EFF + T_TRANSPORT);
    let m = rampguard_report::run::causal_markers(&s);
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].kind, MarkerKind::CausalBound);
    // Without detection there is no bound.
    s.detection = None;
    assert!(rampguard_report::run::causal_markers(&s).is_empty());
}
