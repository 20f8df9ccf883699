//! The physical meter's ramp (`control.meter = "physical"`): the on-ramp queue `R` fed by the
//! arrivals `a(t)`, and the split of the demand into the mainline's and the ramp's.
//!
//! Each loop step: `r = clip(r*_sigma + U, r_min, r_max)`, at most `R/dt + a`
//! ([`rampguard_control::ramp_release`]); the plant is given `q_s + r` (the mainline is never
//! metered; what the road refuses waits in the plant's upstream queue); then
//! `R += (a - r) dt`. The account `arrived - released = R_end - R_start` holds to round-off.
//!
//! The arrivals are `[demand]`'s ramp profile; without `[demand]` the paper's demand `q_s` is
//! split: the mainline carries `(1 - ramp_share) q_s`, the ramp receives `ramp_share q_s`.

use std::sync::Arc;

use rampguard_control::{ControlSettings, ramp_release};

use crate::demand::Profile;

/// The ramp queue and its account.
#[derive(Debug, Clone)]
pub struct RampQueue {
    /// `[demand]`'s ramp profile, `None`: a share of `q_s` ([`RampQueue::split`]).
    arrivals: Option<Arc<Profile>>,
    /// with `[demand]`: the mainline's `q_s` is all mainline
    profiled: bool,
    share: f64,
    r_min: f64,
    r_max: f64,
    /// `r*` per mode [veh/s]
    r_star: Vec<f64>,
    /// vehicles queued now
    pub queue: f64,
    /// vehicles arrived so far
    pub arrived: f64,
    /// vehicles released so far
    pub released: f64,
    /// `sum R dt` [veh s]
    pub queue_veh_s: f64,
    /// the largest queue \[veh\]
    pub max_queue: f64,
    /// time the release sat at `r_min` \[s\]
    pub at_r_min_s: f64,
    /// time the release sat at `r_max` \[s\]
    pub at_r_max_s: f64,
}

impl RampQueue {
    /// The ramp of `control` for the modes' set points `q_stars` (the operator's), with the
    /// ramp profile of `[demand]` when `profiled` (`None` there: no ramp arrivals).
    pub fn new(
        control: &ControlSettings,
        q_stars: &[f64],
        profiled: bool,
        arrivals: Option<Profile>,
    ) -> Self {
        Self {
            arrivals: arrivals.map(Arc::new),
            profiled,
            share: control.ramp_share,
            r_min: control.ramp_min,
            r_max: control.ramp_max,
            r_star: q_stars.iter().map(|q| control.ramp_share * q).collect(),
            queue: 0.0,
            arrived: 0.0,
            released: 0.0,
            queue_veh_s: 0.0,
            max_queue: 0.0,
            at_r_min_s: 0.0,
            at_r_max_s: 0.0,
        }
    }

    /// `(mainline demand, ramp arrivals)` [veh/s] at `t` from the demand `q_s`.
    pub fn split(&self, t: f64, q_s: f64) -> (f64, f64) {
        match (&self.arrivals, self.profiled) {
            (Some(p), _) => (q_s, p.at(t)),
            (None, true) => (q_s, 0.0),
            (None, false) => ((1.0 - self.share) * q_s, self.share * q_s),
        }
    }

    /// The most the ramp can release over the next `dt` with arrivals `a`: `R/dt + a` [veh/s].
    pub fn cap(&self, a: f64, dt: f64) -> f64 {
        self.queue / dt + a
    }

    /// `r*` of mode index `i` [veh/s].
    pub fn r_star(&self, i: usize) -> f64 {
        self.r_star[i]
    }

    /// The release over the next `dt` for the applied mode index `i`, command `u` and arrivals
    /// `a` [veh/s].
    pub fn release(&self, i: usize, u: f64, a: f64, dt: f64) -> f64 {
        ramp_release(self.r_star[i], u, self.r_min, self.r_max, self.queue, a, dt)
    }

    /// Books one step: the queue held over `dt`, the time at `r_min` / `r_max`, then `R += (a - r) dt` (clamped at 0 against
    /// round-off; `r <= R/dt + a` keeps it non-negative).
    #[allow(clippy::float_cmp)] // the clamp returns its bounds exactly
    pub fn advance(&mut self, a: f64, r: f64, dt: f64) {
        self.queue_veh_s += self.queue * dt;
        if r == self.r_min {
            self.at_r_min_s += dt;
        }
        if r == self.r_max {
            self.at_r_max_s += dt;
        }
        self.arrived += a * dt;
        self.released += r * dt;
        self.queue = (self.queue + (a - r) * dt).max(0.0);
        self.max_queue = self.max_queue.max(self.queue);
    }
}
