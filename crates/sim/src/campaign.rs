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

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use rampguard_detect::{Rate, ResidualSeries, false_alarm_rates};

use crate::calibrate::derived_seed;
use crate::scenario::{AttackKind, Scenario, ScenarioError};
use crate::simulation::{
    Prepared, RecordOptions, SimError, Simulation, critical_gains, decision_settings,
    validate_against,
};
use crate::table::{Column, Table};

/// The critical gains of one scenario shape, or why they could not be found.
type CriticalGains = Result<Vec<Option<f64>>, String>;

/// Why a campaign could not run (a failed case is not an error: it is recorded).
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// Bad campaign file or scenario.
    #[error("{0}")]
    Input(String),
    /// Reading or writing the output directory.
    #[error("{0}")]
    Io(String),
}

fn io_err(what: &str, p: &Path, e: impl std::fmt::Display) -> CampaignError {
    CampaignError::Io(format!("cannot {what} {}: {e}", p.display()))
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
    fn len(&self) -> usize {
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
    /// Overrides applied to the base before the axes (`--set`, `--calibration`).
    pub sets: Vec<String>,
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
            CampaignError::Input(format!(
                "`{spec}` is neither a preset ({}) nor a readable file: {e}",
                crate::presets::names().join(", ")
            ))
        })
}

