//! Renders synthetic run directories and checks the files that come out.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rampguard_report::{PlotFormat, ReportError, render_run};

const L: f64 = 1000.0;
const T_END: usize = 400;
const T_MODE: f64 = 150.0; // alpha 2 -> 1 (rain)
const T_EFF: f64 = 150.0; // DoS effective: sigma_applied stays 2
const T_SWITCH: f64 = 185.0; // supervisor commands 1
const J: f64 = 0.04;

/// A fresh, unique directory under the system temp dir.
fn fresh_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let d = std::env::temp_dir().join(format!(
        "rampguard-report-{tag}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn summary(detection: bool) -> String {
    let det = if detection {
        format!(
            r#","detection": {{"rule": "persistence(3)", "threshold": {J}, "first_alarm_s": 322.0, "delay_s": 172.0, "alarms_before_effective": 0, "detected": true}}"#
        )
    } else {
        String::new()
    };
    format!(
        r#"{{
  "scenario": "dos-synthetic",
  "seed": 42,
  "numerics": {{"dx": 20.0, "dt": 0.5, "order": 2, "cfl": 0.8}},
  "modes": [
    {{"id": 1, "v_f": 24.0, "rho_star": 0.12, "v_star": 6.0, "q_star": 0.72, "p_star": 18.0, "h": 0.33, "l": 0.5, "c": 0.66, "lambda1": 6.0, "lambda2": -12.0, "equilibrium_gap": 0.0, "k": 1.8, "k_crit": 3.88}},
    {{"id": 2, "v_f": 28.0, "rho_star": 0.12, "v_star": 7.0, "q_star": 0.84, "p_star": 21.0, "h": 0.33, "l": 0.5, "c": 0.66, "lambda1": 7.0, "lambda2": -14.0, "equilibrium_gap": 0.0, "k": 1.64, "k_crit": 2.66}}
  ],
  "conservation": {{"vehicles_start": 120.0, "vehicles_end": 131.5, "inflow": 340.2, "outflow": 328.7, "queue_start": 0.0, "queue_end": 0.0, "source": 0.0, "relative_error": 3.1e-15}},
  "attack": {{"kind": "DenialOfSwitching", "onset_s": 140.0, "effective_s": {T_EFF}}}{det},
  "impact": {{"peak_density_veh_per_km": 171.2, "min_spacing_m": 5.8}},
  "supervisor_switches": [{{"t": {T_SWITCH}, "from": 2, "to": 1}}],
  "warnings": ["synthetic data: <not> from a simulation & only for tests"]
}}"#
    )
}

fn timeseries(detection: bool) -> String {
    let mut s =
        String::from("t,alpha,sigma,sigma_applied,q_s,u_nominal,u_applied,q_in,y,y_meas,queue");
    if detection {
        s.push_str(",r,r_stat,zeta_1,zeta_2,best_detector,alarm");
    }
    s.push('\n');
    let t_vis = T_EFF + L / 6.0;
    for i in 0..=T_END {
        let t = i as f64;
        let alpha = if t < T_MODE { 2 } else { 1 };
        let sigma = if t < T_SWITCH { 2 } else { 1 };
        let sigma_applied = if t < T_EFF { sigma } else { 2 };
        let q_s = 0.6;
        let u_nom = if sigma == 2 { 0.24 } else { 0.12 } + 0.01 * (t / 30.0).sin();
        let u_app = if sigma_applied == 2 { 0.24 } else { 0.12 } + 0.01 * (t / 30.0).sin();
        let q_in = q_s + u_app;
        let y = 0.84 + 0.05 * ((t - T_MODE) / 40.0).tanh().max(0.0);
        let noise = 0.01 * ((t * 12.9898).sin() * 43758.5453).fract();
        let queue = 3.0 + 2.0 * (t / 50.0).sin().abs();
        write!(
            s,
            "{t},{alpha},{sigma},{sigma_applied},{q_s},{u_nom},{u_app},{q_in},{y},{},{queue}",
            y + noise
        )
        .unwrap();
        if detection {
            let z1 = 0.005 * (t / 7.0).sin() + if t > t_vis { 0.002 * (t - t_vis) } else { 0.0 };
            let z2 =
                0.08 + 0.01 * (t / 11.0).cos() + if t > t_vis { 0.001 * (t - t_vis) } else { 0.0 };
            let r = z1.abs().min(z2.abs());
            let r_stat = if t > t_vis { r * 1.1 } else { r * 0.9 };
            let best = if z1.abs() <= z2.abs() { 1 } else { 2 };
            let alarm = i32::from(r_stat > J);
            write!(s, ",{r},{r_stat},{z1},{z2},{best},{alarm}").unwrap();
        }
        s.push('\n');
    }
    s
}

fn fields() -> String {
    let mut s = String::from("t,x,rho,q,v\n");
    for it in 0..=(T_END / 2) {
        let t = 2.0 * it as f64;
        for ix in 0..=50 {
            let x = 20.0 * ix as f64;
            // A congestion wave entering at x = 0 after the attack, travelling downstream.
            let front = (t - T_EFF) * 6.0;
            let bump = if t > T_EFF && x < front {
                0.04 * (-(x / 400.0)).exp()
            } else {
                0.0
            };
            let rho = 0.12 + bump + 0.003 * (x / 130.0 + t / 45.0).sin();
            let v = 28.0 * (1.0 - rho / 0.16) + 0.5;
            write!(s, "{t},{x},{rho},{},{v}\n", rho * v).unwrap();
        }
    }
    s
}

fn write_run(dir: &Path, detection: bool, with_fields: bool) {
    std::fs::write(dir.join("summary.json"), summary(detection)).unwrap();
    std::fs::write(dir.join("timeseries.csv"), timeseries(detection)).unwrap();
    if with_fields {
        std::fs::write(dir.join("fields.csv"), fields()).unwrap();
    }
}

fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    const MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    if bytes.len() < 24 || bytes[..8] != MAGIC || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let w = u32::from_be_bytes(bytes[16..20].try_into().ok()?);
    let h = u32::from_be_bytes(bytes[20..24].try_into().ok()?);
    Some((w, h))
}

fn img_srcs(html: &str) -> Vec<String> {
    html.match_indices("<img src=\"")
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            rest[..rest.find('"').unwrap()].to_string()
        })
        .collect()
}

/// Every `<polyline ... points="...">` with its stroke colour and parsed points.
fn polylines(svg: &str) -> Vec<(String, Vec<(f64, f64)>)> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let i = tag.find(&key)? + key.len();
        Some(tag[i..i + tag[i..].find('"')?].to_string())
    };
    svg.match_indices("<polyline")
        .filter_map(|(i, _)| {
            let tag = &svg[i..i + svg[i..].find("/>")?];
            let stroke = attr(tag, "stroke")?;
            let pts = attr(tag, "points")?
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            Some((stroke, pts))
        })
        .collect()
}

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
