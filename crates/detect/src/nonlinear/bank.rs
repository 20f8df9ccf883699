//! The hypothesis bank: the blocks of samples, the tracker (`H0`, the intended law), forks that
//! apply another mode's law from a given time on, their log-likelihood ratios, the GLR statistic,
//! and the replay at a switch. See the module documentation of [`crate::nonlinear`] for the
//! equations.
//!
//! Timing: block `j` holds the demands of samples `jB .. (j+1)B - 1` and the readings of samples
//! `jB + 1 ..= (j+1)B`; it is processed when sample `(j+1)B` arrives (its readings are the state
//! the demands produced), and the statistic it yields is returned for that sample and held
//! until the next block. A switch seen at sample `n` belongs to the block of `n`'s demand.

use std::collections::VecDeque;

use rampguard_model::{ArzPlant, Grid, Segment, SensorLayout, StepSettings, relaxation_dt_limit};

use crate::generator::{MonitorSample, ResidualGenerator, Residuals};
use crate::nonlinear::faults::SensorHealth;
use crate::nonlinear::observe::{ChannelNoise, ObservationMap};
use crate::nonlinear::pool::Pool;
use crate::nonlinear::tracker::{CopyFactory, Tracker};
use crate::nonlinear::{ModeModel, NonlinearSettings};
use crate::{DetectError, Hypothesis};

/// Which alternative a fork belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// "The law of mode `modes[i]` is applied since the fork's start" (FDI to that mode, or any
    /// attack that delivers it).
    Mode(usize),
    /// "The previous mode's law is still applied since the supervisor's switch" (a blocked
    /// switch: DoS).
    Previous,
}

/// One alternative hypothesis: a copy of the tracker's best copy at `start_s`, driven from then
/// on by the demand of law `law`.
#[derive(Debug, Clone)]
struct Fork {
    plant: ArzPlant,
    /// offset of its parent variant from the fitted `v_f`
    offset: f64,
    family: Family,
    law: usize,
    start_s: f64,
    llr: f64,
}

/// A switch of the supervisor's command seen in a block.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Switch {
    t: f64,
    from: usize,
    to: usize,
}

/// One block's inputs (logged for the replay at a switch).
#[derive(Debug, Clone, Default)]
struct Block {
    index: u64,
    t_start: f64,
    t_end: f64,
    /// intended mode at the block's first sample
    sigma_start: usize,
    /// mean intended demand `max(0, q_s + U_sigma)`
    demand_intended: f64,
    /// mean demand of every mode's law
    demand_law: Vec<f64>,
    /// block-mean readings (of the delivered ones; a channel that delivered none holds its
    /// previous mean)
    z: Vec<f64>,
    /// delivered readings per channel in the mean
    counts: Vec<usize>,
    switch: Option<Switch>,
}

/// A tracker snapshot at a block boundary.
#[derive(Debug, Clone)]
struct Snapshot {
    block: u64,
    t: f64,
    tracker: Tracker,
}

/// Running sums of the block being accumulated.
#[derive(Debug, Clone)]
struct Accumulator {
    t_start: f64,
    sigma_start: usize,
    demands: usize,
    readings: usize,
    demand_intended: f64,
    demand_law: Vec<f64>,
    z: Vec<f64>,
    counts: Vec<usize>,
    switch: Option<Switch>,
}

/// What the bank is doing (for tests and the timeseries).
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// The fitted free-flow speed of the tracker [m/s].
    pub v_f: f64,
    /// The mode (1-based id) whose diagram the tracker uses.
    pub tracker_mode: u32,
    /// Forks alive.
    pub forks: usize,
    /// Blocks processed.
    pub blocks: u64,
    /// Tracker copies restored from a healthy neighbour after a numerical breakdown.
    pub recoveries: u64,
    /// Forks dropped after a numerical breakdown.
    pub fork_failures: u64,
    /// Replays done at switches.
    pub replays: u64,
    /// The selected main-filter variant (0: at the fitted `v_f`).
    pub variant: usize,
    /// Each variant's inlet regime (true: free flow) and recent score.
    pub variant_free: Vec<bool>,
    /// Each variant's recent score.
    pub variant_score: Vec<f64>,

    /// The tracker's last prediction of the block-mean readings.
    pub prediction: Vec<f64>,
    /// The last block-mean readings.
    pub observation: Vec<f64>,
    /// The last standardized innovations `(z - yhat_0)/s`.
    pub innovation: Vec<f64>,
    /// Per component: the start time of the fork that sets it \[s\] (`None` without a live fork).
    pub change_time: Vec<Option<f64>>,
    /// Per sensor: the fault hypothesis' CUSUM `F_s` \[nats\] ([`crate::health`]).
    pub fault_stat: Vec<f64>,
    /// The flow-balance test's largest CUSUM over its pairs \[veh\] ([`crate::health`]).
    pub balance_stat: f64,
}

