//! Road segment, traffic modes and the constants derived from a mode's equilibrium.
//!
//! Notation follows the paper (Sec. II): pressure `p(rho) = v_f (rho/rho_m)^gamma`,
//! equilibrium speed `V(rho) = v_f - p(rho) = v_f (1 - (rho/rho_m)^gamma)`,
//! `h = (gamma p* - v*)/v*`, `beta(x) = -exp(-x/(tau v*))/tau`, `l = exp(-L/(tau v*))`,
//! `c = (gamma p*/v*) l`. SI units throughout: m, s, veh/m, veh/s.

use serde::{Deserialize, Serialize};

use crate::ModelError;
use crate::field::{Checks, FieldError, num};

/// The 0-based position of mode `id` in a mode list sorted by id (ids are exactly `1..=m`).
#[inline]
pub fn mode_index(id: u32) -> usize {
    (id as usize).saturating_sub(1)
}

/// Largest free-flow or linearization speed accepted [m/s] (288 km/h).
pub const MAX_SPEED: f64 = 80.0;
/// Smallest equilibrium density `rho_star` accepted [veh/m] (1 veh/km).
pub const MIN_RHO_STAR: f64 = 1e-3;
/// Smallest equilibrium speed `v_star` accepted when given [m/s].
pub const MIN_V_STAR: f64 = 0.5;

/// `[segment]`: the freeway segment `[0, L]` and the mode-independent ARZ parameters. Defaults
/// are the paper's (`L = 1000 m`, `rho_m = 0.16 veh/m`, `gamma = 1`, `tau = 60 s`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Segment {
    /// Length `L` \[m\].
    pub length: f64,
    /// Maximum (jam) density `rho_m` [veh/m].
    pub rho_max: f64,
    /// Pressure exponent `gamma` [-] (> 0).
    pub gamma: f64,
    /// Relaxation time `tau` \[s\].
    pub tau: f64,
}

impl Default for Segment {
    fn default() -> Self {
        crate::samples::paper_segment()
    }
}

impl Segment {
    /// Admissible ranges: `10 m <= L <= 100 km`; `0 < rho_m <= 1 veh/m` (a jam of one vehicle per
    /// metre is beyond any multi-lane road); `0.1 <= gamma <= 10` (the pressure exponents used
    /// in the literature are 0.5-4; larger ones make `gamma p(rho)`, a wave speed, explode);
    /// `1 s <= tau <= 3600 s`. Names the fields `{prefix}.length`, ...
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        c.within("length", self.length, 10.0, 1e5);
        c.above_within("rho_max", self.rho_max, 0.0, 1.0);
        c.within("gamma", self.gamma, 0.1, 10.0);
        c.within("tau", self.tau, 1.0, 3600.0);
        c.into_errors()
    }
}

/// `[[modes]]`: a traffic mode, one curve of the family of fundamental diagrams. `id`, `v_f` and
/// `rho_star` are required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrafficMode {
    /// 1-based mode id (the paper's `alpha`); modes are listed sorted by id, ids exactly `1..=m`.
    pub id: u32,
    /// Human-readable name ("rainy", "light", "heavy"); default `""`.
    #[serde(default)]
    pub name: String,
    /// Free-flow velocity `v_f^alpha` [m/s].
    pub v_f: f64,
    /// Desired (outlet) density `rho^alpha = rho*` [veh/m], `< segment.rho_max`.
    pub rho_star: f64,
    /// Equilibrium velocity `v*` [m/s]; `None` (recommended) means the equilibrium `V(rho*)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_star: Option<f64>,
}

