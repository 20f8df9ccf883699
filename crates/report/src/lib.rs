//! Plots and an HTML report drawn from a saved rampguard run directory.
//!
//! The crate is a pure function of files: it reads `summary.json`, `timeseries.csv` and
//! (optionally) `fields.csv` from a run directory and writes `plots/*.png|svg` and
//! `report.html` next to them. It does not depend on the simulation crates, so
//! `rampguard report DIR` can redraw any saved run.
//!
//! Units: the CSV files are SI (m, s, veh, veh/m, veh/s, m/s). Plots show density in veh/km,
//! flows in veh/h, speeds in m/s, spacing in m, queue in veh, time in s.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;

pub mod campaign;
pub mod data;
pub mod design;
mod html;
pub mod plots;

pub use campaign::render_campaign;
pub use design::render_design;

use data::{Field, Summary, Table, change_times, nearest};
use plots::{Heatmap, Marker, MarkerKind, Panel, Series, THRESHOLD_COLOR, padded, y_range_of};

/// DejaVu Sans, embedded so that no system font library is needed.
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT_INIT: Once = Once::new();

/// Registers the embedded font with plotters (idempotent).
pub fn register_font() {
    FONT_INIT.call_once(|| {
        for style in [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ] {
            // The embedded file is a valid TTF; a failure here would show up as missing text.
            let _ = plotters::style::register_font(plots::FONT, style, FONT_BYTES);
        }
    });
}

/// Failures while reading a run or writing its report. Each names the file and the reason.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read (missing, unreadable).
    #[error("cannot read {path}: {reason}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// `summary.json` is not valid JSON or lacks `scenario`.
    #[error("bad JSON in {path}: {reason}")]
    Json {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A JSON field has the wrong type or value.
    #[error("{path}: field `{field}`: {reason}")]
    Field {
        /// The file.
        path: PathBuf,
        /// JSON path of the field, e.g. `groups[2].detection_rate.lo`.
        field: String,
        /// Why.
        reason: String,
    },
    /// A CSV file is malformed.
    #[error("bad CSV in {path}: {reason}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A required CSV column is missing.
    #[error("{path}: missing column `{column}`")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// Column name.
        column: String,
    },
    /// A plot could not be drawn or written.
    #[error("cannot draw {path}: {reason}")]
    Draw {
        /// The output file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// An output file could not be written.
    #[error("cannot write {path}: {reason}")]
    Write {
        /// The output file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// Image format of a plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotFormat {
    /// Raster (heatmaps).
    Png,
    /// Vector (line charts).
    Svg,
}

/// Where one chart panel's data range sits in the image, to map pixels back to data.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelInfo {
    /// Panel name (e.g. `"residual"`, `"heatmap"`, `"colorbar"`).
    pub name: String,
    /// Data range on x (min, max).
    pub x_range: (f64, f64),
    /// Data range on y (min, max); y max is at the top pixel.
    pub y_range: (f64, f64),
    /// Pixel columns of the plotting area [start, end).
    pub pixel_x: (i32, i32),
    /// Pixel rows of the plotting area [start, end), top to bottom.
    pub pixel_y: (i32, i32),
}

impl PanelInfo {
    /// Data y value at pixel row `py` (linear axes).
    pub fn y_at_pixel(&self, py: f64) -> f64 {
        let (top, bottom) = (self.pixel_y.0 as f64, self.pixel_y.1 as f64);
        let (lo, hi) = self.y_range;
        hi - (py - top) / (bottom - top) * (hi - lo)
    }
    /// Data x value at pixel column `px` (linear axes).
    pub fn x_at_pixel(&self, px: f64) -> f64 {
        let (l, r) = (self.pixel_x.0 as f64, self.pixel_x.1 as f64);
        let (lo, hi) = self.x_range;
        lo + (px - l) / (r - l) * (hi - lo)
    }
}

