//! The campaign engine. Case `i` uses seed `derived_seed(campaign seed, seed index)`, so its
//! result depends on neither threads, shard nor order. Cases that share a seed and all
//! non-`attack.*` axis values share one nominal twin, simulated once; each attacked run is
//! forked from its twin just before the attack can act (`run_until`, `clone`, `set_attack`), so
//! the common prefix is simulated once. Every finished case is appended to `cases.jsonl`
//! (flushed), so `resume` skips what an interrupted campaign finished.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rampguard_attack::AttackKind;
use rampguard_detect::Rate;
use rampguard_schema::{CampaignCalibration, CaseRecord, Timings};
use rayon::prelude::*;

use super::calcache::CalibrationCache;
use super::integrity::{code_version, spec_file};
use super::jsonl::expected;
use super::outdir::prepare;
use super::record::{CaseRecorder, base_record, fin, finish_run};
use super::spec::{CampaignSpec, Case};
use super::{CampaignError, io_err};
use crate::fsio::{DirLock, write_atomic};
use crate::scenario::Scenario;
use crate::simulation::{
    Prepared, ResidualRecorder, SimError, Simulation, critical_gains, prepare_with,
};
use rampguard_model::time_reached;

/// The critical gains of one scenario shape, or why it is refused.
type CriticalGains = Result<Vec<Option<f64>>, SimError>;

/// Engine options.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Threads (None: `RAYON_NUM_THREADS`, then all cores).
    pub threads: Option<usize>,
    /// `(i, n)`, 1-based: run the cases whose index is `i - 1` mod `n`.
    pub shard: Option<(usize, usize)>,
    /// Skip the cases already in `cases.jsonl` (the directory's spec must be this one).
    pub resume: bool,
    /// Replace what a campaign wrote into the directory, whatever its spec.
    pub force: bool,
    /// Stop after this many new cases (lowest indices first): tests, dry runs.
    pub limit: Option<usize>,
    /// Fork attacked runs from their twins (default on; off: every run from t = 0).
    pub no_fork: bool,
    /// The user calibration cache directory shared across campaigns (`None`: only the
    /// campaign directory's own cache; see [`super::calcache`]).
    pub calibration_cache: Option<PathBuf>,
}

/// What [`run_campaign`] did.
#[derive(Debug, Clone)]
pub struct CampaignRun {
    /// `--resume` of a finished campaign: nothing ran and nothing was written (its outputs are
    /// as they were; finalizing would only change its timings).
    pub complete: bool,
    /// Why the bad lines were bad (`1 a case recorded twice`), empty without bad lines.
    pub bad_reasons: String,
    /// Timings of this invocation.
    pub timings: Timings,
    /// Cases skipped (already in `cases.jsonl`).
    pub skipped: usize,
    /// Cases of the shard (or campaign).
    pub total: usize,
    /// Bad lines (truncated, corrupt, not UTF-8) cut from `cases.jsonl` before resuming.
    pub bad_lines: usize,
    /// `--limit` stopped the run before the last case of the shard.
    pub limited: bool,
    /// What went wrong without stopping the campaign (a calibration cache that could not be
    /// read or written).
    pub warnings: Vec<String>,
}

/// One combination of the axes: its attacked scenario and its preparation (or why it is
/// refused, recorded in every case of it).
pub(crate) struct Shape {
    pub(crate) attacked: Scenario,
    prepared: Result<Prepared, String>,
}

/// What a campaign is doing when it reports progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Running the held-out nominal twins that calibrate the operating point (`done` of
    /// `total` twins, over every twin shape).
    Calibration,
    /// Running the cases (`done` of `total`).
    Cases,
}

/// A campaign's progress callback: `(phase, done, total)`.
pub type Progress<'a> = &'a (dyn Fn(Phase, usize, usize) + Sync);

