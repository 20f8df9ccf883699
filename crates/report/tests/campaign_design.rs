//! Renders synthetic campaign and design directories and checks the files that come out.

mod common;

use common::*;
use rampguard_report::{ReportError, render_campaign, render_design, render_dir};

#[test]
fn campaign_writes_roc_histograms_and_rates() {
    let dir = fresh_dir("camp");
    write_campaign(&dir, true, true);
    let rep = render_campaign(&dir).expect("render campaign");
    let names: Vec<&str> = rep.plots.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["roc", "delay_histogram", "rates"]);
    for p in &rep.plots {
        assert_eq!(p.rel, format!("plots/{}.svg", p.name));
        assert_svg(&p.path, p.size.0);
    }
    // The no-attack group has no delays: its histogram panel is skipped and listed.
    assert!(
        rep.skipped
            .iter()
            .any(|(n, why)| n.contains("no-attack") && why.contains("no case")),
        "{:?}",
        rep.skipped
    );
    let hist = rep.plot("delay_histogram").unwrap();
    let panels: Vec<&str> = hist.panels.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(panels, ["delay_dos-rain", "delay_fdi-ramp"]);
    // Each histogram's x range covers its delays and its bound L/v*.
    let svg = std::fs::read_to_string(&hist.path).unwrap();
    for (pi, (name, _, _, centre, tt)) in GROUPS.iter().take(2).enumerate() {
        let p = &hist.panels[pi];
        let tt = tt.unwrap();
        assert!(p.x_range.0 <= tt && tt <= p.x_range.1, "{name}");
        // cases.csv delays span centre - 25 .. centre + 55.
        assert!(p.x_range.0 <= centre - 25.0 && centre + 54.0 <= p.x_range.1);
        assert!(
            svg.contains(&format!("L/v* = {tt:.1} s")),
            "bound of {name} in the legend"
        );
    }
    let roc = rep.plot("roc").unwrap();
    let rsvg = std::fs::read_to_string(&roc.path).unwrap();
    assert!(rsvg.contains("AUC = 0.800"), "AUC in the legend");
    assert!(rsvg.contains("causal ROC (AUC = 0.714)"));
    let rates = rep.plot("rates").unwrap();
    let rsvg = std::fs::read_to_string(&rates.path).unwrap();
    for (g, ..) in GROUPS {
        assert!(rsvg.contains(g), "group {g} labelled on the rates axis");
    }
    assert_eq!(rates.panels[0].name, "per_run_far");

    let srcs = assert_img_refs_exist(&rep.html);
    assert_eq!(srcs.len(), rep.plots.len());
    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert!(!html.contains("<script") && !html.contains("http"));
    for needle in [
        "synthetic-campaign",
        "dos-rain",
        "0.9 [0.78, 0.98]",
        "cases per second",
        "<td>8.8</td>",
        "<td>0.8</td>",
    ] {
        assert!(html.contains(needle), "page lacks {needle}");
    }
}

#[test]
fn campaign_without_roc_renders_without_the_roc_plot() {
    let dir = fresh_dir("camp-noroc");
    write_campaign(&dir, false, true);
    let rep = render_campaign(&dir).unwrap();
    assert!(rep.plot("roc").is_none());
    assert!(!dir.join("plots/roc.svg").exists());
    assert!(rep.skipped.iter().any(|(n, _)| n == "roc"));
    assert!(rep.plot("rates").is_some());
    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert!(!html.contains("roc.svg"));
    assert_img_refs_exist(&rep.html);
}

#[test]
fn campaign_without_cases_csv_or_groups_still_renders() {
    let dir = fresh_dir("camp-min");
    write_campaign(&dir, true, false);
    let rep = render_campaign(&dir).unwrap();
    assert!(rep.plot("delay_histogram").is_none());
    assert!(rep.plot("roc").is_some());
    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert!(html.contains("cases.csv not found"));
    // The emptiest valid campaign: an empty object.
    std::fs::write(dir.join("campaign.json"), "{}").unwrap();
    let rep = render_campaign(&dir).unwrap();
    assert!(rep.plots.is_empty());
    assert!(rep.html.is_file());
    assert_img_refs_exist(&rep.html);
}

