//! Reading `cases.jsonl` line by line as bytes: good records are kept, bad lines are counted,
//! never skipped silently, and can be cut away atomically. A line is bad when it cannot be read
//! (truncated, corrupt, not UTF-8) or when its record does not belong where it is
//! ([`Lines::refuse_strays`]: an index outside the campaign or the shard, a seed or axis values
//! that are not its case's, an index already recorded).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

use rampguard_schema::CaseRecord;

use super::spec::{CampaignSpec, Case, display_value};
use super::{CampaignError, io_err};

/// Why a line is bad (the counts of [`Lines::reasons`]).
pub const UNREADABLE: &str = "unreadable (truncated, corrupt or not UTF-8)";
/// A record whose index is not a case of the campaign (or of the directory's shard).
pub const OUTSIDE: &str = "an index outside the campaign or its shard";
/// A record whose seed, seed index or axis values are not those of its case.
pub const NOT_ITS_CASE: &str = "a seed or axis values that are not its case's";
/// A record of an index recorded on an earlier line.
pub const DUPLICATE: &str = "a case recorded twice";

/// The lines of a `cases.jsonl`.
#[derive(Debug, Clone, Default)]
pub struct Lines {
    /// The records of the good lines, in file order.
    pub records: Vec<CaseRecord>,
    /// 1-based numbers of the bad lines; empty lines are neither good nor bad.
    pub bad: Vec<usize>,
    /// The bad lines per reason ([`UNREADABLE`], [`OUTSIDE`], [`NOT_ITS_CASE`], [`DUPLICATE`]).
    pub reasons: BTreeMap<&'static str, usize>,
    /// The file is non-empty and does not end with a newline.
    pub unterminated: bool,
    /// Per good record: its line number and its bytes as they were (what a cut keeps).
    kept: Vec<(usize, Vec<u8>)>,
}

/// What a record of case `index` must carry: its seed index, seed and axis values (as
/// `cases.jsonl` writes them).
#[derive(Debug, Clone, PartialEq)]
pub struct Expected {
    /// Seeds-axis index.
    pub seed_index: usize,
    /// Run seed.
    pub seed: u64,
    /// Axis values in axis order.
    pub axes: Vec<(String, String)>,
}

/// The expected record of every case of `cases` (of `spec`), by index.
pub fn expected(spec: &CampaignSpec, cases: &[Case]) -> HashMap<usize, Expected> {
    cases
        .iter()
        .map(|c| {
            let axes = spec
                .axes
                .iter()
                .zip(spec.combo_values(c.combo))
                .map(|((k, _), v)| (k.clone(), display_value(v)))
                .collect();
            (
                c.index,
                Expected {
                    seed_index: c.seed_index,
                    seed: c.seed,
                    axes,
                },
            )
        })
        .collect()
}

impl Lines {
    /// Moves to the bad lines every record that is not one of `expected`'s cases as it was
    /// run (an index outside them, another seed, seed index or axis values), and every record
    /// of an index already recorded on an earlier line (the first is kept); each is counted in
    /// [`Lines::reasons`].
    pub fn refuse_strays(&mut self, expected: &HashMap<usize, Expected>) {
        let mut seen = BTreeSet::new();
        let records = std::mem::take(&mut self.records);
        let kept = std::mem::take(&mut self.kept);
        for (r, (line, bytes)) in records.into_iter().zip(kept) {
            let reason = match expected.get(&r.index) {
                None => Some(OUTSIDE),
                Some(e) if e.seed != r.seed || e.seed_index != r.seed_index || e.axes != r.axes => {
                    Some(NOT_ITS_CASE)
                }
                Some(_) if !seen.insert(r.index) => Some(DUPLICATE),
                Some(_) => None,
            };
            match reason {
                Some(why) => {
                    self.bad.push(line);
                    *self.reasons.entry(why).or_default() += 1;
                }
                None => {
                    self.records.push(r);
                    self.kept.push((line, bytes));
                }
            }
        }
        self.bad.sort_unstable();
    }

