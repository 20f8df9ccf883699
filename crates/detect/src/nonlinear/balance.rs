//! The flow-balance test: conservation of vehicles between two flow loops, the one sensor-health
//! test that needs neither the model's parameters nor the law the meter applies.
//!
//! Between two flow channels at `x_a < x_b` vehicles are conserved,
//! ```text
//!   int_{t0}^{t} (q(x_a) - q(x_b)) dt = S_ab(t) - S_ab(t0),   S_ab = int_{x_a}^{x_b} rho dx,
//! ```
//! whatever the meter releases (an attack changes the inflow, not conservation) and whatever the
//! road's diagram, relaxation time or inlet. A loop whose counts are off by a relative bias
//! `beta` breaks it by `beta q` vehicles per second, without bound, while the storage `S_ab`
//! stays within `[0, rho_m (x_b - x_a)]`. Per block `b` of duration `D_b` with block-mean flow
//! readings `z_a`, `z_b`, the balance increment is
//! ```text
//!   d_b = (z_a - z_b) D_b - dS^_ab(b)      [veh],
//! ```
//! `dS^_ab(b)` the change of the vehicles stored between the loops over the block in the filter
//! of the most likely hypothesis: the attack fork with the largest log-likelihood ratio if that
//! is positive, else the selected `H0` variant (before its advance and after its correction,
//! so a change of the filter chosen between blocks adds nothing). Under an attack the `H0`
//! filter, driven by the intended inflow, misses the storage the attack moves (measured: 20-27
//! vehicles over 300 s of FDI on the 1 km road); the attack's own filter does not.
//!
//! The test is a two-sided CUSUM with a relative allowance `kappa` (`balance_allowance`) per
//! vehicle counted,
//! ```text
//!   B+_b = max(0, B+_{b-1} + d_b - kappa qbar D_b),
//!   B-_b = max(0, B-_{b-1} - d_b - kappa qbar D_b),      qbar = (z_a + z_b)/2,
//! ```
//! breaks the pair when `max(B+, B-) > h` (`balance_threshold`, vehicles). The allowance absorbs
//! a loop's calibration tolerance; `h` absorbs the storage estimate's error, which does not grow
//! with time. A 10 % bias at 0.9 veh/s with `kappa = 0.04` would break a pair after
//! `h / 0.054` s with the whole imbalance; the filters' corrections absorb part of it (measured
//! with `h = 15`: 300-445 s instead of 280 s, 12 runs).
//!
//! **Which loop.** A broken pair says that one of its two loops is wrong. The inlet balance of
//! each flow channel `s` against the intended law's inflow `d_0` (the mainline plus the release
//! the operator's meter settings give), with the storage of the intended law's filter `S^0`,
//! ```text
//!   E_s(t) = int (d_0 - q(x_s)) dt - (S^0_{0 s}(t) - S^0_{0 s}(t0)),
//! ```
//! stays bounded for a healthy loop when the meter applies the intended law. Over the CUSUM's
//! run (since it last left 0, the change time's estimate `t^`) the loop whose
//! `|E_s(t) - E_s(t^)|` is larger is named. (With the most likely filter's storage instead, a
//! fork whose law explains the biased counts absorbs them and the healthy loop was named in
//! 28-40 % of the runs.) Under an attack both loops' inlet balances move by the attack's change
//! of inflow, so the naming is then the larger of two shifted values: with two flow loops an
//! attack *and* a bias cannot always be told apart loop by loop (docs/VALIDATION.md). With a
//! third flow loop, a loop inside the chain breaks both of its pairs.
//!
//! `t^` is also the fault's estimated start ([`crate::Isolation::since_s`]): the alarms raised
//! from then to the isolation are explained by the fault ([`crate::Diagnosis::of_alarms`]). It
//! is late rather than early (measured: 26-159 s after a 10 % bias began, 12 runs), so an alarm
//! the fault raised early stays unexplained, and an alarm raised before the fault is never
//! explained by it.
//!
//! The test counts from `balance_start_s` (200 s) after the first sample: while the filters
//! converge from their initial state their storage moves without a vehicle counted (on SUMO's
//! road, where the filters start far from the traffic, 34 of 40 runs isolated a healthy loop in
//! their first 300 s when the test counted from the start).
//!
//! Pairs are consecutive trusted flow channels in position order; a block in which either
//! channel of a pair delivered no reading, or is not assimilated (suspect), adds nothing to it.
//! So a loop that reports 30 s counts enters only the blocks it reports in, and the test is in
//! effect off for such loops (one block of 0.5 s in 60). Balancing every block on the held last
//! report was tried: its lag behind the filters' storage isolated a healthy loop in all 40 SUMO
//! runs with two loops (docs/VALIDATION.md). After an isolation the pairs are formed again from
//! the remaining channels and start from 0.

