//! Threshold calibration from nominal Monte Carlo runs, eq. (threshold).
//!
//! `N` nominal twins of a scenario (attack off; seeds derived from the scenario's seed and the run
//! index) run in parallel; the residual of every plant step is kept; the threshold is the smallest
//! one whose false-alarm rate meets the target, on the chosen basis (per output sample, the
//! paper's reading, or per run). Both rates are reported with Wilson intervals.

use rayon::prelude::*;

use rampguard_attack::AttackKind;
use rampguard_detect::{RateBasis, ResidualSeries};
pub use rampguard_schema::CalibrationReport;

use crate::scenario::Scenario;
use crate::simulation::{ResidualRecorder, SimError, Simulation, prepare};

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
    let results: Vec<Result<(Vec<f64>, f64), SimError>> = seeds
        .par_iter()
        .map(|&seed| {
            let mut sc = nominal.clone();
            sc.seed = seed;
            let mut sim = Simulation::new(&sc, &prepared, true, ResidualRecorder::default())?;
            sim.run_to_end(None)?;
            let dt = sim.dt();
            let (_, rec, _) = sim.finish();
            Ok((rec.r, dt))
        })
        .collect();
    let mut series = Vec::with_capacity(runs);
    let mut dt = 0.0;
    for r in results {
        let (r, d) = r?;
        dt = d;
        series.push(ResidualSeries { r });
    }
    // the threshold from what the operator knows (its decision rule, its loop period)
    let knowledge = crate::knowledge::knowledge(&nominal)?;
    debug_assert_eq!(knowledge.loop_dt.to_bits(), dt.to_bits());
    let settings = knowledge.decision;
    let cal = rampguard_operator::calibrate::threshold(&knowledge, &series, basis, far)
        .map_err(|e| SimError::Invalid(e.into()))?;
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
        detector: scenario.detector.kind,
        sensors: scenario.sensor_list(),
        notes,
    })
}
