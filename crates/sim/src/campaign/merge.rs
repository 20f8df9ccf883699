//! The merge of shard directories: shards `1..=n` each exactly once, of one spec hash, each
//! complete, unless `partial` (then `campaign.json` says `partial: true`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rampguard_schema::{CampaignReport, CaseRecord, SpecFile, Timings};

use super::engine::OPERATING_POINT_FILE;
use super::integrity::{differences, spec_cases};
use super::jsonl::{check_hashes, expected, read_lines};
use super::outdir::{canonical, prepare_merge};
use super::output::{Marks, read_operating_points, read_spec, write_outputs_marked};
use super::{CampaignError, io_err};

/// [`merge_shards`] of complete shards only (`partial` false), into a directory that holds no
/// other campaign (`force` false).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<CampaignReport, CampaignError> {
    merge_shards(dirs, out, false, false)
}

/// A shard directory as merge reads it.
struct Shard {
    dir: PathBuf,
    spec: SpecFile,
    /// `(i, n)`; a whole campaign is shard `1/1`.
    shard: (usize, usize),
}

/// Checks the shards against each other before reading any record: `out` is none of them
/// (canonical paths); each `spec.json` has a hash, all the same (else the first differing
/// field is named), all of the same `n`; no shard twice; without `partial`, none missing.
fn check_shards(dirs: &[PathBuf], out: &Path, partial: bool) -> Result<Vec<Shard>, CampaignError> {
    if dirs.is_empty() {
        return Err(CampaignError::NoShards);
    }
    let out_c = canonical(out);
    let mut shards: Vec<Shard> = Vec::new();
    for d in dirs {
        if canonical(d) == out_c {
            return Err(CampaignError::OutputIsInput { dir: d.clone() });
        }
        let spec = read_spec(d)?;
        if spec.spec_hash.is_none() {
            return Err(CampaignError::NoSpecHash {
                path: d.join("spec.json"),
            });
        }
        let shard = spec.shard.unwrap_or((1, 1));
        shards.push(Shard {
            dir: d.clone(),
            spec,
            shard,
        });
    }
    let first = &shards[0];
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    for s in &shards {
        if s.shard.1 != first.shard.1 {
            return Err(CampaignError::ShardCount {
                dir: s.dir.clone(),
                n: s.shard.1,
                first: first.dir.clone(),
                first_n: first.shard.1,
            });
        }
        if s.spec.spec_hash != first.spec.spec_hash {
            return Err(CampaignError::ShardSpecDiffers {
                dir: s.dir.clone(),
                first: first.dir.clone(),
                diff: differences(&s.spec, &first.spec),
            });
        }
        if let Some(other) = seen.insert(s.shard.0, &s.dir) {
            return Err(CampaignError::DuplicateShard {
                dir: s.dir.clone(),
                other: other.to_path_buf(),
                shard: s.shard,
            });
        }
    }
    let n = first.shard.1;
    let missing: Vec<usize> = (1..=n).filter(|i| !seen.contains_key(i)).collect();
    if !partial && !missing.is_empty() {
        return Err(CampaignError::MissingShards { missing, n });
    }
    Ok(shards)
}