/// One written plot.
#[derive(Debug, Clone)]
pub struct Plot {
    /// Stable name (file stem), e.g. `"heatmap_rho"`.
    pub name: String,
    /// Absolute path of the file.
    pub path: PathBuf,
    /// Path relative to the run directory (as referenced from `report.html`).
    pub rel: String,
    /// Format.
    pub format: PlotFormat,
    /// Image size in pixels.
    pub size: (u32, u32),
    /// Title.
    pub title: String,
    /// Panels and their data ranges.
    pub panels: Vec<PanelInfo>,
}

/// What [`render_run`] wrote.
#[derive(Debug, Clone)]
pub struct RenderedReport {
    /// `report.html`.
    pub html: PathBuf,
    /// Plots written, in report order.
    pub plots: Vec<Plot>,
    /// Plots not drawn and why (e.g. no detector columns).
    pub skipped: Vec<(String, String)>,
}

impl RenderedReport {
    /// Every file written (plots, then the HTML page).
    pub fn files(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self.plots.iter().map(|p| p.path.clone()).collect();
        v.push(self.html.clone());
        v
    }
    /// The plot named `name`.
    pub fn plot(&self, name: &str) -> Option<&Plot> {
        self.plots.iter().find(|p| p.name == name)
    }
}

/// Everything read from a run directory.
struct Run {
    summary: Summary,
    ts: Table,
    fields: Option<Table>,
    notes: Vec<String>,
}