/// Runs `spec` into `dir` (`cases.jsonl` streamed; call [`super::finalize`] for the other outputs).
/// `progress(phase, done, total)` is called after each calibration twin, then after each case.
///
/// Before any case runs, the directory is locked (a second writer is refused,
/// [`CampaignError::Locked`]) and checked ([`prepare`]): resumed only when its `spec.json` is
/// this spec and shard, refused when it holds a campaign and neither `resume` nor `force` is set.
/// Every record written carries the spec hash and code version of `spec.json`. A resumed
/// campaign calibrates the operating points of every shape of its shard (not only of the cases
/// left), so they do not depend on where it stopped; a resumed campaign with nothing left to
/// run and its outputs written returns at once ([`CampaignRun::complete`]), writing nothing.
/// A case whose run panics is recorded as failed with the panic's message.
pub fn run_campaign(
    spec: &CampaignSpec,
    dir: &Path,
    opts: &RunOptions,
    progress: Option<Progress<'_>>,
) -> Result<CampaignRun, CampaignError> {
    let mut cases = spec.cases();
    if let Some((i, n)) = opts.shard {
        if n == 0 || i == 0 || i > n {
            return Err(CampaignError::Option {
                option: "shard",
                value: format!("{i}/{n}"),
                rule: "need 1 <= i <= n".into(),
            });
        }
        cases.retain(|c| c.index % n == i - 1);
    }
    let mut sf = spec_file(spec, opts.shard)?;
    let _lock = DirLock::acquire(dir)?;
    let found = prepare(dir, &sf, &expected(spec, &cases), opts.resume, opts.force)?;
    let total = cases.len();
    let jsonl = dir.join("cases.jsonl");
    // every shape of the shard: the operating points do not depend on the cases left
    let all_combos: BTreeSet<usize> = cases.iter().map(|c| c.combo).collect();
    cases.retain(|c| !found.done.contains(&c.index));
    let skipped = total - cases.len();
    let outcome = |complete: bool, threads: usize, limited: bool| CampaignRun {
        complete,
        bad_reasons: found.bad_reasons.clone(),
        timings: Timings {
            threads,
            ..Timings::default()
        },
        skipped,
        total,
        bad_lines: found.bad_lines,
        limited,
        warnings: Vec::new(),
    };
    if cases.is_empty()
        && opts.resume
        && found.bad_lines == 0
        && ["campaign.json", "spec.json", OPERATING_POINT_FILE]
            .iter()
            .all(|f| dir.join(f).is_file())
    {
        return Ok(outcome(true, 0, false));
    }
    if let Some(k) = opts.limit {
        sf.limited = cases.len() > k;
        cases.truncate(k);
    }
    let sp = dir.join("spec.json");
    write_atomic(
        &sp,
        serde_json::to_string_pretty(&sf).unwrap_or_default() + "\n",
    )
    .map_err(|e| io_err("write", &sp, e))?;
    let hash = sf.spec_hash.clone();
    let version = sf.version.clone();

    // shapes: one validation (critical gains) per distinct nominal scenario
    let combos: BTreeSet<usize> = cases.iter().map(|c| c.combo).collect();
    let mut kcrit: HashMap<String, (Scenario, CriticalGains)> = HashMap::new();
    let mut shapes: HashMap<usize, Shape> = HashMap::new();
    for &c in &all_combos {
        let key = spec.twin_combo_key(c);
        if !kcrit.contains_key(&key) {
            let nominal = spec.scenario(c, true)?;
            // the cheap rules first: an invalid shape costs no root search
            let ok = nominal.validate().map_err(SimError::Invalid).and_then(|_| {
                let kc = critical_gains(&nominal);
                prepare_with(&nominal, &kc).map(|_| kc)
            });
            kcrit.insert(key.clone(), (nominal, ok));
        }
        if !combos.contains(&c) {
            continue;
        }
        let attacked = spec.scenario(c, false)?;
        let prepared = match &kcrit[&key].1 {
            Ok(kc) => prepare_with(&attacked, kc).map_err(|e| e.to_string()),
            Err(e) => Err(e.to_string()),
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
        .map_err(|e| CampaignError::Option {
            option: "threads",
            value: threads.to_string(),
            rule: format!("no thread pool: {e}"),
        })?;
    let mut cache = CalibrationCache::new(dir, opts.calibration_cache.as_deref(), &code_version());
    let points = pool.install(|| calibrate_shapes(spec, &kcrit, &mut cache, progress))?;
    let op_path = dir.join(OPERATING_POINT_FILE);
    let mut cal: Vec<CampaignCalibration> = points.values().cloned().collect();
    cal.sort_by(|a, b| a.shape.cmp(&b.shape));
    write_atomic(
        &op_path,
        serde_json::to_string_pretty(&cal).unwrap_or_default() + "\n",
    )
    .map_err(|e| io_err("write", &op_path, e))?;
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jsonl)
        .map_err(|e| io_err("open", &jsonl, e))?;
    let writer = Mutex::new((std::io::BufWriter::new(file), None::<std::io::Error>));
    let n_cases: usize = jobs.iter().map(|(_, v)| v.len()).sum();
    let finished = AtomicUsize::new(0);
    let sims = AtomicUsize::new(0);
    let start = Instant::now();
    pool.install(|| {
        jobs.par_iter().for_each(|((tkey, _), job)| {
            let (nominal, kc) = &kcrit[tkey];
            let op = points.get(tkey).map(|p| p.threshold);
            let recs = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                run_job(spec, nominal, kc, &shapes, job, opts.no_fork, op, &sims)
            }))
            .unwrap_or_else(|panic| {
                let why = panic
                    .downcast_ref::<&str>()
                    .map(ToString::to_string)
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                job.iter()
                    .map(|c| {
                        let kind = shapes[&c.combo].attacked.attack.kind;
                        let e = format!("internal error (a panic; please report it): {why}");
                        base_record(spec, c, kind, Some(e))
                    })
                    .collect()
            });
            let mut w = writer.lock().unwrap_or_else(|e| e.into_inner());
            for mut r in recs {
                r.spec_hash.clone_from(&hash);
                r.version.clone_from(&version);
                let line = serde_json::to_string(&r).unwrap_or_default();
                if let Err(e) = writeln!(w.0, "{line}").and_then(|_| w.0.flush()) {
                    w.1 = Some(e);
                }
                let k = finished.fetch_add(1, Ordering::Relaxed) + 1;
                if let Some(p) = progress {
                    p(Phase::Cases, k, n_cases);
                }
            }
        });
    });
    let wall = start.elapsed().as_secs_f64();
    let (_, err) = writer.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = err {
        return Err(io_err("append to", &jsonl, e));
    }
    let mut run = outcome(false, threads, sf.limited);
    run.warnings = std::mem::take(&mut cache.warnings);
    run.timings = Timings {
        cases: n_cases,
        simulations: sims.load(Ordering::Relaxed),
        wall_s: wall,
        cases_per_second: if wall > 0.0 {
            n_cases as f64 / wall
        } else {
            0.0
        },
        threads,
        calibration_simulated: cache.simulated,
        calibration_cached: cache.cached,
    };
    Ok(run)
}