/// Combines shard directories (their `cases.jsonl`) into `out`: `spec.json` (the shards', no
/// shard), `cases.jsonl`, the operating points and the [`super::write_outputs`] files. Refused
/// (nothing written): see `check_shards`; a record of another spec hash; without `partial`,
/// a shard missing cases ([`CampaignError::LimitedShard`] when `--limit` stopped it,
/// [`CampaignError::IncompleteShard`] otherwise); shards with different operating points.
/// With `partial`, `campaign.json` has `partial: true` when a shard or a case is missing. Bad
/// lines of the shards are left out and counted in `bad_lines`. Timings: cases, simulations and
/// wall time summed, threads the largest. `out` holding another campaign is refused unless
/// `force` ([`super::outdir::prepare_merge`]).
pub fn merge_shards(
    dirs: &[PathBuf],
    out: &Path,
    partial: bool,
    force: bool,
) -> Result<CampaignReport, CampaignError> {
    let shards = check_shards(dirs, out, partial)?;
    let first = &shards[0];
    let sf = first.spec.clone();
    let hash = sf.spec_hash.clone().unwrap_or_default();
    let n = first.shard.1;
    let (cspec, all_cases) = spec_cases(&sf).ok_or_else(|| CampaignError::NoCases {
        path: first.dir.join("spec.json"),
    })?;
    let mut recs: Vec<CaseRecord> = Vec::new();
    let mut bad_lines = 0;
    let mut incomplete = shards.len() < n;
    let mut t = Timings::default();
    for s in &shards {
        let path = s.dir.join("cases.jsonl");
        let mut lines = read_lines(&path)?;
        check_hashes(&path, &lines, &hash)?;
        let i = s.shard.0;
        // a record must be one of this shard's cases, as run, once
        let shard_cases: Vec<_> = all_cases
            .iter()
            .filter(|c| c.index % n == i - 1)
            .cloned()
            .collect();
        lines.refuse_strays(&expected(&cspec, &shard_cases));
        bad_lines += lines.bad.len();
        let expected = shard_cases.len();
        let done = lines.records.len();
        if done < expected {
            if !partial {
                return Err(if s.spec.limited {
                    CampaignError::LimitedShard {
                        dir: s.dir.clone(),
                        done,
                        expected,
                    }
                } else {
                    CampaignError::IncompleteShard {
                        dir: s.dir.clone(),
                        done,
                        expected,
                    }
                });
            }
            incomplete = true;
        }
        recs.extend(lines.records);
        if let Ok(text) = std::fs::read_to_string(s.dir.join("campaign.json"))
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
            && let Some(ti) = v
                .get("timings")
                .and_then(|x| serde_json::from_value::<Timings>(x.clone()).ok())
        {
            t.cases += ti.cases;
            t.simulations += ti.simulations;
            t.wall_s += ti.wall_s;
            t.threads = t.threads.max(ti.threads);
        }
    }
    t.cases_per_second = if t.wall_s > 0.0 {
        t.cases as f64 / t.wall_s
    } else {
        0.0
    };
    // every shard calibrated the same operating points (a deterministic function of the spec)
    let cal = read_operating_points(&first.dir)?;
    for s in &shards[1..] {
        if read_operating_points(&s.dir)? != cal {
            return Err(CampaignError::OperatingPointsDiffer {
                path: s.dir.join(OPERATING_POINT_FILE),
                first: first.dir.join(OPERATING_POINT_FILE),
            });
        }
    }
    let merged = SpecFile {
        shard: None,
        limited: false,
        ..sf
    };
    // the merged directory is written by this process alone from here on (created only now:
    // a refused merge writes nothing)
    let _lock = crate::fsio::DirLock::acquire(out)?;
    prepare_merge(out, &merged, force)?;
    recs.sort_by_key(|r| r.index);
    let write = |name: &str, text: String| -> Result<(), CampaignError> {
        let p = out.join(name);
        crate::fsio::write_atomic(&p, text).map_err(|e| io_err("write", &p, e))
    };
    write(
        "spec.json",
        serde_json::to_string_pretty(&merged).unwrap_or_default() + "\n",
    )?;
    let mut jl = String::new();
    for r in &recs {
        jl.push_str(&serde_json::to_string(r).unwrap_or_default());
        jl.push('\n');
    }
    write("cases.jsonl", jl)?;
    write(
        OPERATING_POINT_FILE,
        serde_json::to_string_pretty(&cal).unwrap_or_default() + "\n",
    )?;
    let marks = Marks {
        partial: incomplete,
        bad_lines,
    };
    write_outputs_marked(out, &merged, &recs, t, cal, marks)
}
