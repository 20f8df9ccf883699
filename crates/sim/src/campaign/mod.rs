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
//! - [`statistics`] (pure over [`CaseRecord`]s), [`roc_of`], [`write_outputs`], [`merge()`]; the
//!   output tables ([`cases_table`], [`roc_table`]) are built once as typed columns and written as
//!   CSV (and, with the `parquet` feature, as Parquet).
//!
//! The ROC always uses the threshold rule on `r` (whatever the scenario's rule): a twin raises a
//! false alarm at threshold `J` when `max r > J` after the warm-up; an attacked run detects when
//! `max r > J` over `[max(effective, warm-up), t_end]`. The causal operating characteristic
//! (not a ROC, no area) counts an attacked run as detected at `J` only when `max r > J` from
//! `earliest_visible_s` and never before it: an early alarm is a miss.

pub mod calcache;
pub mod engine;
pub mod hourly;
pub mod integrity;
pub mod jsonl;
pub mod merge;
pub mod outdir;
pub mod output;
pub mod record;
pub mod regime;
pub mod spec;
pub mod stats;

use std::path::{Path, PathBuf};

pub use engine::{CampaignRun, Phase, Progress, RunOptions, run_campaign};
pub use integrity::{SpecDiff, code_version, spec_file, spec_hash};
pub use merge::{merge, merge_shards};
pub use output::{
    Marks, OUTPUT_FILES, cases_csv, cases_table, finalize, finalize_run, roc_table, write_outputs,
    write_outputs_marked,
};
pub use rampguard_schema::campaign::quantile;
pub use rampguard_schema::{
    CampaignReport, CaseRecord, Distribution, GroupStats, RocPoint, SpecFile, Timings,
};
pub use record::read_records;
pub use spec::{CampaignSpec, Case, MAX_CASES, Seeds};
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
    /// Two shards of one spec hash calibrated different operating points.
    #[error(
        "merge: {} differs from {} (shards of one spec calibrate the same operating points)",
        path.display(),
        first.display()
    )]
    OperatingPointsDiffer {
        /// The shard's operating-point file.
        path: PathBuf,
        /// The first shard's.
        first: PathBuf,
    },
    /// `--resume` into a directory whose `spec.json` is of another spec (or shard).
    #[error("--resume: {} differs at {diff}", path.display())]
    ResumeDiffers {
        /// The existing `spec.json`.
        path: PathBuf,
        /// How it differs ("there") from the new spec ("here").
        diff: SpecDiff,
    },
    /// A directory holds another campaign (no `--resume`, no `--force`).
    #[error(
        "{} holds another campaign (its spec.json differs at {diff}): use --force to replace \
         it, or another --out",
        dir.display()
    )]
    OtherCampaign {
        /// The output directory.
        dir: PathBuf,
        /// How its spec differs ("there") from the new one ("here").
        diff: SpecDiff,
    },
    /// A directory already holds this campaign (no `--resume`, no `--force`).
    #[error(
        "{} already holds this campaign: add --resume to complete it, or --force to start over",
        dir.display()
    )]
    SameCampaign {
        /// The output directory.
        dir: PathBuf,
    },
    /// A directory has a `cases.jsonl` but no `spec.json`: whose cases they are is unknown.
    #[error(
        "{} has a cases.jsonl but no spec.json: use --force to replace it, or another --out",
        dir.display()
    )]
    NoSpec {
        /// The output directory.
        dir: PathBuf,
    },
    /// A record of `cases.jsonl` carries another spec hash than the directory's spec.
    #[error(
        "{}: the record of case {index} has spec_hash {}, not {expected}: it is of another \
         campaign or version",
        path.display(),
        found.as_deref().unwrap_or("none")
    )]
    ForeignRecord {
        /// The `cases.jsonl`.
        path: PathBuf,
        /// The record's case index.
        index: usize,
        /// Its spec hash (none: an older version's line).
        found: Option<String>,
        /// The spec's hash.
        expected: String,
    },
    /// `merge` got no shard directory.
    #[error("merge: needs at least one shard directory")]
    NoShards,
    /// `merge --out` is one of its inputs.
    #[error("merge: --out {} is one of the shard directories", dir.display())]
    OutputIsInput {
        /// The shard directory (as given).
        dir: PathBuf,
    },
    /// A shard's `spec.json` has no hash (an older version wrote it).
    #[error("merge: {} has no spec_hash (an older rampguard wrote it): run that shard again", path.display())]
    NoSpecHash {
        /// The `spec.json`.
        path: PathBuf,
    },
    /// A shard's `spec.json` does not say which cases the campaign has (no resolved spec, or
    /// one that does not read): its records cannot be checked.
    #[error(
        "merge: {} does not describe its campaign's cases (no resolved spec, or one that does \
         not read): run that shard again",
        path.display()
    )]
    NoCases {
        /// The `spec.json`.
        path: PathBuf,
    },
    /// Shards split the campaign into different numbers of shards.
    #[error(
        "merge: {} is a shard of {n}, {} a shard of {first_n}",
        dir.display(),
        first.display()
    )]
    ShardCount {
        /// The shard directory.
        dir: PathBuf,
        /// Its number of shards.
        n: usize,
        /// The first shard directory.
        first: PathBuf,
        /// Its number of shards.
        first_n: usize,
    },
    /// Two directories are the same shard.
    #[error(
        "merge: {} and {} are both shard {}/{}",
        dir.display(),
        other.display(),
        shard.0,
        shard.1
    )]
    DuplicateShard {
        /// The later directory.
        dir: PathBuf,
        /// The earlier one.
        other: PathBuf,
        /// The shard `(i, n)`.
        shard: (usize, usize),
    },
    /// Shards are missing (without `--partial`).
    #[error(
        "merge: shard {} of {n} missing (merge --partial merges the shards there are)",
        missing.iter().map(|i| format!("{i}/{n}")).collect::<Vec<_>>().join(", ")
    )]
    MissingShards {
        /// The missing shards' numbers.
        missing: Vec<usize>,
        /// The number of shards.
        n: usize,
    },
    /// A shard is of another spec than the first.
    #[error(
        "merge: {} is not of the campaign of {}: its spec.json differs at {diff} (there: the \
         former, here: the latter)",
        dir.display(),
        first.display()
    )]
    ShardSpecDiffers {
        /// The shard directory.
        dir: PathBuf,
        /// The first shard directory.
        first: PathBuf,
        /// How `dir`'s spec ("there") differs from `first`'s ("here").
        diff: SpecDiff,
    },
    /// A shard stopped at `--limit` (without `--partial`).
    #[error(
        "merge: {} stopped at --limit ({done} of its {expected} cases): resume it without \
         --limit, or merge --partial",
        dir.display()
    )]
    LimitedShard {
        /// The shard directory.
        dir: PathBuf,
        /// Its recorded cases.
        done: usize,
        /// The cases of the shard.
        expected: usize,
    },
    /// A shard lacks cases (interrupted; without `--partial`).
    #[error(
        "merge: {} has {done} of its {expected} cases: resume it, or merge --partial",
        dir.display()
    )]
    IncompleteShard {
        /// The shard directory.
        dir: PathBuf,
        /// Its recorded cases.
        done: usize,
        /// The cases of the shard.
        expected: usize,
    },
    /// The output directory is being written by another process (or cannot be locked).
    #[error(transparent)]
    Locked(#[from] crate::fsio::LockError),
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
