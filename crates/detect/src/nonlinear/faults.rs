//! The bank's sensor health ([`crate::health`]): the per-sample tests, one leave-one-out filter
//! and fault CUSUM per sensor, and the isolation rule.

use rampguard_model::{ArzPlant, Quantity, Segment, SensorLayout};

use crate::HealthSettings;
use crate::health::{ChannelHealth, FaultEvidence, Isolation};
use crate::nonlinear::ModeModel;
use crate::nonlinear::balance::FlowBalance;
use crate::nonlinear::bank::{advance, huber};
use crate::nonlinear::observe::{ChannelNoise, ObservationMap};

/// The bank's sensor-health state.
#[derive(Debug, Clone)]
pub(crate) struct SensorHealth {
    /// per channel: its sensor, stated noise level, plausible maximum, test state, and whether
    /// it is still trusted
    sensor_of: Vec<usize>,
    level: Vec<f64>,
    max: Vec<f64>,
    channels: Vec<ChannelHealth>,
    active: Vec<bool>,
    /// per sensor: the leave-one-out filter (`None` before the first block, once isolated, or
    /// with a single sensor) and its fault CUSUM
    loo: Vec<Option<ArzPlant>>,
    pub fault: Vec<f64>,
    /// since when `F_s` has been above the fault threshold and the attack statistic
    above_since: Vec<Option<f64>>,
    /// evidence of the tests found since the last block, applied at its end
    pending: Vec<(usize, FaultEvidence, Option<f64>)>,
    pub isolated: Vec<Isolation>,
    /// this block's active channels (trusted and delivered), and the same without one sensor
    pub block_active: Vec<bool>,
    others: Vec<bool>,
    pred: Vec<f64>,
    started: bool,
    /// the flow-balance test between consecutive flow loops
    pub balance: FlowBalance,
}