/// The bank of nonlinear estimators, one per hypothesis, with the GLR statistic
/// (`detector.kind = "nonlinear"`).
#[derive(Debug, Clone)]
pub struct NonlinearBank {
    modes: Vec<ModeModel>,
    settings: NonlinearSettings,
    factory: CopyFactory,
    obs: ObservationMap,
    /// per-channel variance of one sample's relative noise
    noise_var: Vec<f64>,
    identification_delay: f64,
    block_len: usize,
    substeps: usize,
    fork_every: u64,
    snapshot_every: u64,
    vf_window: u64,
    adopt_every: u64,
    forget: f64,
    // state
    started: bool,
    sigma: usize,
    last_t: f64,
    acc: Accumulator,
    block: u64,
    tracker: Tracker,
    forks: Vec<Fork>,
    snapshots: VecDeque<Snapshot>,
    log: VecDeque<Block>,
    last_outflow: f64,
    // scratch
    /// dropped trackers (snapshots), plants (forks) and blocks, reused
    spare_trackers: Pool<Tracker>,
    spare_plants: Pool<ArzPlant>,
    spare_blocks: Pool<Block>,
    scores: Vec<f64>,
    best_llr: Vec<f64>,
    pred: Vec<f64>,
    pred_main: Vec<f64>,
    pred_fork: Vec<f64>,
    inv_var: Vec<f64>,
    /// the previous block's readings and rate terms (timing jitter of the variance)
    z_prev: Vec<f64>,
    rate_prev: Vec<f64>,
    // sensor health
    health: SensorHealth,
    /// the flow balance's storages: the selected variant's before its advance, one filter's
    /// before and after, the best fork's change, H0's change
    bal_main: Vec<f64>,
    bal_before: Vec<f64>,
    bal_after: Vec<f64>,
    bal_fork: Vec<f64>,
    bal_ds0: Vec<f64>,
    // outputs
    residuals: Residuals,
    diag: Diagnostics,
}

impl NonlinearBank {
    /// A bank for `segment` with the admissible `modes` (nominal constants and laws, in any id
    /// order), the monitor's `layout` (resolved on the plant's grid) with each channel's `noise`,
    /// the supervisor's identification delay \[s\] and the loop's sample period `sample_dt` \[s\].
    /// Nothing is random: the bank is a deterministic function of its inputs.
    pub fn new(
        segment: Segment,
        modes: &[ModeModel],
        layout: &SensorLayout,
        noise: &[ChannelNoise],
        identification_delay_s: f64,
        sample_dt: f64,
        settings: NonlinearSettings,
    ) -> Result<Self, DetectError> {
        let setting = |field: &'static str, value: f64, rule: &'static str| {
            Err(DetectError::Setting { field, value, rule })
        };
        let errors = settings.validate("detector.nonlinear");
        if !errors.is_empty() {
            return Err(DetectError::InvalidSettings { errors });
        }
        if !segment.validate("segment").is_empty() {
            return setting("segment", segment.length, "invalid segment");
        }
        if modes.is_empty() {
            return setting("modes", 0.0, "the bank needs at least one mode");
        }
        for m in modes {
            m.check(segment.rho_max)?;
        }
        if layout.is_empty() {
            return setting("sensors", 0.0, "the layout has no channel");
        }
        if noise.len() != layout.len() {
            return setting(
                "noise",
                noise.len() as f64,
                "needs one noise description per channel",
            );
        }
        for n in noise {
            if !(n.level.is_finite() && n.level >= 0.0 && n.level < 1.0) {
                return setting("noise.level", n.level, "must be finite, >= 0 and < 1");
            }
        }
        if !(sample_dt.is_finite() && sample_dt > 0.0) {
            return setting("dt", sample_dt, "must be finite and > 0");
        }
        if !(identification_delay_s.is_finite() && identification_delay_s >= 0.0) {
            return setting(
                "supervisor.identification_delay_s",
                identification_delay_s,
                "must be finite and >= 0",
            );
        }
        let s = settings;
        let block_len = ((s.block_s / sample_dt).round() as usize).max(1);
        let block_s = block_len as f64 * sample_dt;
        let grid = Grid::with_dx(segment.length, s.dx);
        let v_max = modes.iter().map(|m| m.v_f).fold(0.0, f64::max) + s.vf_half_width;
        let speed = segment.gamma.max(1.0) * v_max;
        // the CFL step at the fastest wave, and at most tau/2 (the plant's relaxation limit)
        let substeps = ((block_s * speed / (s.cfl * grid.dx)).ceil() as usize)
            .max((block_s / relaxation_dt_limit(segment.tau)).ceil() as usize)
            .max(1);
        let factory = CopyFactory {
            segment,
            grid,
            step: StepSettings {
                order: s.scheme_order(),
                scheme: rampguard_model::SecondOrderScheme::Rk2,
                cfl: 1.0,
                rho_cap_fraction: s.rho_cap_fraction,
                max_substeps: 32,
                inlet: s.inlet.unwrap_or_default(),
            },
            dt: block_s / substeps as f64,
            half_width: s.vf_half_width,
            points: s.vf_points as usize,
            offsets: {
                let mut o = [0.0; 8];
                for (k, v) in o.iter_mut().enumerate() {
                    let step = k.div_ceil(2) as f64 * s.variant_dv;
                    *v = if k % 2 == 1 { -step } else { step };
                }
                o
            },
            variants: s.variants as usize,
        };
        let obs = ObservationMap::new(layout, segment.length, grid);
        let health = SensorHealth::new(layout, noise, modes, &segment, &s.health, grid.dx);
        let flows = health.balance.flows();
        let channels = obs.len();
        let tracker = Tracker::new(&factory, modes, 0)?;
        let g = tracker.copies.len();
        let nv = tracker.main.len();
        let m = modes.len();
        let every = |sec: f64| ((sec / block_s).round() as u64).max(1);
        let x_first = layout
            .channels()
            .iter()
            .map(|c| c.position_m)
            .fold(segment.length, f64::min);
        let v_min = modes
            .iter()
            .map(|m| m.v_f * (1.0 - (m.rho_star / segment.rho_max).powf(segment.gamma)))
            .fold(f64::INFINITY, f64::min);
        let fork_s = s.fork_every_s.max(s.fork_spacing * x_first / v_min);
        Ok(Self {
            modes: modes.to_vec(),
            settings: s,
            factory,
            obs,
            noise_var: noise.iter().map(ChannelNoise::variance).collect(),
            identification_delay: identification_delay_s,
            block_len,
            substeps,
            fork_every: every(fork_s),
            snapshot_every: every(s.snapshot_every_s),
            vf_window: every(s.vf_window_s),
            adopt_every: every(s.adopt_every_s),
            forget: if s.vf_memory_s > 0.0 {
                (-block_s / s.vf_memory_s).exp()
            } else {
                1.0
            },
            started: false,
            sigma: 0,
            last_t: f64::NEG_INFINITY,
            acc: Accumulator {
                t_start: 0.0,
                sigma_start: 0,
                demands: 0,
                readings: 0,
                demand_intended: 0.0,
                demand_law: vec![0.0; m],
                z: vec![0.0; channels],
                counts: vec![0; channels],
                switch: None,
            },
            block: 0,
            tracker,
            forks: Vec::new(),
            snapshots: VecDeque::new(),
            log: VecDeque::new(),
            spare_trackers: Pool::default(),
            spare_plants: Pool::default(),
            spare_blocks: Pool::default(),
            scores: Vec::new(),
            best_llr: Vec::new(),
            last_outflow: 0.0,
            pred: vec![0.0; g * channels],
            pred_main: vec![0.0; nv * channels],
            pred_fork: vec![0.0; channels],
            inv_var: vec![0.0; channels],
            z_prev: Vec::new(),
            rate_prev: vec![0.0; channels],
            health,
            bal_main: vec![0.0; flows],
            bal_before: vec![0.0; flows],
            bal_after: vec![0.0; flows],
            bal_fork: vec![0.0; flows],
            bal_ds0: vec![0.0; flows],
            residuals: Residuals {
                components: vec![0.0; m + 1],
                r: 0.0,
                best: 0,
            },
            diag: Diagnostics {
                v_f: modes[0].v_f,
                tracker_mode: modes[0].id,
                forks: 0,
                blocks: 0,
                recoveries: 0,
                fork_failures: 0,
                replays: 0,
                variant: 0,
                variant_free: Vec::new(),
                variant_score: Vec::new(),
                prediction: vec![0.0; channels],
                observation: vec![0.0; channels],
                innovation: vec![0.0; channels],
                change_time: vec![None; m + 1],
                fault_stat: vec![0.0; layout.sensors()],
                balance_stat: 0.0,
            },
        })
    }

