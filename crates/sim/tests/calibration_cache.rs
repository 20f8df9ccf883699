//! The calibration cache: a second campaign of the same twin shape runs no calibration twin
//! and gets the same operating point bit for bit, from the user cache or the campaign
//! directory's own; another shape, or a corrupt entry, is simulated again.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rampguard_sim::campaign::calcache::DIR_CACHE;
use rampguard_sim::campaign::engine::Phase;
use rampguard_sim::campaign::{CampaignReport, CampaignSpec, RunOptions, finalize, run_campaign};

const SETS: [&str; 5] = [
    "numerics.t_end=300",
    "numerics.dx=20",
    "numerics.order=1",
    "attack.onset_s=220",
    "decision.warmup_s=150",
];

fn spec(extra: &str) -> CampaignSpec {
    let text =
        format!("base = \"fdi\"\nseed = 9\ncalibration_runs = 5\n{extra}[axes]\nseeds = 3\n");
    let sets: Vec<String> = SETS.iter().map(ToString::to_string).collect();
    CampaignSpec::from_toml(&text, None, &sets).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-calcache-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `s` into `dir` and returns the report and how many calibration twins were simulated.
fn run(s: &CampaignSpec, dir: &Path, user: Option<&Path>) -> (CampaignReport, usize, Vec<String>) {
    let twins = AtomicUsize::new(0);
    let tick = |p: Phase, _: usize, _: usize| {
        if p == Phase::Calibration {
            twins.fetch_add(1, Ordering::Relaxed);
        }
    };
    let o = RunOptions {
        threads: Some(2),
        force: true,
        calibration_cache: user.map(Path::to_path_buf),
        ..RunOptions::default()
    };
    let r = run_campaign(s, dir, &o, Some(&tick)).unwrap();
    let w = r.warnings.clone();
    (finalize(dir, r.timings).unwrap(), twins.into_inner(), w)
}

fn threshold(r: &CampaignReport) -> u64 {
    r.calibration[0].threshold.to_bits()
}

#[test]
fn a_second_campaign_of_the_same_shape_runs_no_calibration_twin() {
    let user = tmp("user");
    let (a, b, c) = (tmp("a"), tmp("b"), tmp("c"));
    let s = spec("");
    let (first, n1, _) = run(&s, &a, Some(&user));
    assert_eq!((n1, first.timings.calibration_cached), (5, 0));
    assert!(a.join(DIR_CACHE).read_dir().unwrap().count() == 1);

    // another directory, the same spec: all five from the user cache, same figures
    let (second, n2, _) = run(&s, &b, Some(&user));
    assert_eq!((n2, second.timings.calibration_cached), (0, 5));
    assert_eq!(threshold(&first), threshold(&second));
    assert_eq!(
        serde_json::to_value(&first.groups).unwrap(),
        serde_json::to_value(&second.groups).unwrap()
    );

    // the campaign directory's own cache serves a rerun without the user cache
    let (third, n3, _) = run(&s, &a, None);
    assert_eq!((n3, third.timings.calibration_cached), (0, 5));
    assert_eq!(threshold(&first), threshold(&third));

    // another target rate of the same twins: the maxima are reused, the threshold is new
    let (far, n4, _) = run(&spec("far = 0.4\n"), &c, Some(&user));
    assert_eq!(n4, 0);
    assert!(far.calibration[0].threshold <= first.calibration[0].threshold);

    // more calibration twins: only the new seeds run
    let mut seven = spec("");
    seven.calibration_runs = 7;
    let (more, n5, _) = run(&seven, &c, Some(&user));
    assert_eq!((n5, more.timings.calibration_cached), (2, 5));

    // another twin shape (the noise level) shares nothing
    let noisy = {
        let mut x = spec("");
        x.sets.push("uncertainty.noise.level=0.03".into());
        x
    };
    let (_, n6, _) = run(&noisy, &c, Some(&user));
    assert_eq!(n6, 5);
    for d in [user, a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_corrupt_entry_is_ignored_with_a_warning_and_simulated_again() {
    let (user, a, b) = (tmp("cu"), tmp("ca"), tmp("cb"));
    let s = spec("");
    let (first, _, _) = run(&s, &a, Some(&user));
    let entry = std::fs::read_dir(user.join("calibration"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::write(&entry, b"{ not json").unwrap();
    let (again, n, w) = run(&s, &b, Some(&user));
    assert_eq!(n, 5);
    assert!(w.iter().any(|x| x.contains("unreadable")), "{w:?}");
    assert_eq!(threshold(&first), threshold(&again));
    // and the entry is whole again
    let text = std::fs::read_to_string(&entry).unwrap();
    assert!(serde_json::from_str::<serde_json::Value>(&text).is_ok());
    for d in [user, a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}
