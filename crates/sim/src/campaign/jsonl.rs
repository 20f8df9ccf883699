//! Reading `cases.jsonl` line by line as bytes: good records are kept, bad lines (truncated,
//! corrupt, not UTF-8) are counted, never skipped silently, and can be cut away atomically.

use std::path::Path;

use rampguard_schema::CaseRecord;

use super::{CampaignError, io_err};

/// The lines of a `cases.jsonl`.
#[derive(Debug, Clone, Default)]
pub struct Lines {
    /// The records of the good lines, in file order.
    pub records: Vec<CaseRecord>,
    /// 1-based numbers of the bad lines (not UTF-8, not a JSON record); empty lines are neither.
    pub bad: Vec<usize>,
    /// The file is non-empty and does not end with a newline.
    pub unterminated: bool,
    /// The good lines' bytes as they were, each ending in a newline (what a cut keeps).
    kept: Vec<u8>,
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
                out.kept.extend_from_slice(line);
                out.kept.push(b'\n');
            }
            None => out.bad.push(i + 1),
        }
    }
    Ok(out)
}

/// Rewrites `path` with only the good lines of `lines` (byte for byte, each ending in a
/// newline), atomically: written to a temporary file next to it, then renamed over it. Does
/// nothing when there is no bad line and the file ends with a newline.
pub fn cut_bad_lines(path: &Path, lines: &Lines) -> Result<(), CampaignError> {
    if lines.bad.is_empty() && !lines.unterminated {
        return Ok(());
    }
    let tmp = path.with_extension("jsonl.tmp");
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp).map_err(|e| io_err("create", &tmp, e))?;
        f.write_all(&lines.kept)
            .and_then(|_| f.sync_all())
            .map_err(|e| io_err("write", &tmp, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| io_err("replace", path, e))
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
        assert!(!d.join("cases.jsonl.tmp").exists());
        let again = read_lines(&p).unwrap();
        assert!(again.bad.is_empty() && !again.unterminated);
        let _ = std::fs::remove_dir_all(&d);
    }
}
