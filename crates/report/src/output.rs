//! What a report writes: the plot files (through `Output`), `report.html`, and the record of
//! both that the renderers return ([`RenderedReport`]).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::ReportError;
use crate::plots::{self, Panel};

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
    /// The y axis is logarithmic (base 10) between `y_range.0 > 0` and `y_range.1`.
    pub y_log: bool,
    /// Pixel columns of the plotting area [start, end).
    pub pixel_x: (i32, i32),
    /// Pixel rows of the plotting area [start, end), top to bottom.
    pub pixel_y: (i32, i32),
}

impl PanelInfo {
    /// Data y value at pixel row `py` (linear, or logarithmic when [`PanelInfo::y_log`]).
    pub fn y_at_pixel(&self, py: f64) -> f64 {
        let (top, bottom) = (self.pixel_y.0 as f64, self.pixel_y.1 as f64);
        let (lo, hi) = if self.y_log {
            (self.y_range.0.log10(), self.y_range.1.log10())
        } else {
            self.y_range
        };
        let a = hi - (py - top) / (bottom - top) * (hi - lo);
        if self.y_log { 10f64.powf(a) } else { a }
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

/// What [`render_run`](crate::render_run) (or the campaign and design renderers) wrote.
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

/// Writes `text` to `path`, or an error naming the file.
pub(crate) fn write_file(path: &Path, text: &str) -> Result<(), ReportError> {
    std::fs::write(path, text).map_err(|e| ReportError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// The plots of one report as they are written into `dir/plots`, and those skipped.
pub(crate) struct Output {
    dir: PathBuf,
    pub(crate) plots: Vec<Plot>,
    pub(crate) skipped: Vec<(String, String)>,
}

impl Output {
    /// Creates `dir/plots`.
    pub(crate) fn new(dir: &Path) -> Result<Self, ReportError> {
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

    /// Writes the page to `html` and returns what was written.
    pub(crate) fn finish(self, html: PathBuf, page: &str) -> Result<RenderedReport, ReportError> {
        write_file(&html, page)?;
        Ok(RenderedReport {
            html,
            plots: self.plots,
            skipped: self.skipped,
        })
    }

    /// Draws plot `name` with `draw` into `plots/name.{png,svg}` and records it.
    pub(crate) fn write<F>(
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

    /// Records that plot `name` was not drawn, and why.
    pub(crate) fn skip(&mut self, name: &str, why: impl Into<String>) {
        self.skipped.push((name.to_string(), why.into()));
    }
}

/// Where a drawing goes.
pub(crate) struct PlotTarget<'a> {
    pub(crate) path: &'a Path,
    pub(crate) size: (u32, u32),
    format: PlotFormat,
}

impl PlotTarget<'_> {
    /// Draws stacked line-chart panels in this target's format.
    pub(crate) fn line_chart(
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
