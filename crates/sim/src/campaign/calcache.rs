//! The calibration twins' results, cached: a campaign's operating point needs the maximum of
//! `r` after the warm-up in each held-out nominal twin, and those depend only on the twin's
//! scenario, its seed and the code. They are stored once and reused across resumes, shards,
//! reruns and other campaigns of the same twin shape.
//!
//! - Key: FNV-1a 64 of the code version and the nominal twin's scenario as JSON (its seed and
//!   name blanked): `<key>.json` holds `{ version, scenario, maxima: { seed: max } }`.
//! - Where: the campaign directory's `calibration-cache/` (always), and a user cache directory
//!   (`--calibration-cache DIR`, default `$RAMPGUARD_CACHE`, else `$XDG_CACHE_HOME/rampguard`, else
//!   `~/.cache/rampguard`), shared by every campaign. The user cache is not used when the
//!   build has no git commit (version `+unknown`): the version would not tell code apart. A
//!   build from a tree with uncommitted changes has its own version (`-dirty.<hash of the
//!   diff>`, `crates/sim/build.rs`), so it never takes another build's entries.
//! - An entry is used only when its version and scenario text equal this run's (a hash
//!   collision or a foreign file is ignored); a seed missing from it is simulated and added.
//!   A cache that cannot be read or written is skipped with a warning, never an error.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::integrity::fnv1a64;
use crate::fsio::write_atomic;
use crate::scenario::Scenario;

/// The campaign directory's cache (a subdirectory `--force` leaves in place: its entries are
/// keyed by their content).
pub const DIR_CACHE: &str = "calibration-cache";

/// One twin shape's cached maxima.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
struct Entry {
    version: String,
    scenario: String,
    /// seed (decimal text) -> max of r after the warm-up (`null`: no sample after it)
    maxima: BTreeMap<String, Option<f64>>,
}

/// The caches a campaign reads and writes.
#[derive(Debug, Clone)]
pub struct CalibrationCache {
    dirs: Vec<PathBuf>,
    version: String,
    /// Warnings (a cache that could not be read or written).
    pub warnings: Vec<String>,
    /// Calibration twins simulated (not found in a cache).
    pub simulated: usize,
    /// Calibration twins found in a cache.
    pub cached: usize,
}

/// The default user cache directory: `$RAMPGUARD_CACHE`, `$XDG_CACHE_HOME/rampguard`,
/// `$HOME/.cache/rampguard` (`None` without any of them).
pub fn default_user_cache() -> Option<PathBuf> {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("RAMPGUARD_CACHE")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("rampguard")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("rampguard")))
}

/// A twin shape's scenario as JSON, its seed and name blanked (what the twins depend on besides
/// their seeds and the code).
fn shape_text(nominal: &Scenario) -> String {
    let mut sc = nominal.clone();
    sc.seed = 0;
    sc.name = String::new();
    serde_json::to_string(&sc).unwrap_or_default()
}

impl CalibrationCache {
    /// The caches of campaign directory `dir` and of `user` (see the module doc).
    pub fn new(dir: &Path, user: Option<&Path>, version: &str) -> Self {
        let mut dirs = vec![dir.join(DIR_CACHE)];
        let mut warnings = Vec::new();
        match user {
            Some(u) if version.ends_with("+unknown") => warnings.push(format!(
                "calibration cache {}: not used (this build has no git commit to key it by)",
                u.display()
            )),
            Some(u) => dirs.push(u.join("calibration")),
            None => {}
        }
        Self {
            dirs,
            version: version.to_string(),
            warnings,
            simulated: 0,
            cached: 0,
        }
    }

    fn key(&self, text: &str) -> String {
        format!(
            "{:016x}",
            fnv1a64(format!("{}\n{text}", self.version).as_bytes())
        )
    }

    /// The cached maxima of `nominal`'s twins with these `seeds` (`None` where not cached).
    pub fn lookup(&mut self, nominal: &Scenario, seeds: &[u64]) -> Vec<Option<Option<f64>>> {
        let text = shape_text(nominal);
        let key = self.key(&text);
        let mut found: BTreeMap<String, Option<f64>> = BTreeMap::new();
        for d in &self.dirs {
            let p = d.join(format!("{key}.json"));
            let Ok(bytes) = std::fs::read(&p) else {
                continue;
            };
            match serde_json::from_slice::<Entry>(&bytes) {
                Ok(e) if e.version == self.version && e.scenario == text => {
                    for (s, m) in e.maxima {
                        found.entry(s).or_insert(m);
                    }
                }
                Ok(_) => {}
                Err(err) => self.warnings.push(format!(
                    "calibration cache {}: unreadable, ignored ({err})",
                    p.display()
                )),
            }
        }
        seeds
            .iter()
            .map(|s| found.get(&s.to_string()).copied())
            .collect()
    }

    /// Adds `maxima` (seed, max) of `nominal`'s twins to every cache.
    pub fn store(&mut self, nominal: &Scenario, maxima: &[(u64, Option<f64>)]) {
        let text = shape_text(nominal);
        let key = self.key(&text);
        for d in &self.dirs {
            let p = d.join(format!("{key}.json"));
            let mut e = std::fs::read(&p)
                .ok()
                .and_then(|b| serde_json::from_slice::<Entry>(&b).ok())
                .filter(|e| e.version == self.version && e.scenario == text)
                .unwrap_or_else(|| Entry {
                    version: self.version.clone(),
                    scenario: text.clone(),
                    maxima: BTreeMap::new(),
                });
            let before = e.maxima.len();
            for &(s, m) in maxima {
                e.maxima.insert(s.to_string(), m);
            }
            if e.maxima.len() == before && p.is_file() {
                continue;
            }
            let res = std::fs::create_dir_all(d).and_then(|_| {
                write_atomic(&p, serde_json::to_string(&e).unwrap_or_default() + "\n")
            });
            if let Err(err) = res {
                self.warnings.push(format!(
                    "calibration cache {}: not written ({err})",
                    p.display()
                ));
            }
        }
    }
}