/// The shape of a fundamental diagram, written as an ARZ pressure `p(rho) = v_f - V(rho)` (so
/// the relaxation drives `v` to the diagram's equilibrium speed `V`).
///
/// ```text
///   power:       p(rho) = v_f (rho/rho_m)^gamma,          V(rho) = v_f (1 - (rho/rho_m)^gamma)
///   triangular:  p(rho) = max(0, v_f + w - w rho_m/rho),  V(rho) = min(v_f, w (rho_m/rho - 1))
/// ```
/// The power law is the paper's (Greenshields' parabola for `gamma = 1`). The triangular diagram
/// is Newell's and Daganzo's (the cell transmission model's): free flow at `v_f` up to the
/// critical density `rho_c = w rho_m/(v_f + w)`, then congestion with the backward wave speed
/// `w` to the jam density `rho_m`; capacity `q_c = v_f rho_c`. As an ARZ pressure it is zero in
/// free flow (both characteristics move at `v`) and `rho p'(rho) = w rho_m/rho = v_f + w - p`
/// above `rho_c`, so the 1-characteristic `lambda1 = v - rho p'` is `w_ARZ - v_f - w` there,
/// constant along a 1-wave (a congested 1-wave is a contact, as in the LWR triangular model).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DiagramShape {
    /// `p = v_f (rho/rho_m)^gamma` (`segment.gamma`), the paper's; the default.
    #[default]
    Power,
    /// `p = max(0, v_f + w - w rho_m/rho)`: Newell-Daganzo's triangular diagram.
    Triangular {
        /// The backward (congestion) wave speed `w` [m/s], `0 < w <= 80`.
        wave_speed: f64,
    },
}

impl DiagramShape {
    /// The shape's own rules, named `{prefix}.wave_speed`: `0.5 <= w <= 80 m/s`.
    pub fn validate(&self, prefix: &str) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        if let DiagramShape::Triangular { wave_speed } = *self {
            c.within("wave_speed", wave_speed, MIN_V_STAR, MAX_SPEED);
        }
        c.into_errors()
    }

    /// `power` or `triangular`.
    pub fn name(&self) -> &'static str {
        match self {
            DiagramShape::Power => "power",
            DiagramShape::Triangular { .. } => "triangular",
        }
    }
}

/// The fundamental diagram of one mode: `p(rho)` and `V(rho)` ([`DiagramShape`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FundamentalDiagram {
    /// Free-flow velocity [m/s].
    pub v_f: f64,
    /// Jam density [veh/m].
    pub rho_max: f64,
    /// Pressure exponent (of the power law; unused by the triangular shape).
    pub gamma: f64,
    /// The shape.
    pub shape: DiagramShape,
}

impl FundamentalDiagram {
    /// The power-law diagram `p(rho) = v_f (rho/rho_m)^gamma`.
    pub fn power(v_f: f64, rho_max: f64, gamma: f64) -> Self {
        Self {
            v_f,
            rho_max,
            gamma,
            shape: DiagramShape::Power,
        }
    }

    /// Traffic pressure `p(rho)` [m/s] ([`DiagramShape`]).
    pub fn pressure(&self, rho: f64) -> f64 {
        match self.shape {
            DiagramShape::Power => self.v_f * (rho / self.rho_max).powf(self.gamma),
            DiagramShape::Triangular { wave_speed: w } => {
                (self.v_f + w - w * self.rho_max / rho).max(0.0)
            }
        }
    }
    /// Equilibrium speed `V(rho) = v_f - p(rho)` [m/s].
    pub fn eq_speed(&self, rho: f64) -> f64 {
        self.v_f - self.pressure(rho)
    }
    /// `rho p'(rho)` [m/s] as a function of the pressure `p = p(rho)`: `gamma p` (power), `v_f +
    /// w - p` above the critical density and 0 in free flow (triangular). The 1-characteristic
    /// is `lambda1 = v - rho p'(rho)`.
    pub fn rho_dp(&self, p: f64) -> f64 {
        match self.shape {
            DiagramShape::Power => self.gamma * p,
            DiagramShape::Triangular { wave_speed: w } => {
                if p > 0.0 {
                    self.v_f + w - p
                } else {
                    0.0
                }
            }
        }
    }
    /// The critical density `rho_c` (the maximum of `rho V(rho)`) [veh/m]: `rho_m (1 +
    /// gamma)^(-1/gamma)` (power), `w rho_m/(v_f + w)` (triangular).
    pub fn critical_density(&self) -> f64 {
        match self.shape {
            DiagramShape::Power => self.rho_max * (1.0 + self.gamma).powf(-1.0 / self.gamma),
            DiagramShape::Triangular { wave_speed: w } => w * self.rho_max / (self.v_f + w),
        }
    }
    /// True when the pressure is exactly linear (the power law with `gamma = 1`): the plant takes
    /// its fast path (an exact comparison on purpose: any other value must take the general
    /// `powf` path).
    #[allow(clippy::float_cmp)]
    pub fn is_linear(&self) -> bool {
        self.shape == DiagramShape::Power && self.gamma == 1.0
    }
    /// Density whose pressure is `p`: `rho = rho_m (p/v_f)^(1/gamma)` (power; 0 for `p <= 0`),
    /// `rho = w rho_m/(v_f + w - p)` (triangular; the critical density for `p <= 0`, the densest
    /// state of zero pressure).
    pub fn density_of_pressure(&self, p: f64) -> f64 {
        match self.shape {
            DiagramShape::Power => {
                if p <= 0.0 {
                    0.0
                } else {
                    self.rho_max * (p / self.v_f).powf(1.0 / self.gamma)
                }
            }
            DiagramShape::Triangular { wave_speed: w } => {
                if p <= 0.0 {
                    self.critical_density()
                } else {
                    w * self.rho_max / (self.v_f + w - p).max(1e-12)
                }
            }
        }
    }
}

