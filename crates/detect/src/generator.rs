//! The seam between the loop and the detectors: what a monitor knows at one sample
//! ([`MonitorSample`]) and the residual generators that turn it into residuals
//! ([`ResidualGenerator`]).
//!
//! A monitor at the supervisor knows, at each sample `t_n`:
//! - the supervisor's intended mode `sigma` and the command it expects the meter to apply,
//!   `U_sigma` (the intended law of the measured outlet flow);
//! - the mainline demand `q_s` (measured exactly, as in the paper);
//! - every sensor's measured reading, in the [`rampguard_model::SensorLayout`]'s channel order.
//!
//! It never knows the command the meter actually applied, the true traffic mode, the drawn
//! uncertainties or the plant state. A generator reports one residual per hypothesis (or per
//! mode) and the scalar `r` that the decision rules threshold.

use crate::{DetectError, Hypothesis};

/// What the monitor knows at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorSample<'a> {
    /// Time `t_n` \[s\].
    pub t: f64,
    /// The supervisor's intended mode `sigma` (1-based).
    pub sigma: u32,
    /// The command the supervisor expects the meter to apply, `U_sigma` [veh/s].
    pub u_intended: f64,
    /// Mainline demand `q_s` [veh/s].
    pub q_s: f64,
    /// The sensors' measured readings, in channel order (a channel that delivered nothing at
    /// this sample holds its last reading).
    pub readings: &'a [f64],
    /// Which channels delivered a reading at this sample (`None`: all of them). A channel that
    /// did not (a dropout, a `null` in the feed) is not assimilated.
    pub fresh: Option<&'a [bool]>,
    /// With the physical meter: the most the ramp can release over the step [veh/s] (its queue
    /// over the step plus its arrivals, from the operator's ramp loops); `None`: the paper's
    /// meter, or not measured (the release is then taken as unlimited by the queue).
    pub ramp_cap: Option<f64>,
}

impl MonitorSample<'_> {
    /// True when channel `c` delivered a reading at this sample.
    #[inline]
    pub fn is_fresh(&self, c: usize) -> bool {
        self.fresh.is_none_or(|f| f.get(c).copied().unwrap_or(true))
    }
}

/// One sample of a generator's output.
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals {
    /// One value per component (mode observer or hypothesis), in [`ResidualGenerator::labels`]
    /// order.
    pub components: Vec<f64>,
    /// The scalar statistic the decision rule thresholds.
    pub r: f64,
    /// Index (into the labels) of the component that decided `r`: the minimizing observer, or
    /// the most likely alternative hypothesis.
    pub best: usize,
}

/// A residual generator: fed one [`MonitorSample`] per loop step, in time order.
pub trait ResidualGenerator: std::fmt::Debug + Send {
    /// Names of the components (timeseries column names, e.g. `zeta_1`).
    fn labels(&self) -> Vec<String>;

    /// The hypothesis of component `best` of a sample: the law it says the meter applies.
    fn hypothesis(&self, best: usize) -> Hypothesis;

    /// Takes the sample at `t_n` (the generator advances from `t_{n-1}` first) and returns the
    /// residuals at `t_n`.
    fn step(&mut self, sample: &MonitorSample<'_>) -> Result<&Residuals, DetectError>;

    /// The last residuals returned.
    fn last(&self) -> &Residuals;

    /// The sensors the generator no longer trusts, in the order it isolated them
    /// ([`crate::health`]); a generator without health tests isolates none.
    fn isolations(&self) -> &[crate::Isolation] {
        &[]
    }

    /// A boxed copy (generators are cloned when a run is forked).
    fn clone_box(&self) -> Box<dyn ResidualGenerator>;
}

impl Clone for Box<dyn ResidualGenerator> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}
