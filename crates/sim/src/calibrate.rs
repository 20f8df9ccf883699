//! Threshold calibration from nominal Monte Carlo runs, eq. (threshold).
//!
//! `N` nominal twins of a scenario (attack off; seeds derived from the scenario's seed and the run
//! index) run in parallel; the residual of every plant step is kept; the threshold is the smallest
//! one whose false-alarm rate meets the target, on the chosen basis (per output sample, the
//! paper's reading, or per run). Both rates are reported with Wilson intervals.

use rayon::prelude::*;
use serde::Serialize;

use rampguard_detect::{Rate, RateBasis, ResidualSeries};

use crate::scenario::{AttackKind, Scenario};
use crate::simulation::{RecordOptions, SimError, Simulation, decision_settings, prepare};

/// SplitMix64 finalizer: decorrelates nearby inputs.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of run `index` of a campaign or calibration with master seed `seed`
/// (a hash, not `seed + index`, so nearby master seeds do not share runs).
pub fn derived_seed(seed: u64, index: u64) -> u64 {
    splitmix(seed ^ splitmix(index.wrapping_add(0x5EED)))
}

/// `calibration.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// Scenario name.
    pub scenario: String,
    /// The calibrated threshold (`J`; `h` for CUSUM).
    pub threshold: f64,
    /// Rule name.
    pub rule: String,
    /// The rule's parameters, with the calibrated threshold in place.
    pub decision: rampguard_detect::DecisionSettings,
    /// Warm-up [s].
    pub warmup_s: f64,
    /// What `far_target` means: "sample" or "run".
    pub basis: RateBasis,
    /// Target rate.
    pub far_target: f64,
    /// Fraction of output samples after warm-up at which the rule decides "attack".
    pub per_sample_far: Rate,
    /// Fraction of nominal runs with at least one alarm after warm-up.
    pub per_run_far: Rate,
    /// Number of nominal runs.
    pub runs: usize,
    /// Their seeds (`ChaCha8Rng`, one stream per source).
    pub seeds: Vec<u64>,
    /// Plain-language reading of the rates.
    pub notes: Vec<String>,
}

/// Calibrates the threshold of `scenario`'s decision rule on `runs` nominal twins.
pub fn calibrate_scenario(
    scenario: &Scenario,
    runs: usize,
    far: f64,
    basis: RateBasis,
) -> Result<CalibrationReport, SimError> {
    let mut nominal = scenario.clone();
    nominal.attack.kind = AttackKind::None;
    let prepared = prepare(&nominal)?;
    let seeds: Vec<u64> = (0..runs as u64)
        .map(|i| derived_seed(scenario.seed, i))
        .collect();
    let record = RecordOptions {
        residual_steps: true,
        ..RecordOptions::summary_only()
    };
    let results: Vec<Result<(Vec<f64>, f64), SimError>> = seeds
        .par_iter()
        .map(|&seed| {
            let mut sc = nominal.clone();
            sc.seed = seed;
            let mut sim = Simulation::new(&sc, &prepared, record)?;
            sim.run_to_end(None)?;
            Ok((sim.residual_steps().to_vec(), sim.dt()))
        })
        .collect();
    let mut series = Vec::with_capacity(runs);
    let mut dt = 0.0;
    for r in results {
        let (r, d) = r?;
        dt = d;
        series.push(ResidualSeries { r });
    }
    let settings = decision_settings(&scenario.decision);
    let cal = rampguard_detect::calibrate(&series, &settings, dt, scenario.output.dt, basis, far)
        .map_err(SimError::Detect)?;
    let ps = cal.rates.per_sample.value;
    let mut notes = vec![format!(
        "per-sample rate {:.4}: with one output sample every {} s, a nominal run raises the \
         decision on average every {:.1} s after warm-up",
        ps,
        scenario.output.dt,
        if ps > 0.0 {
            scenario.output.dt / ps
        } else {
            f64::INFINITY
        }
    )];
    notes.push(format!(
        "per-run rate {:.3}: the fraction of nominal runs ({}) with at least one false alarm",
        cal.rates.per_run.value, runs
    ));
    notes.push(
        "per-sample intervals treat samples as independent; residual samples are autocorrelated, \
         so the per-sample interval is optimistic (the per-run interval is exact for independent \
         runs)"
            .to_string(),
    );
    Ok(CalibrationReport {
        scenario: scenario.name.clone(),
        threshold: cal.threshold,
        rule: settings.rule.name().to_string(),
        decision: settings.with_threshold(cal.threshold),
        warmup_s: settings.warmup_s,
        basis,
        far_target: far,
        per_sample_far: cal.rates.per_sample,
        per_run_far: cal.rates.per_run,
        runs,
        seeds,
        notes,
    })
}
