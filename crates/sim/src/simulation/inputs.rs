//! The detector's inputs at every loop step, for `inputs.jsonl` ([`rampguard_schema::inputs`]):
//! exactly what the loop put in each [`rampguard_detect::MonitorSample`] (`t`, `sigma`, the
//! intended command `u_nominal`, `q_s`, the measured readings in channel order), so that a
//! monitor fed the file decides as the run did.

use std::io::{self, Write};
use std::path::Path;

use rampguard_schema::{InputRecord, InputsHeader};

use super::recorder::{Recorder, StepView};

/// Records the detector's inputs of every loop step (the time series of the monitor's feed).
#[derive(Debug, Clone, Default)]
pub struct InputsRecorder {
    /// `t_k` \[s\].
    pub t: Vec<f64>,
    /// The supervisor's intended mode.
    pub sigma: Vec<u32>,
    /// The command it expects the meter to apply [veh/s].
    pub u_nominal: Vec<f64>,
    /// The demand the detectors were fed as `q_s` [veh/s].
    pub q_s: Vec<f64>,
    /// The ramp's cap the detectors were told (physical meter only).
    pub ramp_cap: Vec<Option<f64>>,
    /// The measured readings, step after step (`channels` values per step).
    pub readings: Vec<f64>,
    /// Whether each reading was delivered (`channels` per step; false: written as `null`).
    pub fresh: Vec<bool>,
    /// Readings per step (fixed by the first step).
    pub channels: usize,
}

impl Recorder for InputsRecorder {
    #[inline]
    fn record(&mut self, s: &StepView<'_>) {
        let g = &s.signals;
        self.t.push(g.t);
        self.sigma.push(g.sigma);
        self.u_nominal.push(g.u_nominal);
        self.q_s.push(s.q_s_fed);
        self.ramp_cap.push(s.ramp_cap);
        self.channels = s.readings.len();
        self.readings.extend_from_slice(s.readings);
        self.fresh.extend_from_slice(s.fresh);
    }
}

impl InputsRecorder {
    /// Number of recorded steps.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The readings of step `i`.
    pub fn readings_at(&self, i: usize) -> &[f64] {
        &self.readings[i * self.channels..(i + 1) * self.channels]
    }

    /// Which readings of step `i` were delivered.
    pub fn fresh_at(&self, i: usize) -> &[bool] {
        &self.fresh[i * self.channels..(i + 1) * self.channels]
    }

    /// Appends the recorded steps as JSON lines of [`InputRecord`]s (keyed by `channels`, the
    /// header's) to `w`.
    pub fn write_records(&self, channels: &[String], w: &mut impl Write) -> io::Result<()> {
        for i in 0..self.len() {
            let rec = InputRecord {
                t: self.t[i],
                sigma: self.sigma[i],
                u_nominal: self.u_nominal[i],
                q_s: self.q_s[i],
                ramp_cap: self.ramp_cap[i],
                channels,
                readings: self.readings_at(i),
                fresh: Some(self.fresh_at(i)),
            };
            serde_json::to_writer(&mut *w, &rec).map_err(io::Error::other)?;
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    /// Forgets the recorded steps (keeping the buffers' capacity), once they were written.
    pub fn clear(&mut self) {
        self.t.clear();
        self.sigma.clear();
        self.u_nominal.clear();
        self.q_s.clear();
        self.ramp_cap.clear();
        self.readings.clear();
        self.fresh.clear();
    }
}

/// A run's recorded inputs with their header: the contents of `inputs.jsonl`.
#[derive(Debug, Clone)]
pub struct InputsLog {
    /// The header line.
    pub header: InputsHeader,
    /// The records.
    pub inputs: InputsRecorder,
}

impl InputsLog {
    /// Writes the header and one record per step as JSON lines to `w`.
    pub fn write_jsonl(&self, w: &mut impl Write) -> io::Result<()> {
        write_header(&self.header, w)?;
        self.inputs.write_records(&self.header.channels, w)?;
        w.flush()
    }

    /// Writes `inputs.jsonl` at `path`.
    pub fn write_file(&self, path: &Path) -> io::Result<()> {
        let mut w = io::BufWriter::new(std::fs::File::create(path)?);
        self.write_jsonl(&mut w)
    }
}

/// Writes the header line of `inputs.jsonl` to `w`.
pub fn write_header(header: &InputsHeader, w: &mut impl Write) -> io::Result<()> {
    serde_json::to_writer(&mut *w, header).map_err(io::Error::other)?;
    w.write_all(b"\n")
}
