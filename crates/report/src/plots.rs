//! Drawing: space-time heatmaps (PNG) and line charts (SVG) with plotters.
//!
//! Every chart is drawn by a function generic over the plotters backend; legends live in their
//! own strip under each panel so they never cover data.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::PanelInfo;
use crate::data::{Field, finite_range};

/// The font family registered from the embedded DejaVu Sans.
pub const FONT: &str = "sans-serif";

const TITLE_PX: u32 = 28;
const CAPTION_PX: u32 = 22;
const DESC_PX: u32 = 18;
const TICK_PX: u32 = 15;
const LEGEND_PX: u32 = 16;
const LEGEND_ROW_H: u32 = 28;

/// Threshold line colour (tests look for it in the residual SVG).
pub const THRESHOLD_COLOR: RGBColor = RGBColor(213, 0, 0);

/// What a vertical time marker stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkerKind {
    /// The true traffic mode changed (alpha column).
    ModeChange,
    /// The supervisor switched its command (sigma column).
    SupervisorSwitch,
    /// The attack became effective (summary.attack.effective_s).
    AttackEffective,
    /// The causal bound `detection.earliest_visible_s`: the earliest time the attack was visible
    /// at a sensor (measured against the nominal twin, or the transport estimate).
    CausalBound,
    /// `effective + detection.nominal_transport_s` (`x_s/v*` of the scheduled mode), drawn
    /// beside a measured bound as a reference.
    NominalTransport,
}

impl MarkerKind {
    /// Every kind, in legend order.
    pub const ALL: [MarkerKind; 5] = [
        MarkerKind::ModeChange,
        MarkerKind::SupervisorSwitch,
        MarkerKind::AttackEffective,
        MarkerKind::CausalBound,
        MarkerKind::NominalTransport,
    ];

    /// The legend text.
    pub fn label(self) -> &'static str {
        match self {
            Self::ModeChange => "traffic mode change (\u{3b1})",
            Self::SupervisorSwitch => "supervisor switch (\u{3c3})",
            Self::AttackEffective => "attack effective",
            Self::CausalBound => "causal bound (earliest visible at a sensor)",
            Self::NominalTransport => "effective + x_s/v* (nominal transport)",
        }
    }
    /// Colour on white line charts.
    fn line_color(self) -> RGBColor {
        match self {
            Self::ModeChange => RGBColor(0, 0, 0),
            Self::SupervisorSwitch => RGBColor(0, 150, 150),
            Self::AttackEffective => RGBColor(200, 0, 90),
            Self::CausalBound => RGBColor(130, 60, 210),
            Self::NominalTransport => RGBColor(150, 150, 150),
        }
    }
    /// Colour on the viridis heatmap (drawn over a black halo).
    fn heat_color(self) -> RGBColor {
        match self {
            Self::ModeChange => RGBColor(255, 255, 255),
            Self::SupervisorSwitch => RGBColor(0, 200, 255),
            Self::AttackEffective => RGBColor(255, 40, 60),
            Self::CausalBound => RGBColor(255, 0, 255),
            Self::NominalTransport => RGBColor(200, 200, 200),
        }
    }
    /// Stroke width [px]; the attack is a wide band so coincident lines stay visible.
    fn width(self) -> u32 {
        if self == Self::AttackEffective { 5 } else { 2 }
    }
    fn dashed(self) -> bool {
        matches!(
            self,
            Self::ModeChange | Self::CausalBound | Self::NominalTransport
        )
    }
}

/// A vertical marker at time `t`.
#[derive(Debug, Clone, Copy)]
pub struct Marker {
    /// Time \[s\].
    pub t: f64,
    /// Meaning.
    pub kind: MarkerKind,
}

