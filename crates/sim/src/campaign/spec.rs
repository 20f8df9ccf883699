//! The campaign file: a base scenario, overrides, and axes (`seeds`, any scenario path -> list
//! of values); the product of the axes, or a seeded random sample of it, is the list of cases.

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{CampaignError, io_err};
use crate::calibrate::derived_seed;
use rampguard_detect::DecisionSettings;
use rampguard_schema::CalibrationReport;

use crate::scenario::Scenario;

/// Salt of the calibration twins' seeds (`derived_seed(seed ^ salt, i)`).
const CALIBRATION_SALT: u64 = 0xCA11_B4A7_E0F0_0D5E;

fn bad(key: &str, message: impl Into<String>) -> CampaignError {
    CampaignError::Spec {
        key: key.to_string(),
        message: message.into(),
    }
}

/// The seeds axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Seeds {
    /// `N` seeds `derived_seed(seed, 0..N)`.
    Count(u64),
    /// These seeds, used as given.
    List(Vec<u64>),
}

impl Seeds {
    /// Number of seeds.
    pub(crate) fn len(&self) -> usize {
        match self {
            Seeds::Count(n) => *n as usize,
            Seeds::List(l) => l.len(),
        }
    }
    fn seed(&self, master: u64, i: usize) -> u64 {
        match self {
            Seeds::Count(_) => derived_seed(master, i as u64),
            Seeds::List(l) => l[i],
        }
    }
}

/// A campaign: base scenario and axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignSpec {
    /// Campaign name (default: the base's).
    pub name: String,
    /// Base scenario: preset name or file.
    pub base: String,
    /// The base scenario's text (resolved once).
    #[serde(skip)]
    pub base_text: String,
    /// Overrides applied to the base before the axes (`--set`).
    pub sets: Vec<String>,
    /// A calibration's decision settings, applied after `sets` and before the axes
    /// ([`CampaignSpec::apply_calibration`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decision: Option<DecisionSettings>,
    /// Campaign seed.
    pub seed: u64,
    /// Seeds axis.
    pub seeds: Seeds,
    /// Other axes: scenario path -> values (TOML text of each value), in path order.
    pub axes: Vec<(String, Vec<String>)>,
    /// Run a seeded random sample of this many cases of the product.
    pub sample: Option<usize>,
    /// Axes that define the statistics groups (default: every axis but the seeds).
    pub group_by: Vec<String>,
    /// The operating point: held-out nominal twins per twin shape whose per-run false-alarm
    /// rate sets the threshold on `r` (0: no operating point). Default 40.
    #[serde(default = "default_calibration_runs")]
    pub calibration_runs: usize,
    /// The operating point's target per-run false-alarm rate, in `(0, 1)`. Default 0.05.
    #[serde(default = "default_far")]
    pub far: f64,
}

/// Most cases a campaign may have (the product of its seeds and axis values, before `sample`):
/// more would need gigabytes before the first case runs (every case is listed up front).
pub const MAX_CASES: usize = 1_000_000;

/// Default number of held-out calibration twins per twin shape.
pub const DEFAULT_CALIBRATION_RUNS: usize = 40;
/// Default per-run false-alarm rate of the operating point.
pub const DEFAULT_FAR: f64 = 0.05;

fn default_calibration_runs() -> usize {
    DEFAULT_CALIBRATION_RUNS
}

fn default_far() -> f64 {
    DEFAULT_FAR
}

/// One case: an attacked run (its axis values) paired with its nominal twin.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// 0-based case index.
    pub index: usize,
    /// Index on the seeds axis.
    pub seed_index: usize,
    /// The run seed.
    pub seed: u64,
    /// Index into the product of the other axes.
    pub combo: usize,
}

