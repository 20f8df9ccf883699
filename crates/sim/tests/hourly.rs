//! False alarms per hour (campaign.json's `false_alarms_per_hour`), checked against a second
//! method: each distinct twin re-simulated on its own, its alarms and supervisor modes read
//! from the loop's steps, the episodes chained and the exposure summed here.

use std::path::PathBuf;

use rampguard_schema::CaseRecord;
use rampguard_sim::campaign::{CampaignSpec, RunOptions, finalize, run_campaign};
use rampguard_sim::simulation::{Recorder, StepView};
use rampguard_sim::{ResidualRecorder, Scenario, Simulation, prepare};

/// Case II's backstepping bank at a low threshold (many false alarms) through three switches.
const SETS: [&str; 5] = [
    "numerics.t_end=1500",
    "numerics.dx=10",
    "numerics.order=1",
    "decision.threshold=0.003",
    "schedule.changes=[{t=400.0,mode=2},{t=900.0,mode=1},{t=1200.0,mode=3}]",
];

fn campaign() -> String {
    let sets: Vec<String> = SETS.iter().map(|s| format!("{s:?}")).collect();
    format!(
        "base = \"fdi\"\nseed = 3\ncalibration_runs = 4\nfar = 0.75\nset = [{}]\n[axes]\nseeds = 4\n",
        sets.join(", ")
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-hourly-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Every step's time and supervisor mode.
#[derive(Clone, Default)]
struct Modes(Vec<(f64, u32)>);

impl Recorder for Modes {
    fn record(&mut self, s: &StepView<'_>) {
        self.0.push((s.signals.t, s.signals.sigma));
    }
}

/// Onsets each within 60 s of the previous one form one episode; its first onset's time.
fn chain(onsets: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    let mut last = f64::NEG_INFINITY;
    for &t in onsets {
        if t - last >= 60.0 {
            out.push(t);
        }
        last = t;
    }
    out
}

#[test]
fn false_alarms_per_hour_count_the_twins_episodes() {
    let spec = CampaignSpec::from_toml(&campaign(), None, &[]).unwrap();
    let dir = tmp("fdi");
    let opts = RunOptions {
        threads: Some(2),
        ..RunOptions::default()
    };
    let r = run_campaign(&spec, &dir, &opts, None).unwrap();
    let rep = finalize(&dir, r.timings).unwrap();
    let records: Vec<CaseRecord> = std::fs::read_to_string(dir.join("cases.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let g = &rep.groups[0];
    let h = g.false_alarms_per_hour.as_ref().expect("rule's rate");
    let op = g.operating_point.as_ref().unwrap();
    let hop = op
        .false_alarms_per_hour
        .as_ref()
        .expect("operating point's rate");
    let j = op.threshold;
    assert_eq!(h.twins, 4);

    // the second method: each twin alone
    let (mut episodes, mut op_episodes) = (0u64, 0u64);
    let mut per_mode = std::collections::BTreeMap::<u32, (u64, f64)>::new();
    let mut fresh = 0u64;
    for rec in &records {
        let mut sets: Vec<String> = SETS.iter().map(ToString::to_string).collect();
        sets.push(format!("seed={}", rec.seed));
        sets.push("attack.kind=none".into());
        let sc = Scenario::load_with_overrides("fdi", &sets).unwrap();
        let prepared = prepare(&sc).unwrap();
        let mut sim = Simulation::new(
            &sc,
            &prepared,
            true,
            (Modes::default(), ResidualRecorder::default()),
        )
        .unwrap();
        sim.run_to_end(None).unwrap();
        let dt = sim.dt();
        let (summary, (modes, res), _) = sim.finish();
        let warm = sc.decision.warmup_s;
        let alarms = summary.detection.unwrap().alarms;
        let starts = chain(&alarms);
        episodes += starts.len() as u64;
        let mode_at = |t: f64| modes.0.iter().rev().find(|x| x.0 <= t).unwrap().1;
        for &t in &starts {
            per_mode.entry(mode_at(t)).or_default().0 += 1;
        }
        // exposure: the steps' dt in [warm, t_end), by mode (a Riemann sum)
        for &(t, m) in &modes.0 {
            if t >= warm && t < sc.numerics.t_end {
                per_mode.entry(m).or_default().1 += dt / 3600.0;
            }
        }
        // the threshold rule at J: rising edges of r > J after the warm-up
        let mut above = false;
        let mut onsets = Vec::new();
        for (k, &x) in res.r.iter().enumerate() {
            let t = k as f64 * dt;
            if t + 1e-9 < warm {
                continue;
            }
            if x > j && !above {
                onsets.push(t);
            }
            above = x > j;
        }
        op_episodes += chain(&onsets).len() as u64;
        // the campaign's record of this twin says the same
        let tr = rec.twin_regime.as_ref().unwrap();
        assert_eq!(tr.episodes.len(), starts.len(), "seed {}", rec.seed);
        for (e, &t) in tr.episodes.iter().zip(&starts) {
            assert_eq!(e.t_s.to_bits(), t.to_bits());
            assert_eq!(e.mode, mode_at(t));
            fresh += 1;
        }
    }
    assert!(episodes >= 4, "the low threshold must alarm: {episodes}");
    assert!(fresh > 0);
    assert!(
        op_episodes > 0,
        "far = 0.75 must leave twins alarming at J = {j}"
    );
    assert_eq!(h.all.count, episodes);
    assert_eq!(hop.all.count, op_episodes);
    // armed hours: 4 twins x (1500 - 200) s
    assert!(
        (h.all.hours - 4.0 * 1300.0 / 3600.0).abs() < 1e-9,
        "{}",
        h.all.hours
    );
    assert!((h.all.per_hour - episodes as f64 / h.all.hours).abs() < 1e-12);
    assert!(h.all.lo <= h.all.per_hour && h.all.per_hour <= h.all.hi);
    for r in &h.by_mode {
        let m: u32 = r.regime.trim_start_matches("mode=").parse().unwrap();
        let (n, hours) = per_mode[&m];
        assert_eq!(r.rate.count, n, "{}", r.regime);
        // the Riemann sum is within a step per switch of the exact exposure
        assert!(
            (r.rate.hours - hours).abs() < 8.0 * 0.5 / 3600.0,
            "{} {hours}",
            r.rate.hours
        );
    }
    let bins: f64 = h.by_since_switch.iter().map(|r| r.rate.hours).sum();
    assert!((bins - h.all.hours).abs() < 1e-9);
    let binned: u64 = h.by_since_switch.iter().map(|r| r.rate.count).sum();
    assert_eq!(binned, episodes);
    let _ = std::fs::remove_dir_all(&dir);
}