use crate::HealthSettings;

/// One pair of consecutive flow channels and its two-sided CUSUM.
#[derive(Debug, Clone)]
struct Pair {
    /// indices into [`FlowBalance::flows`], `a` upstream of `b`
    a: usize,
    b: usize,
    /// `B+` and `B-` \[veh\]
    stat: [f64; 2],
    /// per side: when it last left 0 \[s\] and both loops' inlet balance then
    since: [f64; 2],
    inlet_at: [[f64; 2]; 2],
}

/// A flow channel the test balances.
#[derive(Debug, Clone, Copy)]
struct Flow {
    channel: usize,
    sensor: usize,
    /// position in estimator cells (`x / dx`)
    cells: f64,
}

/// A pair found broken: the loop named, and the change time's estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Broken {
    pub sensor: usize,
    pub since: f64,
}

/// The flow-balance state of the bank's sensor health.
#[derive(Debug, Clone)]
pub(crate) struct FlowBalance {
    flows: Vec<Flow>,
    dx: f64,
    pairs: Vec<Pair>,
    /// which of `flows` the pairs were formed from
    formed_from: Vec<bool>,
    /// per flow: the inlet balance `E_s`
    inlet: Vec<f64>,
    /// the first block's end \[s\]
    first: Option<f64>,
}

impl FlowBalance {
    /// The test over the flow channels `(channel, sensor, position_m)` on an estimator grid of
    /// cell width `dx`.
    pub fn new(flows: impl IntoIterator<Item = (usize, usize, f64)>, dx: f64) -> Self {
        let mut flows: Vec<Flow> = flows
            .into_iter()
            .map(|(channel, sensor, x)| Flow {
                channel,
                sensor,
                cells: x / dx,
            })
            .collect();
        flows.sort_by(|p, q| p.cells.total_cmp(&q.cells));
        let n = flows.len();
        Self {
            flows,
            dx,
            pairs: Vec::new(),
            formed_from: Vec::new(),
            inlet: vec![0.0; n],
            first: None,
        }
    }

    /// The largest CUSUM value of the pairs \[veh\] (0 without a pair).
    pub fn max_stat(&self) -> f64 {
        self.pairs.iter().flat_map(|p| p.stat).fold(0.0, f64::max)
    }

    /// The number of flow channels balanced.
    pub fn flows(&self) -> usize {
        self.flows.len()
    }

    /// `out[k] = int_0^{x_k} rho dx` for each balanced flow channel `k` (in position order) of
    /// the cell densities `rho`.
    pub fn storage(&self, rho: &[f64], out: &mut [f64]) {
        for (o, f) in out.iter_mut().zip(&self.flows) {
            *o = Self::storage_to(rho, self.dx, f.cells);
        }
    }

    /// `int_0^{x} rho dx` of the cell densities `rho` (cells of width `dx`), `x = cells dx`.
    fn storage_to(rho: &[f64], dx: f64, cells: f64) -> f64 {
        let whole = (cells.floor() as usize).min(rho.len());
        let mut s: f64 = rho[..whole].iter().sum();
        if whole < rho.len() {
            s += rho[whole] * (cells - whole as f64).clamp(0.0, 1.0);
        }
        s * dx
    }

