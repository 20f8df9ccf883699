//! Profiling aid: one case of the case-study grid (nominal twin + attacked run forked at the
//! onset), without the critical-gain search. Instruction counts, reproducible under load:
//! `cargo build --release -p rampguard-sim --example profile_case &&
//! valgrind --tool=callgrind target/release/examples/profile_case [path=value ...]`
//! (overrides as with `--set`, e.g. `numerics.dx=10 numerics.order=1`).

use rampguard_sim::{Prepared, ResidualRecorder, Scenario, Simulation};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sets: Vec<String> = std::env::args().skip(1).collect();
    let attacked = Scenario::load_with_overrides("fdi", &sets)?;
    let mut nominal = attacked.clone();
    nominal.attack.kind = rampguard_sim::AttackKind::None;
    let prepared = Prepared {
        k_crit: vec![None, None, None],
        warnings: Vec::new(),
    };
    let mut twin = Simulation::new(&nominal, &prepared, true, ResidualRecorder::default())?;
    twin.run_until(300.0 - 2.0 * twin.dt())?;
    let mut fork = twin.clone();
    fork.set_attack(&attacked.attack)?;
    fork.run_to_end(None)?;
    twin.run_to_end(None)?;
    let (a, b) = (fork.finish().0, twin.finish().0);
    println!(
        "attacked: first causal alarm {:?}; twin alarms {}",
        a.detection.and_then(|d| d.first_causal_alarm_s),
        b.detection.map_or(0, |d| d.alarms.len())
    );
    Ok(())
}