    /// Samples per block.
    pub fn block_len(&self) -> usize {
        self.block_len
    }

    /// Blocks between two forks of the same law.
    pub fn fork_every_blocks(&self) -> u64 {
        self.fork_every
    }

    /// Internal estimator steps per block.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The estimators' grid.
    pub fn grid(&self) -> Grid {
        self.factory.grid
    }

    /// The settings.
    pub fn settings(&self) -> &NonlinearSettings {
        &self.settings
    }

    /// What the bank is doing.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The selected main filter (the intended-law estimate of the plant on the estimator grid).
    pub fn tracker_state(&self) -> &ArzPlant {
        self.tracker.selected()
    }

    /// The live forks: `(family, law as a 1-based mode id, start time [s], log-likelihood ratio)`.
    pub fn forks(&self) -> Vec<(Family, u32, f64, f64)> {
        self.forks
            .iter()
            .map(|f| (f.family, self.modes[f.law].id, f.start_s, f.llr))
            .collect()
    }

    /// The tracker of `mode`.
    fn new_tracker(&self, mode: usize) -> Result<Tracker, DetectError> {
        Tracker::new(&self.factory, &self.modes, mode)
    }

    fn mode_index(&self, id: u32, t: f64) -> Result<usize, DetectError> {
        self.modes
            .iter()
            .position(|m| m.id == id)
            .ok_or(DetectError::BadInput {
                field: "sigma",
                t,
                value: f64::from(id),
                rule: "is not an admissible mode of the bank",
            })
    }

