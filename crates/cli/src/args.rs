//! The command line: commands, their arguments and the value enums (clap derive).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use rampguard_sim::DEFAULT_PRESET;

#[derive(Parser)]
#[command(
    name = "rampguard",
    version = version(),
    about = "Freeway ramp metering under switching attacks: simulate, attack, detect"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// `--version`: the crate version and the git commit it was built from (`unknown` when the
/// build saw neither a repository nor an exported commit), as campaigns record it
/// ([`rampguard_sim::campaign::code_version`]): `0.1.0 (commit 3f2a...)`.
fn version() -> &'static str {
    static VERSION: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| {
        let v = rampguard_sim::campaign::code_version();
        match v.split_once('+') {
            Some((crate_version, commit)) => format!("{crate_version} (commit {commit})"),
            None => v,
        }
    });
    VERSION.as_str()
}

#[derive(Subcommand)]
pub enum Command {
    /// The main job: the closed loop with its attack and the detectors; writes the outputs,
    /// plots and report.html, and prints a summary.
    Run(RunArgs),
    /// The closed loop without detectors (preset name or TOML file); writes the outputs.
    Simulate(SimulateArgs),
    /// Validate a scenario (preset or file, with `--set`) and print it resolved, every key with
    /// its value and the defaults in place, without running it; exit 2 when it is invalid.
    Check(CheckArgs),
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
    /// with the `parquet` feature, cases.parquet and roc.parquet). Needs shards 1..n each
    /// exactly once, complete and of the same spec hash (unless --partial).
    Merge {
        /// Shard output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory (not one of the shards).
        #[arg(long)]
        out: PathBuf,
        /// Merge what there is (missing shards, shards stopped by --limit or interrupted);
        /// campaign.json then says `partial: true`.
        #[arg(long)]
        partial: bool,
        /// Replace another campaign's outputs in --out (what a campaign writes is cleared first;
        /// an earlier merge of the same shards is replaced without it)
        #[arg(long)]
        force: bool,
    },
    /// Redraw the plots and report.html of a saved run, campaign or design directory.
    Report {
        /// The output directory.
        dir: PathBuf,
    },
    /// The run's detector on a live feed: reads newline-delimited JSON records (t, sigma,
    /// u_nominal, q_s, each sensor keyed like its timeseries.csv column) and writes one JSON line
    /// per decision change (alarm raised or cleared, most likely hypothesis), then the counts.
    Monitor(crate::commands::monitor::MonitorArgs),
    /// Write a run's inputs.jsonl (the detector's inputs at every loop step) to stdout: the feed
    /// of `rampguard monitor`.
    Replay(crate::commands::monitor::ReplayArgs),
    /// Fit a mode's fundamental diagram V(rho) = v_f (1 - (rho/rho_max)^gamma) to nominal loop
    /// data (CSV `t,sensor,flow,speed[,occupancy]`, flow in veh/s, speed in m/s); prints the
    /// `[segment]` / `[[modes]]` TOML fragment with the fit's residuals and confidence.
    Fit(crate::commands::fit::FitArgs),
    /// Print the shell completion script for `shell` to stdout, e.g.
    /// `rampguard completions bash > ~/.local/share/bash-completion/completions/rampguard`.
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
}

/// What `--far` means.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Basis {
    /// Per output sample after the warm-up (the paper's P(r > J)).
    Sample,
    /// Per run: the fraction of nominal runs with any alarm after the warm-up.
    Run,
}

/// A decision rule (its parameters come from the scenario's `[decision]`).
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Rule {
    /// `stat > J`.
    Threshold,
    /// Moving average over `decision.window_s` above `J`.
    MovingAverage,
    /// `k` of the last `n` output samples above `J`.
    Persistence,
    /// CUSUM above `h`.
    Cusum,
}

impl Rule {
    /// The detect crate's rule.
    pub fn kind(self) -> rampguard_sim::RuleKind {
        use rampguard_sim::RuleKind;
        match self {
            Rule::Threshold => RuleKind::Threshold,
            Rule::MovingAverage => RuleKind::MovingAverage,
            Rule::Persistence => RuleKind::Persistence,
            Rule::Cusum => RuleKind::Cusum,
        }
    }
}

