//! `rampguard`: run ramp-metering scenarios under switching attacks.
//!
//! Exit codes: 0 ran, 1 numerical breakdown, 2 bad input.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use rampguard_detect::{GainKind, RateBasis};
use rampguard_model::stability::FeedbackSign;
use rampguard_sim::calibrate::calibrate_scenario;
use rampguard_sim::{
    DEFAULT_PRESET, RecordOptions, RunResult, Scenario, SimError, presets, run_with, write_outputs,
};

#[derive(Parser)]
#[command(
    name = "rampguard",
    version,
    about = "Freeway ramp metering under switching attacks"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The main job: the closed loop with its attack and the detector bank; writes the outputs,
    /// plots and report.html, and prints a summary (default preset `fdi`).
    Run(RunArgs),
    /// The closed loop without detectors (preset name or TOML file); writes the outputs.
    Simulate(RunArgs),
    /// List the presets, or print one as TOML that runs unchanged.
    Presets {
        /// Preset to print.
        name: Option<String>,
    },
    /// Threshold from a false-alarm rate on nominal Monte Carlo runs; writes calibration.json.
    Calibrate(CalibrateArgs),
    /// Closed-loop stability, Theorem 1 verdicts and measured detector indices; writes
    /// design.json and design.md.
    Design(DesignArgs),
    /// Monte Carlo campaign: a campaign file (base + axes) or a plain scenario with --runs seeds;
    /// each case is an attacked run with its nominal twin. Writes cases.jsonl (streamed),
    /// cases.csv, campaign.json (statistics per group, ROC, AUC, timings) and roc.csv (built
    /// with the `parquet` feature: also cases.parquet and roc.parquet).
    Campaign(CampaignArgs),
    /// Combine campaign shard directories into one cases.csv, campaign.json and roc.csv (and,
    /// with the `parquet` feature, cases.parquet and roc.parquet).
    Merge {
        /// Shard output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Redraw the plots and report.html of a saved run, campaign or design directory.
    Report {
        /// The output directory.
        dir: PathBuf,
    },
}

#[derive(Args)]
struct CalibrateArgs {
    /// Preset name or scenario file (its attack is turned off).
    #[arg(default_value = DEFAULT_PRESET)]
    scenario: String,
    /// Target false-alarm rate.
    #[arg(long, default_value_t = 0.15)]
    far: f64,
    /// Number of nominal runs.
    #[arg(long, default_value_t = 40)]
    runs: usize,
    /// What --far means: per output sample (the paper's P(r > J)) or per run.
    #[arg(long, value_parser = ["sample", "run"], default_value = "sample")]
    basis: String,
    /// Decision rule (its parameters come from the scenario's [decision]).
    #[arg(long, value_parser = ["threshold", "moving-average", "persistence", "cusum"])]
    rule: Option<String>,
    /// Output directory (default `out/<scenario>-calibration`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Master seed.
    #[arg(long)]
    seed: Option<u64>,
    /// `path=value` override (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
}