    fn check(&self, s: &MonitorSample<'_>) -> Result<(), DetectError> {
        let bad = |field: &'static str, value: f64| {
            Err(DetectError::NonFiniteInput {
                field,
                t: s.t,
                value,
            })
        };
        if !s.t.is_finite() {
            return bad("t", s.t);
        }
        if !s.u_intended.is_finite() {
            return bad("u_intended", s.u_intended);
        }
        if !s.q_s.is_finite() {
            return bad("q_s", s.q_s);
        }
        if let Some(c) = s.ramp_cap
            && !(c.is_finite() && c >= 0.0)
        {
            return bad("ramp_cap", c);
        }
        if let Some(&v) = s.readings.iter().find(|v| !v.is_finite()) {
            return bad("readings", v);
        }
        if s.readings.len() != self.obs.len() {
            return Err(DetectError::BadInput {
                field: "readings",
                t: s.t,
                value: s.readings.len() as f64,
                rule: "must have one reading per channel of the layout",
            });
        }
        if !(s.t > self.last_t) {
            return Err(DetectError::BadInput {
                field: "t",
                t: s.t,
                value: s.t,
                rule: "samples must come in increasing time",
            });
        }
        Ok(())
    }

    /// The outlet flow the meter measured: the outlet channel, else the intended law inverted,
    /// else the tracker's own outlet flux.
    fn y_meas(&self, s: &MonitorSample<'_>) -> f64 {
        if let Some(c) = self.obs.outlet() {
            return s.readings[c];
        }
        self.modes[self.sigma]
            .law
            .invert(s.u_intended)
            .unwrap_or(self.last_outflow)
    }

    /// The inlet demand of a sample under mode `m`'s law with command `u`, the supervisor
    /// intending mode `sigma`:
    /// - the paper's meter: `max(0, q_s + u)`;
    /// - the physical meter: the mainline `q_s - r*_sigma` (a physical meter's sample carries
    ///   `q_s + r*_sigma`, what the backstepping bank adds `U` to) plus the release
    ///   `min(clip(r*_m + u, r_min, r_max), cap)` ([`super::law::ReleaseLaw`]).
    fn demand(&self, m: usize, sigma: usize, u: f64, s: &MonitorSample<'_>) -> f64 {
        match (&self.modes[m].release, &self.modes[sigma].release) {
            (Some(rm), Some(rs)) => (s.q_s - rs.r_star).max(0.0) + rm.release(u, s.ramp_cap),
            _ => (s.q_s + u).max(0.0),
        }
    }

    /// Takes one sample; see [`ResidualGenerator::step`].
    pub fn step(&mut self, s: &MonitorSample<'_>) -> Result<&Residuals, DetectError> {
        self.check(s)?;
        let sigma = self.mode_index(s.sigma, s.t)?;
        if !self.started {
            self.started = true;
            self.sigma = sigma;
            self.tracker = self.new_tracker(sigma)?;
            self.last_outflow = self.tracker.selected().outflow();
            self.acc.t_start = s.t;
            self.snapshot(0, s.t);
            self.health.start(s.t);
        } else {
            for (c, r) in s.readings.iter().enumerate() {
                if s.is_fresh(c) {
                    self.acc.z[c] += r;
                    self.acc.counts[c] += 1;
                }
            }
            self.acc.readings += 1;
            if self.settings.health.enabled {
                let scale = self.scale();
                let (pred, q) = (&self.diag.prediction, self.obs.quantities());
                self.health.sample(
                    &self.settings.health,
                    s.t,
                    s.readings,
                    |c| s.is_fresh(c),
                    |c| pred[c] / scale[q[c] as usize],
                );
            }
            if self.acc.demands == self.block_len {
                self.finish_block(s.t)?;
            }
        }
        self.last_t = s.t;
        if self.acc.demands == 0 {
            self.acc.sigma_start = sigma;
        }
        if sigma != self.sigma {
            self.acc.switch = Some(Switch {
                t: s.t,
                from: self.sigma,
                to: sigma,
            });
            self.sigma = sigma;
        }
        let y = self.y_meas(s);
        let intended = self.demand(sigma, sigma, s.u_intended, s);
        self.acc.demand_intended += intended;
        for m in 0..self.acc.demand_law.len() {
            let d = if m == sigma {
                intended
            } else {
                self.demand(m, sigma, self.modes[m].law.u(y), s)
            };
            self.acc.demand_law[m] += d;
        }
        self.acc.demands += 1;
        Ok(&self.residuals)
    }

    fn finish_block(&mut self, t_end: f64) -> Result<(), DetectError> {
        let a = &mut self.acc;
        let inv_d = 1.0 / a.demands as f64;
        let z_prev = &self.z_prev;
        let mut block = self.spare_blocks.take().unwrap_or_default();
        block.index = self.block;
        block.t_start = a.t_start;
        block.t_end = t_end;
        block.sigma_start = a.sigma_start;
        block.demand_intended = a.demand_intended * inv_d;
        block.demand_law.clear();
        block
            .demand_law
            .extend(a.demand_law.iter().map(|d| d * inv_d));
        block.z.clear();
        block
            .z
            .extend(a.z.iter().zip(&a.counts).enumerate().map(|(c, (z, &n))| {
                if n > 0 {
                    z * (1.0 / n as f64)
                } else {
                    z_prev.get(c).copied().unwrap_or(0.0)
                }
            }));
        block.counts.clone_from(&a.counts);
        block.switch = a.switch.take();
        a.t_start = t_end;
        a.demands = 0;
        a.readings = 0;
        a.demand_intended = 0.0;
        a.demand_law.iter_mut().for_each(|d| *d = 0.0);
        a.z.iter_mut().for_each(|z| *z = 0.0);
        a.counts.iter_mut().for_each(|n| *n = 0);
        self.block += 1;
        // processed before it is logged (the snapshot's pruning inside may then keep one block
        // too many, which the replay's index filter ignores): no copy
        let done = self.process(&block, false);
        self.log.push_back(block);
        done?;
        self.statistic();
        if self.settings.health.enabled {
            self.isolate(t_end);
        }
        Ok(())
    }

    /// The isolation rule after a block ([`crate::health`]): a newly isolated sensor's channels
    /// leave every estimator, the variants restart from its leave-one-out filter (whose state
    /// never saw it) and the forks, whose ratios counted it, are dropped: `r` starts again.
    fn isolate(&mut self, t: f64) {
        let Some(restart) = self
            .health
            .decide(&self.settings.health, t, self.residuals.r)
        else {
            return;
        };
        if let Some(plant) = restart {
            let rho_out = self.modes[self.tracker.mode].rho_star;
            let tr = &mut self.tracker;
            for (k, c) in tr.main.iter_mut().enumerate() {
                c.clone_from(&plant);
                c.set_free_flow_speed(tr.main_v_f + tr.offsets[k], rho_out);
            }
        }
        self.drop_forks(|_| true);
        self.statistic();
    }

    /// The scales of the mode's equilibrium readings: `[rho* v*, v*, rho*]` (flow, speed,
    /// density), `v* = V(rho*)`.
    fn scale(&self) -> [f64; 3] {
        let seg = &self.factory.segment;
        let m = &self.modes[self.tracker.mode];
        let v_star = m.v_f * (1.0 - (m.rho_star / seg.rho_max).powf(seg.gamma));
        [m.rho_star * v_star, v_star, m.rho_star]
    }

    /// The sensors isolated so far.
    pub fn isolations(&self) -> &[crate::Isolation] {
        &self.health.isolated
    }

    /// Drops the forks `drop` selects (their plants kept for reuse), the others in order.
    fn drop_forks(&mut self, mut drop: impl FnMut(&Fork) -> bool) {
        for f in self.forks.extract_if(.., |f| drop(f)) {
            self.spare_plants.put(f.plant);
        }
    }

    fn snapshot(&mut self, block: u64, t: f64) {
        let tracker = self.spare_trackers.copy_of(&self.tracker);
        self.snapshots.push_back(Snapshot { block, t, tracker });
        // keep the newest snapshot at or before t - delay - one period, and all later ones
        let keep_after = t - self.identification_delay - self.settings.snapshot_every_s;
        while self.snapshots.len() > 1 && self.snapshots[1].t <= keep_after {
            if let Some(s) = self.snapshots.pop_front() {
                self.spare_trackers.put(s.tracker);
            }
        }
        let oldest = self.snapshots[0].block;
        while self.log.front().is_some_and(|b| b.index < oldest) {
            if let Some(b) = self.log.pop_front() {
                self.spare_blocks.put(b);
            }
        }
    }

    /// A fork of law `law`: a clone of the selected main filter.
    fn spawn(&mut self, family: Family, law: usize, t: f64) {
        let k = self.tracker.best;
        let plant = self.spare_plants.copy_of(&self.tracker.main[k]);
        self.forks.push(Fork {
            plant,
            offset: self.tracker.offsets[k],
            family,
            law,
            start_s: t,
            llr: 0.0,
        });
    }

    /// Rewinds the tracker to the switch minus the identification delay, changes its mode there
    /// and replays the logged blocks up to (not including) block `current`.
    fn replay(&mut self, sw: Switch, current: u64) -> Result<(), DetectError> {
        let t_c = sw.t - self.identification_delay;
        let Some(i) = self.snapshots.iter().rposition(|s| s.t <= t_c + 1e-9).or(
            if self.snapshots.is_empty() {
                None
            } else {
                Some(0)
            },
        ) else {
            self.tracker.change_mode(&self.factory, &self.modes, sw.to);
            return Ok(());
        };
        while self.snapshots.len() > i + 1 {
            if let Some(s) = self.snapshots.pop_back() {
                self.spare_trackers.put(s.tracker);
            }
        }
        let snap_block = self.snapshots[i].block;
        self.tracker.clone_from(&self.snapshots[i].tracker);
        self.drop_forks(|_| true);
        let blocks: Vec<Block> = self
            .log
            .iter()
            .filter(|b| b.index >= snap_block && b.index < current)
            .cloned()
            .collect();
        let mut changed = false;
        for b in &blocks {
            if !changed && b.t_start + 1e-9 >= t_c {
                self.tracker.change_mode(&self.factory, &self.modes, sw.to);
                changed = true;
            }
            self.process(b, true)?;
        }
        if !changed {
            self.tracker.change_mode(&self.factory, &self.modes, sw.to);
        }
        self.diag.replays += 1;
        Ok(())
    }

    /// One block: switch handling, the variants and forks at the fitted `v_f`, every estimator
    /// advanced over the block, innovations and log-likelihood ratios, the selection, nudging,
    /// the `v_f` fit, pruning.
    fn process(&mut self, b: &Block, replaying: bool) -> Result<(), DetectError> {
        if let Some(sw) = b.switch
            && !replaying
        {
            if self.settings.replay_at_switch {
                self.replay(sw, b.index)?;
            } else {
                self.tracker.change_mode(&self.factory, &self.modes, sw.to);
            }
        }
        let health = self.settings.health.enabled && !replaying;
        if health && b.switch.is_some() {
            let m = &self.modes[self.tracker.mode];
            let fd = self.factory.diagram(m.v_f);
            self.health.each_filter(|p| p.set_diagram(fd, m.rho_star));
        }
        // the variants and every fork follow the fitted v_f
        let rho_out = self.modes[self.tracker.mode].rho_star;
        let v_hat = self.tracker.v_f_estimate();
        if (v_hat - self.tracker.main_v_f).abs() > VF_STEP {
            self.tracker.follow(rho_out, v_hat);
            for f in &mut self.forks {
                f.plant.set_free_flow_speed(v_hat + f.offset, rho_out);
            }
            if health {
                self.health
                    .each_filter(|p| p.set_free_flow_speed(v_hat, rho_out));
            }
        }
        // the channels this block assimilates: trusted, and delivered at least once
        self.health.set_block(&b.counts);
        self.obs.set_active(&self.health.block_active);
        if let Some(sw) = b.switch {
            self.drop_forks(|f| f.family == Family::Previous);
            self.spawn(Family::Previous, sw.from, b.t_start);
        }
        if b.index.is_multiple_of(self.fork_every) {
            // a fork of the pre-switch law in the switch's block would duplicate the
            // previous-law fork
            let dup = b.switch.map(|sw| sw.from);
            for m in 0..self.modes.len() {
                if m != b.sigma_start && Some(m) != dup {
                    self.spawn(Family::Mode(m), m, b.t_start);
                }
            }
        }
        let w = 1.0 / self.substeps as f64;
        let channels = self.obs.len();
        let nv = self.tracker.main.len();
        // the grid copies (open loop), then the variants
        let failed = advance_all(
            &mut self.tracker.copies,
            b.demand_intended,
            self.substeps,
            &mut self.obs,
            &mut self.pred,
        );
        let balance = health && self.settings.health.balance && self.health.balance.flows() > 1;
        if balance {
            // the selected variant's storage before its advance (the selection changes only
            // after the block is scored)
            let sel = &self.tracker.main[self.tracker.best];
            self.health.balance.storage(sel.rho(), &mut self.bal_main);
        }
        let mut best_fork_llr = 0.0;
        let mut fork_source = false;
        let failed_main = advance_all(
            &mut self.tracker.main,
            b.demand_intended,
            self.substeps,
            &mut self.obs,
            &mut self.pred_main,
        );
        if !failed_main.is_empty() {
            self.recover_main(&failed_main, b.t_end)?;
        }
        if !failed.is_empty() {
            self.recover(&failed);
        }
        let best = self.tracker.best;
        self.diag
            .prediction
            .copy_from_slice(&self.pred_main[best * channels..(best + 1) * channels]);
        // the stated variance and H0's innovations
        let scale = self.scale();
        let me2 = self.settings.model_error * self.settings.model_error;
        let k = self.settings.huber_k;
        let dt_b = (b.t_end - b.t_start).max(1e-9);
        for c in 0..channels {
            let z = b.z[c];
            let q = self.obs.quantities()[c] as usize;
            let floor = 1e-3 * scale[q];
            let noise = self.noise_var[c] / b.counts[c].max(1) as f64;
            // timing jitter: the denoised rate of change of the readings
            let rate = match self.z_prev.get(c) {
                Some(&zp) => {
                    let sd = (z * z * noise * 2.0).sqrt();
                    ((z - zp).abs() - 3.0 * sd).max(0.0) / dt_b
                }
                None => 0.0,
            };
            let jitter = self.settings.timing_s * rate.max(self.rate_prev[c]);
            self.rate_prev[c] = rate;
            let var = z * z * (noise + me2) + floor * floor + jitter * jitter;
            // a channel not assimilated in this block weighs nothing
            self.inv_var[c] = if self.health.block_active[c] {
                1.0 / var
            } else {
                0.0
            };
        }
        self.z_prev.clone_from(&b.z);
        let score = |pred: &[f64], z: &[f64], inv_var: &[f64]| -> f64 {
            (0..pred.len())
                .map(|c| huber((z[c] - pred[c]) * inv_var[c].sqrt(), k))
                .sum()
        };
        let mut scores = std::mem::take(&mut self.scores);
        scores.clear();
        scores.resize(nv, 0.0);
        for (kk, sc) in scores.iter_mut().enumerate() {
            *sc = score(
                &self.pred_main[kk * channels..(kk + 1) * channels],
                &b.z,
                &self.inv_var,
            );
        }
        let rho0 = scores[best];
        for c in 0..channels {
            let z = b.z[c];
            self.diag.observation[c] = z;
            self.diag.innovation[c] = (z - self.diag.prediction[c]) * self.inv_var[c].sqrt();
        }
        let (gain, cap) = (
            self.settings.nudge,
            self.settings.rho_cap_fraction * self.factory.segment.rho_max,
        );
        // forks: each its own filter; the ratio of its innovations' likelihood to H0's
        let mut f = 0;
        while f < self.forks.len() {
            self.pred_fork.iter_mut().for_each(|p| *p = 0.0);
            let fork = &mut self.forks[f];
            if balance {
                self.health
                    .balance
                    .storage(fork.plant.rho(), &mut self.bal_before);
            }
            let ok = advance(
                &mut fork.plant,
                b.demand_law[fork.law],
                self.substeps,
                &mut self.obs,
                w,
                &mut self.pred_fork,
            )
            .is_ok();
            let llr = rho0 - score(&self.pred_fork, &b.z, &self.inv_var);
            if ok && llr.is_finite() {
                fork.llr += llr;
                self.obs
                    .nudge(&mut fork.plant, &self.pred_fork, &b.z, gain, cap);
                if balance && fork.llr > best_fork_llr {
                    best_fork_llr = fork.llr;
                    fork_source = true;
                    self.health
                        .balance
                        .storage(fork.plant.rho(), &mut self.bal_after);
                    for ((d, a), b0) in self
                        .bal_fork
                        .iter_mut()
                        .zip(&self.bal_after)
                        .zip(&self.bal_before)
                    {
                        *d = a - b0;
                    }
                }
                f += 1;
            } else {
                let dead = self.forks.swap_remove(f);
                self.spare_plants.put(dead.plant);
                self.diag.fork_failures += 1;
            }
        }
        if health {
            let sel = &self.tracker.main[self.tracker.best];
            self.health.block(
                &self.settings.health,
                sel,
                b.demand_intended,
                self.substeps,
                &mut self.obs,
                &b.z,
                &self.inv_var,
                k,
                rho0,
                gain,
                cap,
            );
            self.diag.fault_stat.clone_from(&self.health.fault);
        }
        // the variants: scores and selection (for the next block), nudging, adoption
        let forget = (-dt_b / self.settings.select_memory_s).exp();
        self.tracker
            .score(&scores, forget, self.settings.select_margin);
        self.scores = scores;
        for (kk, copy) in self.tracker.main.iter_mut().enumerate() {
            let row = &self.pred_main[kk * channels..(kk + 1) * channels];
            self.obs.nudge(copy, row, &b.z, gain, cap);
        }
        if balance {
            // H0's storage change over the block (the selected variant's), and the most likely
            // filter's: the best fork's if it is more likely than H0, else H0's
            self.health
                .balance
                .storage(self.tracker.main[best].rho(), &mut self.bal_after);
            for ((d, a), b0) in self
                .bal_ds0
                .iter_mut()
                .zip(&self.bal_after)
                .zip(&self.bal_main)
            {
                *d = a - b0;
            }
            let ds = if fork_source {
                &self.bal_fork
            } else {
                &self.bal_ds0
            };
            self.health.balance_block(
                &self.settings.health,
                b.t_end,
                dt_b,
                &b.z,
                ds,
                &self.bal_ds0,
                b.demand_intended,
            );
            self.diag.balance_stat = self.health.balance.max_stat();
        }
        if (b.index + 1).is_multiple_of(self.adopt_every) {
            self.tracker
                .adopt(rho_out, b.demand_intended, self.settings.flip_lambda);
        }
        // the v_f fit (one-block-ahead errors of the grid) and the grid's restart
        self.tracker
            .update_fit(&self.pred, channels, &b.z, &self.inv_var, self.forget);
        if (b.index + 1).is_multiple_of(self.vf_window) {
            self.tracker.resync(&self.factory, rho_out);
        }
        // pruning
        let (refute, max_age) = (self.settings.refute, self.settings.fork_max_age_s);
        let t_end = b.t_end;
        self.drop_forks(|f| !(f.llr > -refute && t_end - f.start_s <= max_age + 1e-9));
        self.last_outflow = self.tracker.selected().outflow();
        let next = b.index + 1;
        if next.is_multiple_of(self.snapshot_every) {
            self.snapshot(next, b.t_end);
        }
        self.diag.blocks += 1;
        Ok(())
    }

    /// Broken variants restart from a healthy one (its state, their own diagram; from the grid
    /// copy nearest the fitted `v_f` if every variant broke, an error if that is broken too);
    /// forks cloned from a broken variant are not told apart and all survive.
    fn recover_main(&mut self, failed: &[usize], t: f64) -> Result<(), DetectError> {
        let channels = self.obs.len();
        let rho_out = self.modes[self.tracker.mode].rho_star;
        let tr = &mut self.tracker;
        let healthy = (0..tr.main.len()).find(|k| !failed.contains(k));
        let source = match healthy {
            Some(h) => tr.main[h].clone(),
            None => {
                let i = (0..tr.copies.len())
                    .min_by(|&a, &b| {
                        (tr.v_f[a] - tr.main_v_f)
                            .abs()
                            .total_cmp(&(tr.v_f[b] - tr.main_v_f).abs())
                    })
                    .unwrap_or(0);
                let c = tr.copies[i].clone();
                if c.rho().iter().any(|r| !r.is_finite()) {
                    return Err(DetectError::Estimator {
                        t,
                        source: rampguard_model::StepError::NonFinite {
                            t,
                            cell: 0,
                            value: f64::NAN,
                        },
                    });
                }
                c
            }
        };
        for &k in failed {
            let mut c = source.clone();
            c.set_diagram(self.factory.diagram(tr.main_v_f + tr.offsets[k]), rho_out);
            tr.main[k] = c;
            let from = healthy.unwrap_or(k);
            if from != k {
                self.pred_main
                    .copy_within(from * channels..(from + 1) * channels, k * channels);
            }
            self.diag.recoveries += 1;
        }
        Ok(())
    }

    /// Failed grid copies restart from the selected variant (their own diagram); their prediction
    /// for this block is that variant's.
    fn recover(&mut self, failed: &[usize]) {
        let channels = self.obs.len();
        let rho_out = self.modes[self.tracker.mode].rho_star;
        let best = self.tracker.best;
        for &i in failed {
            let mut c = self.tracker.selected().clone();
            c.set_diagram(self.factory.diagram(self.tracker.v_f[i]), rho_out);
            self.tracker.copies[i] = c;
            let (src, dst) = (best * channels, i * channels);
            for c in 0..channels {
                self.pred[dst + c] = self.pred_main[src + c];
            }
            self.diag.recoveries += 1;
        }
    }

    /// `S_a = max(0, max over forks of family a of LLR)`, `r = max_a S_a`.
    fn statistic(&mut self) {
        let m = self.modes.len();
        let comps = &mut self.residuals.components;
        comps.iter_mut().for_each(|c| *c = 0.0);
        self.diag.change_time.iter_mut().for_each(|c| *c = None);
        let best_llr = &mut self.best_llr;
        best_llr.clear();
        best_llr.resize(m + 1, f64::NEG_INFINITY);
        for f in &self.forks {
            let i = match f.family {
                Family::Mode(k) => k,
                Family::Previous => m,
            };
            if f.llr > best_llr[i] {
                best_llr[i] = f.llr;
                self.diag.change_time[i] = Some(f.start_s);
            }
        }
        let (mut r, mut best) = (0.0, 0);
        let mut best_raw = f64::NEG_INFINITY;
        // `previous` first: it wins a tie with the pre-switch mode's law (the same law)
        for i in std::iter::once(m).chain(0..m) {
            comps[i] = best_llr[i].max(0.0);
            // the most likely alternative, also when every ratio is negative
            if best_llr[i] > best_raw {
                best_raw = best_llr[i];
                best = i;
            }
            if comps[i] > r {
                r = comps[i];
            }
        }
        self.residuals.r = r;
        self.residuals.best = best;
        self.diag.v_f = self.tracker.main_v_f;
        self.diag.variant = self.tracker.best;
        self.diag.variant_free.clear();
        self.diag
            .variant_free
            .extend(self.tracker.main.iter().map(|p| p.inlet_free()));
        self.diag.variant_score.clone_from(&self.tracker.score);
        self.diag.tracker_mode = self.modes[self.tracker.mode].id;
        self.diag.forks = self.forks.len();
    }
}

