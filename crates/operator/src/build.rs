//! [`Operator`]: the one place that builds the operator's side from a [`Knowledge`]: the
//! model's mode constants, the sensor layout, the meter, the supervisor, the residual generator
//! of `detector.kind` and the decision rule.

use rampguard_control::{MeterKind, RampMeter, Supervisor};
use rampguard_detect::nonlinear::{ChannelNoise, ModeModel, RampLaw, ReleaseLaw};
use rampguard_detect::{
    Decision, DetectError, DetectorBank, DetectorKind, NonlinearBank, ObserverSettings,
    ResidualGenerator,
};
use rampguard_model::field::num;
use rampguard_model::{FeedbackSign, FieldError, ModeConstants, ModelError, Order, SensorLayout};

use crate::{Knowledge, OperatorError};

/// The operator's side of one road: its [`Knowledge`] with what every builder derives from it
/// once (the modes' constants at their nominal `v_f`, the sensor layout).
#[derive(Debug, Clone)]
pub struct Operator {
    knowledge: Knowledge,
    consts: Vec<ModeConstants>,
    layout: SensorLayout,
}

impl Operator {
    /// The operator's side of `knowledge`: the modes' constants at their nominal `v_f` (an
    /// invalid mode is an error naming `modes[i]`) and the sensor layout.
    pub fn new(knowledge: Knowledge) -> Result<Self, OperatorError> {
        let consts = knowledge
            .modes
            .iter()
            .map(|m| m.constants(&knowledge.segment, 0.0))
            .collect::<Result<_, _>>()
            .map_err(|ModelError::Invalid(e)| OperatorError::Invalid(vec![e]))?;
        let layout = knowledge.layout();
        Ok(Self {
            knowledge,
            consts,
            layout,
        })
    }

    /// What the operator knows.
    pub fn knowledge(&self) -> &Knowledge {
        &self.knowledge
    }

    /// The modes' constants at their nominal `v_f`, in mode order (the set points `q*`, `v*`).
    pub fn constants(&self) -> &[ModeConstants] {
        &self.consts
    }

    /// The sensors resolved into channels.
    pub fn layout(&self) -> &SensorLayout {
        &self.layout
    }

    /// The timeseries column of each channel (`flow_100m`, ...), in channel order.
    pub fn columns(&self) -> Vec<String> {
        self.layout.channels().iter().map(|c| c.column()).collect()
    }

    /// The meter: mode `j`'s law `U = -k_j (y - q*_j)` (or the paper's sign), with the bounds.
    pub fn meter(&self) -> Result<RampMeter, OperatorError> {
        let q_stars: Vec<f64> = self.consts.iter().map(|c| c.q_star).collect();
        RampMeter::new(self.knowledge.control.laws(&q_stars))
            .map_err(|e| OperatorError::Invalid(e.into()))
    }

    /// The supervisor, starting in mode `initial` (the mode the operator identified at the
    /// start).
    pub fn supervisor(&self, initial: u32) -> Result<Supervisor, OperatorError> {
        Supervisor::new(self.knowledge.supervisor, initial)
            .map_err(|e| OperatorError::Invalid(e.into()))
    }

    /// The decision rule of `[decision]`, updated every loop period.
    pub fn decision(&self) -> Result<Decision, OperatorError> {
        let k = &self.knowledge;
        Decision::new(k.decision, k.loop_dt, k.decision_dt)
            .map_err(|e| OperatorError::field("decision", "", e.to_string()))
    }

    /// The residual generator of `[detector]`, reading the layout's channels, sampled every
    /// loop period.
    pub fn generator(&self) -> Result<Box<dyn ResidualGenerator>, OperatorError> {
        match self.knowledge.detector.kind {
            DetectorKind::Backstepping => self.backstepping(),
            DetectorKind::Nonlinear => self.nonlinear(),
        }
    }

