//! A run directory: `summary.json` (the typed [`Summary`]), `timeseries.csv` and (optionally)
//! `fields.csv` -> space-time heatmaps, the ramp control, the residual with the causal bound,
//! the outlet, and `report.html` ([`render_run`]).

use std::path::Path;

use plotters::prelude::*;
use rampguard_schema::Summary;

use crate::data::{self, Field, Table, change_times};
use crate::format::fmt_num;
use crate::output::{Output, PlotFormat, RenderedReport};
use crate::plots::{
    self, Band, Heatmap, Marker, MarkerKind, Panel, Series, THRESHOLD_COLOR, YScale, padded,
    y_range_of,
};
use crate::statistic::{self, Statistic};
use crate::{ReportError, html, read_json};

/// Rows of `timeseries.csv` the plots read at most (a long run's rows are decimated,
/// [`Table::read_bounded`]; a day at `output.dt = 10` s is 8641 rows, read whole).
pub const MAX_TIMESERIES_ROWS: usize = 20_000;

/// Cells of `fields.csv` the heatmaps read at most (whole times; a day of `day-sensors` is
/// 28 900 cells, read whole).
pub const MAX_FIELD_ROWS: usize = 200_000;

/// Everything read from a run directory.
#[derive(Debug, Clone)]
pub struct Run {
    /// `summary.json`.
    pub summary: Summary,
    /// `timeseries.csv`.
    pub ts: Table,
    /// `fields.csv`, when the run wrote one.
    pub fields: Option<Table>,
    /// Things the reader should know (files not found).
    pub notes: Vec<String>,
}

/// Reads the run in `dir`: `summary.json` as [`Summary`] and `timeseries.csv` (with `t`)
/// required, `fields.csv` optional.
pub fn load(dir: &Path) -> Result<Run, ReportError> {
    let summary: Summary = read_json(&dir.join("summary.json"))?;
    let ts = Table::read_bounded(&dir.join("timeseries.csv"), MAX_TIMESERIES_ROWS)?;
    ts.require("t")?;
    let mut notes = Vec::new();
    let fpath = dir.join("fields.csv");
    let fields = if fpath.exists() {
        Some(Table::read_bounded(&fpath, MAX_FIELD_ROWS)?)
    } else {
        notes.push("fields.csv not found: space-time heatmaps and outlet spacing skipped".into());
        None
    };
    Ok(Run {
        summary,
        ts,
        fields,
        notes,
    })
}

/// Reads the run in `dir`, writes `dir/plots/*.{png,svg}` and `dir/report.html`.
///
/// Required: `summary.json` (a [`Summary`]) and `timeseries.csv` (with `t`). Optional:
/// `fields.csv` and every other column; plots whose inputs are missing are skipped and listed
/// in [`RenderedReport::skipped`].
pub fn render_run(dir: &Path) -> Result<RenderedReport, ReportError> {
    crate::register_font();
    let run = load(dir)?;
    let mut out = Output::new(dir)?;
    let markers = markers(&run);
    heatmaps(&run, &markers, &mut out)?;
    control(&run, &markers, &mut out)?;
    residual(&run, &markers, &mut out)?;
    outlet(&run, &markers, &mut out)?;
    let page = html::run_page(&run.summary, &out.plots, &out.skipped, &run.notes);
    out.finish(dir.join("report.html"), &page)
}

/// Time markers shared by all plots: mode changes (`alpha`), supervisor switches (`sigma`, or
/// `summary.supervisor_switches` without that column) and the attack's effective time.
fn markers(run: &Run) -> Vec<Marker> {
    let mut m = Vec::new();
    let t = run.ts.col("t").unwrap_or(&[]);
    if let Some(alpha) = run.ts.col("alpha") {
        m.extend(change_times(t, alpha).into_iter().map(|t| Marker {
            t,
            kind: MarkerKind::ModeChange,
        }));
    }
    let sw = match run.ts.col("sigma") {
        Some(sigma) => change_times(t, sigma),
        None => run
            .summary
            .supervisor_switches
            .iter()
            .map(|s| s.t)
            .collect(),
    };
    m.extend(sw.into_iter().map(|t| Marker {
        t,
        kind: MarkerKind::SupervisorSwitch,
    }));
    if let Some(te) = run.summary.attack.effective_s {
        m.push(Marker {
            t: te,
            kind: MarkerKind::AttackEffective,
        });
    }
    m
}

