//! Plots and an HTML report drawn from a saved rampguard run, campaign or design directory.
//!
//! The crate is a pure function of files: it reads the typed output contract
//! ([`rampguard_schema::Summary`] from `summary.json`, [`rampguard_schema::CampaignReport`] from
//! `campaign.json`, [`rampguard_design::DesignReport`] from `design.json`, with serde) and the
//! CSV tables (`timeseries.csv`, `fields.csv`, `cases.csv`, by header name), and writes
//! `plots/*.png|svg` and `report.html` next to them. Nothing is re-derived: every figure on a
//! page is a field the simulation wrote. It does not depend on the simulation crate, so
//! `rampguard report DIR` can redraw any saved run.
//!
//! Layout: [`run`] (a run and its figures), [`campaign`], [`design`], [`output`] (the plot
//! writer and what was written), [`format`](mod@format) (numbers and units as text),
//! [`statistic`] (what a detector kind's statistic is called and measured in), [`data`] (the
//! CSV tables), [`plots`] (drawing), `html` (page pieces).
//!
//! Units: the files are SI (m, s, veh, veh/m, veh/s, m/s); `summary.json` carries a `units`
//! map that the run page shows in its tables. Plots show density in veh/km, flows in veh/h,
//! speeds in m/s, spacing in m, queue in veh, time in s.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::FontStyle;
use serde::de::DeserializeOwned;

pub mod campaign;
pub mod data;
pub mod design;
pub mod format;
mod html;
pub mod output;
pub mod plots;
pub mod run;
pub mod statistic;

pub use campaign::render_campaign;
pub use design::render_design;
pub use format::fmt_num;
pub use output::{PanelInfo, Plot, PlotFormat, RenderedReport};
pub use run::render_run;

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
    /// A JSON file is not valid JSON (serde_json's reason, with line and column).
    #[error("bad JSON in {path}: {reason}")]
    Json {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A JSON file is valid JSON but does not match the output contract: a field is missing or
    /// has the wrong type or value.
    #[error("{path}: field `{field}`: {reason}")]
    Field {
        /// The file.
        path: PathBuf,
        /// Path of the field, e.g. `seed` or `groups[2].detection.lo` (`(top level)` for the
        /// document itself, e.g. when one of its fields is missing).
        field: String,
        /// serde's reason, with line and column (a missing field is named here).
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

/// Reads `path` and deserializes it as `T` (a type of the output contract). Invalid JSON is a
/// [`ReportError::Json`]; valid JSON that does not match `T` is a [`ReportError::Field`] naming
/// the field's path (serde's own message names a missing field but not a mistyped one).
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, ReportError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReportError::Read {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let json_err = |e: serde_json::Error| ReportError::Json {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let mut de = serde_json::Deserializer::from_str(&text);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        if !inner.is_data() {
            return json_err(inner);
        }
        ReportError::Field {
            path: path.to_path_buf(),
            field: if field == "." {
                "(top level)".into()
            } else {
                field
            },
            reason: inner.to_string(),
        }
    })?;
    // Nothing but whitespace after the document.
    de.end().map_err(json_err)?;
    Ok(value)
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
