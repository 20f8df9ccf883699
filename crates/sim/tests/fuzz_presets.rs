//! Mutation fuzzing of the preset files: each case takes a preset's TOML text, mutates it (a
//! number replaced by a hostile value, a line dropped or doubled, the text cut short, a byte
//! inserted), then parses, validates and, when valid, runs it (detection on, its nominal twin
//! included). Every outcome must be a value or a typed error: no panic, no hang (the work of a
//! valid case is bounded by `[limits]`, lowered here so that every run stays short), no abort,
//! no non-finite number in the outputs, and every refusal names a field or the file.
//!
//! `RAMPGUARD_FUZZ_CASES` sets the number of cases (default 48; `.ci/run` runs more in a
//! release build). The counts of each outcome are printed (`--nocapture`).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use rampguard_sim::{Scenario, ScenarioError, SimError, presets, run};

const HOSTILE: [&str; 16] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "0.5",
    "1e9",
    "2.5",
    "7",
    "99999999999999999999",
    "-0.0",
    "\"x\"",
    "[]",
];

/// Work small enough for a debug build: about a second per valid case at most.
const LIMITS: &str = "\n[limits]\ncell_updates = 3e7\nsamples = 1e5\nfield_values = 1e6\n";

#[derive(Debug, Clone)]
enum Mutation {
    Number { nth: usize, with: &'static str },
    DropLine(usize),
    DoubleLine(usize),
    Cut(usize),
    Insert { at: usize, byte: u8 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (0usize..200, prop::sample::select(HOSTILE.to_vec()))
            .prop_map(|(nth, with)| Mutation::Number { nth, with }),
        1 => (0usize..300).prop_map(Mutation::DropLine),
        1 => (0usize..300).prop_map(Mutation::DoubleLine),
        1 => (0usize..20_000).prop_map(Mutation::Cut),
        1 => (0usize..20_000, any::<u8>()).prop_map(|(at, byte)| Mutation::Insert { at, byte }),
    ]
}

/// The byte ranges of the numeric literals of `text` outside comments.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split('#').next().unwrap_or("");
        let b = code.as_bytes();
        let mut i = 0;
        while i < b.len() {
            let starts = (b[i].is_ascii_digit() || b[i] == b'-')
                && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
            if starts {
                let j = (i + 1..b.len())
                    .find(|&j| !(b[j].is_ascii_alphanumeric() || b"._+-".contains(&b[j])))
                    .unwrap_or(b.len());
                if b[i..j].iter().any(u8::is_ascii_digit) {
                    out.push((offset + i, offset + j));
                }
                i = j;
            } else {
                i += 1;
            }
        }
        offset += line.len();
    }
    out
}

fn apply(text: &str, m: &Mutation) -> Vec<u8> {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    match *m {
        Mutation::Number { nth, with } => {
            let n = numbers(text);
            let (a, b) = n[nth % n.len()];
            format!("{}{with}{}", &text[..a], &text[b..]).into_bytes()
        }
        Mutation::DropLine(i) => {
            let i = i % lines.len();
            lines
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != i)
                .map(|(_, l)| *l)
                .collect::<String>()
                .into_bytes()
        }
        Mutation::DoubleLine(i) => {
            let i = i % lines.len();
            let mut v: Vec<&str> = lines.clone();
            v.insert(i, lines[i]);
            v.concat().into_bytes()
        }
        Mutation::Cut(at) => text.as_bytes()[..at % text.len()].to_vec(),
        Mutation::Insert { at, byte } => {
            let mut v = text.as_bytes().to_vec();
            v.insert(at % text.len(), byte);
            v
        }
    }
}

static TRIED: AtomicUsize = AtomicUsize::new(0);
static REFUSED: AtomicUsize = AtomicUsize::new(0);
static RAN: AtomicUsize = AtomicUsize::new(0);

fn cases() -> u32 {
    std::env::var("RAMPGUARD_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(48)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]
    #[test]
    fn a_mutated_preset_is_refused_clearly_or_runs_finitely(
        preset in prop::sample::select(presets::names()),
        m in mutation(),
    ) {
        TRIED.fetch_add(1, Ordering::Relaxed);
        let text = presets::get(preset).unwrap();
        let bytes = apply(text, &m);
        let Ok(mutated) = String::from_utf8(bytes) else {
            // the CLI refuses invalid UTF-8 when reading a file; nothing to parse here
            REFUSED.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        };
        // lowered limits (a mutated [limits] table of its own makes the text a duplicate: refused)
        let start = Instant::now();
        let scenario = match Scenario::from_toml_str(&format!("{mutated}{LIMITS}")) {
            Ok(s) => s,
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(!msg.is_empty());
                if let ScenarioError::Invalid(errors) = &e {
                    for f in errors {
                        prop_assert!(!f.path.is_empty(), "{m:?}: an error without a path: {f}");
                    }
                }
                REFUSED.fetch_add(1, Ordering::Relaxed);
                return Ok(());
            }
        };
        match run(&scenario, None) {
            Ok(r) => {
                RAN.fetch_add(1, Ordering::Relaxed);
                let (c, i) = (&r.summary.conservation, &r.summary.impact);
                for x in [c.vehicles_start, c.vehicles_end, c.inflow, c.outflow, c.queue_end,
                    i.vehicle_hours_total, i.max_queue_veh, i.vehicles_out] {
                    prop_assert!(x.is_finite(), "{m:?}: a non-finite summary number");
                }
                prop_assert!(r.summary.conservation.relative_error <= 1e-10,
                    "{m:?}: balance {}", r.summary.conservation.relative_error);
                for s in &r.timeseries {
                    let g = &s.signals;
                    for x in [g.t, g.q_s, g.u_nominal, g.u_applied, g.q_in, g.y, g.y_meas, s.queue] {
                        prop_assert!(x.is_finite(), "{m:?}: non-finite sample at t = {}", g.t);
                    }
                    prop_assert!(s.readings.iter().all(|x| x.is_finite()));
                    if let Some(d) = &s.detection {
                        prop_assert!(d.r.is_finite() && d.r_stat.is_finite(), "{m:?}: r at {}", g.t);
                    }
                }
                for f in &r.fields {
                    prop_assert!(f.rho.is_finite() && f.q.is_finite() && f.v.is_finite());
                }
            }
            Err(SimError::Invalid(errors)) => {
                REFUSED.fetch_add(1, Ordering::Relaxed);
                for f in &errors {
                    prop_assert!(!f.path.is_empty(), "{m:?}: an error without a path: {f}");
                }
            }
            // a valid scenario must not break down
            Err(e) => prop_assert!(false, "{preset} {m:?}: {e}"),
        }
        prop_assert!(start.elapsed() < Duration::from_secs(60), "{m:?} took {:?}", start.elapsed());
        let n = TRIED.load(Ordering::Relaxed);
        if n.is_multiple_of(16) || n == cases() as usize {
            println!("fuzz: {n} tried, {} refused clearly, {} ran (0 panics, 0 breakdowns)",
                REFUSED.load(Ordering::Relaxed), RAN.load(Ordering::Relaxed));
        }
    }
}