/// An axis value as shown in records: strings without their quotes.
fn display_value(v: &str) -> String {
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
    /// A plain scenario (preset or file) as a campaign: one axis, `runs` seeds.
    pub fn from_scenario(spec: &str, runs: u64, sets: &[String]) -> Result<Self, CampaignError> {
        let (_, text) = resolve_text(spec, None)?;
        let sc = Scenario::parse_with_overrides(&text, spec, sets)
            .map_err(|e| CampaignError::Input(e.to_string()))?;
        Ok(Self {
            name: sc.name.clone(),
            base: spec.to_string(),
            base_text: text,
            sets: sets.to_vec(),
            seed: sc.seed,
            seeds: Seeds::Count(runs),
            axes: Vec::new(),
            sample: None,
            group_by: Vec::new(),
        })
    }

    /// Parses a campaign file's text (`dir`: where relative `base` files are looked up).
    pub fn from_toml(
        text: &str,
        dir: Option<&Path>,
        sets: &[String],
    ) -> Result<Self, CampaignError> {
        let bad = |m: String| CampaignError::Input(format!("campaign: {m}"));
        let t: toml::Table = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        for k in t.keys() {
            if !["name", "base", "seed", "set", "axes", "sample", "group_by"].contains(&k.as_str())
            {
                return Err(bad(format!(
                    "unknown key `{k}` (known: name, base, seed, set, axes, sample, group_by)"
                )));
            }
        }
        // the file's own overrides first, then the command line's
        let mut all_sets: Vec<String> = match t.get("set") {
            Some(toml::Value::Array(l)) => l
                .iter()
                .map(|x| x.as_str().map(str::to_string))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| bad("`set`: a list of \"path=value\" strings".into()))?,
            Some(_) => return Err(bad("`set`: a list of \"path=value\" strings".into())),
            None => Vec::new(),
        };
        all_sets.extend(sets.iter().cloned());
        let sets = &all_sets[..];
        let base = t
            .get("base")
            .and_then(|v| v.as_str())
            .ok_or_else(|| bad("`base` (preset or scenario file) is required".into()))?
            .to_string();
        let (_, base_text) = resolve_text(&base, dir)?;
        let sc = Scenario::parse_with_overrides(&base_text, &base, sets)
            .map_err(|e| CampaignError::Input(e.to_string()))?;
        let seed = match t.get("seed") {
            Some(v) => v
                .as_integer()
                .filter(|&s| s >= 0)
                .ok_or_else(|| bad("`seed` must be an integer >= 0".into()))?
                as u64,
            None => sc.seed,
        };
        let mut seeds = Seeds::Count(1);
        let mut axes = Vec::new();
        if let Some(a) = t.get("axes") {
            let a = a
                .as_table()
                .ok_or_else(|| bad("`axes` must be a table".into()))?;
            for (k, v) in a {
                if k == "seeds" {
                    seeds = match v {
                        toml::Value::Integer(n) if *n >= 1 => Seeds::Count(*n as u64),
                        toml::Value::Array(l) => Seeds::List(
                            l.iter()
                                .map(|x| x.as_integer().filter(|&s| s >= 0).map(|s| s as u64))
                                .collect::<Option<Vec<_>>>()
                                .ok_or_else(|| bad("axes.seeds: integers >= 0".into()))?,
                        ),
                        _ => return Err(bad("axes.seeds: a count >= 1 or a list of seeds".into())),
                    };
                    continue;
                }
                let vals = match v {
                    toml::Value::Array(l) if !l.is_empty() => l.iter().map(value_text).collect(),
                    _ => return Err(bad(format!("axes.\"{k}\": a non-empty list of values"))),
                };
                axes.push((k.clone(), vals));
            }
        }
        let sample = match t.get("sample") {
            Some(v) => Some(
                v.as_integer()
                    .filter(|&n| n >= 1)
                    .ok_or_else(|| bad("`sample` must be an integer >= 1".into()))?
                    as usize,
            ),
            None => None,
        };
        let group_by = match t.get("group_by") {
            Some(toml::Value::Array(l)) => l
                .iter()
                .map(|x| x.as_str().map(str::to_string))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| bad("`group_by`: a list of axis names".into()))?,
            Some(_) => return Err(bad("`group_by`: a list of axis names".into())),
            None => axes.iter().map(|(k, _)| k.clone()).collect(),
        };
        for g in &group_by {
            if !axes.iter().any(|(k, _)| k == g) {
                return Err(bad(format!("group_by: `{g}` is not an axis")));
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
            seed,
            seeds,
            axes,
            sample,
            group_by,
        };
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
        Scenario::parse_with_overrides(&self.base_text, &self.base, &sets)
            .map_err(|e: ScenarioError| CampaignError::Input(e.to_string()))
    }

    /// The twin key of combination `c`: its non-attack axis values.
    fn twin_combo_key(&self, c: usize) -> String {
        self.axes
            .iter()
            .zip(self.combo_values(c))
            .filter(|((k, _), _)| !k.starts_with("attack."))
            .map(|((k, _), v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(";")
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

/// One case's result (a line of `cases.jsonl`, a row of `cases.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    /// Case index.
    pub index: usize,
    /// Axis values (TOML text), in axis order.
    pub axes: Vec<(String, String)>,
    /// Seeds-axis index.
    pub seed_index: usize,
    /// Run seed.
    pub seed: u64,
    /// Identifies the nominal twin (seed and non-attack axes).
    pub twin: String,
    /// The error of a failed case.
    pub error: Option<String>,
    /// Attack kind of the attacked run.
    pub attack: String,
    /// First time the delivered command differed [s].
    pub effective_s: Option<f64>,
    /// The scenario's rule detected the attack.
    pub detected: bool,
    /// First alarm at or after the effective time [s].
    pub first_alarm_s: Option<f64>,
    /// Its delay [s].
    pub delay_s: Option<f64>,
    /// First alarm after `earliest_visible_s` [s].
    pub first_causal_alarm_s: Option<f64>,
    /// `first_causal_alarm_s - effective_s` [s].
    pub causal_delay_s: Option<f64>,
    /// Alarms of the attacked run after warm-up and before the effective time.
    pub false_alarms: usize,
    /// Alarms of the twin after warm-up.
    pub twin_alarms: usize,
    /// Output samples of the twin after warm-up.
    pub twin_samples: u64,
    /// Of those, samples at which the rule decided "attack".
    pub twin_samples_alarmed: u64,
    /// Max of `r` after warm-up in the twin (ROC).
    pub twin_max_r: Option<f64>,
    /// Max of `r` over the attacked run's window `[max(effective, warm-up), t_end]` in the
    /// twin (window-matched ROC).
    pub twin_max_r_window: Option<f64>,
    /// Max of `r` over `[max(effective, warm-up), t_end]` in the attacked run (ROC).
    pub attacked_max_r: Option<f64>,
    /// Max of `r` over `[max(earliest_visible, warm-up), t_end]` (causal ROC).
    pub attacked_max_r_causal: Option<f64>,
    /// Attacked minus twin total vehicle-hours.
    pub extra_vehicle_hours: Option<f64>,
    /// Largest ramp queue of the attacked run [veh].
    pub max_queue_veh: Option<f64>,
    /// Largest ramp queue of the twin [veh].
    pub twin_max_queue_veh: Option<f64>,
    /// Larger relative conservation error of the two runs.
    pub conservation_error: Option<f64>,
    /// Wall time of the case (not deterministic) [s].
    pub wall_s: f64,
}

fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// What one finished run gives the records.
#[derive(Debug, Clone)]
struct RunOut {
    vh: f64,
    max_queue: f64,
    cons: f64,
    effective: Option<f64>,
    det: Option<crate::simulation::DetectionSummary>,
    max_warm: Option<f64>,
    max_eff: Option<f64>,
    max_causal: Option<f64>,
    samples: u64,
    samples_alarmed: u64,
    r: Vec<f64>,
    dt: f64,
}

impl RunOut {
    fn max_from(&self, t0: f64) -> Option<f64> {
        let m = self
            .r
            .iter()
            .enumerate()
            .filter(|(i, _)| *i as f64 * self.dt + 1e-9 >= t0)
            .map(|(_, &x)| x)
            .fold(f64::NEG_INFINITY, f64::max);
        fin(m)
    }
}

fn finish_run(sim: Simulation, scenario: &Scenario) -> RunOut {
    let dt = sim.dt();
    let r = sim.residual_steps().to_vec();
    let res = sim.finish();
    let s = &res.summary;
    let warm = scenario.decision.warmup_s;
    let max_from = |t0: f64| -> Option<f64> {
        let m = r
            .iter()
            .enumerate()
            .filter(|(i, _)| *i as f64 * dt + 1e-9 >= t0)
            .map(|(_, &x)| x)
            .fold(f64::NEG_INFINITY, f64::max);
        fin(m)
    };
    let effective = s.attack.effective_s;
    let det = s.detection.clone();
    let (samples, samples_alarmed) = if effective.is_none() && !r.is_empty() {
        false_alarm_rates(
            &[ResidualSeries { r: r.clone() }],
            &decision_settings(&scenario.decision),
            dt,
            scenario.output.dt,
        )
        .map(|f| (f.per_sample.trials, f.per_sample.count))
        .unwrap_or((0, 0))
    } else {
        (0, 0)
    };
    RunOut {
        vh: s.impact.vehicle_hours_total,
        max_queue: s.impact.max_queue_veh,
        cons: s.conservation.relative_error,
        effective,
        max_warm: max_from(warm),
        max_eff: effective.and_then(|te| max_from(te.max(warm))),
        max_causal: det
            .as_ref()
            .and_then(|d| d.earliest_visible_s)
            .and_then(|tv| max_from(tv.max(warm))),
        det,
        samples,
        samples_alarmed,
        r: if effective.is_none() { r } else { Vec::new() },
        dt,
    }
}

/// Engine options.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Threads (None: `RAYON_NUM_THREADS`, then all cores).
    pub threads: Option<usize>,
    /// `(i, n)`, 1-based: run the cases whose index is `i - 1` mod `n`.
    pub shard: Option<(usize, usize)>,
    /// Skip the cases already in `cases.jsonl`.
    pub resume: bool,
    /// Stop after this many new cases (lowest indices first): tests, dry runs.
    pub limit: Option<usize>,
    /// Fork attacked runs from their twins (default on; off: every run from t = 0).
    pub no_fork: bool,
}

/// Timings of one invocation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Cases run (each with its twin).
    pub cases: usize,
    /// Simulations built (twins + attacked runs; a fork counts as one).
    pub simulations: usize,
    /// Wall time of running the cases [s].
    pub wall_s: f64,
    /// `cases / wall_s`.
    pub cases_per_second: f64,
    /// Threads.
    pub threads: usize,
}