/// Markers in drawing order: solid ones first, dashed ones on top so coincident lines show both.
fn ordered(m: &[Marker]) -> Vec<Marker> {
    let rank = |k: MarkerKind| match k {
        MarkerKind::AttackEffective => 0,
        MarkerKind::SupervisorSwitch => 1,
        MarkerKind::NominalTransport => 2,
        MarkerKind::CausalBound => 3,
        MarkerKind::ModeChange => 4,
    };
    let mut v = m.to_vec();
    v.sort_by_key(|m| rank(m.kind));
    v
}

/// One line (or point set) in a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Data points; NaN values break the line.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Opacity 0..1.
    pub opacity: f64,
    /// Stroke width \[px\].
    pub width: u32,
    /// Dashed line.
    pub dashed: bool,
    /// Draw as circles instead of a line.
    pub points_only: bool,
    /// Draw as filled bars of this width (x units) from y = 0 up to each point.
    pub bar_width: Option<f64>,
    /// Interval bars: `(lo, hi)` per point (same order as `points`), drawn with caps under a
    /// circle at the point. Empty: none.
    pub intervals: Vec<(f64, f64)>,
}

impl Series {
    /// A solid line.
    pub fn line(
        label: impl Into<String>,
        points: Vec<(f64, f64)>,
        color: RGBColor,
        width: u32,
    ) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            opacity: 1.0,
            width,
            dashed: false,
            points_only: false,
            bar_width: None,
            intervals: Vec::new(),
        }
    }
    /// Builder: filled bars of width `w` (x units).
    pub fn bars(mut self, w: f64) -> Self {
        self.bar_width = Some(w);
        self
    }
    /// Builder: interval bars `(lo, hi)` per point, drawn with a circle at the point.
    pub fn intervals(mut self, iv: Vec<(f64, f64)>) -> Self {
        self.intervals = iv;
        self.points_only = true;
        self
    }
    /// Builder: dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    /// Builder: opacity.
    pub fn opacity(mut self, a: f64) -> Self {
        self.opacity = a;
        self
    }
    /// Builder: markers only.
    pub fn points_only(mut self) -> Self {
        self.points_only = true;
        self
    }
}

/// A panel of a line chart.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Name recorded in [`PanelInfo`].
    pub name: String,
    /// Caption drawn above the panel.
    pub caption: String,
    /// x axis description with units.
    pub x_desc: String,
    /// y axis description with units.
    pub y_desc: String,
    /// Data x range.
    pub x_range: (f64, f64),
    /// Data y range.
    pub y_range: (f64, f64),
    /// Lines.
    pub series: Vec<Series>,
    /// Vertical markers.
    pub markers: Vec<Marker>,
    /// Integer y ticks (mode ids, counts).
    pub integer_y: bool,
    /// Categorical x axis: label `x_categories[i]` at x = i (empty: numeric axis).
    pub x_categories: Vec<String>,
}

fn de<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Tick label: no trailing zeros ("1000", "0.25", "1.5e-3").
pub fn tick(v: &f64) -> String {
    let v = *v;
    if !v.is_finite() {
        return String::new();
    }
    let a = v.abs();
    if a < 1e-12 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn font(px: u32) -> TextStyle<'static> {
    TextStyle::from((FONT, px).into_font()).color(&BLACK)
}

