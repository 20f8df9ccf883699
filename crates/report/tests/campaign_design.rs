//! Renders synthetic campaign and design directories and checks the files that come out.

mod common;

use common::*;
use rampguard_report::format::{DASH, rate};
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
            svg.contains(&format!("transport bound L/v* = {tt:.1} s")),
            "bound of {name} in the legend"
        );
    }
    let roc = rep.plot("roc").unwrap();
    let rsvg = std::fs::read_to_string(&roc.path).unwrap();
    assert!(rsvg.contains("AUC = 0.800"), "AUC in the legend");
    // The causal operating characteristic is a panel of its own, never called a ROC, with no
    // area.
    assert!(!rsvg.contains("causal ROC"));
    assert_eq!(
        rsvg.matches("AUC").count(),
        2,
        "the ROC's and the window-matched ROC's"
    );
    assert!(rsvg.contains("Causal operating characteristic: early alarms counted as misses"));
    assert!(rsvg.contains("alarmed before the causal bound (counted as missed)"));
    let names: Vec<&str> = roc.panels.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["roc", "causal_oc"]);
    // Every title and caption fits the image (DejaVu Sans averages under 0.6 em per
    // character): the rule is on the page, not in a caption wider than the plot.
    for (i, _) in rsvg.match_indices("<text ") {
        let el = &rsvg[i..];
        let size: f64 = el[el.find("font-size=\"").unwrap() + 11..]
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        let text = &el[el.find('>').unwrap() + 1..el.find("</text>").unwrap()];
        assert!(
            text.chars().count() as f64 * 0.6 * size <= roc.size.0 as f64,
            "{text:?} at {size} px is wider than {} px",
            roc.size.0
        );
    }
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
    let groups = group_stats();
    let paper_rate = rate(&groups[0].detection);
    assert_eq!(paper_rate, "0.9 [0.7695, 0.9604] (36/40)");
    for needle in [
        "synthetic-campaign",
        "dos-rain",
        paper_rate.as_str(),
        "cases per second",
        "<td>8.8</td>",
        "<td>0.8</td>",
    ] {
        assert!(html.contains(needle), "page lacks {needle}");
    }
}

#[test]
fn campaign_with_transport_time_draws_the_bound_marker_at_it() {
    let dir = fresh_dir("camp-bound");
    write_campaign(&dir, true, true);
    let rep = render_campaign(&dir).unwrap();
    let hist = rep.plot("delay_histogram").unwrap();
    let svg = std::fs::read_to_string(&hist.path).unwrap();
    let lines = polylines(&svg);
    for (pi, (name, _, _, _, tt)) in GROUPS.iter().take(2).enumerate() {
        let tt = tt.unwrap();
        let p = &hist.panels[pi];
        let px = (p.x_range.1 - p.x_range.0) / (p.pixel_x.1 - p.pixel_x.0) as f64;
        // A vertical line in the bound colour inside this panel, at x = L/v*.
        let at: Vec<f64> = lines
            .iter()
            .filter(|(stroke, pts)| {
                stroke.eq_ignore_ascii_case("#C8005A")
                    && pts.len() >= 2
                    && (pts[0].0 - pts[pts.len() - 1].0).abs() < 0.5
                    && pts
                        .iter()
                        .all(|q| q.1 >= p.pixel_y.0 as f64 - 2.0 && q.1 <= p.pixel_y.1 as f64 + 2.0)
                    && (pts[0].0 as i32) > p.pixel_x.0
            })
            .map(|(_, pts)| p.x_at_pixel(pts[0].0))
            .collect();
        assert!(
            at.iter().any(|x| (x - tt).abs() <= 1.5 * px),
            "{name}: no bound line at {tt} (lines at {at:?})"
        );
        // The recorded causal bound (median) is drawn too, and named.
        let tb = group_stats()[pi].causal_bound_s.unwrap().p50;
        assert!(svg.contains(&format!(
            "causal bound (earliest visible), median = {tb:.1} s"
        )));
    }
    // Without transport_time_s no bound line is drawn.
    let mut c = campaign_value(true);
    for g in &mut c.groups {
        g.transport_time_s.clear();
    }
    std::fs::write(
        dir.join("campaign.json"),
        serde_json::to_string(&c).unwrap(),
    )
    .unwrap();
    let rep = render_campaign(&dir).unwrap();
    let svg = std::fs::read_to_string(&rep.plot("delay_histogram").unwrap().path).unwrap();
    assert!(!svg.contains("transport bound L/v*"));
    assert!(
        !polylines(&svg)
            .iter()
            .any(|(stroke, _)| stroke.eq_ignore_ascii_case("#C8005A")),
        "no bound line"
    );
}