    /// The paper's bank: one observer per admissible mode at the nominal `v_f` (the operator
    /// does not know a run's drawn offsets), reading the outlet flow.
    fn backstepping(&self) -> Result<Box<dyn ResidualGenerator>, OperatorError> {
        let k = &self.knowledge;
        // the observers' V travels upstream at v* h: a free-flow mode (h <= 0) has none
        let free: Vec<FieldError> = self
            .consts
            .iter()
            .enumerate()
            .filter(|(_, c)| !(c.h > 0.0))
            .map(|(i, c)| {
                FieldError::new(
                    format!("modes[{i}].rho_star"),
                    num(c.rho_star),
                    format!(
                        "gives h = (gamma p* - v*)/v* = {:.3} <= 0 (free flow): the observers \
                         of detector.kind = \"backstepping\" need congested modes (simulate \
                         runs it without detectors)",
                        c.h
                    ),
                )
            })
            .collect();
        if !free.is_empty() {
            return Err(OperatorError::Invalid(free));
        }
        let modes: Vec<(u32, ModeConstants)> = self
            .consts
            .iter()
            .enumerate()
            .map(|(i, c)| (i as u32 + 1, *c))
            .collect();
        let settings = ObserverSettings {
            gains: k.detector.gains,
            lambda: k.detector.lambda,
            dx: k.detector_dx(),
            order: if k.detector_order() == 1 {
                Order::First
            } else {
                Order::Second
            },
        };
        let outlet = self.layout.outlet_flow().ok_or_else(|| {
            OperatorError::field(
                "sensors",
                "(no outlet flow)",
                "detector.kind = \"backstepping\" reads the outlet flow y",
            )
        })?;
        let bank = DetectorBank::new(&modes, settings, k.loop_dt)
            .map_err(|e| OperatorError::field("detector.dx", "", e.to_string()))?;
        Ok(Box::new(bank.reading_outlet(outlet)))
    }

    /// The nonlinear bank: the nominal modes, every mode's law, the sensors with their stated
    /// noise, the supervisor's delay and the inlet the model assumes.
    fn nonlinear(&self) -> Result<Box<dyn ResidualGenerator>, OperatorError> {
        let k = &self.knowledge;
        let ctl = &k.control;
        let sign = match ctl.sign {
            FeedbackSign::Negative => -1.0,
            FeedbackSign::Paper => 1.0,
        };
        let models: Vec<ModeModel> = k
            .modes
            .iter()
            .zip(&self.consts)
            .zip(&ctl.gains)
            .map(|((m, c), &gain)| ModeModel {
                id: m.id,
                v_f: m.v_f,
                rho_star: c.rho_star,
                law: RampLaw {
                    k: gain,
                    q_star: c.q_star,
                    sign,
                    u_min: ctl.u_min,
                    u_max: ctl.u_max,
                },
                // the physical meter's release, as the meter computes it (the operator's own
                // settings: control.ramp_share, ramp_min, ramp_max)
                release: (ctl.meter == MeterKind::Physical).then_some(ReleaseLaw {
                    r_star: ctl.ramp_share * c.q_star,
                    r_min: ctl.ramp_min,
                    r_max: ctl.ramp_max,
                }),
            })
            .collect();
        let noise: Vec<ChannelNoise> = self
            .layout
            .channels()
            .iter()
            .map(|c| k.sensors[c.sensor].noise)
            .collect();
        let mut settings = k.detector.nonlinear;
        settings.inlet = Some(k.inlet);
        let bank = NonlinearBank::new(
            k.segment,
            &models,
            &self.layout,
            &noise,
            k.supervisor.identification_delay_s,
            k.loop_dt,
            settings,
        )
        .map_err(|e| match e {
            DetectError::InvalidSettings { errors } => OperatorError::Invalid(errors),
            e => OperatorError::field("detector", "", e.to_string()),
        })?;
        Ok(Box::new(bank))
    }
}