/// What [`run_campaign`] did.
#[derive(Debug, Clone)]
pub struct CampaignRun {
    /// Timings of this invocation.
    pub timings: Timings,
    /// Cases skipped (already in `cases.jsonl`).
    pub skipped: usize,
    /// Cases of the shard (or campaign).
    pub total: usize,
}

/// The `spec.json` written next to the cases (what `merge` needs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecFile {
    /// Campaign name.
    pub name: String,
    /// Base.
    pub base: String,
    /// Campaign seed.
    pub seed: u64,
    /// Cases in the whole campaign.
    pub cases: usize,
    /// Axis names.
    pub axes: Vec<String>,
    /// Group-by axes.
    pub group_by: Vec<String>,
}

/// Reads `cases.jsonl` (a truncated last line, from an interrupted run, is ignored).
pub fn read_records(dir: &Path) -> Result<Vec<CaseRecord>, CampaignError> {
    let p = dir.join("cases.jsonl");
    if !p.exists() {
        return Ok(Vec::new());
    }
    let f = std::fs::File::open(&p).map_err(|e| io_err("open", &p, e))?;
    let mut out = Vec::new();
    for line in std::io::BufReader::new(f).lines() {
        let line = line.map_err(|e| io_err("read", &p, e))?;
        if line.trim().is_empty() {
            continue;
        }
        if let Ok(r) = serde_json::from_str::<CaseRecord>(&line) {
            out.push(r);
        }
    }
    Ok(out)
}

struct Shape {
    attacked: Scenario,
    prepared: Result<Prepared, String>,
}

/// Runs `spec` into `dir` (`cases.jsonl` streamed; call [`finalize`] for the other outputs).
/// `progress(done, total)` is called after each case.
pub fn run_campaign(
    spec: &CampaignSpec,
    dir: &Path,
    opts: &RunOptions,
    progress: Option<&(dyn Fn(usize, usize) + Sync)>,
) -> Result<CampaignRun, CampaignError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err("create", dir, e))?;
    let sf = SpecFile {
        name: spec.name.clone(),
        base: spec.base.clone(),
        seed: spec.seed,
        cases: spec.cases().len(),
        axes: spec.axes.iter().map(|(k, _)| k.clone()).collect(),
        group_by: spec.group_by.clone(),
    };
    let sp = dir.join("spec.json");
    std::fs::write(
        &sp,
        serde_json::to_string_pretty(&sf).unwrap_or_default() + "\n",
    )
    .map_err(|e| io_err("write", &sp, e))?;
    let mut cases = spec.cases();
    if let Some((i, n)) = opts.shard {
        if n == 0 || i == 0 || i > n {
            return Err(CampaignError::Input(format!(
                "--shard {i}/{n}: need 1 <= i <= n"
            )));
        }
        cases.retain(|c| c.index % n == i - 1);
    }
    let total = cases.len();
    let jsonl = dir.join("cases.jsonl");
    let done: BTreeSet<usize> = if opts.resume {
        read_records(dir)?.iter().map(|r| r.index).collect()
    } else {
        BTreeSet::new()
    };
    if !opts.resume && jsonl.exists() {
        std::fs::remove_file(&jsonl).map_err(|e| io_err("remove", &jsonl, e))?;
    }
    let before = cases.len();
    cases.retain(|c| !done.contains(&c.index));
    let skipped = before - cases.len();
    if let Some(k) = opts.limit {
        cases.truncate(k);
    }

    // shapes: one validation (critical gains) per distinct nominal scenario
    let combos: BTreeSet<usize> = cases.iter().map(|c| c.combo).collect();
    let mut kcrit: HashMap<String, (Scenario, CriticalGains)> = HashMap::new();
    let mut shapes: HashMap<usize, Shape> = HashMap::new();
    for &c in &combos {
        let key = spec.twin_combo_key(c);
        if !kcrit.contains_key(&key) {
            let nominal = spec.scenario(c, true)?;
            let kc = critical_gains(&nominal);
            let ok = validate_against(&nominal, &kc)
                .map(|_| kc)
                .map_err(|e| SimError::Invalid(e).to_string());
            kcrit.insert(key.clone(), (nominal, ok));
        }
        let attacked = spec.scenario(c, false)?;
        let prepared = match &kcrit[&key].1 {
            Ok(kc) => validate_against(&attacked, kc)
                .map(|warnings| Prepared {
                    k_crit: kc.clone(),
                    warnings,
                })
                .map_err(|e| SimError::Invalid(e).to_string()),
            Err(e) => Err(e.clone()),
        };
        shapes.insert(c, Shape { attacked, prepared });
    }
    // twin jobs: (twin key, seed index) -> cases
    let mut jobs: BTreeMap<(String, usize), Vec<Case>> = BTreeMap::new();
    for c in cases {
        jobs.entry((spec.twin_combo_key(c.combo), c.seed_index))
            .or_default()
            .push(c);
    }
    let jobs: Vec<((String, usize), Vec<Case>)> = jobs.into_iter().collect();

    let threads = opts
        .threads
        .or_else(|| {
            std::env::var("RAYON_NUM_THREADS")
                .ok()
                .and_then(|v| v.parse().ok())
        })
        .filter(|&n| n > 0)
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CampaignError::Input(format!("thread pool: {e}")))?;
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jsonl)
        .map_err(|e| io_err("open", &jsonl, e))?;
    // an interrupted write may have left a partial last line: start on a fresh one
    if let Ok(text) = std::fs::read(&jsonl)
        && text.last().is_some_and(|&b| b != b'\n')
    {
        file.write_all(b"\n")
            .map_err(|e| io_err("append to", &jsonl, e))?;
    }
    let writer = Mutex::new((std::io::BufWriter::new(file), None::<std::io::Error>));
    let n_cases: usize = jobs.iter().map(|(_, v)| v.len()).sum();
    let finished = AtomicUsize::new(0);
    let sims = AtomicUsize::new(0);
    let start = Instant::now();
    pool.install(|| {
        jobs.par_iter().for_each(|((tkey, _), job)| {
            let (nominal, kc) = &kcrit[tkey];
            let recs = run_job(spec, nominal, kc, &shapes, job, opts.no_fork, &sims);
            let mut w = writer.lock().unwrap_or_else(|e| e.into_inner());
            for r in recs {
                let line = serde_json::to_string(&r).unwrap_or_default();
                if let Err(e) = writeln!(w.0, "{line}").and_then(|_| w.0.flush()) {
                    w.1 = Some(e);
                }
                let k = finished.fetch_add(1, Ordering::Relaxed) + 1;
                if let Some(p) = progress {
                    p(k, n_cases);
                }
            }
        });
    });
    let wall = start.elapsed().as_secs_f64();
    let (_, err) = writer.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = err {
        return Err(io_err("append to", &jsonl, e));
    }
    Ok(CampaignRun {
        timings: Timings {
            cases: n_cases,
            simulations: sims.load(Ordering::Relaxed),
            wall_s: wall,
            cases_per_second: if wall > 0.0 {
                n_cases as f64 / wall
            } else {
                0.0
            },
            threads,
        },
        skipped,
        total,
    })
}