/// The residual plot's extra markers, as the simulation recorded them: the causal bound
/// `detection.earliest_visible_s` and, when that bound was measured against the nominal twin,
/// the transport reference `effective + detection.nominal_transport_s` beside it.
pub fn causal_markers(summary: &Summary) -> Vec<Marker> {
    let Some(d) = &summary.detection else {
        return Vec::new();
    };
    let mut m = Vec::new();
    if let Some(tb) = d.earliest_visible_s {
        m.push(Marker {
            t: tb,
            kind: MarkerKind::CausalBound,
        });
    }
    if d.causal_bound != "transport"
        && let (Some(te), Some(tt)) = (summary.attack.effective_s, d.nominal_transport_s)
        && d.earliest_visible_s
            .is_none_or(|tb| (tb - (te + tt)).abs() > 1e-9)
    {
        m.push(Marker {
            t: te + tt,
            kind: MarkerKind::NominalTransport,
        });
    }
    m
}

fn time_range(run: &Run) -> (f64, f64) {
    let t = run.ts.col("t").unwrap_or(&[]);
    padded(data::finite_range(t.iter().copied()), 0.0)
}

fn pts(t: &[f64], y: &[f64], scale: f64) -> Vec<(f64, f64)> {
    t.iter().zip(y).map(|(&t, &y)| (t, y * scale)).collect()
}

fn step_pts(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let mut v = Vec::with_capacity(2 * t.len());
    for i in 0..t.len().min(y.len()) {
        if i > 0 {
            v.push((t[i], y[i - 1]));
        }
        v.push((t[i], y[i]));
    }
    v
}

fn heatmaps(run: &Run, markers: &[Marker], out: &mut Output) -> Result<(), ReportError> {
    let Some(ft) = &run.fields else {
        out.skip("heatmaps", "fields.csv not found");
        return Ok(());
    };
    let specs = [
        (
            "rho",
            "heatmap_rho",
            "Density \u{3c1}(x, t)",
            1000.0,
            "density \u{3c1} [veh/km]",
        ),
        ("q", "heatmap_q", "Flow q(x, t)", 3600.0, "flow q [veh/h]"),
        ("v", "heatmap_v", "Speed v(x, t)", 1.0, "speed v [m/s]"),
    ];
    for (col, name, title, scale, unit) in specs {
        if ft.col(col).is_none() {
            out.skip(name, format!("fields.csv has no column `{col}`"));
            continue;
        }
        let field = Field::from_long(ft, col)?;
        let title = format!("{title} \u{2014} {}", run.summary.scenario);
        let h = Heatmap {
            title: title.clone(),
            field: &field,
            scale,
            unit_label: unit.to_string(),
            markers: markers.to_vec(),
        };
        out.write(name, &title, PlotFormat::Png, (1200, 560), |tg| {
            plots::draw_heatmap(BitMapBackend::new(tg.path, tg.size).into_drawing_area(), &h)
        })?;
    }
    Ok(())
}