#[derive(Args)]
struct CampaignArgs {
    /// Campaign file (TOML with `base` and `[axes]`), or a preset / scenario file.
    #[arg(default_value = DEFAULT_PRESET)]
    spec: String,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Number of seeds (default 100 for a plain scenario; replaces a campaign file's seeds).
    #[arg(long)]
    runs: Option<u64>,
    /// Run the shard `i/n` (1-based): the cases whose 0-based index is i-1 mod n.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Worker threads (default RAYON_NUM_THREADS, then all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the cases already in OUT/cases.jsonl.
    #[arg(long)]
    resume: bool,
    /// Run at most this many new cases (then write the outputs of what is done).
    #[arg(long)]
    limit: Option<usize>,
    /// Use the threshold, rule and parameters of a calibration.json (from `calibrate`).
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// `path=value` override of the base scenario (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// Do not draw plots and report.html.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Args)]
struct DesignArgs {
    /// Preset name or scenario file.
    #[arg(default_value = DEFAULT_PRESET)]
    scenario: String,
    /// Output directory (default `out/<scenario>-design`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// `path=value` override (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
}

#[derive(Args)]
struct RunArgs {
    /// Preset name or scenario file.
    #[arg(default_value = DEFAULT_PRESET)]
    scenario: String,
    /// Output directory (default `out/<scenario name>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Master seed (overrides `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// `path=value` override, e.g. `--set numerics.t_end=60` (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// Use the threshold, rule and parameters of a calibration.json (from `calibrate`).
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Do not draw plots and report.html.
    #[arg(long)]
    no_plots: bool,
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    lines: Vec<String>,
}

impl Failure {
    fn input(lines: Vec<String>) -> Self {
        Self { code: 2, lines }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Self {
            code: 2,
            lines: vec![format!("error: {e:#}")],
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate(a, false),
        Command::Run(a) => simulate(a, true),
        Command::Presets { name } => list_presets(name),
        Command::Calibrate(a) => calibrate(a),
        Command::Design(a) => design(a),
        Command::Report { dir } => report(&dir),
        Command::Campaign(a) => campaign(a),
        Command::Merge { dirs, out } => merge(&dirs, &out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            for l in f.lines {
                eprintln!("{l}");
            }
            ExitCode::from(f.code)
        }
    }
}

fn list_presets(name: Option<String>) -> Result<(), Failure> {
    match name {
        Some(n) => {
            let text = presets::get(&n).ok_or_else(|| {
                Failure::input(vec![format!(
                    "error: unknown preset `{n}`; presets: {}",
                    presets::names().join(", ")
                )])
            })?;
            print!("{text}");
        }
        None => {
            for n in presets::names() {
                let s = Scenario::load(n).map_err(|e| Failure::input(vec![e.to_string()]))?;
                let default = if n == DEFAULT_PRESET {
                    " (default)"
                } else {
                    ""
                };
                println!("{n:<12} {}{default}", s.description);
            }
        }
    }
    Ok(())
}

/// `--set` overrides that apply a calibration.json's rule, threshold and parameters.
fn calibration_overrides(path: &std::path::Path) -> Result<Vec<String>, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::input(vec![format!("error: cannot read {}: {e}", path.display())]))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Failure::input(vec![format!("error: {}: {e}", path.display())]))?;
    let d = v.get("decision").ok_or_else(|| {
        Failure::input(vec![format!(
            "error: {}: no `decision` object",
            path.display()
        )])
    })?;
    let mut sets = Vec::new();
    for key in [
        "rule",
        "threshold",
        "warmup_s",
        "window_s",
        "k",
        "n",
        "drift",
        "h",
    ] {
        let val = d.get(key).ok_or_else(|| {
            Failure::input(vec![format!(
                "error: {}: decision.{key} is missing",
                path.display()
            )])
        })?;
        sets.push(format!("decision.{key}={val}"));
    }
    Ok(sets)
}

fn load(spec: &str, sets: &[String]) -> Result<Scenario, Failure> {
    Scenario::load_with_overrides(spec, sets)
        .map_err(|e| Failure::input(vec![format!("error: {e}")]))
}

fn sim_failure(e: SimError) -> Failure {
    match e {
        SimError::Invalid(errors) => {
            let mut lines = vec!["error: invalid scenario:".to_string()];
            lines.extend(errors.iter().map(|e| format!("  {e}")));
            Failure::input(lines)
        }
        e => Failure {
            code: 1,
            lines: vec![format!("error: {e}")],
        },
    }
}

fn calibrate(a: CalibrateArgs) -> Result<(), Failure> {
    let mut sets = a.sets.clone();
    if let Some(seed) = a.seed {
        sets.push(format!("seed={seed}"));
    }
    if let Some(rule) = &a.rule {
        sets.push(format!("decision.rule={rule}"));
    }
    let scenario = load(&a.scenario, &sets)?;
    if a.runs == 0 {
        return Err(Failure::input(vec!["error: --runs must be >= 1".into()]));
    }
    if !(0.0..1.0).contains(&a.far) {
        return Err(Failure::input(vec![format!(
            "error: --far = {} must be in [0, 1)",
            a.far
        )]));
    }
    let basis = if a.basis == "run" {
        RateBasis::Run
    } else {
        RateBasis::Sample
    };
    let start = Instant::now();
    let rep = calibrate_scenario(&scenario, a.runs, a.far, basis).map_err(sim_failure)?;
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-calibration", scenario.name)));
    std::fs::create_dir_all(&out).map_err(|e| Failure {
        code: 1,
        lines: vec![format!("error: cannot create {}: {e}", out.display())],
    })?;
    let json = serde_json::to_string_pretty(&rep).map_err(|e| Failure::from(anyhow::anyhow!(e)))?;
    std::fs::write(out.join("calibration.json"), json + "\n").map_err(|e| Failure {
        code: 1,
        lines: vec![format!("error: cannot write calibration.json: {e}")],
    })?;
    println!(
        "scenario        {} ({} nominal runs, {:.1} s wall)",
        rep.scenario,
        rep.runs,
        start.elapsed().as_secs_f64()
    );
    println!("rule            {} (warm-up {} s)", rep.rule, rep.warmup_s);
    println!(
        "threshold       {:.6} for a {} false-alarm rate of {}",
        rep.threshold, a.basis, rep.far_target
    );
    println!(
        "per sample      {:.4} [{:.4}, {:.4}]",
        rep.per_sample_far.value, rep.per_sample_far.lo, rep.per_sample_far.hi
    );
    println!(
        "per run         {:.3} [{:.3}, {:.3}] ({} of {})",
        rep.per_run_far.value,
        rep.per_run_far.lo,
        rep.per_run_far.hi,
        rep.per_run_far.count,
        rep.per_run_far.trials
    );
    for n in &rep.notes {
        println!("note            {n}");
    }
    println!("written         {}", out.join("calibration.json").display());
    Ok(())
}