/// The time at which an attacked run is forked from its twin: two steps before its channel can
/// differ from none (onset, or the replay recording's start).
fn fork_time(s: &Scenario, dt: f64) -> f64 {
    let a = &s.attack;
    let mut t = a.onset_s.unwrap_or(0.0);
    if a.kind == AttackKind::Replay {
        t = t.min(a.record_start_s.unwrap_or(0.0));
    }
    (t - 2.0 * dt).max(0.0)
}

fn run_job(
    spec: &CampaignSpec,
    nominal: &Scenario,
    nominal_kcrit: &Result<Vec<Option<f64>>, String>,
    shapes: &HashMap<usize, Shape>,
    job: &[Case],
    no_fork: bool,
    sims: &AtomicUsize,
) -> Vec<CaseRecord> {
    let t0 = Instant::now();
    let record = RecordOptions {
        residual_steps: true,
        ..RecordOptions::summary_only()
    };
    let mut twin_sc = nominal.clone();
    twin_sc.seed = job[0].seed;
    let fail = |c: &Case, e: String| base_record(spec, c, shapes, Some(e));
    // every case of the job shares the nominal's validation; an invalid nominal fails them all
    let twin_prepared = match nominal_kcrit {
        Ok(kc) => Prepared {
            k_crit: kc.clone(),
            warnings: Vec::new(),
        },
        Err(e) => return job.iter().map(|c| fail(c, e.clone())).collect(),
    };
    let mut twin = match Simulation::new(&twin_sc, &twin_prepared, record) {
        Ok(s) => s,
        Err(e) => return job.iter().map(|c| fail(c, e.to_string())).collect(),
    };
    sims.fetch_add(1, Ordering::Relaxed);
    let dt = twin.dt();
    // attacked runs, forked in order of their fork time
    let mut order: Vec<&Case> = job.iter().collect();
    order.sort_by(|a, b| {
        let fa = fork_time(&shapes[&a.combo].attacked, dt);
        let fb = fork_time(&shapes[&b.combo].attacked, dt);
        fa.total_cmp(&fb).then(a.index.cmp(&b.index))
    });
    let mut forks: Vec<(&Case, Result<Simulation, String>)> = Vec::new();
    let mut twin_err: Option<String> = None;
    for c in order {
        let shape = &shapes[&c.combo];
        let prepared = match &shape.prepared {
            Ok(p) => p,
            Err(e) => {
                forks.push((c, Err(e.clone())));
                continue;
            }
        };
        let mut sc = shape.attacked.clone();
        sc.seed = c.seed;
        let sim = if no_fork {
            Simulation::new(&sc, prepared, record).map_err(|e| e.to_string())
        } else if let Some(e) = &twin_err {
            Err(e.clone())
        } else {
            match twin.run_until(fork_time(&sc, dt)) {
                Err(e) => {
                    twin_err = Some(e.to_string());
                    Err(e.to_string())
                }
                Ok(()) => {
                    let mut a = twin.clone();
                    a.set_attack(&sc.attack)
                        .map(|_| a)
                        .map_err(|e| e.to_string())
                }
            }
        };
        if sim.is_ok() {
            sims.fetch_add(1, Ordering::Relaxed);
        }
        forks.push((c, sim));
    }
    let twin_out = match twin_err {
        Some(e) => Err(e),
        None => twin
            .run_to_end(None)
            .map(|_| finish_run(twin, &twin_sc))
            .map_err(|e| e.to_string()),
    };
    let n = job.len() as f64;
    let twin_wall = t0.elapsed().as_secs_f64() / n;
    let mut out = Vec::with_capacity(job.len());
    for (c, sim) in forks {
        let t1 = Instant::now();
        let shape = &shapes[&c.combo];
        let res = sim.and_then(|mut s| {
            s.run_to_end(None).map_err(|e| e.to_string())?;
            Ok(finish_run(s, &shape.attacked))
        });
        let mut rec = match (&twin_out, res) {
            (Err(e), _) => fail(c, format!("nominal twin: {e}")),
            (_, Err(e)) => fail(c, e),
            (Ok(tw), Ok(a)) => {
                let mut r = base_record(spec, c, shapes, None);
                r.effective_s = a.effective;
                if let Some(d) = &a.det {
                    r.detected = d.detected;
                    r.first_alarm_s = d.first_alarm_s;
                    r.delay_s = d.delay_s;
                    r.first_causal_alarm_s = d.first_causal_alarm_s;
                    r.causal_delay_s = d.first_causal_alarm_s.zip(a.effective).map(|(x, e)| x - e);
                    r.false_alarms = d.alarms_before_effective;
                }
                r.twin_alarms = tw.det.as_ref().map_or(0, |d| d.alarms.len());
                r.twin_samples = tw.samples;
                r.twin_samples_alarmed = tw.samples_alarmed;
                r.twin_max_r = tw.max_warm;
                r.twin_max_r_window = a
                    .effective
                    .and_then(|te| tw.max_from(te.max(shape.attacked.decision.warmup_s)));
                r.attacked_max_r = a.max_eff;
                r.attacked_max_r_causal = a.max_causal;
                r.extra_vehicle_hours = fin(a.vh - tw.vh);
                r.max_queue_veh = fin(a.max_queue);
                r.twin_max_queue_veh = fin(tw.max_queue);
                r.conservation_error = fin(a.cons.abs().max(tw.cons.abs()));
                r
            }
        };
        rec.wall_s = twin_wall + t1.elapsed().as_secs_f64();
        out.push(rec);
    }
    out.sort_by_key(|r| r.index);
    out
}