fn load(dir: &Path) -> Result<Run, ReportError> {
    let summary = Summary::read(&dir.join("summary.json"))?;
    let ts = Table::read(&dir.join("timeseries.csv"))?;
    ts.require("t")?;
    let mut notes = Vec::new();
    let fpath = dir.join("fields.csv");
    let fields = if fpath.exists() {
        Some(Table::read(&fpath)?)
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
/// Required: `summary.json` (with `scenario`) and `timeseries.csv` (with `t`). Optional:
/// `fields.csv` and every other column; plots whose inputs are missing are skipped and listed
/// in [`RenderedReport::skipped`].
pub fn render_run(dir: &Path) -> Result<RenderedReport, ReportError> {
    register_font();
    let run = load(dir)?;
    let mut out = Output::new(dir)?;
    let markers = markers(&run);
    heatmaps(&run, &markers, &mut out)?;
    control(&run, &markers, &mut out)?;
    residual(&run, &markers, &mut out)?;
    outlet(&run, &markers, &mut out)?;
    let html_path = dir.join("report.html");
    let page = html::page(&run.summary, &out.plots, &out.skipped, &run.notes);
    write_file(&html_path, &page)?;
    Ok(out.finish(html_path))
}

/// Renders whatever `dir` holds: a run (`summary.json`), a campaign (`campaign.json`) or a
/// design report (`design.json`), checked in that order.
pub fn render_dir(dir: &Path) -> Result<RenderedReport, ReportError> {
    if dir.join("summary.json").exists() {
        render_run(dir)
    } else if dir.join("campaign.json").exists() {
        render_campaign(dir)
    } else if dir.join("design.json").exists() {
        render_design(dir)
    } else {
        Err(ReportError::Read {
            path: dir.to_path_buf(),
            reason: "no summary.json, campaign.json or design.json in this directory".into(),
        })
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|e| ReportError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

struct Output {
    dir: PathBuf,
    plots: Vec<Plot>,
    skipped: Vec<(String, String)>,
}

impl Output {
    /// Creates `dir/plots`.
    fn new(dir: &Path) -> Result<Self, ReportError> {
        let plots_dir = dir.join("plots");
        std::fs::create_dir_all(&plots_dir).map_err(|e| ReportError::Write {
            path: plots_dir.clone(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            dir: plots_dir,
            plots: Vec::new(),
            skipped: Vec::new(),
        })
    }
    fn finish(self, html: PathBuf) -> RenderedReport {
        RenderedReport {
            html,
            plots: self.plots,
            skipped: self.skipped,
        }
    }
    fn write<F>(
        &mut self,
        name: &str,
        title: &str,
        format: PlotFormat,
        size: (u32, u32),
        draw: F,
    ) -> Result<(), ReportError>
    where
        F: FnOnce(PlotTarget<'_>) -> Result<Vec<PanelInfo>, String>,
    {
        let ext = match format {
            PlotFormat::Png => "png",
            PlotFormat::Svg => "svg",
        };
        let path = self.dir.join(format!("{name}.{ext}"));
        let panels = draw(PlotTarget {
            path: &path,
            size,
            format,
        })
        .map_err(|reason| ReportError::Draw {
            path: path.clone(),
            reason,
        })?;
        self.plots.push(Plot {
            name: name.to_string(),
            rel: format!("plots/{name}.{ext}"),
            path,
            format,
            size,
            title: title.to_string(),
            panels,
        });
        Ok(())
    }
    fn skip(&mut self, name: &str, why: impl Into<String>) {
        self.skipped.push((name.to_string(), why.into()));
    }
}

/// Where a drawing goes.
struct PlotTarget<'a> {
    path: &'a Path,
    size: (u32, u32),
    format: PlotFormat,
}

impl PlotTarget<'_> {
    fn line_chart(
        self,
        title: &str,
        panels: &[Panel],
        heights: &[u32],
    ) -> Result<Vec<PanelInfo>, String> {
        match self.format {
            PlotFormat::Svg => plots::draw_line_chart(
                SVGBackend::new(self.path, self.size).into_drawing_area(),
                title,
                panels,
                heights,
            ),
            PlotFormat::Png => plots::draw_line_chart(
                BitMapBackend::new(self.path, self.size).into_drawing_area(),
                title,
                panels,
                heights,
            ),
        }
    }
}

/// Time markers shared by all plots.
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
        None => run.summary.switch_times(),
    };
    m.extend(sw.into_iter().map(|t| Marker {
        t,
        kind: MarkerKind::SupervisorSwitch,
    }));
    if let Some(te) = run.summary.effective_s() {
        m.push(Marker {
            t: te,
            kind: MarkerKind::AttackEffective,
        });
    }
    m
}

/// Earliest time the outlet sensor could see the attack: effective_s + L / v*(mode at effective).
pub fn sensor_visible_time(summary: &Summary, t: &[f64], alpha: Option<&[f64]>) -> Option<f64> {
    let te = summary.effective_s()?;
    let alpha = alpha?;
    if t.is_empty() {
        return None;
    }
    let i = nearest(t, te);
    let v = summary.v_star_of(*alpha.get(i)?)?;
    Some(te + summary.segment_length() / v)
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
        });
    }
    let mut bottom = Vec::new();
    if let Some(a) = ts.col("alpha") {
        bottom.push(
            Series::line(
                "true mode \u{3b1}",
                step_pts(t, a),
                RGBColor(120, 120, 120),
                2,
            )
            .dashed(),
        );
    }
    if let Some(s) = ts.col("sigma_applied") {
        bottom.push(
            Series::line(
                "applied mode \u{3c3}\u{303}",
                step_pts(t, s),
                RGBColor(220, 60, 20),
                6,
            )
            .opacity(0.5),
        );
    }
    if let Some(s) = ts.col("sigma") {
        bottom.push(Series::line(
            "commanded mode \u{3c3}",
            step_pts(t, s),
            RGBColor(30, 100, 230),
            2,
        ));
    }
    if !bottom.is_empty() {
        let ys: Vec<&[(f64, f64)]> = bottom.iter().map(|s| s.points.as_slice()).collect();
        let (lo, hi) = y_range_of(&ys).unwrap_or((1.0, 2.0));
        panels.push(Panel {
            name: "modes".into(),
            caption: "Supervisor command \u{3c3} vs mode applied at the ramp \u{3c3}\u{303}".into(),
            x_desc: "time t [s]".into(),
            y_desc: "mode id".into(),
            x_range: xr,
            y_range: (lo.floor() - 0.5, hi.ceil() + 0.5),
            series: bottom,
            markers: markers.to_vec(),
            integer_y: true,
            x_categories: Vec::new(),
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
    let j = run.summary.threshold();
    let mut series = vec![Series::line(
        "residual r = min\u{2c7c} |\u{3b6}\u{2c7c}|",
        pts(t, r, 1.0),
        RGBColor(20, 20, 20),
        2,
    )];
    if let Some(rs) = ts.col("r_stat") {
        series.push(Series::line(
            "decision statistic r_stat",
            pts(t, rs, 1.0),
            RGBColor(0, 110, 200),
            2,
        ));
    }
    if let Some(j) = j {
        series.push(Series::line(
            format!("threshold J = {}", fmt_num(j)),
            vec![(xr.0, j), (xr.1, j)],
            THRESHOLD_COLOR,
            2,
        ));
    }
    if let Some(a) = ts.col("alarm") {
        let al: Vec<(f64, f64)> = t
            .iter()
            .zip(a)
            .zip(r)
            .filter(|((_, a), _)| **a > 0.5)
            .map(|((&t, _), &r)| (t, r))
            .collect();
        if !al.is_empty() {
            series.push(Series::line("alarm", al, RGBColor(255, 120, 0), 1).points_only());
        }
    }
    let mut m = markers.to_vec();
    if let Some(tv) = sensor_visible_time(&run.summary, t, ts.col("alpha")) {
        m.push(Marker {
            t: tv,
            kind: MarkerKind::SensorVisible,
        });
    }
    let ys: Vec<&[(f64, f64)]> = series.iter().map(|s| s.points.as_slice()).collect();
    let (_, hi) = y_range_of(&ys).unwrap_or((0.0, 1.0));
    let p1 = Panel {
        name: "residual".into(),
        caption: "Residual and decision".into(),
        x_desc: "time t [s]".into(),
        y_desc: "residual [veh/s]".into(),
        x_range: xr,
        y_range: (0.0, if hi > 0.0 { hi * 1.08 } else { 1.0 }),
        series,
        markers: m.clone(),
        integer_y: false,
        x_categories: Vec::new(),
    };
    let mut panels = vec![p1];
    let zetas = ts.zetas();
    if !zetas.is_empty() {
        let palette = [
            RGBColor(31, 119, 180),
            RGBColor(255, 127, 14),
            RGBColor(44, 160, 44),
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(227, 119, 194),
        ];
        let mut zs: Vec<Series> = zetas
            .iter()
            .enumerate()
            .map(|(k, (jj, z))| {
                let abs: Vec<f64> = z.iter().map(|v| v.abs()).collect();
                Series::line(
                    format!("|\u{3b6}{}| (detector {jj})", subscript(*jj)),
                    pts(t, &abs, 1.0),
                    palette[k % palette.len()],
                    2,
                )
                .opacity(0.45)
            })
            .collect();
        zs.push(Series::line("r", pts(t, r, 1.0), RGBColor(20, 20, 20), 1));
        let ys: Vec<&[(f64, f64)]> = zs.iter().map(|s| s.points.as_slice()).collect();
        let (_, hi) = y_range_of(&ys).unwrap_or((0.0, 1.0));
        panels.push(Panel {
            name: "zeta".into(),
            caption: "Observer output errors |\u{3b6}\u{2c7c}| of the detector bank".into(),
            x_desc: "time t [s]".into(),
            y_desc: "|\u{3b6}\u{2c7c}| [veh/s]".into(),
            x_range: xr,
            y_range: (0.0, if hi > 0.0 { hi * 1.08 } else { 1.0 }),
            series: zs,
            markers: m,
            integer_y: false,
            x_categories: Vec::new(),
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

/// `12` -> "₁₂".
fn subscript(n: usize) -> String {
    n.to_string()
        .chars()
        .map(|c| char::from_u32(0x2080 + c.to_digit(10).unwrap_or(0)).unwrap_or(c))
        .collect()
}

/// Compact number formatting for labels.
pub fn fmt_num(v: f64) -> String {
    if v.abs() < f64::MIN_POSITIVE {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}