#[test]
fn campaign_page_shows_the_causal_figures_per_group_and_dashes_for_absent_ones() {
    let dir = fresh_dir("camp-causal");
    write_campaign(&dir, true, true);
    let rep = render_campaign(&dir).unwrap();
    let html = std::fs::read_to_string(&rep.html).unwrap();
    let groups = group_stats();
    let row_of = |name: &str, section: &str| -> String {
        let s = &html[html.find(section).unwrap_or_else(|| panic!("no {section}"))..];
        let s = &s[s.find(&format!("<tr><th>{name}</th>")).unwrap()..];
        s[..s.find("</tr>").unwrap()].to_string()
    };
    let g = &groups[0];
    let causal = row_of("dos-rain", "Causal detection per group");
    for cell in [
        rate(g.causal_detection.as_ref().unwrap()),
        rate(g.isolation.as_ref().unwrap()),
        "176.6667 [151.6667, 206.6667]".to_string(), // causal_bound_s: median [p10, p90]
        "166.7".to_string(),                         // L/v*
    ] {
        assert!(
            causal.contains(&format!("<td class=\"num\">{cell}</td>")),
            "{cell} not in {causal}"
        );
    }
    // The no-attack group has no causal figures: dashes.
    let none = row_of("no-attack", "Causal detection per group");
    assert_eq!(none.matches(&format!(">{DASH}<")).count(), 5, "{none}");
    // The operating point: dos-rain has one, the others a dash in every cell.
    let op = row_of("dos-rain", "Operating point");
    let p = g.operating_point.as_ref().unwrap();
    for cell in [
        rate(&p.detection),
        rate(&p.false_alarm_per_run),
        rate(p.isolation.as_ref().unwrap()),
    ] {
        assert!(op.contains(&cell), "{cell} not in {op}");
    }
    let none = row_of("fdi-ramp", "Operating point");
    assert_eq!(none.matches(&format!(">{DASH}<")).count(), 7, "{none}");
    assert!(html.contains("calibrated on 40 held-out nominal twins"));
    // Causal first, the paper's reading after it, labelled.
    let c = html.find("Causal detection per group").unwrap();
    let paper = html
        .find("paper's reading: first alarm at or after the effective time, whatever could be seen")
        .unwrap();
    assert!(c < paper);
    assert!(row_of("dos-rain", "Paper's reading per group").contains(&rate(&g.detection)));
}

#[test]
fn campaign_page_shows_false_alarms_per_hour_and_detection_by_onset_regime() {
    let dir = fresh_dir("camp-hourly");
    write_campaign(&dir, true, true);
    let rep = render_campaign(&dir).unwrap();
    let html = std::fs::read_to_string(&rep.html).unwrap();
    let row_of = |name: &str, section: &str| -> String {
        let s = &html[html.find(section).unwrap_or_else(|| panic!("no {section}"))..];
        let s = &s[s.find(&format!("<tr><th>{name}</th>")).unwrap()..];
        s[..s.find("</tr>").unwrap()].to_string()
    };
    let fa = row_of("no-attack", "False alarms per hour of armed operation");
    // 3 episodes in 24 h: 0.125 /h, 3 /day; mode 1: 2 in 6 h
    for cell in ["0.125 [", "(3/24 h)", ">3<", "(2/6 h)", "(1/18 h)"] {
        assert!(fa.contains(cell), "{cell} not in {fa}");
    }
    let onset = row_of("dos-rain", "Detection by the regime at the onset");
    assert!(
        onset.contains(">mode=1<") && onset.contains("(7/10)"),
        "{onset}"
    );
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
    // The emptiest valid campaign: no groups, no ROC points.
    let mut c = campaign_value(false);
    c.groups.clear();
    std::fs::write(
        dir.join("campaign.json"),
        serde_json::to_string(&c).unwrap(),
    )
    .unwrap();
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
        err.contains("campaign.json") && err.contains("`groups[0].causal_detection.lo`"),
        "{err}"
    );

    std::fs::write(dir.join("campaign.json"), r#"{"roc": {"fpr": 1}}"#).unwrap();
    let err = render_campaign(&dir).unwrap_err().to_string();
    assert!(err.contains("`roc`") && err.contains("sequence"), "{err}");

    // A required field missing: serde names it.
    let mut v: serde_json::Value = serde_json::from_str(&campaign_json(true)).unwrap();
    v.as_object_mut().unwrap().remove("roc_rule");
    std::fs::write(dir.join("campaign.json"), v.to_string()).unwrap();
    let err = render_campaign(&dir).unwrap_err().to_string();
    assert!(err.contains("missing field `roc_rule`"), "{err}");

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
    write_design(&dir, &[1, 2, 3]);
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
    // An index the design could not measure (NaN, null in the file) is a dash.
    assert!(
        html.contains(&format!("<td class=\"num\">{DASH}</td>")),
        "NaN index as a dash"
    );
    assert!(html.contains("<tr><th>feedback sign</th><td>negative: "));
    assert!(html.contains("<tr><th>observer gains</th><td>derived</td></tr>"));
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
    write_design(&dir, &[]);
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
        err.contains("design.json") && err.contains("`modes[0].k`"),
        "{err}"
    );
    // A design without modes, verdicts or indices renders a page without plots.
    let mut d = design_value(&[]);
    d.modes.clear();
    d.theorem.clear();
    d.indices.clear();
    d.write(&dir).unwrap();
    let rep = render_design(&dir).unwrap();
    assert!(rep.plots.is_empty());
    assert!(rep.skipped.iter().any(|(n, _)| n == "root_locus"));
}
