//! Drawing: space-time heatmaps (PNG) and line charts (SVG) with plotters.
//!
//! Every chart is drawn by a function generic over the plotters backend; legends live in their
//! own strip under each panel so they never cover data.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::PanelInfo;
use crate::data::{self, Field, finite_range};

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
    /// beside a measured bound as a reference: a downward triangle on the top edge of the plot
    /// area, never a full-height line, so a bound at (nearly) the same time stays visible.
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
    /// Drawn as a tick (a triangle on the top edge) rather than a vertical line.
    fn tick_only(self) -> bool {
        self == Self::NominalTransport
    }
    /// Its legend glyph.
    fn glyph(self) -> Glyph {
        if self.tick_only() {
            Glyph::Triangle
        } else if self.dashed() {
            Glyph::Dashed
        } else {
            Glyph::Line
        }
    }
}

/// Half-width and height [px] of the triangle that marks a tick-only marker.
const TICK_TRIANGLE: (i32, i32) = (7, 13);

/// How a panel maps data values to its y axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum YScale {
    /// Linear.
    #[default]
    Linear,
    /// Base-10 logarithmic: a value `y` sits at `log10(max(y, floor))`, so zeros and values
    /// below the floor are drawn on the floor.
    Log {
        /// The axis floor (> 0).
        floor: f64,
    },
}

impl YScale {
    /// The axis coordinate of a data value: `y` (linear) or `log10(max(y, floor))` (log).
    /// Non-finite values stay non-finite (they break lines).
    pub fn to_axis(self, y: f64) -> f64 {
        match self {
            Self::Linear => y,
            Self::Log { .. } if !y.is_finite() => f64::NAN,
            Self::Log { floor } => y.max(floor).log10(),
        }
    }
    /// The data value at axis coordinate `a` (the inverse of [`YScale::to_axis`] at or above
    /// the floor).
    pub fn from_axis(self, a: f64) -> f64 {
        match self {
            Self::Linear => a,
            Self::Log { .. } => 10f64.powf(a),
        }
    }
    /// Whether it is logarithmic.
    pub fn is_log(self) -> bool {
        matches!(self, Self::Log { .. })
    }
}

/// The y axis of a detection statistic against its threshold `j`, over the plotted values:
/// linear from 0 while the largest value is at most 10 `j` (the threshold then sits at least
/// a tenth up the axis), else logarithmic from a floor at the power of ten at or below the
/// larger of `j/1000` and the smallest positive value, up to the largest value: the threshold
/// and three decades of the statistic below it (what it did before an alarm) show beside a
/// statistic that grows by orders of magnitude after it. Returns the scale and the data range.
pub fn statistic_axis(values: &[&[(f64, f64)]], j: Option<f64>) -> (YScale, (f64, f64)) {
    let hi = y_range_of(values).map_or(0.0, |(_, hi)| hi).max(0.0);
    let top = hi.max(j.unwrap_or(0.0));
    let linear = || {
        (
            YScale::Linear,
            (0.0, if top > 0.0 { top * 1.08 } else { 1.0 }),
        )
    };
    let Some(j) = j.filter(|j| *j > 0.0 && j.is_finite()) else {
        return linear();
    };
    if hi <= 10.0 * j {
        return linear();
    }
    let min_pos = values
        .iter()
        .flat_map(|s| s.iter().map(|p| p.1))
        .filter(|y| y.is_finite() && *y > 0.0)
        .fold(f64::INFINITY, f64::min);
    let floor = 10f64.powf((j / 1000.0).max(min_pos).log10().floor());
    let scale = YScale::Log { floor };
    (scale, (floor, 10f64.powf(hi.log10() + 0.08)))
}

/// Shaded time intervals behind a panel's data (e.g. while the decision says "attack").
#[derive(Debug, Clone)]
pub struct Band {
    /// Legend label.
    pub label: String,
    /// The intervals `(start, end)` [x units].
    pub spans: Vec<(f64, f64)>,
    /// Colour (drawn light).
    pub color: RGBColor,
}

