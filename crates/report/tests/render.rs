//! Renders synthetic run directories and checks the files that come out.

mod common;

use common::*;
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
        "DenialOfSwitching",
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
    std::fs::write(dir.join("summary.json"), "{\"seed\": 1}").unwrap();
    let err = render_run(&dir).unwrap_err().to_string();
    assert!(
        err.contains("summary.json") && err.contains("scenario"),
        "{err}"
    );
    std::fs::write(dir.join("summary.json"), "{not json").unwrap();
    assert!(
        render_run(&dir)
            .unwrap_err()
            .to_string()
            .contains("summary.json")
    );
}

#[test]
fn old_minimal_summary_renders() {
    let dir = fresh_dir("minimal");
    write_run(&dir, false, true);
    std::fs::write(
        dir.join("summary.json"),
        r#"{"scenario": "old", "attack": {"kind": "none", "effective_s": null}}"#,
    )
    .unwrap();
    let rep = render_run(&dir).unwrap();
    assert!(rep.plot("control").is_some());
}

#[test]
fn sensor_visible_time_uses_mode_at_effective_time() {
    let s = rampguard_report::data::Summary {
        scenario: "x".into(),
        raw: serde_json::from_str(&summary(true)).unwrap(),
    };
    let t: Vec<f64> = (0..=T_END).map(|i| i as f64).collect();
    let alpha: Vec<f64> = t
        .iter()
        .map(|&t| if t < T_MODE { 2.0 } else { 1.0 })
        .collect();
    let tv = rampguard_report::sensor_visible_time(&s, &t, Some(&alpha)).unwrap();
    assert!((tv - (T_EFF + L / 6.0)).abs() < 1e-9, "{tv}");
}