fn control(run: &Run, markers: &[Marker], out: &mut Output) -> Result<(), ReportError> {
    let ts = &run.ts;
    let t = ts.col("t").unwrap_or(&[]);
    let mut top = Vec::new();
    if let Some(u) = ts.col("u_nominal") {
        top.push(Series::line(
            "U nominal (\u{3c3})",
            pts(t, u, 3600.0),
            RGBColor(30, 100, 230),
            3,
        ));
    }
    if let Some(u) = ts.col("u_applied") {
        top.push(Series::line(
            "U applied (\u{3c3}\u{303})",
            pts(t, u, 3600.0),
            RGBColor(220, 60, 20),
            2,
        ));
    }
    let mut inflow = Vec::new();
    if let Some(q) = ts.col("q_in") {
        inflow.push(Series::line(
            "inflow q(0, t) = q_s + U\u{303}",
            pts(t, q, 3600.0),
            RGBColor(20, 20, 20),
            2,
        ));
    }
    if let Some(q) = ts.col("q_s") {
        inflow.push(
            Series::line(
                "mainline flow q_s",
                pts(t, q, 3600.0),
                RGBColor(120, 120, 120),
                2,
            )
            .dashed(),
        );
    }
    if top.is_empty() && inflow.is_empty() {
        out.skip(
            "control",
            "timeseries.csv has no u_nominal, u_applied or q_in",
        );
        return Ok(());
    }
    let xr = time_range(run);
    let mut panels = Vec::new();
    for (name, caption, series) in [
        (
            "ramp_control",
            "Ramp metering: nominal control U_\u{3c3} vs applied U_\u{3c3}\u{303}",
            top,
        ),
        ("inflow", "Inflow at the entry x = 0", inflow),
    ] {
        if series.is_empty() {
            continue;
        }
        let ys: Vec<&[(f64, f64)]> = series.iter().map(|s| s.points.as_slice()).collect();
        panels.push(Panel {
            name: name.into(),
            caption: caption.into(),
            x_desc: "time t [s]".into(),
            y_desc: "flow [veh/h]".into(),
            x_range: xr,
            y_range: padded(y_range_of(&ys), 0.08),
            series,
            markers: markers.to_vec(),
            integer_y: false,
            x_categories: Vec::new(),
            ..Default::default()
        });
    }
    // Nested widths, widest first: where the three agree the true mode shows as a grey band
    // around the applied mode's orange, around the commanded mode's blue core.
    let mut bottom = Vec::new();
    if let Some(a) = ts.col("alpha") {
        bottom.push(Series::line(
            "true mode \u{3b1}",
            step_pts(t, a),
            RGBColor(175, 175, 175),
            16,
        ));
    }
    if let Some(s) = ts.col("sigma_applied") {
        bottom.push(Series::line(
            "applied mode \u{3c3}\u{303}",
            step_pts(t, s),
            RGBColor(240, 120, 40),
            8,
        ));
    }
    if let Some(s) = ts.col("sigma") {
        bottom.push(Series::line(
            "commanded mode \u{3c3}",
            step_pts(t, s),
            RGBColor(30, 80, 200),
            2,
        ));
    }
    if !bottom.is_empty() {
        let ys: Vec<&[(f64, f64)]> = bottom.iter().map(|s| s.points.as_slice()).collect();
        let (lo, hi) = y_range_of(&ys).unwrap_or((1.0, 2.0));
        panels.push(Panel {
            name: "modes".into(),
            caption: "True mode \u{3b1}, supervisor command \u{3c3} and mode applied at the ramp \u{3c3}\u{303}".into(),
            x_desc: "time t [s]".into(),
            y_desc: "mode id".into(),
            x_range: xr,
            y_range: (lo.floor() - 0.5, hi.ceil() + 0.5),
            series: bottom,
            markers: markers.to_vec(),
            integer_y: true,
            x_categories: Vec::new(),
            ..Default::default()
        });
    }
    let ph = 380;
    let size = (1200, 50 + ph * panels.len() as u32 + 40);
    let heights = vec![ph + 40; panels.len()];
    let title = format!("Ramp control \u{2014} {}", run.summary.scenario);
    out.write("control", &title, PlotFormat::Svg, size, |tg| {
        tg.line_chart(&title, &panels, &heights)
    })
}

