//! Monte Carlo campaigns: many seeded cases (an attacked run and its nominal twin each), run in
//! parallel, streamed to disk, summarized per group with intervals and an ROC.
//!
//! - [`CampaignSpec`]: a base scenario and axes (`seeds`, any scenario path -> list of values),
//!   the product of the axes or a seeded random sample of it ([`CampaignSpec::cases`]).
//! - [`run_campaign`]: the engine. Case `i` uses seed `derived_seed(campaign seed, seed index)`,
//!   so its result depends on neither threads, shard nor order. Cases that share a seed and all
//!   non-`attack.*` axis values share one nominal twin, simulated once; each attacked run is
//!   forked from its twin just before the attack can act (`run_until`, `clone`, `set_attack`), so
//!   the common prefix is simulated once. Every finished case is appended to `cases.jsonl`
//!   (flushed), so `resume` skips what an interrupted campaign finished.
//! - [`statistics`] (pure over [`CaseRecord`]s), [`roc_of`], [`write_outputs`], [`merge`]; the
//!   output tables ([`cases_table`], [`roc_table`]) are built once as typed columns and written as
//!   CSV (and, with the `parquet` feature, as Parquet).
//!
//! The ROC always uses the threshold rule on `r` (whatever the scenario's rule): a twin raises a
//! false alarm at threshold `J` when `max r > J` after the warm-up; an attacked run detects when
//! `max r > J` over `[max(effective, warm-up), t_end]` (causal ROC: from `earliest_visible_s`).

pub mod engine;
pub mod output;
pub mod record;
pub mod spec;
pub mod stats;

use std::path::{Path, PathBuf};

pub use engine::{CampaignRun, RunOptions, run_campaign};
pub use output::{OUTPUT_FILES, cases_csv, cases_table, finalize, merge, roc_table, write_outputs};
pub use rampguard_schema::campaign::quantile;
pub use rampguard_schema::{
    CampaignReport, CaseRecord, Distribution, GroupStats, RocPoint, SpecFile, Timings,
};
pub use record::read_records;
pub use spec::{CampaignSpec, Case, Seeds};
pub use stats::{RocKind, auc, group_name, group_stats, roc_kind, roc_of, statistics};

use crate::scenario::ScenarioError;
use crate::simulation::SimError;

/// Why a campaign could not run (a failed case is not an error: it is recorded).
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// A key of the campaign file is wrong.
    #[error("campaign file: {key}: {message}")]
    Spec {
        /// The key (`base`, `axes.seeds`, ...).
        key: String,
        /// What is wrong with it.
        message: String,
    },
    /// The base scenario or an axis value does not give a valid scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A scenario of the campaign is refused (validation).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A command-line option is out of range (`--shard`, `--threads`, ...).
    #[error("--{option} {value}: {rule}")]
    Option {
        /// The option's name, without dashes.
        option: &'static str,
        /// The value given.
        value: String,
        /// The rule.
        rule: String,
    },
    /// A directory holds the results of another campaign, or shards do not fit together.
    #[error("{path}: {message}")]
    Mismatch {
        /// The directory or file.
        path: PathBuf,
        /// What differs.
        message: String,
    },
    /// Reading or writing the output directory.
    #[error("cannot {action} {}: {message}", path.display())]
    Io {
        /// What was attempted (`read`, `write`, ...).
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The I/O error.
        message: String,
    },
}

pub(crate) fn io_err(action: &'static str, p: &Path, e: impl std::fmt::Display) -> CampaignError {
    CampaignError::Io {
        action,
        path: p.to_path_buf(),
        message: e.to_string(),
    }
}