fn resolve_text(spec: &str, dir: Option<&Path>) -> Result<(String, String), CampaignError> {
    let looks_like_file = spec.ends_with(".toml") || spec.contains(['/', '\\']);
    if !looks_like_file && let Some(t) = crate::presets::get(spec) {
        return Ok((format!("preset `{spec}`"), t.to_string()));
    }
    let mut p = PathBuf::from(spec);
    if !p.is_file()
        && let Some(d) = dir
        && d.join(spec).is_file()
    {
        p = d.join(spec);
    }
    std::fs::read_to_string(&p)
        .map(|t| (p.display().to_string(), t))
        .map_err(|e| {
            if looks_like_file {
                // a path that cannot be read (missing, a directory): an I/O failure
                io_err("read", &p, e)
            } else {
                bad(
                    "base",
                    format!(
                        "`{spec}` is neither a preset ({}) nor a readable file: {e}",
                        crate::presets::names().join(", ")
                    ),
                )
            }
        })
}

/// An axis value as shown in records: strings without their quotes.
pub(crate) fn display_value(v: &str) -> String {
    match toml::from_str::<toml::Table>(&format!("x = {v}")) {
        Ok(t) => match t.get("x") {
            Some(toml::Value::String(s)) => s.clone(),
            _ => v.to_string(),
        },
        Err(_) => v.to_string(),
    }
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    }
}

