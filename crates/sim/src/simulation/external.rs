//! The loop driven and watched from outside: an external controller (a Python controller, a
//! Gymnasium agent) replacing the proportional law, and a sensor read taken ahead of the step.
//!
//! - [`Simulation::set_ramp_rate`]`(u)`: from the next step the meter applies the ramp command
//!   `u` [veh/s] (held until changed) instead of the law of the delivered mode. The scenario's
//!   attack then acts on the channel between the controller and the meter
//!   ([`rampguard_attack::AgentChannel`]: DoS holds the last command received, FDI applies the
//!   target mode's law, replay loops a recording); the mode channel is no longer used. The
//!   detectors are told what the controller intended, the command it sent.
//! - [`Simulation::sense`]: the sensors read the plant at the current time *before* the step, so
//!   that a controller can act on the reading; the step at this time then uses that very
//!   reading (one noise draw per sample, as without it).

use rampguard_attack::AgentChannel;
use rampguard_control::MeterOutput;

use super::{ImpactAccumulator, Recorder, SimError, Simulation};

impl<R: Recorder> Simulation<R> {
    /// The meter's measurement `(y, y_meas)` at the current step: the read [`Simulation::sense`]
    /// took ahead of it, else a fresh read.
    #[inline]
    pub(crate) fn read_sensors(&mut self) -> (f64, f64) {
        match self.sensed.take() {
            Some((k, y, y_meas)) if k == self.k => (y, y_meas),
            _ => {
                let t = self.clock.time(self.k);
                self.sensors.read(&self.plant, t)
            }
        }
    }

    /// The command delivered at `t` for the supervisor's `sigma` and what the meter makes of it:
    /// `(sigma~, meter output)`; with an external controller `(sigma, its channel's output)`.
    #[inline]
    pub(crate) fn command(
        &mut self,
        t: f64,
        sigma: u32,
        y_meas: f64,
        q_s: f64,
    ) -> (u32, MeterOutput) {
        match self.agent.as_mut() {
            None => {
                let sigma_applied = self.channel.transmit(t, sigma);
                let out = self.meter.command(sigma, sigma_applied, y_meas, q_s);
                (sigma_applied, out)
            }
            Some(agent) => (sigma, agent.transmit(t, &self.meter, y_meas, q_s)),
        }
    }

    /// Reads every sensor at the current time (once: the step at this time uses this reading)
    /// and returns the measured readings in channel order ([`Simulation::sensor_columns`]).
    pub fn sense(&mut self) -> &[f64] {
        if !matches!(self.sensed, Some((k, ..)) if k == self.k) {
            let t = self.clock.time(self.k);
            let (y, y_meas) = self.sensors.read(&self.plant, t);
            self.sensed = Some((self.k, y, y_meas));
        }
        self.sensors.measured()
    }

    /// From the next step on, the meter applies the ramp command `u` [veh/s] (signed:
    /// `q_in = q_s + u`, clipped at 0; clamped to `control.u_min`/`u_max`), held until the next
    /// call, in place of the proportional law. The first call moves the scenario's attack onto
    /// the controller's channel. A non-finite `u` is refused (error naming `u`).
    pub fn set_ramp_rate(&mut self, u: f64) -> Result<(), SimError> {
        match self.agent.as_mut() {
            Some(agent) => agent.set_command(u)?,
            None => {
                let attack = *self.channel.settings();
                self.agent = Some(AgentChannel::new(attack, &self.meter, u)?);
            }
        }
        Ok(())
    }

    /// The external controller's command [veh/s] (after the meter's clamp), `None` while the
    /// proportional law drives the meter.
    pub fn ramp_rate(&self) -> Option<f64> {
        self.agent.as_ref().map(AgentChannel::command)
    }

    /// The meter's bounds on the ramp command `(u_min, u_max)` [veh/s] (`control.u_min`,
    /// `control.u_max`).
    pub fn ramp_bounds(&self) -> (Option<f64>, Option<f64>) {
        let law = self.meter.laws().first();
        (law.and_then(|l| l.u_min), law.and_then(|l| l.u_max))
    }

    /// The first time the meter applied a command other than the one sent (the mode channel's,
    /// else the external controller's channel's); `None` while none did.
    pub fn effective_time(&self) -> Option<f64> {
        self.channel
            .effective_time()
            .or_else(|| self.agent.as_ref().and_then(AgentChannel::effective_time))
    }

    /// The running traffic accounts (vehicle-seconds on the road and in the queue so far).
    pub fn impact(&self) -> &ImpactAccumulator {
        &self.impact
    }

    /// The physical meter's ramp queue \[veh\] (0 with the paper's meter).
    pub fn ramp_queue(&self) -> f64 {
        self.ramp.as_ref().map_or(0.0, |r| r.queue)
    }

    /// Every alarm (rising edge of the decision) so far \[s\]; empty without detection.
    pub fn alarms(&self) -> &[f64] {
        self.detection.as_ref().map_or(&[], |d| d.alarms.as_slice())
    }

    /// The sensor channels' column names (`flow_1000m`, ...), in channel order.
    pub fn sensor_columns(&self) -> Vec<String> {
        self.sensors.columns()
    }

    /// The residual generator's component names (`zeta_1`, ...); empty without detection.
    pub fn component_labels(&self) -> Vec<String> {
        self.detection
            .as_ref()
            .map(|d| d.generator.labels())
            .unwrap_or_default()
    }

    /// The (validated) scenario the loop runs.
    pub fn scenario(&self) -> &crate::Scenario {
        &self.scenario
    }

    /// The loop's clock.
    pub fn clock(&self) -> &crate::Clock {
        &self.clock
    }

    /// The index `k` of the next step (its time is `k dt`).
    pub fn step_index(&self) -> usize {
        self.k
    }
}