/// The variants and forks follow the fitted `v_f` when it has moved by more than this [m/s].
const VF_STEP: f64 = 0.01;

/// Huber's `rho_k(u)`: `u^2/2` for `|u| <= k`, `k |u| - k^2/2` beyond (the negative log of the
/// innovation density up to a constant).
pub(super) fn huber(u: f64, k: f64) -> f64 {
    let a = u.abs();
    if a <= k {
        0.5 * a * a
    } else {
        k * a - 0.5 * k * k
    }
}

/// Advances `plant` over one block with a held `demand` in `substeps` steps and adds the mean of
/// its readings after each step to `row`.
/// [`advance`] of every plant in `plants` over one block, plant `k`'s mean predictions into row
/// `k` of `pred` (`pred` zeroed first; rows of `pred.len() / plants.len()` channels). Returns
/// the indices of the plants that failed.
fn advance_all(
    plants: &mut [ArzPlant],
    demand: f64,
    substeps: usize,
    obs: &mut ObservationMap,
    pred: &mut [f64],
) -> Vec<usize> {
    pred.iter_mut().for_each(|p| *p = 0.0);
    let channels = obs.len();
    let w = 1.0 / substeps as f64;
    let mut failed = Vec::new();
    for (k, plant) in plants.iter_mut().enumerate() {
        let row = &mut pred[k * channels..(k + 1) * channels];
        if advance(plant, demand, substeps, obs, w, row).is_err() {
            failed.push(k);
        }
    }
    failed
}