    /// The reasons as text: `2 unreadable (...), 1 a case recorded twice`.
    pub fn reasons_text(&self) -> String {
        self.reasons
            .iter()
            .map(|(why, n)| format!("{n} {why}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Reads `path` as bytes, split on `b'\n'`; each non-blank line is parsed as a [`CaseRecord`].
/// A missing file has no lines. Only an I/O error is an error.
pub fn read_lines(path: &Path) -> Result<Lines, CampaignError> {
    if !path.exists() {
        return Ok(Lines::default());
    }
    let bytes = std::fs::read(path).map_err(|e| io_err("read", path, e))?;
    let mut out = Lines {
        unterminated: bytes.last().is_some_and(|&b| b != b'\n'),
        ..Lines::default()
    };
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        match std::str::from_utf8(line)
            .ok()
            .and_then(|t| serde_json::from_str::<CaseRecord>(t).ok())
        {
            Some(r) => {
                out.records.push(r);
                out.kept.push((i + 1, line.to_vec()));
            }
            None => {
                out.bad.push(i + 1);
                *out.reasons.entry(UNREADABLE).or_default() += 1;
            }
        }
    }
    Ok(out)
}

/// Rewrites `path` with only the good lines of `lines` (byte for byte, each ending in a
/// newline), atomically ([`crate::fsio::write_atomic`]). Does nothing when there is no bad line
/// and the file ends with a newline.
pub fn cut_bad_lines(path: &Path, lines: &Lines) -> Result<(), CampaignError> {
    if lines.bad.is_empty() && !lines.unterminated {
        return Ok(());
    }
    let mut bytes = Vec::new();
    for (_, l) in &lines.kept {
        bytes.extend_from_slice(l);
        bytes.push(b'\n');
    }
    crate::fsio::write_atomic(path, bytes).map_err(|e| io_err("replace", path, e))
}

/// Refuses the first record whose `spec_hash` is not `hash` (a line of another campaign, or of
/// an older version, which has none).
pub fn check_hashes(path: &Path, lines: &Lines, hash: &str) -> Result<(), CampaignError> {
    match lines
        .records
        .iter()
        .find(|r| r.spec_hash.as_deref() != Some(hash))
    {
        Some(r) => Err(CampaignError::ForeignRecord {
            path: path.to_path_buf(),
            index: r.index,
            found: r.spec_hash.clone(),
            expected: hash.to_string(),
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_lines_are_counted_and_cut_atomically() {
        let d = std::env::temp_dir().join(format!("rampguard-jsonl-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("cases.jsonl");
        let good = |i: usize| {
            serde_json::to_string(&CaseRecord {
                index: i,
                spec_hash: Some("h".into()),
                ..CaseRecord::default()
            })
            .unwrap()
        };
        let mut bytes = format!("{}\n{{corrupt\n\n", good(0)).into_bytes();
        bytes.extend_from_slice(&[0xff, 0xfe, b'\n']);
        bytes.extend_from_slice(format!("{}\n{{\"index\": 7, \"ax", good(1)).as_bytes());
        std::fs::write(&p, bytes).unwrap();
        let l = read_lines(&p).unwrap();
        assert_eq!(l.records.len(), 2);
        assert_eq!(l.bad, vec![2, 4, 6]);
        assert!(l.unterminated);
        check_hashes(&p, &l, "h").unwrap();
        assert!(matches!(
            check_hashes(&p, &l, "other"),
            Err(CampaignError::ForeignRecord { index: 0, .. })
        ));
        cut_bad_lines(&p, &l).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            format!("{}\n{}\n", good(0), good(1))
        );
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            1,
            "no temporary file left"
        );
        let again = read_lines(&p).unwrap();
        assert!(again.bad.is_empty() && !again.unterminated);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn records_that_are_not_their_cases_are_bad_lines() {
        let d = std::env::temp_dir().join(format!("rampguard-strays-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("cases.jsonl");
        let spec = CampaignSpec::load("fdi", Some(3), &[]).unwrap();
        let cases = spec.cases();
        let line = |i: usize, seed: u64| {
            serde_json::to_string(&CaseRecord {
                index: i,
                seed_index: i,
                seed,
                ..CaseRecord::default()
            })
            .unwrap()
        };
        let s = |i: usize| cases[i].seed;
        // case 0; case 1 twice; case 7 outside 0..3; case 2 with case 0's seed
        let text = [
            line(0, s(0)),
            line(1, s(1)),
            line(1, s(1)),
            line(7, 1),
            line(2, s(0)),
        ]
        .join("\n")
            + "\n";
        std::fs::write(&p, text).unwrap();
        let mut l = read_lines(&p).unwrap();
        l.refuse_strays(&expected(&spec, &cases));
        let kept: Vec<usize> = l.records.iter().map(|r| r.index).collect();
        assert_eq!(kept, [0, 1]);
        assert_eq!(l.bad, [3, 4, 5]);
        assert_eq!(
            (
                l.reasons[DUPLICATE],
                l.reasons[OUTSIDE],
                l.reasons[NOT_ITS_CASE]
            ),
            (1, 1, 1)
        );
        // of shard 2/2 only case 1 belongs
        let mut l = read_lines(&p).unwrap();
        let shard: Vec<Case> = cases.iter().filter(|c| c.index % 2 == 1).cloned().collect();
        l.refuse_strays(&expected(&spec, &shard));
        assert_eq!(l.records.len(), 1);
        cut_bad_lines(&p, &l).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), line(1, s(1)) + "\n");
        let _ = std::fs::remove_dir_all(&d);
    }
}