/// The intervals over which `on` is set (> 0.5), at the sample times `t`: each starts at the
/// first sample that is on and ends at the next sample that is off (or the last sample).
pub fn on_spans(t: &[f64], on: &[f64]) -> Vec<(f64, f64)> {
    let mut spans = Vec::new();
    let mut start: Option<f64> = None;
    for (&ti, &a) in t.iter().zip(on) {
        match (a > 0.5, start) {
            (true, None) => start = Some(ti),
            (false, Some(s)) => {
                spans.push((s, ti));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(&last)) = (start, t.last()) {
        spans.push((s, last));
    }
    spans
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
#[derive(Debug, Clone, Default)]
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
    /// Data y range (data units, also on a log axis).
    pub y_range: (f64, f64),
    /// The y axis mapping.
    pub y_scale: YScale,
    /// Lines.
    pub series: Vec<Series>,
    /// Vertical markers.
    pub markers: Vec<Marker>,
    /// Integer y ticks (mode ids, counts).
    pub integer_y: bool,
    /// Categorical x axis: label `x_categories[i]` at x = i (empty: numeric axis).
    pub x_categories: Vec<String>,
    /// Shaded intervals, drawn under everything else.
    pub bands: Vec<Band>,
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
    Triangle,
    Band,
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
            Glyph::Triangle => {
                let (hw, h) = TICK_TRIANGLE;
                area.draw(&Polygon::new(
                    vec![
                        (x + 16 - hw, y - h / 2),
                        (x + 16 + hw, y - h / 2),
                        (x + 16, y + h / 2),
                    ],
                    color.filled(),
                ))
                .map_err(de)?;
            }
            Glyph::Bar => {
                area.draw(&Rectangle::new(
                    [(x + 6, y - 8), (x + 26, y + 8)],
                    color.mix(0.55).filled(),
                ))
                .map_err(de)?;
            }
            Glyph::Band => {
                area.draw(&Rectangle::new(
                    [(x, y - 9), (x + 32, y + 9)],
                    band_fill(*color).filled(),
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

fn marker_legend(markers: &[Marker]) -> Vec<LegendItem> {
    MarkerKind::ALL
        .into_iter()
        .filter(|kind| markers.iter().any(|m| m.kind == *kind))
        .map(|kind| (kind.label().to_string(), kind.line_color(), kind.glyph()))
        .collect()
}

/// The light colour a band is filled with.
fn band_fill(c: RGBColor) -> RGBAColor {
    c.mix(0.18)
}

fn panel_legend(p: &Panel, with_markers: bool) -> Vec<LegendItem> {
    let bands = p
        .bands
        .iter()
        .filter(|b| !b.label.is_empty() && !b.spans.is_empty())
        .map(|b| (b.label.clone(), b.color, Glyph::Band));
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
        .chain(bands)
        .collect();
    if with_markers {
        items.extend(marker_legend(&p.markers));
    }
    items
}

fn pixel_info(name: &str, x: (f64, f64), y: (f64, f64), px: (Range<i32>, Range<i32>)) -> PanelInfo {
    PanelInfo {
        name: name.to_string(),
        x_range: x,
        y_range: y,
        y_log: false,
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
        let sc = p.y_scale;
        let (y0, y1) = (sc.to_axis(p.y_range.0), sc.to_axis(p.y_range.1));
        let ax = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
            pts.iter().map(|&(x, y)| (x, sc.to_axis(y))).collect()
        };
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
        // A log axis is labelled at the powers of ten only.
        let decade_fmt = |v: &f64| {
            if (v - v.round()).abs() < 1e-6 {
                tick(&10f64.powi(v.round() as i32))
            } else {
                String::new()
            }
        };
        if p.integer_y {
            let n = ((y1 - y0).ceil() as usize).clamp(2, 12);
            mesh.y_labels(n * 2 + 1).y_label_formatter(&int_fmt);
        } else if sc.is_log() {
            let n = ((y1 - y0).ceil() as usize).clamp(2, 14);
            mesh.y_labels(n + 1).y_label_formatter(&decade_fmt);
        }
        if !p.x_categories.is_empty() {
            mesh.x_labels(2 * p.x_categories.len() + 1)
                .x_label_formatter(&cat_fmt)
                .disable_x_mesh();
        }
        mesh.draw().map_err(de)?;
        for b in &p.bands {
            let fill = band_fill(b.color).filled();
            chart
                .draw_series(b.spans.iter().filter_map(|&(s0, s1)| {
                    let (s0, s1) = (s0.max(x0), s1.min(x1));
                    (s1 > s0).then(|| Rectangle::new([(s0, y0), (s1, y1)], fill))
                }))
                .map_err(de)?;
        }
        for m in ordered(&p.markers) {
            if m.t >= x0 && m.t <= x1 && m.kind.tick_only() {
                let (hw, h) = TICK_TRIANGLE;
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((m.t, y1))
                            + Polygon::new(
                                vec![(-hw, 0), (hw, 0), (0, h)],
                                m.kind.line_color().filled(),
                            ),
                    ))
                    .map_err(de)?;
            } else if m.t >= x0 && m.t <= x1 {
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
                let base = sc.to_axis(0.0).clamp(y0, y1);
                let fill = s.color.mix(0.55 * s.opacity).filled();
                let edge = ShapeStyle::from(&s.color).stroke_width(1);
                for &(x, y) in ax(&s.points)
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
                    let (lo, hi) = (sc.to_axis(lo), sc.to_axis(hi));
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
                        ax(&s.points)
                            .iter()
                            .filter(|(x, y)| x.is_finite() && y.is_finite())
                            .map(|&pt| Circle::new(pt, 4, st.filled())),
                    )
                    .map_err(de)?;
                continue;
            }
            for seg in segments(&ax(&s.points)) {
                if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(seg, 8, 5, st))
                        .map_err(de)?;
                } else {
                    chart.draw_series(LineSeries::new(seg, st)).map_err(de)?;
                }
            }
        }
        infos.push(PanelInfo {
            y_log: sc.is_log(),
            ..pixel_info(
                &p.name,
                p.x_range,
                p.y_range,
                chart.plotting_area().get_pixel_range(),
            )
        });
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

/// Colours of the heatmap's lookup table.
const HEAT_LUT: usize = 1024;

/// Draws a space-time heatmap (time on x, position on y) with a colour bar: the nearest sample
/// of `h.field` per pixel, viridis over the padded value range.
pub fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    h: &Heatmap<'_>,
) -> Result<Vec<PanelInfo>, String> {
    root.fill(&WHITE).map_err(de)?;
    let root = root.titled(&h.title, font(TITLE_PX)).map_err(de)?;
    let (w, hh) = root.dim_in_pixel();
    let items = marker_legend(&h.markers);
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
    // The nearest sample of each pixel column (time) and row (position), once; the colour
    // from a lookup table of HEAT_LUT viridis colours (the value quantized to 1/(HEAT_LUT - 1)
    // of the colour range: below what a PNG's 8-bit channels resolve).
    let ti: Vec<usize> = (0..pw)
        .map(|px| data::nearest(&f.t, t0 + (px as f64 + 0.5) / pw as f64 * (t1 - t0)))
        .collect();
    let nx = f.x.len();
    let lut: Vec<RGBColor> = (0..HEAT_LUT)
        .map(|i| {
            let u = i as f64 / (HEAT_LUT - 1) as f64;
            ViridisRGB.get_color_normalized(lo + u * (hi - lo), lo, hi)
        })
        .collect();
    let span = if hi > lo { hi - lo } else { 1.0 };
    for py in 0..ph {
        let x = x1 - (py as f64 + 0.5) / ph as f64 * (x1 - x0);
        let j = data::nearest(&f.x, x);
        for (px, &i) in ti.iter().enumerate() {
            let v = f.values[i * nx + j] * h.scale;
            let c = if v.is_finite() {
                let u = ((v - lo) / span).clamp(0.0, 1.0);
                lut[(u * (HEAT_LUT - 1) as f64).round() as usize]
            } else {
                RGBColor(160, 160, 160)
            };
            pa.draw_pixel((px as i32, py), &c).map_err(de)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_statistic_up_to_ten_thresholds_stays_linear_from_zero() {
        let pts = [(0.0, 0.0), (1.0, 0.3), (2.0, 1.39)];
        let (sc, (lo, hi)) = statistic_axis(&[&pts], Some(0.14));
        assert_eq!(sc, YScale::Linear);
        assert!(lo.abs() < f64::EPSILON && (hi - 1.39 * 1.08).abs() < 1e-12);
        // The threshold is on the axis even when the statistic stays below it.
        let (_, (_, hi)) = statistic_axis(&[&pts[..2]], Some(0.5));
        assert!((hi - 0.54).abs() < 1e-12);
    }

    #[test]
    fn a_statistic_past_ten_thresholds_goes_on_a_log_axis_three_decades_below_the_threshold() {
        // The nonlinear bank: zeros, a pre-alarm statistic near 1, 2e4 after the alarm.
        let pts = [(0.0, 0.0), (1.0, 1e-7), (2.0, 1.3), (3.0, 2.2e4)];
        let (sc, (lo, hi)) = statistic_axis(&[&pts], Some(276.0));
        assert_eq!(sc, YScale::Log { floor: 0.1 });
        assert!((lo - 0.1).abs() < 1e-15);
        assert!(hi > 2.2e4 && hi < 3.0e4);
        assert!(
            (sc.to_axis(0.0) - (-1.0)).abs() < 1e-12,
            "zero sits on the floor"
        );
        assert!((sc.to_axis(1000.0) - 3.0).abs() < 1e-12);
        assert!((sc.from_axis(sc.to_axis(276.0)) - 276.0).abs() < 1e-9);
        assert!(sc.to_axis(f64::NAN).is_nan());
        // Values that never come near the floor raise it to their own decade.
        let pts = [(0.0, 5.0), (1.0, 3.0e4)];
        let (sc, _) = statistic_axis(&[&pts], Some(276.0));
        assert_eq!(sc, YScale::Log { floor: 1.0 });
    }

    #[test]
    fn on_spans_run_from_the_first_sample_on_to_the_next_one_off() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(
            on_spans(&t, &[0.0, 1.0, 1.0, 0.0, 1.0, 1.0]),
            [(1.0, 3.0), (4.0, 5.0)]
        );
        assert!(on_spans(&t, &[0.0; 6]).is_empty());
    }
}
