//! The output directory of a campaign before any case runs: resumed only by the same spec,
//! never silently replaced, cleared only with `--force`.

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use rampguard_schema::SpecFile;

use super::engine::OPERATING_POINT_FILE;
use super::integrity::{FieldDiff, SpecDiff, differences, shard_text};
use super::jsonl::{Expected, check_hashes, cut_bad_lines, read_lines};
use super::output::OUTPUT_FILES;
use super::{CampaignError, io_err};

/// What a campaign writes into its directory (and `--force` removes): [`OUTPUT_FILES`],
/// `spec.json` and the operating points.
pub fn campaign_files() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = OUTPUT_FILES.to_vec();
    v.extend(["spec.json", OPERATING_POINT_FILE]);
    v
}

/// What [`prepare`] found in the directory.
#[derive(Debug, Clone, Default)]
pub struct Prepared {
    /// Indices of the cases already recorded (resume).
    pub done: BTreeSet<usize>,
    /// Bad lines cut from `cases.jsonl` (resume).
    pub bad_lines: usize,
    /// Why they were bad (`2 a case recorded twice, ...`).
    pub bad_reasons: String,
}

/// Reads a directory's `spec.json` (`None` when there is none).
pub fn read_spec_file(dir: &Path) -> Result<Option<SpecFile>, CampaignError> {
    let p = dir.join("spec.json");
    if !p.exists() {
        return Ok(None);
    }
    let t = std::fs::read_to_string(&p).map_err(|e| io_err("read", &p, e))?;
    serde_json::from_str(&t)
        .map(Some)
        .map_err(|e| io_err("parse", &p, e))
}

/// The differences of `there` from `here`, the shard included.
fn full_differences(there: &SpecFile, here: &SpecFile) -> SpecDiff {
    let mut d = differences(there, here);
    if there.shard != here.shard {
        d.fields.push(FieldDiff {
            field: "shard".into(),
            there: shard_text(there.shard),
            here: shard_text(here.shard),
        });
    }
    d
}

/// Makes `dir` ready for the campaign `here`:
/// - `force`: removes what a campaign writes ([`campaign_files`]); nothing else is touched.
/// - `resume`: the directory's `spec.json` (if any) must equal `here` in every field and the
///   shard, else [`CampaignError::ResumeDiffers`]; every `cases.jsonl` record must carry `here`'s
///   hash, else [`CampaignError::ForeignRecord`]; bad lines (unreadable ones, and records that
///   are not one of the `expected` cases of the shard, or repeat one:
///   [`super::jsonl::Lines::refuse_strays`]) are cut away (counted in [`Prepared::bad_lines`])
///   and the recorded indices returned.
/// - neither: a directory with a `spec.json` is refused, [`CampaignError::OtherCampaign`] for
///   another spec, [`CampaignError::SameCampaign`] for the same one.
///
/// A `cases.jsonl` without `spec.json` is refused ([`CampaignError::NoSpec`]) unless `force`.
pub fn prepare(
    dir: &Path,
    here: &SpecFile,
    expected: &HashMap<usize, Expected>,
    resume: bool,
    force: bool,
) -> Result<Prepared, CampaignError> {
    if force {
        remove_campaign_files(dir)?;
        return Ok(Prepared::default());
    }
    let jsonl = dir.join("cases.jsonl");
    let Some(there) = read_spec_file(dir)? else {
        if jsonl.exists() {
            return Err(CampaignError::NoSpec {
                dir: dir.to_path_buf(),
            });
        }
        return Ok(Prepared::default());
    };
    let diff = full_differences(&there, here);
    if !resume {
        return Err(if diff.is_empty() {
            CampaignError::SameCampaign {
                dir: dir.to_path_buf(),
            }
        } else {
            CampaignError::OtherCampaign {
                dir: dir.to_path_buf(),
                diff,
            }
        });
    }
    if !diff.is_empty() {
        return Err(CampaignError::ResumeDiffers {
            path: dir.join("spec.json"),
            diff,
        });
    }
    let mut lines = read_lines(&jsonl)?;
    check_hashes(
        &jsonl,
        &lines,
        here.spec_hash.as_deref().unwrap_or_default(),
    )?;
    lines.refuse_strays(expected);
    cut_bad_lines(&jsonl, &lines)?;
    Ok(Prepared {
        done: lines.records.iter().map(|r| r.index).collect(),
        bad_lines: lines.bad.len(),
        bad_reasons: lines.reasons_text(),
    })
}

/// Makes `dir` ready for a merge that writes the campaign `here` (the shards' spec, no shard):
/// - `force`, or a directory that holds `here` already (an earlier merge of these shards):
///   what a campaign writes is removed, so no stale file of the earlier merge is left;
/// - a directory holding another campaign ([`CampaignError::OtherCampaign`], naming the first
///   differing field) or a `cases.jsonl` without `spec.json` ([`CampaignError::NoSpec`]) is
///   refused, and nothing is written.
pub fn prepare_merge(dir: &Path, here: &SpecFile, force: bool) -> Result<(), CampaignError> {
    if !force {
        match read_spec_file(dir)? {
            Some(there) => {
                let diff = full_differences(&there, here);
                if !diff.is_empty() {
                    return Err(CampaignError::OtherCampaign {
                        dir: dir.to_path_buf(),
                        diff,
                    });
                }
            }
            None if dir.join("cases.jsonl").exists() => {
                return Err(CampaignError::NoSpec {
                    dir: dir.to_path_buf(),
                });
            }
            None => {}
        }
    }
    remove_campaign_files(dir)
}

/// Removes what a campaign writes ([`campaign_files`]) from `dir`; nothing else is touched.
fn remove_campaign_files(dir: &Path) -> Result<(), CampaignError> {
    for f in campaign_files() {
        let p = dir.join(f);
        crate::fsio::remove_entry(&p).map_err(|e| io_err("remove", &p, e))?;
    }
    Ok(())
}

/// `path` made absolute and free of `.`, `..` and symbolic links; for a path that does not
/// exist yet, its nearest existing ancestor is canonicalized and the rest appended.
pub fn canonical(path: &Path) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    match (path.parent(), path.file_name()) {
        (Some(parent), Some(name)) => {
            let parent = if parent.as_os_str().is_empty() {
                Path::new(".")
            } else {
                parent
            };
            canonical(parent).join(name)
        }
        _ => path.to_path_buf(),
    }
}