    /// One block ending at `t` of duration `dt`: block-mean readings `z`, `active[c]` (assimilated
    /// in this block), `trusted[c]` (not isolated), `ds[k]` the block's change of the storage of
    /// `[0, x_k]` in the most likely filter ([`FlowBalance::storage`]), `ds0[k]` the same in the
    /// intended law's filter, and the intended law's block-mean inflow `inflow`. Returns the
    /// first pair found broken.
    #[allow(clippy::too_many_arguments)]
    pub fn block(
        &mut self,
        s: &HealthSettings,
        t: f64,
        dt: f64,
        z: &[f64],
        active: &[bool],
        trusted: &[bool],
        ds: &[f64],
        ds0: &[f64],
        inflow: f64,
    ) -> Option<Broken> {
        let first = *self.first.get_or_insert(t);
        if t - first < s.balance_start_s {
            return None;
        }
        // the pairs are formed again only when the trusted flows change (an isolation): no
        // allocation in steady operation
        let changed = self.formed_from.len() != self.flows.len()
            || self
                .flows
                .iter()
                .zip(&self.formed_from)
                .any(|(f, &was)| trusted[f.channel] != was);
        if changed {
            self.formed_from.clear();
            self.formed_from
                .extend(self.flows.iter().map(|f| trusted[f.channel]));
            self.pairs.clear();
            let mut last: Option<usize> = None;
            for k in (0..self.flows.len()).filter(|&k| self.formed_from[k]) {
                if let Some(a) = last {
                    self.pairs.push(Pair {
                        a,
                        b: k,
                        stat: [0.0; 2],
                        since: [t; 2],
                        inlet_at: [[self.inlet[a], self.inlet[k]]; 2],
                    });
                }
                last = Some(k);
            }
        }
        for (k, f) in self.flows.iter().enumerate() {
            if active[f.channel] {
                self.inlet[k] += (inflow - z[f.channel]) * dt - ds0[k];
            }
        }
        let mut broken = None;
        for p in &mut self.pairs {
            let (fa, fb) = (self.flows[p.a], self.flows[p.b]);
            if !(active[fa.channel] && active[fb.channel]) {
                continue;
            }
            let (za, zb) = (z[fa.channel], z[fb.channel]);
            let d = (za - zb) * dt - (ds[p.b] - ds[p.a]);
            if !d.is_finite() {
                continue;
            }
            let allowance = s.balance_allowance * 0.5 * (za + zb).abs() * dt;
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                let next = (p.stat[side] + sign * d - allowance).max(0.0);
                if next == 0.0 {
                    p.since[side] = t;
                    p.inlet_at[side] = [self.inlet[p.a], self.inlet[p.b]];
                }
                p.stat[side] = next;
                if next > s.balance_threshold && broken.is_none() {
                    let ea = (self.inlet[p.a] - p.inlet_at[side][0]).abs();
                    let eb = (self.inlet[p.b] - p.inlet_at[side][1]).abs();
                    let named = if ea >= eb { fa } else { fb };
                    broken = Some(Broken {
                        sensor: named.sensor,
                        since: p.since[side],
                    });
                }
            }
        }
        broken
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-computed storage of cells of 10 m: 0.1 veh/m over 2.5 cells is 2.5 veh.
    #[test]
    fn storage_integrates_whole_and_partial_cells() {
        let rho = [0.1, 0.1, 0.1, 0.2];
        assert!((FlowBalance::storage_to(&rho, 10.0, 2.5) - 2.5).abs() < 1e-12);
        assert!((FlowBalance::storage_to(&rho, 10.0, 4.0) - 5.0).abs() < 1e-12);
        assert!((FlowBalance::storage_to(&rho, 10.0, 3.5) - 4.0).abs() < 1e-12);
    }