fn base_record(
    spec: &CampaignSpec,
    c: &Case,
    shapes: &HashMap<usize, Shape>,
    error: Option<String>,
) -> CaseRecord {
    let vals = spec.combo_values(c.combo);
    CaseRecord {
        index: c.index,
        axes: spec
            .axes
            .iter()
            .zip(vals)
            .map(|((k, _), v)| (k.clone(), display_value(v)))
            .collect(),
        seed_index: c.seed_index,
        seed: c.seed,
        twin: format!("{}#{}", spec.twin_combo_key(c.combo), c.seed_index),
        error,
        attack: shapes[&c.combo].attacked.attack.kind.to_string(),
        effective_s: None,
        detected: false,
        first_alarm_s: None,
        delay_s: None,
        first_causal_alarm_s: None,
        causal_delay_s: None,
        false_alarms: 0,
        twin_alarms: 0,
        twin_samples: 0,
        twin_samples_alarmed: 0,
        twin_max_r: None,
        twin_max_r_window: None,
        attacked_max_r: None,
        attacked_max_r_causal: None,
        extra_vehicle_hours: None,
        max_queue_veh: None,
        twin_max_queue_veh: None,
        conservation_error: None,
        wall_s: 0.0,
    }
}

// ---------------------------------------------------------------------------------------------
// Statistics (pure over records)
// ---------------------------------------------------------------------------------------------

/// Min, quantiles (linear interpolation between order statistics), max and mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    /// Number of values.
    pub n: usize,
    /// Smallest.
    pub min: f64,
    /// 10 % quantile.
    pub p10: f64,
    /// Median.
    pub p50: f64,
    /// 90 % quantile.
    pub p90: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

/// The `q` quantile of sorted `v` (`(n - 1) q` interpolated, R type 7).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

impl Distribution {
    /// The distribution of `values` (None when empty).
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Some(Self {
            n: v.len(),
            min: v[0],
            p10: quantile(&v, 0.1),
            p50: quantile(&v, 0.5),
            p90: quantile(&v, 0.9),
            max: v[v.len() - 1],
            mean: v.iter().sum::<f64>() / v.len() as f64,
        })
    }
}

/// Statistics of one group of cases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupStats {
    /// The group's name: `axis=value` pairs joined by ", " (`all` without `group_by`); the same
    /// text as the `group` column of `cases.csv`.
    pub name: String,
    /// The group's axis values.
    pub group: Vec<(String, String)>,
    /// Cases.
    pub cases: usize,
    /// Failed cases (excluded from everything below).
    pub failed: usize,
    /// Cases whose attack never changed the command (excluded from detection).
    pub not_effective: usize,
    /// Detected attacks (scenario's rule) among the effective ones, Wilson 95 %.
    pub detection: Rate,
    /// Missed attacks.
    pub misses: u64,
    /// Detection delays [s].
    pub delay_s: Option<Distribution>,
    /// Delays of the first causal alarm [s].
    pub causal_delay_s: Option<Distribution>,
    /// Per run: distinct twins with any alarm after warm-up.
    pub false_alarm_per_run: Rate,
    /// Per output sample after warm-up in the twins (samples autocorrelated: the interval is
    /// optimistic).
    pub false_alarm_per_sample: Rate,
    /// Attacked runs with an alarm before the effective time.
    pub attacked_early_alarm: Rate,
    /// Extra vehicle-hours of the attack over the twin.
    pub extra_vehicle_hours: Option<Distribution>,
    /// Largest ramp queue of the attacked runs [veh].
    pub max_queue_veh: Option<Distribution>,
    /// AUC of this group's ROC (threshold rule on r).
    pub auc: Option<f64>,
}