/// The residual plot, labelled by the detector kind that made it ([`Statistic`]): the
/// statistic `r` (and the rule's statistic `r_stat` where it differs) against the threshold,
/// the alarm intervals shaded behind them, the causal bound and the transport reference; then
/// the components (`|zeta_j|`, or `S_a` per alternative). The y axis is
/// [`plots::statistic_axis`]: logarithmic when the statistic grows past ten thresholds, so the
/// threshold and the statistic before the alarm stay readable.
fn residual(run: &Run, markers: &[Marker], out: &mut Output) -> Result<(), ReportError> {
    let ts = &run.ts;
    let Some(r) = ts.col("r") else {
        out.skip(
            "residual",
            "timeseries.csv has no residual column `r` (no detectors ran)",
        );
        return Ok(());
    };
    let t = ts.col("t").unwrap_or(&[]);
    let xr = time_range(run);
    let detection = run.summary.detection.as_ref();
    let stat = Statistic::of(detection.map_or("", |d| d.detector.as_str()));
    let j = detection.map(|d| d.threshold);
    let rule = detection.map_or("", |d| d.rule.as_str());
    let r_stat = ts
        .col("r_stat")
        .filter(|rs| rs.iter().zip(r).any(|(a, b)| a.to_bits() != b.to_bits()));
    let mut series = Vec::new();
    match r_stat {
        // The rule thresholds its own statistic (a moving average, a CUSUM of r): both lines.
        Some(rs) => {
            series.push(Series::line(
                stat.label(),
                pts(t, r, 1.0),
                RGBColor(120, 120, 120),
                1,
            ));
            series.push(Series::line(
                format!("decision statistic r_stat ({rule} rule)"),
                pts(t, rs, 1.0),
                RGBColor(0, 110, 200),
                2,
            ));
        }
        // The threshold rule: r is the statistic it thresholds.
        None => series.push(Series::line(
            stat.label(),
            pts(t, r, 1.0),
            RGBColor(0, 110, 200),
            2,
        )),
    }
    let threshold = j.map(|j| {
        Series::line(
            format!("threshold J = {}", fmt_num(j)),
            vec![(xr.0, j), (xr.1, j)],
            THRESHOLD_COLOR,
            2,
        )
    });
    let mut bands: Vec<Band> = detection
        .filter(|d| d.warmup_s > xr.0)
        .map(|d| Band {
            label: "warm-up (no decision)".into(),
            spans: vec![(xr.0, d.warmup_s)],
            color: RGBColor(170, 170, 170),
        })
        .into_iter()
        .collect();
    bands.extend(ts.col("alarm").map(|a| Band {
        label: "alarm raised (the rule decides \"attack\")".into(),
        spans: plots::on_spans(t, a),
        color: RGBColor(255, 120, 0),
    }));
    let mut m = markers.to_vec();
    m.extend(causal_markers(&run.summary));
    let bound = match detection.map(|d| d.causal_bound.as_str()) {
        Some("measured") => " (causal bound measured against the nominal twin)",
        Some("transport") => " (causal bound: transport estimate effective + x_s/v*)",
        _ => "",
    };
    let ys: Vec<&[(f64, f64)]> = series.iter().map(|s| s.points.as_slice()).collect();
    let (y_scale, y_range) = plots::statistic_axis(&ys, j);
    let scale_note = |scale: YScale| match scale {
        YScale::Log { floor } => {
            format!(
                "; log scale, values below {} on the floor",
                plots::tick(&floor)
            )
        }
        YScale::Linear => String::new(),
    };
    series.extend(threshold.clone());
    let p1 = Panel {
        name: "residual".into(),
        caption: format!(
            "Detection statistic and decision{bound}{}",
            scale_note(y_scale)
        ),
        x_desc: "time t [s]".into(),
        y_desc: stat.axis(),
        x_range: xr,
        y_range,
        y_scale,
        series,
        markers: m.clone(),
        bands: bands.clone(),
        ..Default::default()
    };
    let mut panels = vec![p1];
    let comps = stat.components();
    let columns = comps.map(|c| ts.prefixed(c.prefix)).unwrap_or_default();
    if let (Some(c), false) = (comps, columns.is_empty()) {
        let palette = [
            RGBColor(31, 119, 180),
            RGBColor(255, 127, 14),
            RGBColor(44, 160, 44),
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(227, 119, 194),
        ];
        let mut zs: Vec<Series> = columns
            .iter()
            .enumerate()
            .map(|(k, (name, z))| {
                let v: Vec<f64> = if c.absolute {
                    z.iter().map(|v| v.abs()).collect()
                } else {
                    z.to_vec()
                };
                Series::line(
                    statistic::component_label(&c, name),
                    pts(t, &v, 1.0),
                    palette[k % palette.len()],
                    2,
                )
                .opacity(0.6)
            })
            .collect();
        if c.absolute {
            // r = min_j |zeta_j|: which observer is closest changes, so r is drawn too (the
            // nonlinear r = max_a S_a is the top curve already).
            zs.push(Series::line("r", pts(t, r, 1.0), RGBColor(20, 20, 20), 1));
        }
        let ys: Vec<&[(f64, f64)]> = zs.iter().map(|s| s.points.as_slice()).collect();
        // The components' own axis, with the threshold where the rule compares r itself (the
        // backstepping bank alarms when every |zeta_j| is above it, the nonlinear bank when
        // any S_a is).
        let j2 = j.filter(|_| r_stat.is_none());
        let (y_scale, y_range) = plots::statistic_axis(&ys, j2);
        if r_stat.is_none() {
            zs.extend(threshold);
        }
        panels.push(Panel {
            name: "components".into(),
            caption: format!("{}{}", c.caption, scale_note(y_scale)),
            x_desc: "time t [s]".into(),
            y_desc: c.axis.into(),
            x_range: xr,
            y_range,
            y_scale,
            series: zs,
            markers: m,
            bands,
            ..Default::default()
        });
    }
    let size = if panels.len() == 2 {
        (1200, 960)
    } else {
        (1200, 560)
    };
    let heights = vec![size.1 * 55 / 100];
    let title = format!("Attack detection \u{2014} {}", run.summary.scenario);
    out.write("residual", &title, PlotFormat::Svg, size, |tg| {
        tg.line_chart(&title, &panels, &heights)
    })
}

