//! `rampguard monitor` (the run's detector on a live feed of JSON records) and `rampguard
//! replay` (a run's `inputs.jsonl` as that feed).

use std::io::{self, BufRead, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;
use rampguard_monitor::{Monitor, MonitorSettings, stream};

use rampguard_sim::SimError;

use crate::args::ScenarioArgs;
use crate::commands::load_decided;
use crate::failure::Failure;

#[derive(Args)]
pub struct MonitorArgs {
    /// The scenario the feed comes from (preset, file, or a run's scenario.toml); the monitor is
    /// built from what its operator knows (no `--seed`: the detectors draw nothing).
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
    /// Longest gap between records filled by holding the previous record (seconds); a record
    /// further off the feed's clock is refused, unless the records after it confirm a new clock
    /// (then the detector restarts).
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
    if let Some(seed) = a.scenario.seed {
        return Err(Failure::input(format!(
            "--seed {seed}: the monitor is built from what the operator knows, and a run's seed \
             is not part of it (the detectors draw no random numbers)"
        )));
    }
    let scenario = load_decided(&a.scenario, a.calibration.as_deref())?.scenario;
    let knowledge = rampguard_sim::knowledge(&scenario)?;
    let settings = MonitorSettings {
        max_gap_s: a.max_gap,
        residuals: a.every,
    };
    let mut monitor = Monitor::new(knowledge, settings).map_err(|e| match e {
        rampguard_monitor::MonitorError::Operator(e) => Failure::from(SimError::Invalid(e.into())),
        e @ rampguard_monitor::MonitorError::Setting { .. } => {
            Failure::input(format!("--max-gap: {e}"))
        }
    })?;
    let input: Box<dyn BufRead> = if a.input == "-" {
        Box::new(io::BufReader::with_capacity(1 << 16, io::stdin().lock()))
    } else {
        Box::new(io::BufReader::with_capacity(
            1 << 16,
            open_file(Path::new(&a.input), "--input")?,
        ))
    };
    let stdout = io::stdout();
    let mut out = io::BufWriter::new(stdout.lock());
    match stream::run(&mut monitor, input, &mut out, a.every) {
        Ok(true) => Ok(()),
        Ok(false) => Err(Failure::input(format!(
            "the feed does not fit the scenario: {}",
            monitor.counts().stopped.clone().unwrap_or_default()
        ))),
        Err(stream::StreamError::Write(e)) => Err(Failure::stdout(&e)),
        Err(stream::StreamError::Read(e)) => Err(Failure::io(format!(
            "cannot read the feed {}: {e}",
            if a.input == "-" { "(stdin)" } else { &a.input }
        ))),
    }
}

/// Opens a file to read (`what`: the option or file it is): missing, a directory or
/// unreadable is exit 3.
fn open_file(path: &Path, what: &str) -> Result<std::fs::File, Failure> {
    if path.is_dir() {
        return Err(Failure::io(format!(
            "{what} {}: is a directory, not a file",
            path.display()
        )));
    }
    std::fs::File::open(path).map_err(|e| Failure::io(format!("{what} {}: {e}", path.display())))
}

pub fn replay(a: ReplayArgs) -> Result<(), Failure> {
    if let Some(s) = a.speed
        && !(s.is_finite() && s > 0.0)
    {
        return Err(Failure::input(format!(
            "--speed {s}: must be finite and > 0"
        )));
    }
    let path = a.dir.join("inputs.jsonl");
    let hint = "(`rampguard run` writes inputs.jsonl into its output directory)";
    let open = || {
        open_file(&path, "replay:").map_err(|mut f| {
            if let Some(l) = f.lines.first_mut() {
                l.push_str(&format!(" {hint}"));
            }
            f
        })
    };
    // the whole file is checked before a line is written: a truncated or corrupt feed is
    // refused (exit 2) instead of being replayed in part
    check_feed(io::BufReader::with_capacity(1 << 16, open()?)).map_err(|e| match e {
        FeedError::Read(e) => Failure::file("read", &path, &e),
        FeedError::Bad { line, why } => Failure::input(format!(
            "{}: line {line} {why}: not a feed `rampguard run` wrote (truncated or corrupt)",
            path.display()
        )),
    })?;
    let stdout = io::stdout();
    let mut out = io::BufWriter::with_capacity(1 << 16, stdout.lock());
    match copy_lines(
        io::BufReader::with_capacity(1 << 16, open()?),
        &mut out,
        a.speed,
    ) {
        Ok(()) => Ok(()),
        Err(CopyError::Write(e)) => Err(Failure::stdout(&e)),
        Err(CopyError::Read(e)) => Err(Failure::file("read", &path, &e)),
    }
}

/// Why a feed file is refused.
enum FeedError {
    Read(io::Error),
    Bad { line: u64, why: String },
}

/// Checks a saved feed: a first line that is an `inputs.jsonl` header, then lines that are
/// each one JSON object (`{...}`, not blank), the last one ended by a newline.
fn check_feed(mut input: impl BufRead) -> Result<(), FeedError> {
    let mut buf = Vec::new();
    let mut line = 0u64;
    loop {
        buf.clear();
        let n = input.read_until(b'\n', &mut buf).map_err(FeedError::Read)?;
        if n == 0 {
            break;
        }
        line += 1;
        let bad = |why: &str| FeedError::Bad {
            line,
            why: why.to_string(),
        };
        if buf.last() != Some(&b'\n') {
            return Err(bad("has no newline at its end"));
        }
        let text = std::str::from_utf8(&buf)
            .map_err(|_| bad("is not UTF-8"))?
            .trim();
        if line == 1 {
            serde_json::from_str::<rampguard_sim::schema::InputsHeader>(text)
                .map_err(|e| bad(&format!("is not an inputs.jsonl header ({e})")))?;
        } else if !(text.starts_with('{') && text.ends_with('}')) {
            return Err(bad("is not a JSON object"));
        }
    }
    if line == 0 {
        return Err(FeedError::Bad {
            line: 1,
            why: "is missing (the file is empty)".into(),
        });
    }
    Ok(())
}

/// Which side of a copy failed.
enum CopyError {
    Read(io::Error),
    Write(io::Error),
}

/// Copies the lines of `input` to `out`; with `speed`, each record is written (and flushed) when
/// `t / speed` seconds have passed since its first record.
fn copy_lines(
    mut input: impl BufRead,
    out: &mut impl Write,
    speed: Option<f64>,
) -> Result<(), CopyError> {
    let Some(speed) = speed else {
        loop {
            let chunk = input.fill_buf().map_err(CopyError::Read)?;
            if chunk.is_empty() {
                break;
            }
            let n = chunk.len();
            out.write_all(chunk).map_err(CopyError::Write)?;
            input.consume(n);
        }
        return out.flush().map_err(CopyError::Write);
    };
    let start = Instant::now();
    let mut t0 = None;
    for line in input.lines() {
        let line = line.map_err(CopyError::Read)?;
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
        out.write_all(line.as_bytes())
            .and_then(|()| out.write_all(b"\n"))
            .and_then(|()| out.flush())
            .map_err(CopyError::Write)?;
    }
    Ok(())
}