/// `axis=value, ...` (or `all`).
pub fn group_name(group: &[(String, String)]) -> String {
    if group.is_empty() {
        "all".into()
    } else {
        group
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Statistics of `records` (any order).
pub fn group_stats(group: Vec<(String, String)>, records: &[&CaseRecord]) -> GroupStats {
    let ok: Vec<&CaseRecord> = records
        .iter()
        .copied()
        .filter(|r| r.error.is_none())
        .collect();
    let eff: Vec<&CaseRecord> = ok
        .iter()
        .copied()
        .filter(|r| r.effective_s.is_some())
        .collect();
    let detected = eff.iter().filter(|r| r.detected).count() as u64;
    let delays: Vec<f64> = eff.iter().filter_map(|r| r.delay_s).collect();
    let cdelays: Vec<f64> = eff.iter().filter_map(|r| r.causal_delay_s).collect();
    let mut twins: BTreeMap<&str, &CaseRecord> = BTreeMap::new();
    for r in &ok {
        twins.entry(r.twin.as_str()).or_insert(r);
    }
    let twin_alarmed = twins.values().filter(|r| r.twin_alarms > 0).count() as u64;
    let (samples, hits) = twins.values().fold((0, 0), |(s, h), r| {
        (s + r.twin_samples, h + r.twin_samples_alarmed)
    });
    let early = ok.iter().filter(|r| r.false_alarms > 0).count() as u64;
    let extra: Vec<f64> = ok.iter().filter_map(|r| r.extra_vehicle_hours).collect();
    let queue: Vec<f64> = ok.iter().filter_map(|r| r.max_queue_veh).collect();
    let (_, auc) = roc_of(records, false);
    GroupStats {
        name: group_name(&group),
        group,
        cases: records.len(),
        failed: records.len() - ok.len(),
        not_effective: ok.len() - eff.len(),
        detection: Rate::wilson(detected, eff.len() as u64),
        misses: eff.len() as u64 - detected,
        delay_s: Distribution::of(&delays),
        causal_delay_s: Distribution::of(&cdelays),
        false_alarm_per_run: Rate::wilson(twin_alarmed, twins.len() as u64),
        false_alarm_per_sample: Rate::wilson(hits, samples),
        attacked_early_alarm: Rate::wilson(early, ok.len() as u64),
        extra_vehicle_hours: Distribution::of(&extra),
        max_queue_veh: Distribution::of(&queue),
        auc,
    }
}

/// One ROC point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RocPoint {
    /// Threshold `J` on `r` (alarm: `r > J`).
    pub threshold: f64,
    /// Per-run false-alarm rate of the twins.
    pub fpr: f64,
    /// Detection rate of the attacked runs.
    pub tpr: f64,
    /// Detection rate counting only alarms after `earliest_visible_s`.
    pub tpr_causal: f64,
    /// False-alarm rate of the twins over their attacked runs' windows (window-matched ROC).
    pub fpr_window: f64,
}

/// Area under `(fpr, tpr)` points by trapezoids, from (0, 0) to (1, 1).
pub fn auc(points: &[(f64, f64)]) -> f64 {
    let mut p: Vec<(f64, f64)> = points.to_vec();
    p.push((0.0, 0.0));
    p.push((1.0, 1.0));
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    p.windows(2)
        .map(|w| (w[1].0 - w[0].0) * 0.5 * (w[0].1 + w[1].1))
        .sum()
}

/// The ROC of the threshold rule on `r` as `J` moves over every twin maximum and attacked
/// maximum. Returns the points (decreasing `J`) and the AUC (`causal`: AUC of the causal ROC).
pub fn roc_of(records: &[&CaseRecord], causal: bool) -> (Vec<RocPoint>, Option<f64>) {
    roc_kind(
        records,
        if causal {
            RocKind::Causal
        } else {
            RocKind::Plain
        },
    )
}

/// Which ROC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RocKind {
    /// Twins after warm-up vs attacked runs after the effective time.
    Plain,
    /// Attacked runs after `earliest_visible_s`.
    Causal,
    /// Twins over the same window as their attacked runs (equal-length windows).
    Window,
}

/// [`roc_of`] for any [`RocKind`] (the points carry every rate; the AUC is `kind`'s).
pub fn roc_kind(records: &[&CaseRecord], kind: RocKind) -> (Vec<RocPoint>, Option<f64>) {
    let mut twins: BTreeMap<&str, f64> = BTreeMap::new();
    let mut att = Vec::new();
    let mut attc = Vec::new();
    let mut tww = Vec::new();
    for r in records.iter().filter(|r| r.error.is_none()) {
        if let Some(m) = r.twin_max_r {
            twins.insert(r.twin.as_str(), m);
        }
        if r.effective_s.is_some() {
            att.push(r.attacked_max_r.unwrap_or(f64::NEG_INFINITY));
            attc.push(r.attacked_max_r_causal.unwrap_or(f64::NEG_INFINITY));
            tww.push(r.twin_max_r_window.unwrap_or(f64::NEG_INFINITY));
        }
    }
    let tw: Vec<f64> = twins.into_values().collect();
    if tw.is_empty() || att.is_empty() {
        return (Vec::new(), None);
    }
    let mut js: Vec<f64> = tw
        .iter()
        .chain(&att)
        .chain(&attc)
        .chain(&tww)
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    js.sort_by(|a, b| b.total_cmp(a));
    js.dedup();
    let above = |v: &[f64], j: f64| v.iter().filter(|&&x| x > j).count() as f64 / v.len() as f64;
    let pts: Vec<RocPoint> = js
        .iter()
        .map(|&j| RocPoint {
            threshold: j,
            fpr: above(&tw, j),
            tpr: above(&att, j),
            tpr_causal: above(&attc, j),
            fpr_window: above(&tww, j),
        })
        .collect();
    let xy: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| match kind {
            RocKind::Plain => (p.fpr, p.tpr),
            RocKind::Causal => (p.fpr, p.tpr_causal),
            RocKind::Window => (p.fpr_window, p.tpr),
        })
        .collect();
    (pts, Some(auc(&xy)))
}