/// The file of a campaign directory that holds the operating points (one per twin shape).
pub const OPERATING_POINT_FILE: &str = "operating-point.json";

/// The operating point of every valid twin shape: `spec.calibration_runs` held-out nominal twins
/// (seeds [`CampaignSpec::calibration_seed`], refused if any is an evaluated seed), the maximum
/// of `r` after the warm-up in each, and the threshold `J` = the smallest of those maxima with at
/// most `floor(far N)` maxima above it: the threshold rule `r > J` alarms in at most a fraction
/// `far` of the calibration twins.
///
/// A twin whose maximum is in `cache` is not simulated; the ones simulated are added to it.
fn calibrate_shapes(
    spec: &CampaignSpec,
    kcrit: &HashMap<String, (Scenario, CriticalGains)>,
    cache: &mut CalibrationCache,
    progress: Option<Progress<'_>>,
) -> Result<HashMap<String, CampaignCalibration>, CampaignError> {
    let n = spec.calibration_runs;
    let mut out = HashMap::new();
    if n == 0 {
        return Ok(out);
    }
    let seeds: Vec<u64> = (0..n).map(|i| spec.calibration_seed(i)).collect();
    let evaluated: BTreeSet<u64> = spec.cases().iter().map(|c| c.seed).collect();
    if let Some(s) = seeds.iter().find(|s| evaluated.contains(s)) {
        return Err(CampaignError::Spec {
            key: "axes.seeds".into(),
            message: format!(
                "seed {s} is also a held-out calibration seed: calibration and evaluation must \
                 not share runs (set calibration_runs = 0 or other seeds)"
            ),
        });
    }
    let mut keys: Vec<&String> = kcrit.keys().collect();
    keys.sort();
    let cached: HashMap<&String, Vec<Option<Option<f64>>>> = keys
        .iter()
        .filter(|k| kcrit[**k].1.is_ok())
        .map(|&k| (k, cache.lookup(&kcrit[k].0, &seeds)))
        .collect();
    let total: usize = cached
        .values()
        .map(|v| v.iter().filter(|x| x.is_none()).count())
        .sum();
    let done = AtomicUsize::new(0);
    for key in keys {
        let (nominal, kc) = &kcrit[key];
        let Ok(kc) = kc else { continue };
        let prepared = Prepared {
            k_crit: kc.clone(),
            warnings: Vec::new(),
        };
        let warm = nominal.decision.warmup_s;
        let hits = &cached[key];
        let missing: Vec<u64> = seeds
            .iter()
            .zip(hits)
            .filter(|(_, h)| h.is_none())
            .map(|(&s, _)| s)
            .collect();
        let simulated: Vec<Result<f64, SimError>> = missing
            .par_iter()
            .map(|&seed| {
                let mut sc = nominal.clone();
                sc.seed = seed;
                let mut sim = Simulation::new(&sc, &prepared, true, ResidualRecorder::default())?;
                sim.run_to_end(None)?;
                let dt = sim.dt();
                let (_, rec, _) = sim.finish();
                if let Some(p) = progress {
                    p(
                        Phase::Calibration,
                        done.fetch_add(1, Ordering::Relaxed) + 1,
                        total,
                    );
                }
                Ok(rec
                    .r
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| time_reached(*i as f64 * dt, warm))
                    .map(|(_, &x)| x)
                    .fold(f64::NEG_INFINITY, f64::max))
            })
            .collect();
        let mut fresh: Vec<(u64, Option<f64>)> = Vec::with_capacity(missing.len());
        for (&seed, x) in missing.iter().zip(simulated) {
            let x = x?;
            fresh.push((seed, x.is_finite().then_some(x)));
        }
        cache.store(nominal, &fresh);
        cache.simulated += missing.len();
        cache.cached += n - missing.len();
        let mut fresh_it = fresh.iter();
        let mut m: Vec<f64> = hits
            .iter()
            .map(|h| {
                let v = match h {
                    Some(v) => *v,
                    None => fresh_it.next().and_then(|x| x.1),
                };
                v.unwrap_or(f64::NEG_INFINITY)
            })
            .collect();
        m.sort_by(f64::total_cmp);
        let allowed = (spec.far * n as f64).floor() as usize;
        let threshold = m[n - 1 - allowed.min(n - 1)];
        let above = m.iter().filter(|&&x| x > threshold).count() as u64;
        out.insert(
            key.clone(),
            CampaignCalibration {
                shape: key.clone(),
                runs: n,
                seeds: seeds.iter().take(5).copied().collect(),
                far_target: spec.far,
                threshold,
                false_alarm_per_run: Rate::wilson(above, n as u64),
            },
        );
    }
    Ok(out)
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