    /// A steady road (storage constant, equal flows) never breaks; a 10 % bias on the upstream
    /// loop breaks the pair after `h / ((0.1 - kappa) q)` s, naming the biased loop, whose inlet
    /// balance moved while the other's did not.
    #[test]
    fn a_bias_breaks_the_balance_after_the_predicted_time_and_is_named() {
        let s = HealthSettings::default();
        let (q, dt) = (0.9, 0.5);
        let ds = [0.0; 2];
        // loop 0 at 100 m (channel 0), the outlet loop 1 at 500 m (channel 1), dx 10 m
        let mut b = FlowBalance::new([(1, 1, 500.0), (0, 0, 100.0)], 10.0);
        let on = [true, true];
        let mut t = 0.0;
        // before `balance_start_s` nothing counts, not even a gross imbalance
        while t + dt < s.balance_start_s {
            t += dt;
            assert_eq!(
                b.block(&s, t, dt, &[2.0 * q, q], &on, &on, &ds, &ds, q),
                None
            );
        }
        assert!(b.max_stat() < 1e-12);
        for _ in 0..2000 {
            t += dt;
            assert_eq!(b.block(&s, t, dt, &[q, q], &on, &on, &ds, &ds, q), None);
        }
        assert!(b.max_stat() < 1e-12, "{}", b.max_stat());
        let start = t;
        let mut found = None;
        while found.is_none() && t < start + 1000.0 {
            t += dt;
            found = b.block(&s, t, dt, &[1.1 * q, q], &on, &on, &ds, &ds, q);
        }
        let f = found.expect("the bias breaks the balance");
        assert_eq!(f.sensor, 0);
        // d = 0.09 dt per block, allowance kappa (1.05 q) dt
        let rate = 0.1 * q - s.balance_allowance * 1.05 * q;
        let expected = s.balance_threshold / rate;
        assert!(
            (t - start - expected).abs() <= dt + 1e-9,
            "broken after {} s, expected {expected}",
            t - start
        );
        assert!((f.since - start).abs() <= dt + 1e-9, "since {}", f.since);
        // the same bias on the outlet loop names the outlet loop
        let mut b = FlowBalance::new([(0, 0, 100.0), (1, 1, 500.0)], 10.0);
        let mut found = None;
        let mut t = 0.0;
        while found.is_none() && t < 1000.0 {
            t += dt;
            found = b.block(&s, t, dt, &[q, 1.1 * q], &on, &on, &ds, &ds, q);
        }
        assert_eq!(found.map(|f| f.sensor), Some(1));
    }

    /// Vehicles stored between the loops are not a fault: an upstream loop that counts 20 % more
    /// while the storage between the loops grows by exactly that keeps the CUSUM at 0; the
    /// storage is the densities' integral.
    #[test]
    fn storage_change_is_not_a_fault() {
        let s = HealthSettings {
            balance_start_s: 0.0,
            ..HealthSettings::default()
        };
        let (q, dt) = (0.9, 0.5);
        let mut b = FlowBalance::new([(0, 0, 100.0), (1, 1, 500.0)], 10.0);
        let on = [true, true];
        let mut rho = vec![0.05; 50];
        let (mut before, mut after) = ([0.0; 2], [0.0; 2]);
        let mut t = 0.0;
        for _ in 0..400 {
            t += dt;
            b.storage(&rho, &mut before);
            // 0.2 q dt vehicles more in cells 10..50 (400 m)
            for r in &mut rho[10..] {
                *r += 0.2 * q * dt / 400.0;
            }
            b.storage(&rho, &mut after);
            let ds = [after[0] - before[0], after[1] - before[1]];
            assert_eq!(
                b.block(&s, t, dt, &[1.2 * q, q], &on, &on, &ds, &ds, 1.2 * q),
                None
            );
        }
        assert!(b.max_stat() < 1e-9, "{}", b.max_stat());
    }
}