/// `campaign.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignReport {
    /// Campaign name.
    pub name: String,
    /// Base scenario.
    pub base: String,
    /// Campaign seed.
    pub seed: u64,
    /// Cases in the campaign.
    pub cases_total: usize,
    /// Cases with a record.
    pub cases: usize,
    /// Failed cases.
    pub failed: usize,
    /// The errors of the failed cases (index, message).
    pub failures: Vec<(usize, String)>,
    /// Group-by axes.
    pub group_by: Vec<String>,
    /// Statistics per group.
    pub groups: Vec<GroupStats>,
    /// What the ROC means.
    pub roc_rule: String,
    /// ROC points over the whole campaign.
    pub roc: Vec<RocPoint>,
    /// Its area.
    pub auc: Option<f64>,
    /// Area of the causal ROC.
    pub auc_causal: Option<f64>,
    /// Area of the window-matched ROC (each twin over its attacked run's window: equal-length
    /// windows, so a detector that does not react scores 0.5).
    pub auc_window: Option<f64>,
    /// Timings (of the invocations that ran the cases).
    pub timings: Timings,
}

/// Statistics of the records (sorted by index) of a campaign.
pub fn statistics(sf: &SpecFile, records: &[CaseRecord], timings: Timings) -> CampaignReport {
    let all: Vec<&CaseRecord> = records.iter().collect();
    let mut groups: BTreeMap<Vec<(String, String)>, Vec<&CaseRecord>> = BTreeMap::new();
    for r in records {
        let key: Vec<(String, String)> = r
            .axes
            .iter()
            .filter(|(k, _)| sf.group_by.contains(k))
            .cloned()
            .collect();
        groups.entry(key).or_default().push(r);
    }
    let (roc, auc_v) = roc_of(&all, false);
    let (_, auc_c) = roc_of(&all, true);
    let (_, auc_w) = roc_kind(&all, RocKind::Window);
    CampaignReport {
        name: sf.name.clone(),
        base: sf.base.clone(),
        seed: sf.seed,
        cases_total: sf.cases,
        cases: records.len(),
        failed: records.iter().filter(|r| r.error.is_some()).count(),
        failures: records
            .iter()
            .filter_map(|r| r.error.clone().map(|e| (r.index, e)))
            .collect(),
        group_by: sf.group_by.clone(),
        groups: groups
            .into_iter()
            .map(|(k, v)| group_stats(k, &v))
            .collect(),
        roc_rule: "threshold rule on r for every campaign: a twin alarms at J when max r > J \
                   after the warm-up; an attacked run detects when max r > J over \
                   [max(effective, warm-up), t_end] (causal: from earliest_visible_s)"
            .into(),
        roc,
        auc: auc_v,
        auc_causal: auc_c,
        auc_window: auc_w,
        timings,
    }
}

/// The `cases.csv` table (and `cases.parquet`): one row per record, sorted by index; every
/// column deterministic except `wall_s`. Column names are the CSV header.
pub fn cases_table(sf: &SpecFile, records: &[CaseRecord]) -> Table {
    let mut recs: Vec<&CaseRecord> = records.iter().collect();
    recs.sort_by_key(|r| r.index);
    let axis =
        |r: &CaseRecord, a: &str| r.axes.iter().find(|(k, _)| k == a).map(|(_, v)| v.clone());
    let count = |n: usize| i64::try_from(n).unwrap_or(i64::MAX);
    let mut cols = vec![
        Column::int("case", recs.iter().map(|r| count(r.index))),
        Column::text(
            "group",
            recs.iter().map(|r| {
                let group: Vec<(String, String)> = sf
                    .group_by
                    .iter()
                    .map(|g| (g.clone(), axis(r, g).unwrap_or_default()))
                    .collect();
                group_name(&group)
            }),
        ),
    ];
    for a in &sf.axes {
        cols.push(Column::text_opt(a, recs.iter().map(|r| axis(r, a))));
    }
    let f = |name: &str, get: fn(&CaseRecord) -> Option<f64>| {
        Column::float_opt(name, recs.iter().map(|r| get(r)))
    };
    let n = |name: &str, get: fn(&CaseRecord) -> usize| {
        Column::int(name, recs.iter().map(|r| count(get(r))))
    };
    cols.extend([
        n("seed_index", |r| r.seed_index),
        Column::uint("seed", recs.iter().map(|r| r.seed)),
        Column::text("attack", recs.iter().map(|r| r.attack.clone())),
        Column::text_opt("error", recs.iter().map(|r| r.error.clone())),
        f("effective_s", |r| r.effective_s),
        Column::bool("detected", recs.iter().map(|r| r.detected)),
        f("first_alarm_s", |r| r.first_alarm_s),
        f("delay_s", |r| r.delay_s),
        f("first_causal_alarm_s", |r| r.first_causal_alarm_s),
        f("causal_delay_s", |r| r.causal_delay_s),
        n("false_alarms", |r| r.false_alarms),
        n("twin_alarms", |r| r.twin_alarms),
        Column::uint("twin_samples", recs.iter().map(|r| r.twin_samples)),
        Column::uint(
            "twin_samples_alarmed",
            recs.iter().map(|r| r.twin_samples_alarmed),
        ),
        f("twin_max_r", |r| r.twin_max_r),
        f("twin_max_r_window", |r| r.twin_max_r_window),
        f("attacked_max_r", |r| r.attacked_max_r),
        f("attacked_max_r_causal", |r| r.attacked_max_r_causal),
        f("extra_vehicle_hours", |r| r.extra_vehicle_hours),
        f("max_queue_veh", |r| r.max_queue_veh),
        f("twin_max_queue_veh", |r| r.twin_max_queue_veh),
        f("conservation_error", |r| r.conservation_error),
        Column::float("wall_s", recs.iter().map(|r| r.wall_s), Some(6)),
    ]);
    Table { columns: cols }
}