#[test]
fn campaign_bad_input_errors_name_the_file_and_field() {
    let dir = fresh_dir("camp-bad");
    std::fs::write(dir.join("campaign.json"), "{\"groups\": [").unwrap();
    let err = render_campaign(&dir).unwrap_err();
    assert!(matches!(err, ReportError::Json { .. }), "{err:?}");
    assert!(err.to_string().contains("campaign.json"), "{err}");

    let bad = campaign_json(true).replacen("\"lo\": ", "\"lo\": \"low\", \"x\": ", 1);
    std::fs::write(dir.join("campaign.json"), bad).unwrap();
    let err = render_campaign(&dir).unwrap_err().to_string();
    assert!(
        err.contains("campaign.json") && err.contains("groups[0].detection_rate.lo"),
        "{err}"
    );

    std::fs::write(dir.join("campaign.json"), r#"{"roc": {"fpr": 1}}"#).unwrap();
    let err = render_campaign(&dir).unwrap_err().to_string();
    assert!(err.contains("`roc`") && err.contains("array"), "{err}");

    std::fs::write(dir.join("campaign.json"), "[1, 2]").unwrap();
    assert!(
        render_campaign(&dir)
            .unwrap_err()
            .to_string()
            .contains("campaign.json")
    );

    write_campaign(&dir, true, false);
    std::fs::write(dir.join("cases.csv"), "group,delay_s\ndos-rain,soon\n").unwrap();
    let err = render_campaign(&dir).unwrap_err().to_string();
    assert!(
        err.contains("cases.csv") && err.contains("delay_s"),
        "{err}"
    );

    std::fs::remove_file(dir.join("campaign.json")).unwrap();
    let err = render_campaign(&dir).unwrap_err();
    assert!(matches!(err, ReportError::Read { .. }));
    assert!(err.to_string().contains("campaign.json"));
}

#[test]
fn design_with_root_locus_draws_curves_and_k_crit() {
    let dir = fresh_dir("design");
    std::fs::write(dir.join("design.json"), design_json(&[1, 2, 3])).unwrap();
    let rep = render_design(&dir).expect("render design");
    let names: Vec<&str> = rep.plots.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["root_locus"]);
    let p = &rep.plots[0];
    let svg = assert_svg(&p.path, p.size.0);
    assert_eq!(p.panels.len(), 3);
    // One shared gain axis from 0 that covers every locus and k_crit.
    for panel in &p.panels {
        assert!(
            panel.x_range.0 <= 0.0 && panel.x_range.1 >= 5.0,
            "{:?}",
            panel.x_range
        );
    }
    // The nominal k_crit line sits at k_crit: vertical, red, across the panel.
    let panel = &p.panels[0];
    let lines: Vec<_> = polylines(&svg)
        .into_iter()
        .filter(|(stroke, pts)| {
            stroke.eq_ignore_ascii_case("#D50000")
                && pts.len() >= 2
                && (pts[0].0 - pts[pts.len() - 1].0).abs() < 0.5
                && (pts[0].1 as i32) >= panel.pixel_y.0 - 2
                && (pts[pts.len() - 1].1 as i32) <= panel.pixel_y.1 + 2
        })
        .collect();
    assert!(!lines.is_empty(), "k_crit line in panel 1");
    let k_back = panel.x_at_pixel(lines[0].1[0].0);
    let px = (panel.x_range.1 - panel.x_range.0) / (panel.pixel_x.1 - panel.pixel_x.0) as f64;
    assert!(
        (k_back - MODES[0].3).abs() <= 2.0 * px,
        "k_crit drawn at {k_back}"
    );
    assert!(svg.contains("k_crit (nominal v_f) = 3.88"));
    assert!(!svg.contains("curve not in design.json"));

    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert_img_refs_exist(&rep.html);
    for needle in [
        "Theorem 1 verdicts",
        "\u{3b1} = 3, j = 2",
        "class=\"holds\"",
        "synthetic &lt;reason&gt; for robustness &amp; pair",
        "robustness_gain",
        "38.4",
        "rainy",
    ] {
        assert!(html.contains(needle), "page lacks {needle}");
    }
    // Verdict table: 3 conditions x 9 pairs.
    let vt = &html[html.find("Theorem 1 verdicts").unwrap()..html.find("<details>").unwrap()];
    assert_eq!(
        vt.matches("<tr><th>").count(),
        4,
        "header and three condition rows"
    );
    assert_eq!(vt.matches("<th>\u{3b1} = ").count(), 9, "nine pairs");
}

#[test]
fn design_without_root_locus_plots_points_and_says_so() {
    let dir = fresh_dir("design-nolocus");
    std::fs::write(dir.join("design.json"), design_json(&[])).unwrap();
    let rep = render_design(&dir).unwrap();
    let p = rep
        .plot("root_locus")
        .expect("points and k_crit lines still drawn");
    let svg = assert_svg(&p.path, p.size.0);
    assert_eq!(svg.matches("curve not in design.json").count(), 3);
    assert!(
        svg.contains("examined gain k = 1.8: Re s* = -3.6 10"),
        "point label in axis units"
    );
    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert!(html.contains("no <code>root_locus</code>"));
    // render_dir picks the design renderer.
    let rep2 = render_dir(&dir).unwrap();
    assert_eq!(rep2.plots.len(), 1);
}

#[test]
fn design_bad_input_errors_name_the_file_and_field() {
    let dir = fresh_dir("design-bad");
    std::fs::write(dir.join("design.json"), "not json").unwrap();
    let err = render_design(&dir).unwrap_err().to_string();
    assert!(err.contains("design.json"), "{err}");
    let bad = design_json(&[1]).replacen("\"k\": 1.8", "\"k\": \"high\"", 1);
    std::fs::write(dir.join("design.json"), bad).unwrap();
    let err = render_design(&dir).unwrap_err().to_string();
    assert!(
        err.contains("design.json") && err.contains("modes[0].k"),
        "{err}"
    );
    // An empty design renders a page without plots.
    std::fs::write(dir.join("design.json"), "{}").unwrap();
    let rep = render_design(&dir).unwrap();
    assert!(rep.plots.is_empty());
    assert!(rep.skipped.iter().any(|(n, _)| n == "root_locus"));
}