fn design(a: DesignArgs) -> Result<(), Failure> {
    let scenario = load(&a.scenario, &a.sets)?;
    let u = &scenario.uncertainty;
    let inputs = rampguard_design::DesignInputs {
        segment: scenario.segment(),
        modes: scenario.traffic_modes(),
        gains: scenario.control.gains.clone(),
        sign: match scenario.control.sign {
            rampguard_sim::ControlSign::Negative => FeedbackSign::Negative,
            rampguard_sim::ControlSign::Paper => FeedbackSign::Paper,
        },
        vf_half_width: if u.enabled && u.v_f.enabled {
            u.v_f.half_width
        } else {
            0.0
        },
        detector_dx: scenario.detector_dx().max(10.0),
        kind: match scenario.detector.gains {
            rampguard_sim::DetectorGains::Derived => GainKind::Derived,
            rampguard_sim::DetectorGains::Paper => GainKind::Paper,
            rampguard_sim::DetectorGains::None => GainKind::None,
        },
        lambda: scenario.detector.lambda,
        search: Default::default(),
    };
    let rep = rampguard_design::design_report(&inputs)
        .map_err(|e| Failure::input(vec![format!("error: {e}")]))?;
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-design", scenario.name)));
    rep.write(&out).map_err(|e| Failure {
        code: 1,
        lines: vec![format!(
            "error: cannot write the design report into {}: {e}",
            out.display()
        )],
    })?;
    if let Err(e) = rampguard_report::render_design(&out) {
        eprintln!("warning: design plots not drawn: {e}");
    }
    println!(
        "design report for {} written to {} (design.json, design.md, report.html)",
        scenario.name,
        out.display()
    );
    Ok(())
}

fn report(dir: &std::path::Path) -> Result<(), Failure> {
    let r = rampguard_report::render_dir(dir).map_err(|e| Failure {
        code: 2,
        lines: vec![format!("error: {e}")],
    })?;
    println!("{} plots and {}", r.plots.len(), r.html.display());
    Ok(())
}

fn simulate(args: RunArgs, summary: bool) -> Result<(), Failure> {
    let mut sets = args.sets.clone();
    if let Some(path) = &args.calibration {
        sets.extend(calibration_overrides(path)?);
    }
    if let Some(seed) = args.seed {
        sets.push(format!("seed={seed}"));
    }
    let scenario = Scenario::load_with_overrides(&args.scenario, &sets)
        .map_err(|e| Failure::input(vec![format!("error: {e}")]))?;
    let name = if scenario.name.is_empty() {
        std::path::Path::new(&args.scenario)
            .file_stem()
            .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned())
    } else {
        scenario.name.clone()
    };
    let out = args.out.unwrap_or_else(|| PathBuf::from("out").join(&name));

    let start = Instant::now();
    let bar = progress_bar(&scenario);
    let mut tick = |k: usize, n: usize| {
        if let Some(b) = &bar {
            b.set_length(n as u64);
            b.set_position(k as u64);
        }
    };
    let record = RecordOptions {
        detect: summary,
        ..RecordOptions::default()
    };
    let result = run_with(&scenario, record, Some(&mut tick));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let result = result.map_err(sim_failure)?;
    let wall = start.elapsed().as_secs_f64();
    write_outputs(&out, &result)
        .with_context(|| format!("cannot write the outputs into {}", out.display()))
        .map_err(|e| Failure {
            code: 1,
            lines: vec![format!("error: {e:#}")],
        })?;
    for w in &result.summary.warnings {
        eprintln!("warning: {w}");
    }
    if summary
        && !args.no_plots
        && let Err(e) = rampguard_report::render_run(&out)
    {
        eprintln!("warning: plots not drawn: {e}");
    }
    if summary {
        print_summary(&result, &out, wall);
    } else {
        println!(
            "{}: {} steps of {:.4} s in {wall:.2} s wall; outputs in {}",
            name,
            result.summary.numerics.steps,
            result.summary.numerics.dt,
            out.display()
        );
    }
    Ok(())
}