/// `cases.csv` text: [`cases_table`] as CSV.
pub fn cases_csv(sf: &SpecFile, records: &[CaseRecord]) -> String {
    cases_table(sf, records).to_csv()
}

/// The `roc.csv` table (and `roc.parquet`): `threshold,fpr,tpr,tpr_causal,fpr_window`.
pub fn roc_table(points: &[RocPoint]) -> Table {
    let col =
        |name: &str, get: fn(&RocPoint) -> f64| Column::float(name, points.iter().map(get), None);
    Table {
        columns: vec![
            col("threshold", |p| p.threshold),
            col("fpr", |p| p.fpr),
            col("tpr", |p| p.tpr),
            col("tpr_causal", |p| p.tpr_causal),
            col("fpr_window", |p| p.fpr_window),
        ],
    }
}

/// The files of a finished campaign directory (`cases.jsonl`, then what [`write_outputs`]
/// writes, which depends on the `parquet` feature).
pub const OUTPUT_FILES: &[&str] = &[
    "cases.jsonl",
    "cases.csv",
    "campaign.json",
    "roc.csv",
    #[cfg(feature = "parquet")]
    "cases.parquet",
    #[cfg(feature = "parquet")]
    "roc.parquet",
];

/// Writes `cases.csv`, `campaign.json` and `roc.csv` into `out` from `records`
/// (duplicated indices: the first record wins); with the `parquet` feature also
/// `cases.parquet` and `roc.parquet` (the same tables, typed). See [`OUTPUT_FILES`].
pub fn write_outputs(
    out: &Path,
    sf: &SpecFile,
    records: &[CaseRecord],
    timings: Timings,
) -> Result<CampaignReport, CampaignError> {
    std::fs::create_dir_all(out).map_err(|e| io_err("create", out, e))?;
    let mut seen = BTreeSet::new();
    let mut recs: Vec<CaseRecord> = records
        .iter()
        .filter(|r| seen.insert(r.index))
        .cloned()
        .collect();
    recs.sort_by_key(|r| r.index);
    let rep = statistics(sf, &recs, timings);
    let w = |name: &str, text: String| -> Result<(), CampaignError> {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| io_err("write", &p, e))
    };
    let cases = cases_table(sf, &recs);
    w("cases.csv", cases.to_csv())?;
    w(
        "campaign.json",
        serde_json::to_string_pretty(&rep).unwrap_or_default() + "\n",
    )?;
    let roc = roc_table(&rep.roc);
    w("roc.csv", roc.to_csv())?;
    #[cfg(feature = "parquet")]
    for (name, t) in [("cases.parquet", &cases), ("roc.parquet", &roc)] {
        let p = out.join(name);
        t.write_parquet(&p).map_err(|e| io_err("write", &p, e))?;
    }
    if !out.join("spec.json").exists() {
        w(
            "spec.json",
            serde_json::to_string_pretty(sf).unwrap_or_default() + "\n",
        )?;
    }
    Ok(rep)
}

/// Writes the outputs of a campaign directory from its `cases.jsonl` (records read back, so a
/// run, a resumed run and a merge give the same files).
pub fn finalize(dir: &Path, timings: Timings) -> Result<CampaignReport, CampaignError> {
    let sf = read_spec(dir)?;
    let recs = read_records(dir)?;
    write_outputs(dir, &sf, &recs, timings)
}

fn read_spec(dir: &Path) -> Result<SpecFile, CampaignError> {
    let p = dir.join("spec.json");
    let t = std::fs::read_to_string(&p).map_err(|e| io_err("read", &p, e))?;
    serde_json::from_str(&t).map_err(|e| io_err("parse", &p, e))
}

/// Combines shard directories (their `cases.jsonl`) into `out`: `cases.jsonl` and the
/// [`write_outputs`] files. Timings: cases and simulations summed, wall time summed, threads
/// the largest.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<CampaignReport, CampaignError> {
    let first = dirs
        .first()
        .ok_or_else(|| CampaignError::Input("merge: no directories".into()))?;
    let sf = read_spec(first)?;
    let mut recs = Vec::new();
    let mut t = Timings::default();
    for d in dirs {
        let s = read_spec(d)?;
        if s != sf {
            return Err(CampaignError::Input(format!(
                "merge: {} is not a shard of the same campaign as {}",
                d.display(),
                first.display()
            )));
        }
        recs.extend(read_records(d)?);
        if let Ok(text) = std::fs::read_to_string(d.join("campaign.json"))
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
    std::fs::create_dir_all(out).map_err(|e| io_err("create", out, e))?;
    let mut seen = BTreeSet::new();
    recs.retain(|r| seen.insert(r.index));
    recs.sort_by_key(|r| r.index);
    let p = out.join("spec.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&sf).unwrap_or_default() + "\n",
    )
    .map_err(|e| io_err("write", &p, e))?;
    let mut jl = String::new();
    for r in &recs {
        jl.push_str(&serde_json::to_string(r).unwrap_or_default());
        jl.push('\n');
    }
    let p = out.join("cases.jsonl");
    std::fs::write(&p, jl).map_err(|e| io_err("write", &p, e))?;
    write_outputs(out, &sf, &recs, t)
}