impl TrafficMode {
    /// The mode's fundamental diagram on `segment`, with the free-flow speed shifted by `dv_f`.
    pub fn diagram(&self, segment: &Segment, dv_f: f64) -> FundamentalDiagram {
        FundamentalDiagram::power(self.v_f + dv_f, segment.rho_max, segment.gamma)
    }

    /// Checks the mode's own fields against a (valid) segment, naming them `{prefix}.v_f`, ...:
    /// `1 <= v_f <= 80 m/s`, `1e-3 <= rho_star < segment.rho_max` (at least 1 veh/km),
    /// `0.5 <= v_star <= v_f` m/s when given (a slower equilibrium is a standstill: its transport
    /// time `L/v*` is beyond any run, and the observers' gains divide by it).
    /// The id is the scenario's business (ids `1..=m` in order).
    pub fn validate(&self, prefix: &str, segment: &Segment) -> Vec<FieldError> {
        let mut c = Checks::new(prefix);
        let v_f_ok = c.within("v_f", self.v_f, 1.0, MAX_SPEED);
        if c.within("rho_star", self.rho_star, MIN_RHO_STAR, f64::MAX)
            && self.rho_star >= segment.rho_max
        {
            c.err(
                "rho_star",
                num(self.rho_star),
                format!("must be < segment.rho_max = {}", num(segment.rho_max)),
            );
        }
        if let Some(v) = self.v_star {
            let hi = if v_f_ok { self.v_f } else { MAX_SPEED };
            c.within("v_star", v, MIN_V_STAR.min(hi), hi);
        }
        c.into_errors()
    }

    /// Derived constants of the mode's linearization about `(q*, v*)`.
    ///
    /// With `dv_f != 0` the linearization point is the equilibrium of the shifted diagram
    /// (`rho*` is fixed by the outlet, `v* = V(rho*)`), whatever `v_star` says.
    pub fn constants(&self, segment: &Segment, dv_f: f64) -> Result<ModeConstants, ModelError> {
        self.constants_of(segment, self.diagram(segment, dv_f), dv_f)
    }