/// The cases of one twin (a seed and the non-attack axis values): the twin runs once, each
/// attacked run is forked from it, and each is judged at the shape's operating point `op`.
#[allow(clippy::too_many_arguments)]
fn run_job(
    spec: &CampaignSpec,
    nominal: &Scenario,
    nominal_kcrit: &CriticalGains,
    shapes: &HashMap<usize, Shape>,
    job: &[Case],
    no_fork: bool,
    op: Option<f64>,
    sims: &AtomicUsize,
) -> Vec<CaseRecord> {
    let t0 = Instant::now();
    let record: CaseRecorder = Default::default();
    let mut twin_sc = nominal.clone();
    twin_sc.seed = job[0].seed;
    let fail =
        |c: &Case, e: String| base_record(spec, c, shapes[&c.combo].attacked.attack.kind, Some(e));
    // every case of the job shares the nominal's validation; an invalid nominal fails them all
    let twin_prepared = match nominal_kcrit {
        Ok(kc) => Prepared {
            k_crit: kc.clone(),
            warnings: Vec::new(),
        },
        Err(e) => return job.iter().map(|c| fail(c, e.to_string())).collect(),
    };
    let mut twin = match Simulation::new(&twin_sc, &twin_prepared, true, record.clone()) {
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
    let mut forks: Vec<(&Case, Result<Simulation<CaseRecorder>, String>)> = Vec::new();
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
            Simulation::new(&sc, prepared, true, record.clone()).map_err(|e| e.to_string())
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
        None => twin.run_to_end(None).map_err(|e| e.to_string()).map(|_| {
            let clean = twin.recorder().clean.clone();
            (finish_run(twin, &twin_sc, None, op), clean)
        }),
    };
    let n = job.len() as f64;
    let twin_wall = t0.elapsed().as_secs_f64() / n;
    let mut out = Vec::with_capacity(job.len());
    for (c, sim) in forks {
        let t1 = Instant::now();
        let shape = &shapes[&c.combo];
        let res = sim.and_then(|mut s| {
            s.run_to_end(None).map_err(|e| e.to_string())?;
            let clean = twin_out.as_ref().ok().map(|(_, c)| c);
            Ok(finish_run(s, &shape.attacked, clean, op))
        });
        let mut rec = match (&twin_out, res) {
            (Err(e), _) => fail(c, format!("nominal twin: {e}")),
            (_, Err(e)) => fail(c, e),
            (Ok((tw, _)), Ok(a)) => {
                let mut r = base_record(spec, c, shape.attacked.attack.kind, None);
                r.effective_s = a.effective;
                if let Some(d) = &a.det {
                    r.detected = d.detected;
                    r.first_alarm_s = d.first_alarm_s;
                    r.delay_s = d.delay_s;
                    r.first_causal_alarm_s = d.first_causal_alarm_s;
                    r.causal_delay_s = d.first_causal_alarm_s.zip(a.effective).map(|(x, e)| x - e);
                    r.false_alarms = d.alarms_before_effective;
                    r.earliest_visible_s = d.earliest_visible_s;
                    r.nominal_transport_s = d.nominal_transport_s;
                    r.alarms_before_bound = d.alarms_before_bound;
                    // detected only when the run's diagnosis is an attack (not every alarm
                    // explained by a failed sensor)
                    r.causal_detected = d.first_causal_alarm_s.is_some()
                        && d.alarms_before_bound == 0
                        && d.diagnosis == rampguard_detect::Diagnosis::Attack;
                    r.hypothesis = d.hypothesis;
                    r.hypothesis_correct = a.hypothesis_correct;
                    r.diagnosis = Some(d.diagnosis);
                    r.faulty_sensors.clone_from(&d.faulty_sensors);
                }
                if let Some(d) = &tw.det {
                    r.twin_diagnosis = Some(d.diagnosis);
                }
                r.attacked_max_r_pre_bound = a.max_pre_bound;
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
                r.twin_regime.clone_from(&tw.regime);
                if let Some((m, since)) = a.onset {
                    r.onset_mode = Some(m);
                    r.onset_since_switch_s = Some(since);
                }
                r.conservation_error = fin(a.cons.abs().max(tw.cons.abs()));
                if let Some(j) = op {
                    let warm = shape.attacked.decision.warmup_s;
                    r.op_threshold = Some(j);
                    r.op_twin_alarm = Some(tw.max_warm.is_some_and(|m| m > j));
                    let bound = r.earliest_visible_s;
                    // an alarm before the bound is a false alarm: the run counts as not detected
                    let causal = a
                        .op_first_alarm
                        .zip(bound)
                        .filter(|(t, b)| time_reached(*t, *b));
                    r.op_detected = Some(a.effective.is_some() && causal.is_some());
                    if let (Some((t, b)), Some(te)) = (causal, a.effective) {
                        r.op_delay_s = Some(t - te);
                        r.op_delay_after_bound_s = Some(t - b);
                        r.op_isolated = a.op_isolated;
                    }
                    let _ = warm;
                }
                r
            }
        };
        rec.wall_s = twin_wall + t1.elapsed().as_secs_f64();
        out.push(rec);
    }
    out.sort_by_key(|r| r.index);
    out
}
