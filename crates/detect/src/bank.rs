//! The bank of observers, one per admissible mode, and the residual `r(t) = min_j |zeta_j(t)|`
//! (eq. residual) with the index of the minimizing detector.

use rampguard_model::ModeConstants;

use crate::generator::{MonitorSample, ResidualGenerator, Residuals};
use crate::{DetectError, Hypothesis, ModeObserver, ObserverInput, ObserverSettings};

/// One sample of the bank.
#[derive(Debug, Clone, PartialEq)]
pub struct BankSample {
    /// `zeta_j(t)` for every observer, in mode order.
    pub zeta: Vec<f64>,
    /// `r(t) = min_j |zeta_j(t)|`.
    pub r: f64,
    /// The 1-based mode of the minimizing observer.
    pub best: u32,
}

/// The bank of mode observers.
#[derive(Debug, Clone)]
pub struct DetectorBank {
    observers: Vec<ModeObserver>,
    last: BankSample,
    /// the channel of the outlet flow `y_meas` in a [`MonitorSample`]'s readings
    y_channel: usize,
    /// the last sample as [`Residuals`] (the [`ResidualGenerator`] view)
    residuals: Residuals,
}

impl DetectorBank {
    /// One observer per `(mode id, constants)`; constants at the nominal `v_f` (the detector does
    /// not know the plant's drawn offsets). `dt` is the sample period: an observer whose Courant
    /// number it exceeds takes internal steps ([`ModeObserver::sampled`]).
    pub fn new(
        modes: &[(u32, ModeConstants)],
        settings: ObserverSettings,
        dt: f64,
    ) -> Result<Self, DetectError> {
        if modes.is_empty() {
            return Err(DetectError::Setting {
                field: "modes",
                value: 0.0,
                rule: "the bank needs at least one admissible mode",
            });
        }
        let observers = modes
            .iter()
            .map(|(id, c)| ModeObserver::sampled(*id, *c, &settings, dt))
            .collect::<Result<Vec<_>, _>>()?;
        let m = observers.len();
        Ok(Self {
            observers,
            last: BankSample {
                zeta: vec![0.0; m],
                r: 0.0,
                best: modes[0].0,
            },
            y_channel: 0,
            residuals: Residuals {
                components: vec![0.0; m],
                r: 0.0,
                best: 0,
            },
        })
    }

    /// The same bank reading the outlet flow `y_meas` from channel `channel` of a
    /// [`MonitorSample`] (default 0).
    pub fn reading_outlet(mut self, channel: usize) -> Self {
        self.y_channel = channel;
        self
    }

    /// The observers.
    pub fn observers(&self) -> &[ModeObserver] {
        &self.observers
    }

    /// Computes `zeta_j(t)`, `r(t)` for the current estimates and `input`, then advances every
    /// observer one step; returns the sample at `t`.
    pub fn step(&mut self, input: &ObserverInput) -> Result<&BankSample, DetectError> {
        let mut r = f64::INFINITY;
        let mut best = self.observers[0].mode();
        for (j, o) in self.observers.iter_mut().enumerate() {
            let z = o.step(input)?;
            self.last.zeta[j] = z;
            if z.abs() < r {
                r = z.abs();
                best = o.mode();
            }
        }
        self.last.r = r;
        self.last.best = best;
        Ok(&self.last)
    }

    /// The last sample.
    pub fn last(&self) -> &BankSample {
        &self.last
    }
}

/// The paper's bank as a residual generator: components `zeta_j`, `r = min_j |zeta_j|`, `best` the
/// minimizing observer. It reads the outlet flow, `q_s` and the intended command `U_sigma`.
impl ResidualGenerator for DetectorBank {
    fn labels(&self) -> Vec<String> {
        self.observers
            .iter()
            .map(|o| format!("zeta_{}", o.mode()))
            .collect()
    }

    fn hypothesis(&self, best: usize) -> Hypothesis {
        // `best` indexes the observers (the bank has at least one)
        Hypothesis::Mode(self.observers.get(best).map_or(1, |o| o.mode()))
    }

    fn step(&mut self, sample: &MonitorSample<'_>) -> Result<&Residuals, DetectError> {
        let y_meas = sample
            .readings
            .get(self.y_channel)
            .copied()
            .ok_or(DetectError::Setting {
                field: "readings",
                value: sample.readings.len() as f64,
                rule: "has no outlet flow channel for the backstepping bank",
            })?;
        let s = DetectorBank::step(
            self,
            &ObserverInput {
                y_meas,
                q_s: sample.q_s,
                u_nominal: sample.u_intended,
            },
        )?;
        let (r, best_mode) = (s.r, s.best);
        let best = self
            .observers
            .iter()
            .position(|o| o.mode() == best_mode)
            .unwrap_or(0);
        self.residuals.components.clone_from(&self.last.zeta);
        self.residuals.r = r;
        self.residuals.best = best;
        Ok(&self.residuals)
    }

    fn last(&self) -> &Residuals {
        &self.residuals
    }

    fn clone_box(&self) -> Box<dyn ResidualGenerator> {
        Box::new(self.clone())
    }
}