/// A bar on stderr, only for a terminal and a run long enough to need one.
fn progress_bar(scenario: &Scenario) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let cells = scenario.segment.length / scenario.numerics.dx;
    let steps = scenario.numerics.t_end / rampguard_sim::simulation::loop_dt(scenario)?;
    if cells * steps < 2e6 {
        return None;
    }
    let bar = indicatif::ProgressBar::new(steps as u64);
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    Some(bar)
}

fn print_summary(r: &RunResult, out: &std::path::Path, wall: f64) {
    let s = &r.summary;
    let (ymin, ymax) = r
        .timeseries
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x.y), hi.max(x.y))
        });
    println!("scenario      {} (seed {})", s.scenario, s.seed);
    println!(
        "numerics      dx = {} m, dt = {:.4} s, order {}, {} steps",
        s.numerics.dx, s.numerics.dt, s.numerics.order, s.numerics.steps
    );
    println!(
        "conservation  relative error {:.3e} (in {:.2}, out {:.2}, queue {:.2} veh)",
        s.conservation.relative_error,
        s.conservation.inflow,
        s.conservation.outflow,
        s.conservation.queue_end
    );
    let eff = s
        .attack
        .effective_s
        .map_or_else(|| "never".to_string(), |t| format!("{t:.2} s"));
    println!("attack        {}, effective at {eff}", s.attack.kind);
    println!("outflow y     [{ymin:.4}, {ymax:.4}] veh/s");
    match &s.detection {
        Some(d) => {
            println!(
                "detection     rule {}, threshold {:.4}, warm-up {} s",
                d.rule, d.threshold, d.warmup_s
            );
            match (d.first_alarm_s, d.delay_s) {
                (Some(a), Some(dl)) => println!(
                    "              first alarm {a:.1} s, delay {dl:.1} s after the effective time"
                ),
                _ => println!("              no alarm at or after the effective time"),
            }
            println!(
                "              false alarms (after warm-up, before the effective time): {}",
                d.alarms_before_effective
            );
            if let Some(tc) = d.first_causal_alarm_s {
                println!(
                    "              first alarm after the attack could reach the sensor: {tc:.1} s"
                );
            }
            if let Some(te) = d.earliest_visible_s {
                println!(
                    "              earliest time the outlet sensor can see the attack: {te:.1} s (effective + L/v*)"
                );
            }
        }
        None => println!("detection     off"),
    }
    let im = &s.impact;
    println!(
        "impact        {:.2} veh-h on the road, {:.2} veh-h queued (max queue {:.1} veh), min spacing at the outlet {:.2} m",
        im.vehicle_hours_road, im.vehicle_hours_queue, im.max_queue_veh, im.min_spacing_last_cell_m
    );
    println!(
        "steps         {} redone as {} plant substeps (CFL); {} redone at first order (positivity)",
        s.numerics.substepped_steps, s.numerics.substeps, s.fallback_steps
    );
    println!("wall time     {wall:.2} s");
    println!(
        "outputs       {} (summary.json, timeseries.csv, fields.csv, scenario.toml, report.html)",
        out.display()
    );
}

fn campaign_failure(e: rampguard_sim::campaign::CampaignError) -> Failure {
    use rampguard_sim::campaign::CampaignError;
    match e {
        CampaignError::Input(m) => Failure::input(vec![format!("error: {m}")]),
        CampaignError::Io(m) => Failure {
            code: 1,
            lines: vec![format!("error: {m}")],
        },
    }
}