pub(super) fn advance(
    plant: &mut ArzPlant,
    demand: f64,
    substeps: usize,
    obs: &mut ObservationMap,
    weight: f64,
    row: &mut [f64],
) -> Result<(), rampguard_model::StepError> {
    for _ in 0..substeps {
        plant.step(demand, None)?;
        obs.accumulate(plant, weight, row);
    }
    Ok(())
}

impl ResidualGenerator for NonlinearBank {
    fn labels(&self) -> Vec<String> {
        self.modes
            .iter()
            .map(|m| format!("llr_mode{}", m.id))
            .chain(std::iter::once("llr_previous".to_string()))
            .collect()
    }

    fn hypothesis(&self, best: usize) -> Hypothesis {
        // components: one per mode in `modes` order, then `previous`
        match self.modes.get(best) {
            Some(m) => Hypothesis::Mode(m.id),
            None => Hypothesis::Previous,
        }
    }

    fn step(&mut self, sample: &MonitorSample<'_>) -> Result<&Residuals, DetectError> {
        NonlinearBank::step(self, sample)
    }

    fn isolations(&self) -> &[crate::Isolation] {
        NonlinearBank::isolations(self)
    }

    fn last(&self) -> &Residuals {
        &self.residuals
    }

    fn clone_box(&self) -> Box<dyn ResidualGenerator> {
        Box::new(self.clone())
    }
}