impl CampaignSpec {
    /// The number of cases of the product of the seeds and the axes, refused (named `key`)
    /// above [`MAX_CASES`].
    pub(crate) fn check_size(&self, key: &str) -> Result<usize, CampaignError> {
        let product = self
            .axes
            .iter()
            .try_fold(self.seeds.len(), |n, (_, v)| n.checked_mul(v.len()));
        match product {
            Some(n) if n <= MAX_CASES => Ok(n),
            _ => Err(bad(
                key,
                format!(
                    "asks for {} cases ({} seeds x the axis values), more than {MAX_CASES}; \
                     split the campaign into several",
                    product.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string()),
                    self.seeds.len()
                ),
            )),
        }
    }

    /// A plain scenario (preset or file) as a campaign: one axis, `runs` seeds.
    pub fn from_scenario(spec: &str, runs: u64, sets: &[String]) -> Result<Self, CampaignError> {
        let (_, text) = resolve_text(spec, None)?;
        let sc = Scenario::parse_with_overrides(&text, spec, sets)?;
        let s = Self {
            name: sc.name.clone(),
            base: spec.to_string(),
            base_text: text,
            sets: sets.to_vec(),
            decision: None,
            seed: sc.seed,
            seeds: Seeds::Count(runs),
            axes: Vec::new(),
            sample: None,
            group_by: Vec::new(),
            calibration_runs: DEFAULT_CALIBRATION_RUNS,
            far: DEFAULT_FAR,
        };
        s.check_size("--runs")?;
        Ok(s)
    }

    /// Parses a campaign file's text (`dir`: where relative `base` files are looked up).
    pub fn from_toml(
        text: &str,
        dir: Option<&Path>,
        sets: &[String],
    ) -> Result<Self, CampaignError> {
        let t: toml::Table = toml::from_str(text).map_err(|e| bad("(file)", e.to_string()))?;
        for k in t.keys() {
            const KNOWN: [&str; 9] = [
                "name",
                "base",
                "seed",
                "set",
                "axes",
                "sample",
                "group_by",
                "calibration_runs",
                "far",
            ];
            if !KNOWN.contains(&k.as_str()) {
                return Err(bad(k, format!("unknown key (known: {})", KNOWN.join(", "))));
            }
        }
        // the file's own overrides first, then the command line's
        let mut all_sets: Vec<String> = match t.get("set") {
            Some(toml::Value::Array(l)) => l
                .iter()
                .map(|x| x.as_str().map(str::to_string))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| bad("set", "a list of \"path=value\" strings"))?,
            Some(_) => return Err(bad("set", "a list of \"path=value\" strings")),
            None => Vec::new(),
        };
        all_sets.extend(sets.iter().cloned());
        let sets = &all_sets[..];
        let base = t
            .get("base")
            .and_then(|v| v.as_str())
            .ok_or_else(|| bad("base", "is required (a preset or a scenario file)"))?
            .to_string();
        let (_, base_text) = resolve_text(&base, dir)?;
        let sc = Scenario::parse_with_overrides(&base_text, &base, sets)?;
        let seed = match t.get("seed") {
            Some(v) => {
                v.as_integer()
                    .filter(|&s| s >= 0)
                    .ok_or_else(|| bad("seed", "must be an integer >= 0"))? as u64
            }
            None => sc.seed,
        };
        let mut seeds = Seeds::Count(1);
        let mut axes = Vec::new();
        if let Some(a) = t.get("axes") {
            let a = a.as_table().ok_or_else(|| bad("axes", "must be a table"))?;
            for (k, v) in a {
                if k == "seeds" {
                    seeds = match v {
                        toml::Value::Integer(n) if *n >= 1 => Seeds::Count(*n as u64),
                        toml::Value::Array(l) => Seeds::List(
                            l.iter()
                                .map(|x| x.as_integer().filter(|&s| s >= 0).map(|s| s as u64))
                                .collect::<Option<Vec<_>>>()
                                .ok_or_else(|| bad("axes.seeds", "integers >= 0"))?,
                        ),
                        _ => return Err(bad("axes.seeds", "a count >= 1 or a list of seeds")),
                    };
                    continue;
                }
                let vals = match v {
                    toml::Value::Array(l) if !l.is_empty() => l.iter().map(value_text).collect(),
                    _ => return Err(bad(&format!("axes.\"{k}\""), "a non-empty list of values")),
                };
                axes.push((k.clone(), vals));
            }
        }
        let sample = match t.get("sample") {
            Some(v) => Some(
                v.as_integer()
                    .filter(|&n| n >= 1)
                    .ok_or_else(|| bad("sample", "must be an integer >= 1"))?
                    as usize,
            ),
            None => None,
        };
        let calibration_runs = match t.get("calibration_runs") {
            Some(v) => v
                .as_integer()
                .filter(|&n| (0..=100_000).contains(&n))
                .ok_or_else(|| bad("calibration_runs", "must be an integer in 0..=100000"))?
                as usize,
            None => DEFAULT_CALIBRATION_RUNS,
        };
        let far = match t.get("far") {
            Some(v) => v
                .as_float()
                .filter(|f| *f > 0.0 && *f < 1.0)
                .ok_or_else(|| bad("far", "must be a number in (0, 1)"))?,
            None => DEFAULT_FAR,
        };
        let group_by = match t.get("group_by") {
            Some(toml::Value::Array(l)) => l
                .iter()
                .map(|x| x.as_str().map(str::to_string))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| bad("group_by", "a list of axis names"))?,
            Some(_) => return Err(bad("group_by", "a list of axis names")),
            None => axes.iter().map(|(k, _)| k.clone()).collect(),
        };
        for g in &group_by {
            if !axes.iter().any(|(k, _)| k == g) {
                return Err(bad("group_by", format!("`{g}` is not an axis")));
            }
        }
        let spec = Self {
            name: t
                .get("name")
                .and_then(|v| v.as_str())
                .map_or_else(|| sc.name.clone(), str::to_string),
            base,
            base_text,
            sets: sets.to_vec(),
            decision: None,
            seed,
            seeds,
            axes,
            sample,
            group_by,
            calibration_runs,
            far,
        };
        spec.check_size("axes")?;
        // every axis value must give a valid scenario file
        for c in 0..spec.combos() {
            spec.scenario(c, false)?;
        }
        Ok(spec)
    }

    /// Loads a campaign file, or a plain scenario (preset or file) with `runs` seeds (default
    /// 100). `runs` replaces a campaign file's seed count.
    pub fn load(spec: &str, runs: Option<u64>, sets: &[String]) -> Result<Self, CampaignError> {
        let p = Path::new(spec);
        if p.is_file() {
            let text = std::fs::read_to_string(p).map_err(|e| io_err("read", p, e))?;
            let is_campaign = toml::from_str::<toml::Table>(&text)
                .map(|t| t.contains_key("base"))
                .unwrap_or(false);
            if is_campaign {
                let mut s = Self::from_toml(&text, p.parent(), sets)?;
                if let Some(n) = runs {
                    s.seeds = Seeds::Count(n);
                    s.check_size("--runs")?;
                }
                return Ok(s);
            }
        }
        Self::from_scenario(spec, runs.unwrap_or(100), sets)
    }

    /// Number of combinations of the non-seed axes.
    pub fn combos(&self) -> usize {
        self.axes.iter().map(|(_, v)| v.len()).product()
    }

    /// Values (one per axis) of combination `c` (last axis fastest).
    pub fn combo_values(&self, c: usize) -> Vec<&str> {
        let mut rest = c;
        let mut out = vec![""; self.axes.len()];
        for (i, (_, vals)) in self.axes.iter().enumerate().rev() {
            out[i] = &vals[rest % vals.len()];
            rest /= vals.len();
        }
        out
    }

    /// The base scenario with the overrides and the calibration applied, before the axes.
    pub fn base_scenario(&self) -> Result<Scenario, CampaignError> {
        let mut sc = Scenario::parse_with_overrides(&self.base_text, &self.base, &self.sets)?;
        if let Some(d) = self.decision {
            sc.decision = d;
        }
        Ok(sc)
    }

    /// The scenario of combination `c`; `nominal`: only the non-`attack.*` axes, attack off.
    pub fn scenario(&self, c: usize, nominal: bool) -> Result<Scenario, CampaignError> {
        let mut sets = self.sets.clone();
        for ((k, _), v) in self.axes.iter().zip(self.combo_values(c)) {
            if nominal && k.starts_with("attack.") {
                continue;
            }
            sets.push(format!("{k}={v}"));
        }
        if nominal {
            sets.push("attack.kind=\"none\"".into());
        }
        let Some(d) = self.decision else {
            return Ok(Scenario::parse_with_overrides(
                &self.base_text,
                &self.base,
                &sets,
            )?);
        };
        // the base and its overrides, then the calibration, then the axes
        let axes = sets.split_off(self.sets.len());
        let mut sc = Scenario::parse_with_overrides(&self.base_text, &self.base, &sets)?;
        sc.decision = d;
        Ok(Scenario::parse_with_overrides(
            &sc.to_toml_string()?,
            &self.base,
            &axes,
        )?)
    }

    /// Applies a calibration (its decision rule, threshold and parameters) to every case; the
    /// calibration must fit the base's detector kind and sensors.
    pub fn apply_calibration(
        &mut self,
        report: &CalibrationReport,
        origin: &str,
    ) -> Result<(), CampaignError> {
        let mut base = self.scenario(0, false)?;
        base.apply_calibration(report, origin)?;
        self.decision = Some(report.decision);
        Ok(())
    }

    /// The twin key of combination `c`: its non-attack axis values.
    pub(crate) fn twin_combo_key(&self, c: usize) -> String {
        self.axes
            .iter()
            .zip(self.combo_values(c))
            .filter(|((k, _), _)| !k.starts_with("attack."))
            .map(|((k, _), v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(";")
    }

    /// The seed of held-out calibration twin `i`: from the campaign seed on a salted stream, so it
    /// is disjoint from the evaluated seeds (checked by the engine).
    pub fn calibration_seed(&self, i: usize) -> u64 {
        derived_seed(self.seed ^ CALIBRATION_SALT, i as u64)
    }

    /// Every case, in index order.
    pub fn cases(&self) -> Vec<Case> {
        let ns = self.seeds.len();
        let total = self.combos() * ns;
        let mut flat: Vec<usize> = (0..total).collect();
        if let Some(n) = self.sample
            && n < total
        {
            let mut rng = ChaCha8Rng::seed_from_u64(derived_seed(self.seed, u64::MAX));
            flat.shuffle(&mut rng);
            flat.truncate(n);
            flat.sort_unstable();
        }
        flat.into_iter()
            .enumerate()
            .map(|(index, f)| Case {
                index,
                seed_index: f % ns,
                seed: self.seeds.seed(self.seed, f % ns),
                combo: f / ns,
            })
            .collect()
    }
}