fn campaign(a: CampaignArgs) -> Result<(), Failure> {
    use rampguard_sim::campaign::{CampaignSpec, RunOptions, finalize, run_campaign};
    let mut sets = a.sets.clone();
    if let Some(path) = &a.calibration {
        sets.extend(calibration_overrides(path)?);
    }
    let shard = match &a.shard {
        Some(s) => {
            let parsed = s
                .split_once('/')
                .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)))
                .filter(|&(i, n): &(usize, usize)| i >= 1 && i <= n);
            Some(parsed.ok_or_else(|| {
                Failure::input(vec![format!(
                    "error: --shard {s}: expected i/n with 1 <= i <= n"
                )])
            })?)
        }
        None => None,
    };
    if a.runs == Some(0) {
        return Err(Failure::input(vec!["error: --runs must be >= 1".into()]));
    }
    let spec = CampaignSpec::load(&a.spec, a.runs, &sets).map_err(campaign_failure)?;
    let opts = RunOptions {
        threads: a.threads,
        shard,
        resume: a.resume,
        limit: a.limit,
        no_fork: false,
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} cases  {per_sec}  ETA {eta}",
        ) {
            b.set_style(style);
        }
        b
    });
    let tick = |k: usize, n: usize| {
        if let Some(b) = &bar {
            b.set_length(n as u64);
            b.set_position(k as u64);
        }
    };
    let run = run_campaign(&spec, &a.out, &opts, Some(&tick));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let run = run.map_err(campaign_failure)?;
    let rep = finalize(&a.out, run.timings).map_err(campaign_failure)?;
    if !a.no_plots
        && let Err(e) = rampguard_report::render_campaign(&a.out)
    {
        eprintln!("warning: campaign plots not drawn: {e}");
    }
    print_campaign(&rep, &a.out);
    if run.skipped > 0 {
        println!("resumed       {} cases already done", run.skipped);
    }
    Ok(())
}

fn merge(dirs: &[PathBuf], out: &std::path::Path) -> Result<(), Failure> {
    let rep = rampguard_sim::campaign::merge(dirs, out).map_err(campaign_failure)?;
    if let Err(e) = rampguard_report::render_campaign(out) {
        eprintln!("warning: campaign plots not drawn: {e}");
    }
    print_campaign(&rep, out);
    Ok(())
}

fn print_campaign(rep: &rampguard_sim::campaign::CampaignReport, out: &std::path::Path) {
    let t = &rep.timings;
    println!(
        "campaign      {} ({} of {} cases recorded, {} failed)",
        rep.name, rep.cases, rep.cases_total, rep.failed
    );
    println!(
        "timings       {} cases ({} simulations) in {:.2} s on {} threads: {:.1} cases/s",
        t.cases, t.simulations, t.wall_s, t.threads, t.cases_per_second
    );
    for g in &rep.groups {
        let name = if g.group.is_empty() {
            "all".to_string()
        } else {
            g.group
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let d = &g.detection;
        println!("group         {name}");
        println!(
            "  detection   {:.3} [{:.3}, {:.3}] ({} of {}, {} missed)",
            d.value, d.lo, d.hi, d.count, d.trials, g.misses
        );
        if let Some(dl) = &g.delay_s {
            println!(
                "  delay       p10 {:.1} / median {:.1} / p90 {:.1} s (min {:.1}, max {:.1})",
                dl.p10, dl.p50, dl.p90, dl.min, dl.max
            );
        }
        let f = &g.false_alarm_per_run;
        println!(
            "  FAR run     {:.3} [{:.3}, {:.3}] ({} of {} twins)",
            f.value, f.lo, f.hi, f.count, f.trials
        );
        let s = &g.false_alarm_per_sample;
        println!("  FAR sample  {:.4} [{:.4}, {:.4}]", s.value, s.lo, s.hi);
        if let Some(a) = g.auc {
            println!("  AUC         {a:.3}");
        }
    }
    if let (Some(a), Some(c), Some(w)) = (rep.auc, rep.auc_causal, rep.auc_window) {
        println!(
            "ROC           AUC {a:.3}, causal AUC {c:.3}, window-matched AUC {w:.3} (threshold rule on r)"
        );
    }
    for (i, e) in rep.failures.iter().take(5) {
        println!("failed        case {i}: {e}");
    }
    println!(
        "outputs       {} ({})",
        out.display(),
        rampguard_sim::campaign::OUTPUT_FILES.join(", ")
    );
}