    /// [`TrafficMode::constants`] with the mode's diagram `fd` (of any [`DiagramShape`], its
    /// `v_f` already shifted by `dv_f`): `gamma p*` of the power law becomes `rho* p'(rho*)`.
    pub fn constants_of(
        &self,
        segment: &Segment,
        fd: FundamentalDiagram,
        dv_f: f64,
    ) -> Result<ModeConstants, ModelError> {
        let prefix = format!("modes[{}]", self.id.saturating_sub(1));
        if let Some(e) = segment
            .validate("segment")
            .into_iter()
            .chain(self.validate(&prefix, segment))
            .next()
        {
            return Err(ModelError::Invalid(e));
        }
        let rho = self.rho_star;
        let p_star = fd.pressure(rho);
        let v_eq = fd.eq_speed(rho);
        let v_star = if dv_f == 0.0 {
            self.v_star.unwrap_or(v_eq)
        } else {
            v_eq
        };
        if !(v_star > 0.0) {
            return Err(ModelError::Invalid(FieldError::new(
                format!("{prefix}.v_star"),
                num(v_star),
                "the equilibrium speed V(rho*) must be > 0 (rho* below jam, v_f large enough)",
            )));
        }
        Ok(ModeConstants::new(
            segment,
            fd.v_f,
            rho,
            v_star,
            (p_star, fd.rho_dp(p_star)),
            v_eq - v_star,
        ))
    }
}

/// Constants of one mode at its linearization point, all in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeConstants {
    /// Segment length `L` \[m\].
    pub length: f64,
    /// Relaxation time `tau` \[s\].
    pub tau: f64,
    /// Pressure exponent `gamma`.
    pub gamma: f64,
    /// Free-flow speed used [m/s].
    pub v_f: f64,
    /// Equilibrium density `rho*` [veh/m].
    pub rho_star: f64,
    /// Linearization speed `v*` [m/s].
    pub v_star: f64,
    /// Equilibrium flux `q* = rho* v*` [veh/s].
    pub q_star: f64,
    /// Pressure `p* = v_f (rho*/rho_m)^gamma` [m/s].
    pub p_star: f64,
    /// `h = (gamma p* - v*)/v*`.
    pub h: f64,
    /// `l = exp(-L/(tau v*))`.
    pub l: f64,
    /// `c = (gamma p*/v*) l`.
    pub c: f64,
    /// Upstream characteristic speed `lambda1 = v* - gamma p*` [m/s].
    pub lambda1: f64,
    /// Downstream characteristic speed `lambda2 = v*` [m/s].
    pub lambda2: f64,
    /// `V(rho*) - v*` [m/s]: zero for an equilibrium.
    pub equilibrium_gap: f64,
}

impl ModeConstants {
    /// `(p_star, gp)`: the pressure at `rho*` and `rho* p'(rho*)` (`gamma p*` for the power law).
    fn new(
        seg: &Segment,
        v_f: f64,
        rho_star: f64,
        v_star: f64,
        (p_star, gp): (f64, f64),
        gap: f64,
    ) -> Self {
        let l = (-seg.length / (seg.tau * v_star)).exp();
        Self {
            length: seg.length,
            tau: seg.tau,
            gamma: seg.gamma,
            v_f,
            rho_star,
            v_star,
            q_star: rho_star * v_star,
            p_star,
            h: (gp - v_star) / v_star,
            l,
            c: gp / v_star * l,
            lambda1: v_star - gp,
            lambda2: v_star,
            equilibrium_gap: gap,
        }
    }

    /// `beta(x) = -exp(-x/(tau v*))/tau` [1/s].
    pub fn beta(&self, x: f64) -> f64 {
        -(-x / (self.tau * self.v_star)).exp() / self.tau
    }

    /// Upstream transport speed of `V`: `v* h` [m/s] (equals `-lambda1`).
    pub fn upstream_speed(&self) -> f64 {
        self.v_star * self.h
    }

    /// Transport time of the inlet signal to the outlet `L/v*` \[s\].
    pub fn downstream_time(&self) -> f64 {
        self.length / self.v_star
    }

    /// Round trip `L/v* + L/(v* h)` \[s\]: the finite settling time of a matched observer.
    pub fn round_trip_time(&self) -> f64 {
        self.length / self.v_star + self.length / self.upstream_speed()
    }

    /// True when the regime is congested: `lambda1 < 0 < lambda2`.
    pub fn is_congested(&self) -> bool {
        self.lambda1 < 0.0 && self.lambda2 > 0.0
    }
}