/// Split a polyline at non-finite points.
fn segments(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Pads a (min, max) range so that it is never empty.
pub fn padded(r: Option<(f64, f64)>, frac: f64) -> (f64, f64) {
    match r {
        None => (0.0, 1.0),
        Some((lo, hi)) if (hi - lo).abs() < 1e-12 * hi.abs().max(1.0) => {
            let d = if lo.abs() > 0.0 { 0.05 * lo.abs() } else { 1.0 };
            (lo - d, hi + d)
        }
        Some((lo, hi)) => {
            let d = (hi - lo) * frac;
            (lo - d, hi + d)
        }
    }
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Glyph {
    Line,
    Dashed,
    Circle,
    Bar,
    Interval,
}

/// Legend items: (label, colour, glyph).
type LegendItem = (String, RGBColor, Glyph);

/// Draws legend items left to right in a strip, wrapping to new rows.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[LegendItem],
) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let style = font(LEGEND_PX);
    let (mut x, mut y) = (90i32, (LEGEND_ROW_H / 2) as i32);
    for (label, color, glyph) in items {
        let (tw, _) = area.estimate_text_size(label, &style).map_err(de)?;
        let item_w = 40 + tw as i32 + 28;
        if x + item_w > w as i32 && x > 90 {
            x = 90;
            y += LEGEND_ROW_H as i32;
        }
        let st = ShapeStyle::from(color).stroke_width(3);
        match glyph {
            Glyph::Circle => {
                area.draw(&Circle::new((x + 15, y), 4, st.filled()))
                    .map_err(de)?;
            }
            Glyph::Dashed => {
                for k in 0..3 {
                    let x0 = x + k * 12;
                    area.draw(&PathElement::new(vec![(x0, y), (x0 + 7, y)], st))
                        .map_err(de)?;
                }
            }
            Glyph::Line => {
                area.draw(&PathElement::new(vec![(x, y), (x + 32, y)], st))
                    .map_err(de)?;
            }
            Glyph::Bar => {
                area.draw(&Rectangle::new(
                    [(x + 6, y - 8), (x + 26, y + 8)],
                    color.mix(0.55).filled(),
                ))
                .map_err(de)?;
            }
            Glyph::Interval => {
                let thin = ShapeStyle::from(color).stroke_width(2);
                for el in [
                    vec![(x + 15, y - 9), (x + 15, y + 9)],
                    vec![(x + 10, y - 9), (x + 20, y - 9)],
                    vec![(x + 10, y + 9), (x + 20, y + 9)],
                ] {
                    area.draw(&PathElement::new(el, thin)).map_err(de)?;
                }
                area.draw(&Circle::new((x + 15, y), 4, st.filled()))
                    .map_err(de)?;
            }
        }
        area.draw(&Text::new(
            label.clone(),
            (x + 40, y),
            style.pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(de)?;
        x += item_w;
    }
    Ok(())
}

/// Rows a legend needs at a given width (rough, by character count).
fn legend_rows(items: &[LegendItem], width: u32) -> u32 {
    let mut rows = 1;
    let mut x = 90;
    for (label, ..) in items {
        let w = 40 + (label.chars().count() as u32) * (LEGEND_PX * 6 / 10) + 28;
        if x + w > width && x > 90 {
            rows += 1;
            x = 90;
        }
        x += w;
    }
    rows
}

fn marker_legend(markers: &[Marker], heat: bool) -> Vec<LegendItem> {
    let mut items: Vec<LegendItem> = Vec::new();
    for kind in MarkerKind::ALL {
        if markers.iter().any(|m| m.kind == kind) {
            let _ = heat;
            let g = if kind.dashed() {
                Glyph::Dashed
            } else {
                Glyph::Line
            };
            items.push((kind.label().to_string(), kind.line_color(), g));
        }
    }
    items
}

fn panel_legend(p: &Panel, with_markers: bool) -> Vec<LegendItem> {
    let mut items: Vec<LegendItem> = p
        .series
        .iter()
        .filter(|s| !s.label.is_empty())
        .map(|s| {
            let g = if s.bar_width.is_some() {
                Glyph::Bar
            } else if !s.intervals.is_empty() {
                Glyph::Interval
            } else if s.points_only {
                Glyph::Circle
            } else if s.dashed {
                Glyph::Dashed
            } else {
                Glyph::Line
            };
            (s.label.clone(), s.color, g)
        })
        .collect();
    if with_markers {
        items.extend(marker_legend(&p.markers, false));
    }
    items
}

fn pixel_info(name: &str, x: (f64, f64), y: (f64, f64), px: (Range<i32>, Range<i32>)) -> PanelInfo {
    PanelInfo {
        name: name.to_string(),
        x_range: x,
        y_range: y,
        pixel_x: (px.0.start, px.0.end),
        pixel_y: (px.1.start, px.1.end),
    }
}

fn draw_vline<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    t: f64,
    (y0, y1): (f64, f64),
    color: RGBColor,
    width: u32,
    dashed: bool,
) -> Result<(), String> {
    let st = ShapeStyle::from(&color).stroke_width(width);
    let pts = vec![(t, y0), (t, y1)];
    if dashed {
        chart
            .draw_series(DashedLineSeries::new(pts, 9, 6, st))
            .map_err(de)?;
    } else {
        chart.draw_series(LineSeries::new(pts, st)).map_err(de)?;
    }
    Ok(())
}

/// Height a panel needs for its legend.
pub fn legend_height(p: &Panel, width: u32, with_markers: bool) -> u32 {
    let items = panel_legend(p, with_markers);
    if items.is_empty() {
        8
    } else {
        legend_rows(&items, width) * LEGEND_ROW_H + 6
    }
}

/// Draws a line chart: title, then the panels stacked with the given heights.
pub fn draw_line_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
    heights: &[u32],
) -> Result<Vec<PanelInfo>, String> {
    root.fill(&WHITE).map_err(de)?;
    let root = root.titled(title, font(TITLE_PX)).map_err(de)?;
    let (width, _) = root.dim_in_pixel();
    let mut rest = root;
    let mut infos = Vec::new();
    for (i, p) in panels.iter().enumerate() {
        let (area, tail) = if i + 1 < panels.len() {
            rest.split_vertically(heights[i])
        } else {
            let h = rest.dim_in_pixel().1;
            rest.split_vertically(h)
        };
        rest = tail;
        let lh = legend_height(p, width, i == 0);
        let ah = area.dim_in_pixel().1;
        let (chart_area, legend_area) = area.split_vertically(ah.saturating_sub(lh));
        let (x0, x1) = p.x_range;
        let (y0, y1) = p.y_range;
        let mut chart = ChartBuilder::on(&chart_area)
            .caption(&p.caption, font(CAPTION_PX))
            .margin_left(10)
            .margin_right(30)
            .margin_top(5)
            .x_label_area_size(52)
            .y_label_area_size(95)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(de)?;
        let int_fmt = |v: &f64| {
            if (v - v.round()).abs() < 1e-6 {
                format!("{}", v.round() as i64)
            } else {
                String::new()
            }
        };
        let cat_fmt = |v: &f64| {
            let r = v.round();
            if (v - r).abs() < 1e-6 && r >= 0.0 {
                p.x_categories.get(r as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(&p.x_desc)
            .y_desc(&p.y_desc)
            .label_style(font(TICK_PX))
            .axis_desc_style(font(DESC_PX))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_label_formatter(&tick)
            .y_label_formatter(&tick);
        if p.integer_y {
            let n = ((y1 - y0).ceil() as usize).clamp(2, 12);
            mesh.y_labels(n * 2 + 1).y_label_formatter(&int_fmt);
        }
        if !p.x_categories.is_empty() {
            mesh.x_labels(2 * p.x_categories.len() + 1)
                .x_label_formatter(&cat_fmt)
                .disable_x_mesh();
        }
        mesh.draw().map_err(de)?;
        for m in ordered(&p.markers) {
            if m.t >= x0 && m.t <= x1 {
                let c = m.kind.line_color();
                let c = if m.kind == MarkerKind::AttackEffective {
                    // Light band: lines drawn over it stay visible.
                    RGBColor(
                        (c.0 as u16 * 6 / 10 + 102) as u8,
                        (c.1 as u16 * 6 / 10 + 102) as u8,
                        (c.2 as u16 * 6 / 10 + 102) as u8,
                    )
                } else {
                    c
                };
                draw_vline(
                    &mut chart,
                    m.t,
                    (y0, y1),
                    c,
                    m.kind.width(),
                    m.kind.dashed(),
                )?;
            }
        }
        for s in &p.series {
            let st = ShapeStyle::from(&s.color.mix(s.opacity)).stroke_width(s.width);
            if let Some(w) = s.bar_width {
                let base = 0f64.clamp(y0, y1);
                let fill = s.color.mix(0.55 * s.opacity).filled();
                let edge = ShapeStyle::from(&s.color).stroke_width(1);
                for &(x, y) in s
                    .points
                    .iter()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                {
                    if (y - base).abs() <= f64::EPSILON * y.abs().max(1.0) {
                        continue;
                    }
                    let r = [(x - w / 2.0, base), (x + w / 2.0, y)];
                    chart
                        .draw_series([Rectangle::new(r, fill), Rectangle::new(r, edge)])
                        .map_err(de)?;
                }
                continue;
            }
            if !s.intervals.is_empty() {
                // Cap half-width: a fifth of the spacing of a categorical axis, else 1% of x.
                let cap = if p.x_categories.is_empty() {
                    0.01 * (x1 - x0)
                } else {
                    0.12
                };
                let thin = ShapeStyle::from(&s.color).stroke_width(2);
                for (&(x, _), &(lo, hi)) in s.points.iter().zip(&s.intervals) {
                    if !(x.is_finite() && lo.is_finite() && hi.is_finite()) {
                        continue;
                    }
                    for seg in [
                        vec![(x, lo), (x, hi)],
                        vec![(x - cap, lo), (x + cap, lo)],
                        vec![(x - cap, hi), (x + cap, hi)],
                    ] {
                        chart.draw_series(LineSeries::new(seg, thin)).map_err(de)?;
                    }
                }
            }
            if s.points_only {
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .filter(|(x, y)| x.is_finite() && y.is_finite())
                            .map(|&pt| Circle::new(pt, 4, st.filled())),
                    )
                    .map_err(de)?;
                continue;
            }
            for seg in segments(&s.points) {
                if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(seg, 8, 5, st))
                        .map_err(de)?;
                } else {
                    chart.draw_series(LineSeries::new(seg, st)).map_err(de)?;
                }
            }
        }
        infos.push(pixel_info(
            &p.name,
            p.x_range,
            p.y_range,
            chart.plotting_area().get_pixel_range(),
        ));
        draw_legend(&legend_area, &panel_legend(p, i == 0))?;
    }
    root_present(&rest)?;
    Ok(infos)
}