/// The scenario, its overrides and its seed (shared by every command that runs a scenario).
#[derive(Args, Clone)]
pub struct ScenarioArgs {
    /// Preset name or scenario file.
    #[arg(default_value = DEFAULT_PRESET)]
    pub scenario: String,
    /// `path=value` override, e.g. `--set numerics.t_end=60`, `--set modes[id=2].v_f=30` (the
    /// mode with id 2, also `modes[1]`: indices are 0-based) (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
    /// Master seed (replaces the scenario's `seed`; any 64-bit unsigned integer).
    #[arg(long, allow_negative_numbers = true)]
    pub seed: Option<u64>,
}

#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory (default `out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Use the decision rule, threshold and parameters of a calibration.json (from `calibrate`).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Do not draw plots and report.html.
    #[arg(long)]
    pub no_plots: bool,
    /// Replace the outputs of another scenario in --out (what a run writes is cleared first).
    #[arg(long)]
    pub force: bool,
}

#[derive(Args)]
pub struct CheckArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Apply the decision rule, threshold and parameters of a calibration.json first.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
}

#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory (default `out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the outputs of another scenario in --out (what a run writes is cleared first).
    #[arg(long)]
    pub force: bool,
}

#[derive(Args)]
pub struct CalibrateArgs {
    /// The scenario (its attack is turned off).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Target false-alarm rate, in [0, 1).
    #[arg(long, default_value_t = 0.15)]
    pub far: f64,
    /// Number of nominal runs.
    #[arg(long, default_value_t = 40, allow_negative_numbers = true)]
    pub runs: usize,
    /// What --far means.
    #[arg(long, value_enum, default_value_t = Basis::Sample)]
    pub basis: Basis,
    /// Decision rule (its parameters come from the scenario's `[decision]` table).
    #[arg(long, value_enum)]
    pub rule: Option<Rule>,
    /// Output directory (default `out/<scenario>-calibration`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args)]
pub struct CampaignArgs {
    /// Campaign file (TOML with `base` and `[axes]`), or a preset / scenario file.
    #[arg(default_value = DEFAULT_PRESET)]
    pub spec: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of seeds (default 100 for a plain scenario; replaces a campaign file's seeds).
    #[arg(long, allow_negative_numbers = true)]
    pub runs: Option<u64>,
    /// Run the shard `i/n` (1-based): the cases whose 0-based index is i-1 mod n.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Worker threads, 1 to 256; 0 or absent: RAYON_NUM_THREADS, then all cores.
    #[arg(long, allow_negative_numbers = true,
          value_parser = clap::value_parser!(u16).range(0..=256))]
    pub threads: Option<u16>,
    /// Skip the cases already in OUT/cases.jsonl (OUT/spec.json must be this spec and shard).
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Run at most this many new cases (then write the outputs of what is done).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Use the decision rule, threshold and parameters of a calibration.json (from `calibrate`).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// `path=value` override of the base scenario (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
    /// Do not draw plots and report.html.
    #[arg(long)]
    pub no_plots: bool,
    /// Replace the campaign in --out, of any spec (what a campaign writes is cleared first).
    #[arg(long)]
    pub force: bool,
    /// Reuse and add to the calibration twins' results in DIR, shared across campaigns
    /// (default: $RAMPGUARD_CACHE, else $XDG_CACHE_HOME/rampguard, else ~/.cache/rampguard; the
    /// campaign's own OUT/calibration-cache is always used).
    #[arg(long, value_name = "DIR", conflicts_with = "no_calibration_cache")]
    pub calibration_cache: Option<PathBuf>,
    /// Use no shared calibration cache (only OUT/calibration-cache).
    #[arg(long)]
    pub no_calibration_cache: bool,
}

#[derive(Args)]
pub struct DesignArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory (default `out/<scenario>-design`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}
