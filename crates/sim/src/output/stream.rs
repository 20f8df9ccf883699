//! Writing a run's rows as it goes: [`RunStream`] opens `timeseries.csv`, `fields.csv` and
//! (optionally) `inputs.jsonl` in the (staging) run directory, and [`RunStream::drain`] moves
//! what the recorders hold into them, so a run keeps at most one drain's worth of rows in
//! memory, whatever its `t_end`. The bytes are those of [`super::write_outputs`] and
//! [`crate::simulation::InputsLog::write_file`] (same row formatting, `output/rows.rs`).

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use rampguard_schema::InputsHeader;

use super::rows::{FIELDS_HEADER, field_row, timeseries_header, timeseries_row};
use crate::simulation::{InputsRecorder, RunRecorder, inputs};

/// Bytes a file's buffer holds before it is written out.
const FLUSH_AT: usize = 1 << 18;

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct StreamError {
    /// The file.
    pub path: PathBuf,
    /// The cause.
    pub source: io::Error,
}

/// One output file and its preallocated buffer.
#[derive(Debug)]
struct Sink {
    path: PathBuf,
    file: File,
    buf: Vec<u8>,
}

impl Sink {
    fn create(path: PathBuf) -> Result<Self, StreamError> {
        match File::create(&path) {
            Ok(file) => Ok(Sink {
                path,
                file,
                buf: Vec::with_capacity(FLUSH_AT + (1 << 14)),
            }),
            Err(source) => Err(StreamError { path, source }),
        }
    }

    /// Writes the buffer out once it holds [`FLUSH_AT`] bytes (`force`: whatever it holds).
    fn flush(&mut self, force: bool) -> Result<(), StreamError> {
        if self.buf.len() >= FLUSH_AT || (force && !self.buf.is_empty()) {
            self.file
                .write_all(&self.buf)
                .map_err(|source| StreamError {
                    path: self.path.clone(),
                    source,
                })?;
            self.buf.clear();
        }
        Ok(())
    }

    fn finish(mut self) -> Result<(), StreamError> {
        self.flush(true)
    }
}

/// What the written rows showed, for the run's printout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamStats {
    /// Rows of `timeseries.csv`.
    pub timeseries_rows: usize,
    /// Rows of `fields.csv`.
    pub field_rows: usize,
    /// `(min, max)` of the outflow `y` over the time series (`(inf, -inf)` without rows).
    pub outflow_range: (f64, f64),
}

/// The streamed files of a run (see the module doc).
#[derive(Debug)]
pub struct RunStream {
    timeseries: Sink,
    fields: Sink,
    inputs: Option<(Sink, Vec<String>)>,
    components: Vec<String>,
    channels: Vec<String>,
    header_written: bool,
    stats: StreamStats,
}

impl RunStream {
    /// Creates `timeseries.csv`, `fields.csv` and, with `inputs`, `inputs.jsonl` (its header
    /// line written) in `dir`; `components` and `channels` are the time series' column names
    /// ([`crate::simulation::RunResult`]'s).
    pub fn create(
        dir: &Path,
        components: Vec<String>,
        channels: Vec<String>,
        inputs: Option<&InputsHeader>,
    ) -> Result<Self, StreamError> {
        let timeseries = Sink::create(dir.join("timeseries.csv"))?;
        let mut fields = Sink::create(dir.join("fields.csv"))?;
        fields.buf.extend_from_slice(FIELDS_HEADER.as_bytes());
        let inputs = match inputs {
            Some(h) => {
                let mut s = Sink::create(dir.join("inputs.jsonl"))?;
                inputs::write_header(h, &mut s.buf).map_err(|source| StreamError {
                    path: s.path.clone(),
                    source,
                })?;
                Some((s, h.channels.clone()))
            }
            None => None,
        };
        Ok(RunStream {
            timeseries,
            fields,
            inputs,
            components,
            channels,
            header_written: false,
            stats: StreamStats {
                timeseries_rows: 0,
                field_rows: 0,
                outflow_range: (f64::INFINITY, f64::NEG_INFINITY),
            },
        })
    }

    /// Appends what `rec` and `inputs` recorded since the last drain to the files and empties
    /// them. The time series' header is written with the first sample (its detection columns
    /// when that sample has them, as [`super::timeseries_csv`] decides from the samples).
    pub fn drain(
        &mut self,
        rec: &mut RunRecorder,
        inputs: Option<&mut InputsRecorder>,
    ) -> Result<(), StreamError> {
        if !self.header_written
            && let Some(first) = rec.timeseries.first()
        {
            timeseries_header(
                &mut self.timeseries.buf,
                first.detection.is_some(),
                &self.components,
                &self.channels,
            );
            self.header_written = true;
        }
        let (lo, hi) = &mut self.stats.outflow_range;
        for s in &rec.timeseries {
            (*lo, *hi) = (lo.min(s.signals.y), hi.max(s.signals.y));
            timeseries_row(&mut self.timeseries.buf, s);
        }
        self.stats.timeseries_rows += rec.timeseries.len();
        rec.timeseries.clear();
        self.timeseries.flush(false)?;
        for s in &rec.fields {
            field_row(&mut self.fields.buf, s);
        }
        self.stats.field_rows += rec.fields.len();
        rec.fields.clear();
        self.fields.flush(false)?;
        if let (Some((sink, channels)), Some(r)) = (self.inputs.as_mut(), inputs) {
            r.write_records(channels, &mut sink.buf)
                .map_err(|source| StreamError {
                    path: sink.path.clone(),
                    source,
                })?;
            r.clear();
            sink.flush(false)?;
        }
        Ok(())
    }

    /// Writes out what is buffered and closes the files.
    pub fn finish(mut self) -> Result<StreamStats, StreamError> {
        if !self.header_written {
            // no sample at all (never for a run that took a step): the header without detection
            timeseries_header(
                &mut self.timeseries.buf,
                false,
                &self.components,
                &self.channels,
            );
        }
        self.timeseries.finish()?;
        self.fields.finish()?;
        if let Some((sink, _)) = self.inputs {
            sink.finish()?;
        }
        Ok(self.stats)
    }
}
