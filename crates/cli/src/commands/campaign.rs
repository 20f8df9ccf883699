//! `rampguard campaign` and `rampguard merge`: Monte Carlo campaigns and their shards.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use rampguard_sim::campaign::{CampaignSpec, Phase, RunOptions, finalize_run, run_campaign};

use crate::args::CampaignArgs;
use crate::commands::read_calibration;
use crate::failure::Failure;
use crate::print::{self, Out, say};

/// `--shard i/n`, 1-based.
fn parse_shard(s: &str) -> Result<(usize, usize), Failure> {
    s.split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)))
        .filter(|&(i, n): &(usize, usize)| i >= 1 && i <= n)
        .ok_or_else(|| Failure::input(format!("--shard {s}: expected i/n with 1 <= i <= n")))
}

pub fn campaign(a: CampaignArgs) -> Result<(), Failure> {
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    if a.runs == Some(0) {
        return Err(Failure::input("--runs must be >= 1"));
    }
    let mut spec = CampaignSpec::load(&a.spec, a.runs, &a.sets)?;
    if let Some(path) = &a.calibration {
        let cal = read_calibration(path)?;
        spec.apply_calibration(&cal, &path.display().to_string())?;
    }
    let opts = RunOptions {
        threads: a.threads.map(usize::from),
        shard,
        resume: a.resume,
        force: a.force,
        limit: a.limit,
        no_fork: false,
        calibration_cache: if a.no_calibration_cache {
            None
        } else {
            a.calibration_cache
                .clone()
                .or_else(rampguard_sim::campaign::calcache::default_user_cache)
        },
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{msg:18} {bar:40} {pos}/{len}  {per_sec}  ETA {eta}",
        ) {
            b.set_style(style);
        }
        b
    });
    // Calibration (the held-out twins) and the cases are phases of their own: each has its own
    // count and rate, so the ETA of the cases is not that of the calibration.
    let phase = std::sync::Mutex::new(None::<Phase>);
    let tick = |p: Phase, k: usize, n: usize| {
        let Some(b) = &bar else { return };
        let mut cur = phase.lock().unwrap_or_else(|e| e.into_inner());
        if *cur != Some(p) {
            *cur = Some(p);
            b.reset();
            b.set_message(match p {
                Phase::Calibration => "calibration twins",
                Phase::Cases => "cases",
            });
        }
        b.set_length(n as u64);
        b.set_position(k as u64);
    };
    let run = run_campaign(&spec, &a.out, &opts, Some(&tick));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let run = run?;
    if run.bad_lines > 0 {
        print::warn(&format!(
            "warning: {}: cut {} bad line(s) ({}); their cases ran again",
            a.out.join("cases.jsonl").display(),
            run.bad_lines,
            run.bad_reasons
        ));
    }
    for w in &run.warnings {
        print::warn(&format!("warning: {w}"));
    }
    let rep = finalize_run(&a.out, &run)?;
    let mut o = Out::stdout();
    if run.complete {
        // a finished campaign: its outputs stay byte for byte as they were
        print::campaign(&mut o, &rep, &a.out);
        say!(
            o,
            "complete      all {} cases were already done: nothing ran, the outputs are as they \
             were",
            run.total
        );
        return o.finish();
    }
    if !a.no_plots
        && let Err(e) = rampguard_report::render_campaign(&a.out)
    {
        print::warn(&format!("warning: campaign plots not drawn: {e}"));
    }
    print::campaign(&mut o, &rep, &a.out);
    if run.skipped > 0 {
        say!(o, "resumed       {} cases already done", run.skipped);
    }
    if run.limited {
        say!(
            o,
            "limited       stopped at --limit {}: --resume completes it",
            a.limit.unwrap_or_default()
        );
    }
    o.finish()
}

/// `rampguard merge`: every shard exactly once, complete and of one spec, unless `partial`.
pub fn merge(dirs: &[PathBuf], out: &Path, partial: bool, force: bool) -> Result<(), Failure> {
    let rep = rampguard_sim::campaign::merge_shards(dirs, out, partial, force)?;
    if rep.bad_lines > 0 {
        print::warn(&format!(
            "warning: {} bad line(s) of the shards' cases.jsonl left out (unreadable, outside \
             their shard, not their case's, or repeated)",
            rep.bad_lines
        ));
    }
    if let Err(e) = rampguard_report::render_campaign(out) {
        print::warn(&format!("warning: campaign plots not drawn: {e}"));
    }
    let mut o = Out::stdout();
    print::campaign(&mut o, &rep, out);
    o.finish()
}