impl SensorHealth {
    /// The tests of `layout`'s channels with their stated `noise`, against the physical range of
    /// the model's `modes` on `segment` (see [`crate::health`]); `dx` is the estimators' cell
    /// width.
    pub fn new(
        layout: &SensorLayout,
        noise: &[ChannelNoise],
        modes: &[ModeModel],
        segment: &Segment,
        s: &HealthSettings,
        dx: f64,
    ) -> Self {
        let (rho_m, gamma) = (segment.rho_max, segment.gamma);
        let v_max = modes.iter().map(|m| m.v_f).fold(0.0, f64::max);
        // the power-law diagram's capacity: rho_c V(rho_c), rho_c = rho_m (1 + gamma)^(-1/gamma)
        let rho_c = rho_m * (1.0 + gamma).powf(-1.0 / gamma);
        let capacity = v_max * rho_c * (1.0 - (rho_c / rho_m).powf(gamma));
        let channels = layout.channels();
        let max = channels
            .iter()
            .zip(noise)
            .map(|(c, n)| {
                let bound = match c.quantity {
                    Quantity::Flow => s.flow_factor * capacity,
                    Quantity::Speed => s.speed_factor * v_max,
                    Quantity::Density => rho_m,
                };
                // the noise's support (six standard deviations of a Gaussian)
                bound * (1.0 + 6.0 * n.level)
            })
            .collect();
        let sensors = layout.sensors();
        let flows = channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.quantity == Quantity::Flow)
            .map(|(k, c)| (k, c.sensor, c.position_m.min(segment.length)));
        let balance = FlowBalance::new(flows, dx);
        Self {
            sensor_of: channels.iter().map(|c| c.sensor).collect(),
            level: noise.iter().map(|n| n.level).collect(),
            max,
            channels: vec![ChannelHealth::new(0.0); channels.len()],
            active: vec![true; channels.len()],
            loo: vec![None; sensors],
            fault: vec![0.0; sensors],
            above_since: vec![None; sensors],
            pending: Vec::new(),
            isolated: Vec::new(),
            block_active: vec![true; channels.len()],
            others: vec![true; channels.len()],
            pred: vec![0.0; channels.len()],
            started: false,
            balance,
        }
    }

    /// Starts the clocks of the dropout tests at `t`.
    pub fn start(&mut self, t: f64) {
        for c in &mut self.channels {
            *c = ChannelHealth::new(t);
        }
    }

    /// One sample's tests: `readings` and `fresh` (delivered) per channel, `share[c]` the
    /// filter's prediction over the mode's equilibrium value. A dropout counts only while some
    /// other sensor delivers (a feed that stalls as a whole is not a sensor's fault).
    pub fn sample(
        &mut self,
        s: &HealthSettings,
        t: f64,
        readings: &[f64],
        fresh: impl Fn(usize) -> bool,
        share: impl Fn(usize) -> f64,
    ) {
        for c in 0..readings.len() {
            if !self.active[c] {
                continue;
            }
            let sensor = self.sensor_of[c];
            let f = fresh(c);
            let others = (0..readings.len()).any(|o| self.sensor_of[o] != sensor && fresh(o));
            let e =
                self.channels[c].sample(s, t, readings[c], f, self.level[c], self.max[c], share(c));
            match e {
                Some(FaultEvidence::Dropout) if !others => {}
                Some(e) if !self.pending.iter().any(|p| p.0 == sensor) => {
                    self.pending.push((sensor, e, None));
                }
                _ => {}
            }
        }
    }

    /// This block's active channels: trusted, delivered at least once (`counts`), and not
    /// suspect at the block's end.
    pub fn set_block(&mut self, counts: &[usize]) {
        for (c, a) in self.block_active.iter_mut().enumerate() {
            *a = self.active[c] && counts[c] > 0 && !self.channels[c].suspect();
        }
    }

    /// The leave-one-out filters of one block: each advanced with the intended demand, scored on
    /// the active channels but its sensor's, its CUSUM `F_s` updated against `H0`'s score `rho0`,
    /// then nudged by those channels. A filter that breaks down restarts from `selected` at the
    /// next block. On the first block (or with a single sensor) nothing runs but the cloning.
    #[allow(clippy::too_many_arguments)]
    pub fn block(
        &mut self,
        s: &HealthSettings,
        selected: &ArzPlant,
        demand: f64,
        substeps: usize,
        obs: &mut ObservationMap,
        z: &[f64],
        inv_var: &[f64],
        huber_k: f64,
        rho0: f64,
        gain: f64,
        rho_cap: f64,
    ) {
        let sensors = self.loo.len();
        if sensors < 2 || !s.fault_hypothesis {
            return;
        }
        let w = 1.0 / substeps as f64;
        for sensor in 0..sensors {
            if self.isolated.iter().any(|i| i.sensor == sensor) {
                continue;
            }
            let Some(plant) = self.loo[sensor].as_mut() else {
                if !self.started {
                    self.loo[sensor] = Some(selected.clone());
                }
                continue;
            };
            self.pred.iter_mut().for_each(|p| *p = 0.0);
            if advance(plant, demand, substeps, obs, w, &mut self.pred).is_err() {
                self.loo[sensor] = Some(selected.clone());
                continue;
            }
            let mut score = 0.0;
            let mut own = 0usize;
            for c in 0..z.len() {
                let mine = self.sensor_of[c] == sensor;
                self.others[c] = self.block_active[c] && !mine;
                if self.others[c] {
                    score += huber((z[c] - self.pred[c]) * inv_var[c].sqrt(), huber_k);
                } else if mine && self.block_active[c] {
                    own += 1;
                }
            }
            if own > 0 {
                let f = self.fault[sensor] + rho0 - score - s.penalty * own as f64;
                if f.is_finite() {
                    self.fault[sensor] = f.max(0.0);
                }
            }
            obs.set_active(&self.others);
            obs.nudge(plant, &self.pred, z, gain, rho_cap);
        }
        obs.set_active(&self.block_active);
        self.started = true;
    }

    /// The flow-balance test of one block ending at `t` ([`FlowBalance::block`]; `ds` the most
    /// likely filter's storage changes, `ds0` the intended law's): a broken pair's named loop
    /// becomes evidence for the isolation rule.
    #[allow(clippy::too_many_arguments)]
    pub fn balance_block(
        &mut self,
        s: &HealthSettings,
        t: f64,
        dt: f64,
        z: &[f64],
        ds: &[f64],
        ds0: &[f64],
        inflow: f64,
    ) {
        if !s.balance {
            return;
        }
        // the blocks a loop delivered in (a loop that reports 30 s counts enters only the
        // blocks it reports in: on its held reports, which lag the filters' storage by up to a
        // period, SUMO's healthy loops broke the balance in every run)
        let broken = self.balance.block(
            s,
            t,
            dt,
            z,
            &self.block_active,
            &self.active,
            ds,
            ds0,
            inflow,
        );
        if let Some(b) = broken
            && !self.pending.iter().any(|p| p.0 == b.sensor)
        {
            self.pending
                .push((b.sensor, FaultEvidence::Balance, Some(b.since)));
        }
    }

    /// Every leave-one-out filter takes the diagram `set` gives it (a mode change, a new `v_f`).
    pub fn each_filter(&mut self, mut set: impl FnMut(&mut ArzPlant)) {
        for p in self.loo.iter_mut().flatten() {
            set(p);
        }
    }

    /// The isolation rule at the end of a block at `t` with attack statistic `r`: the sensors
    /// with test evidence, else the one whose `F_s` passes the fault threshold and `r`. Returns
    /// the leave-one-out filter of the first newly isolated sensor (its state never saw that
    /// sensor), if any.
    pub fn decide(&mut self, s: &HealthSettings, t: f64, r: f64) -> Option<Option<ArzPlant>> {
        let mut found: Vec<(usize, FaultEvidence, Option<f64>)> = std::mem::take(&mut self.pending);
        for k in 0..self.fault.len() {
            let above =
                self.loo[k].is_some() && self.fault[k] > s.fault_threshold && self.fault[k] >= r;
            self.above_since[k] = if above {
                self.above_since[k].or(Some(t))
            } else {
                None
            };
        }
        if found.is_empty()
            && let Some((sensor, _)) = self
                .fault
                .iter()
                .copied()
                .enumerate()
                .filter(|&(k, _)| self.above_since[k].is_some_and(|t0| t - t0 >= s.confirm_s))
                .max_by(|a, b| a.1.total_cmp(&b.1))
        {
            found.push((sensor, FaultEvidence::Hypothesis, self.above_since[sensor]));
        }
        let mut restart = None;
        for (sensor, evidence, since_s) in found {
            if self.isolated.iter().any(|i| i.sensor == sensor) {
                continue;
            }
            self.isolated.push(Isolation {
                sensor,
                t,
                evidence,
                since_s,
            });
            for (c, a) in self.active.iter_mut().enumerate() {
                if self.sensor_of[c] == sensor {
                    *a = false;
                }
            }
            let filter = self.loo[sensor].take();
            self.fault[sensor] = 0.0;
            self.above_since[sensor] = None;
            if restart.is_none() {
                restart = Some(filter);
            }
        }
        restart
    }
}