fn outlet(run: &Run, markers: &[Marker], out: &mut Output) -> Result<(), ReportError> {
    let ts = &run.ts;
    let t = ts.col("t").unwrap_or(&[]);
    let xr = time_range(run);
    let mut panels = Vec::new();
    let mut s1 = Vec::new();
    if let Some(y) = ts.col("y_meas") {
        s1.push(Series::line(
            "measured y (with noise)",
            pts(t, y, 3600.0),
            RGBColor(150, 150, 150),
            1,
        ));
    }
    if let Some(y) = ts.col("y") {
        s1.push(Series::line(
            "outlet flow y = q(L)",
            pts(t, y, 3600.0),
            RGBColor(30, 100, 230),
            2,
        ));
    }
    if !s1.is_empty() {
        let ys: Vec<&[(f64, f64)]> = s1.iter().map(|s| s.points.as_slice()).collect();
        panels.push(Panel {
            name: "outlet_flow".into(),
            caption: "Outlet sensor".into(),
            x_desc: "time t [s]".into(),
            y_desc: "flow [veh/h]".into(),
            x_range: xr,
            y_range: padded(y_range_of(&ys), 0.08),
            series: s1,
            markers: markers.to_vec(),
            integer_y: false,
            x_categories: Vec::new(),
            ..Default::default()
        });
    }
    if let Some(ft) = &run.fields
        && ft.col("rho").is_some()
    {
        let f = Field::from_long(ft, "rho")?;
        let sp: Vec<(f64, f64)> = f
            .last_x_series()
            .into_iter()
            .map(|(t, r)| (t, if r > 0.0 { 1.0 / r } else { f64::NAN }))
            .collect();
        let xl = f.x.last().copied().unwrap_or(0.0);
        let s = vec![Series::line(
            format!("spacing 1/\u{3c1} at x = {} m", fmt_num(xl)),
            sp,
            RGBColor(0, 140, 100),
            2,
        )];
        let ys: Vec<&[(f64, f64)]> = s.iter().map(|s| s.points.as_slice()).collect();
        panels.push(Panel {
            name: "spacing".into(),
            caption: "Spacing between vehicles at the outlet".into(),
            x_desc: "time t [s]".into(),
            y_desc: "spacing 1/\u{3c1}(L) [m]".into(),
            x_range: xr,
            y_range: padded(y_range_of(&ys), 0.08),
            series: s,
            markers: markers.to_vec(),
            integer_y: false,
            x_categories: Vec::new(),
            ..Default::default()
        });
    }
    if let Some(qu) = ts.col("queue") {
        let s = vec![Series::line(
            "ramp queue",
            pts(t, qu, 1.0),
            RGBColor(130, 60, 160),
            2,
        )];
        let ys: Vec<&[(f64, f64)]> = s.iter().map(|s| s.points.as_slice()).collect();
        let (lo, hi) = padded(y_range_of(&ys), 0.08);
        panels.push(Panel {
            name: "queue".into(),
            caption: "On-ramp queue".into(),
            x_desc: "time t [s]".into(),
            y_desc: "queue [veh]".into(),
            x_range: xr,
            y_range: (lo.max(0.0).min(hi - 1e-9), hi),
            series: s,
            markers: markers.to_vec(),
            integer_y: false,
            x_categories: Vec::new(),
            ..Default::default()
        });
    }
    if panels.is_empty() {
        out.skip("outlet", "no y, y_meas, queue columns and no fields.csv");
        return Ok(());
    }
    let ph = 400;
    let size = (1200, 50 + ph * panels.len() as u32);
    let heights = vec![ph; panels.len()];
    let title = format!("Outlet and ramp queue \u{2014} {}", run.summary.scenario);
    out.write("outlet", &title, PlotFormat::Svg, size, |tg| {
        tg.line_chart(&title, &panels, &heights)
    })
}