fn root_present<DB: DrawingBackend>(a: &DrawingArea<DB, Shift>) -> Result<(), String> {
    a.present().map_err(de)
}

/// A heatmap request.
pub struct Heatmap<'a> {
    /// Title.
    pub title: String,
    /// The field (SI values).
    pub field: &'a Field,
    /// Display scale applied to values (e.g. 1000 for veh/m -> veh/km).
    pub scale: f64,
    /// Colour bar label with units.
    pub unit_label: String,
    /// Vertical markers.
    pub markers: Vec<Marker>,
}

/// Draws a space-time heatmap (time on x, position on y) with a colour bar.
pub fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    h: &Heatmap<'_>,
) -> Result<Vec<PanelInfo>, String> {
    root.fill(&WHITE).map_err(de)?;
    let root = root.titled(&h.title, font(TITLE_PX)).map_err(de)?;
    let (w, hh) = root.dim_in_pixel();
    let items = marker_legend(&h.markers, true);
    let lh = if items.is_empty() {
        8
    } else {
        legend_rows(&items, w) * LEGEND_ROW_H + 6
    };
    let (main, legend_area) = root.split_vertically(hh - lh);
    let (plot_area, bar_area) = main.split_horizontally(w - 190);
    let f = h.field;
    let (t0, t1) = (f.t[0], *f.t.last().unwrap_or(&f.t[0]));
    let (t0, t1) = if t1 > t0 {
        (t0, t1)
    } else {
        (t0 - 0.5, t0 + 0.5)
    };
    let (x0, x1) = (f.x[0], *f.x.last().unwrap_or(&f.x[0]));
    let (x0, x1) = if x1 > x0 {
        (x0, x1)
    } else {
        (x0 - 0.5, x0 + 0.5)
    };
    let (lo, hi) = padded(f.range().map(|(a, b)| (a * h.scale, b * h.scale)), 0.0);
    let top = 10;
    let bottom_label = 55;
    let mut chart = ChartBuilder::on(&plot_area)
        .margin_left(10)
        .margin_right(30)
        .margin_top(top)
        .x_label_area_size(bottom_label)
        .y_label_area_size(95)
        .build_cartesian_2d(t0..t1, x0..x1)
        .map_err(de)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("time t [s]")
        .y_desc("position x [m]")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style(font(TICK_PX))
        .axis_desc_style(font(DESC_PX))
        .draw()
        .map_err(de)?;
    // Rasterize: one nearest-sample lookup per pixel, independent of the field's size.
    let (pr_x, pr_y) = chart.plotting_area().get_pixel_range();
    let pa = chart.plotting_area().strip_coord_spec();
    let (pw, ph) = (
        (pr_x.end - pr_x.start).max(1),
        (pr_y.end - pr_y.start).max(1),
    );
    for py in 0..ph {
        let x = x1 - (py as f64 + 0.5) / ph as f64 * (x1 - x0);
        for px in 0..pw {
            let t = t0 + (px as f64 + 0.5) / pw as f64 * (t1 - t0);
            let v = f.at(t, x) * h.scale;
            let c = if v.is_finite() {
                ViridisRGB.get_color_normalized(v, lo, hi)
            } else {
                RGBColor(160, 160, 160)
            };
            pa.draw_pixel((px, py), &c).map_err(de)?;
        }
    }
    // Black halos first, then the coloured lines, so coincident markers all stay visible.
    let shown: Vec<Marker> = ordered(&h.markers)
        .into_iter()
        .filter(|m| m.t >= t0 && m.t <= t1)
        .collect();
    for m in &shown {
        draw_vline(
            &mut chart,
            m.t,
            (x0, x1),
            RGBColor(0, 0, 0),
            m.kind.width() + 3,
            false,
        )?;
    }
    for m in &shown {
        draw_vline(
            &mut chart,
            m.t,
            (x0, x1),
            m.kind.heat_color(),
            m.kind.width(),
            m.kind.dashed(),
        )?;
    }
    let info = pixel_info("heatmap", (t0, t1), (x0, x1), (pr_x, pr_y));
    // Colour bar aligned with the plot area.
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(top)
        .margin_right(5)
        .x_label_area_size(bottom_label)
        .right_y_label_area_size(82)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(de)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(&h.unit_label)
        .y_label_formatter(&tick)
        .label_style(font(TICK_PX))
        .axis_desc_style(font(DESC_PX))
        .draw()
        .map_err(de)?;
    let n = 256;
    bar.draw_series((0..n).map(|k| {
        let a = lo + (hi - lo) * k as f64 / n as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            ViridisRGB
                .get_color_normalized(0.5 * (a + b), lo, hi)
                .filled(),
        )
    }))
    .map_err(de)?;
    let items: Vec<LegendItem> = items
        .into_iter()
        .map(|(l, _, g)| {
            let kind = MarkerKind::ALL
                .into_iter()
                .find(|k| k.label() == l)
                .unwrap_or(MarkerKind::ModeChange);
            // On the white legend strip use the dark variant of light colours.
            let col = if kind == MarkerKind::ModeChange {
                RGBColor(90, 90, 90)
            } else {
                kind.heat_color()
            };
            (l, col, g)
        })
        .collect();
    draw_legend(&legend_area, &items)?;
    root.present().map_err(de)?;
    Ok(vec![
        info,
        pixel_info(
            "colorbar",
            (0.0, 1.0),
            (lo, hi),
            bar.plotting_area().get_pixel_range(),
        ),
    ])
}

/// (min, max) over several series' y values.
pub fn y_range_of(series: &[&[(f64, f64)]]) -> Option<(f64, f64)> {
    finite_range(series.iter().flat_map(|s| s.iter().map(|p| p.1)))
}
