//! `rampguard monitor` (the run's detector on a live feed of JSON records) and `rampguard
//! replay` (a run's `inputs.jsonl` as that feed).

use std::io::{self, BufRead, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Args;
use rampguard_monitor::{Monitor, MonitorSettings, stream};

use crate::args::ScenarioArgs;
use crate::commands::load_decided;
use crate::failure::Failure;

#[derive(Args)]
pub struct MonitorArgs {
    /// The scenario the feed comes from (preset, file, or a run's scenario.toml); `--seed`
    /// seeds a detector that draws random numbers (else the header's seed).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Use the decision rule, threshold and parameters of a calibration.json.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// The feed: a file of newline-delimited JSON records, or `-` for stdin.
    #[arg(long, default_value = "-", value_name = "FILE|-")]
    pub input: String,
    /// Write a decision line for every sample (with its residual components), not only on
    /// changes.
    #[arg(long)]
    pub every: bool,
    /// Longest gap between records filled by holding the previous record \[s\]; a longer gap
    /// restarts the detector.
    #[arg(long, default_value_t = rampguard_monitor::DEFAULT_MAX_GAP_S, value_name = "SECONDS")]
    pub max_gap: f64,
}

#[derive(Args)]
pub struct ReplayArgs {
    /// A run's output directory (holding inputs.jsonl, written by `rampguard run`).
    pub dir: PathBuf,
    /// Pace the records at this multiple of real time (1 = as recorded); default: as fast as
    /// the reader takes them.
    #[arg(long, value_name = "FACTOR")]
    pub speed: Option<f64>,
}

pub fn monitor(a: MonitorArgs) -> Result<(), Failure> {
    let scenario = load_decided(&a.scenario, a.calibration.as_deref())?;
    let settings = MonitorSettings {
        max_gap_s: a.max_gap,
        seed: a.scenario.seed,
        residuals: a.every,
    };
    let mut monitor = Monitor::new(&scenario, settings).map_err(|e| match e {
        rampguard_monitor::MonitorError::Sim(e) => Failure::from(e),
        e @ rampguard_monitor::MonitorError::Setting { .. } => {
            Failure::input(format!("--max-gap: {e}"))
        }
    })?;
    let stdout = io::stdout();
    let mut out = io::BufWriter::new(stdout.lock());
    let input: Box<dyn BufRead> = if a.input == "-" {
        Box::new(io::BufReader::with_capacity(1 << 16, io::stdin().lock()))
    } else {
        let f = std::fs::File::open(&a.input)
            .map_err(|e| Failure::input(format!("--input {}: {e}", a.input)))?;
        Box::new(io::BufReader::with_capacity(1 << 16, f))
    };
    match stream::run(&mut monitor, input, &mut out, a.every) {
        Ok(true) => Ok(()),
        Ok(false) => Err(Failure::input(format!(
            "the feed does not fit the scenario: {}",
            monitor.counts().stopped.clone().unwrap_or_default()
        ))),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Failure::io(format!("monitor: {e}"))),
    }
}

pub fn replay(a: ReplayArgs) -> Result<(), Failure> {
    let path = a.dir.join("inputs.jsonl");
    let f = std::fs::File::open(&path).map_err(|e| {
        Failure::input(format!(
            "{}: {e} (`rampguard run` writes inputs.jsonl into its output directory)",
            path.display()
        ))
    })?;
    if let Some(s) = a.speed
        && !(s.is_finite() && s > 0.0)
    {
        return Err(Failure::input(format!(
            "--speed {s}: must be finite and > 0"
        )));
    }
    let stdout = io::stdout();
    let mut out = io::BufWriter::with_capacity(1 << 16, stdout.lock());
    match copy_lines(io::BufReader::with_capacity(1 << 16, f), &mut out, a.speed) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Failure::io(format!("replay {}: {e}", path.display()))),
    }
}

/// Copies the lines of `input` to `out`; with `speed`, each record is written (and flushed) when
/// `t / speed` seconds have passed since its first record.
fn copy_lines(input: impl BufRead, out: &mut impl Write, speed: Option<f64>) -> io::Result<()> {
    let Some(speed) = speed else {
        let mut input = input;
        io::copy(&mut input, out)?;
        return out.flush();
    };
    let start = Instant::now();
    let mut t0 = None;
    for line in input.lines() {
        let line = line?;
        let t = serde_json::from_str::<serde_json::Value>(&line)
            .ok()
            .and_then(|v| v.get("t").and_then(serde_json::Value::as_f64));
        if let Some(t) = t {
            let t0 = *t0.get_or_insert(t);
            let due = Duration::try_from_secs_f64(((t - t0) / speed).max(0.0));
            if let Some(wait) = due.ok().and_then(|d| d.checked_sub(start.elapsed())) {
                std::thread::sleep(wait);
            }
        }
        out.write_all(line.as_bytes())?;
        out.write_all(b"\n")?;
        out.flush()?;
    }
    Ok(())
}
