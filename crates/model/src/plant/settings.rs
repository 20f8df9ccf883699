//! The scheme's settings: order, second-order time integration, CFL number, inlet cap, substep
//! limit, inlet condition.

/// Spatial order of the scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Order {
    /// Piecewise constant, explicit Euler.
    First,
    /// MUSCL (monotonized-central limiter) on `(rho, v)`, advanced in time by
    /// [`StepSettings::scheme`] (SSP-RK2 or MUSCL-Hancock).
    Second,
}

impl Order {
    /// `1` or `2`.
    pub fn as_u8(self) -> u8 {
        match self {
            Order::First => 1,
            Order::Second => 2,
        }
    }
    /// From `1` or `2`.
    pub fn from_u8(order: u8) -> Option<Self> {
        match order {
            1 => Some(Order::First),
            2 => Some(Order::Second),
            _ => None,
        }
    }
}

/// The inlet boundary condition (see [`crate::plant`]'s boundaries).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum InletKind {
    /// The branch follows the first cell's 1-characteristic: congested, `v_b` is carried out of
    /// the road and `w_b = v_b + p(rho_b)` floats; free flow, the demand enters at its free-flow
    /// equilibrium (`w = v_f`). Hysteretic: which branch acts depends on the history. Default.
    #[default]
    Characteristic,
    /// Demand-supply (Lebacque, Mammar & Haj-Salem 2007) with `w_in = v_f`: the admitted flux is
    /// `min(demand + queue/dt, supply of the first cell at w = v_f)`, a function of the demand
    /// and the first cell's state only.
    Lebacque,
}

/// How the second-order scheme advances the MUSCL reconstruction in time (both are second
/// order for smooth solutions and conservative in `(rho, m)`; see [`crate::plant`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum SecondOrderScheme {
    /// SSP-RK2 (Heun): two evaluations of `L(U)`, each with its own reconstruction and HLL
    /// fluxes, `U^{n+1} = U^n/2 + (U^(1) + dt L(U^(1)))/2`.
    Rk2,
    /// MUSCL-Hancock on the primitive variables `W = (rho, v)`: the limited traces advance half a
    /// step with the quasi-linear system, then one HLL flux per interface,
    /// `U^{n+1} = U^n - dt/dx (F_{i+1/2} - F_{i-1/2}) + dt S(W^{n+1/2})` (plant/hancock.rs).
    /// Default: measured faster and more accurate than RK2 (docs/VALIDATION.md).
    #[default]
    Hancock,
}

/// Settings of the time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSettings {
    /// Scheme order. Default: second.
    pub order: Order,
    /// The time integration of the second-order scheme (ignored at first order). Default:
    /// [`SecondOrderScheme::Hancock`].
    pub scheme: SecondOrderScheme,
    /// CFL number checked at every stage: `max |S| dt/dx <= cfl`. Default 0.9.
    pub cfl: f64,
    /// The inlet density cap as a fraction of `rho_m`. Default 0.98.
    pub rho_cap_fraction: f64,
    /// Most substeps one step may be split into when the state outruns the CFL limit of `dt`
    /// (an emptying road, where `|lambda| -> v_f`): the step is redone as `m` equal substeps,
    /// `m = ceil(max|S| dt / (cfl dx))`, the demand interpolated over them. `1` makes a CFL
    /// violation an error. Default 32.
    pub max_substeps: u32,
    /// The inlet boundary condition. Default: [`InletKind::Characteristic`].
    pub inlet: InletKind,
}

impl Default for StepSettings {
    fn default() -> Self {
        Self {
            order: Order::Second,
            scheme: SecondOrderScheme::Hancock,
            cfl: 0.9,
            rho_cap_fraction: 0.98,
            max_substeps: 32,
            inlet: InletKind::Characteristic,
        }
    }
}

/// The largest step as a fraction of the relaxation time `tau`: `dt <= tau/2`.
///
/// The relaxation `v_t = (V+(rho) - v)/tau` is explicit in every scheme (plant/source.rs). One
/// Euler step of it moves `v` a fraction `dt/tau` of the way to `V+ >= 0`, monotone only for
/// `dt <= tau`; it is added to the flux update of the same step, evaluated on the old state, so
/// a cell that a jam front stops within the step (flux update `v* ~ 0`) loses another
/// `(dt/tau) (v - V+)` and goes backwards unless `dt/tau` is small. Half of `tau` leaves that
/// margin. Measured (`simulate fdi --set segment.tau=1 --set numerics.dx=100`, CFL step 1.3 s):
/// `v = -4.6 m/s` at t = 10 s before the cap, runs through at 0.5 s and at 0.25 s. The paper's
/// `tau = 60 s` never meets it (CFL steps are below 3 s up to dx = 100 m).
pub const RELAXATION_DT_FRACTION: f64 = 0.5;

/// `RELAXATION_DT_FRACTION * tau`, the largest plant step the relaxation time allows \[s\].
pub fn relaxation_dt_limit(tau: f64) -> f64 {
    RELAXATION_DT_FRACTION * tau
}

impl StepSettings {
    /// The fixed step `dt = cfl dx / (margin * max_speed)`.
    pub fn dt_for(&self, dx: f64, max_speed: f64, margin: f64) -> f64 {
        self.cfl * dx / (margin * max_speed)
    }
}
