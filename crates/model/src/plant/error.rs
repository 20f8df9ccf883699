//! Numerical breakdowns of a step ([`StepError`]), each carrying the numbers.

/// Numerical breakdowns of a step. Outcomes of traffic (a queue, a jam) are not errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The fixed `dt` exceeds what the CFL condition allows for the current state.
    #[error(
        "CFL violated at t = {t} s: dt = {dt} s > dt_max = {dt_max} s (max wave speed {speed} m/s)"
    )]
    CflViolated {
        /// Time of the step \[s\].
        t: f64,
        /// The run's step \[s\].
        dt: f64,
        /// The largest step the CFL number allows now \[s\].
        dt_max: f64,
        /// The largest wave speed [m/s].
        speed: f64,
    },
    /// A non-finite value appeared.
    #[error("non-finite value at t = {t} s in cell {cell}: {value}")]
    NonFinite {
        /// Time \[s\].
        t: f64,
        /// Cell index (0-based).
        cell: usize,
        /// The value.
        value: f64,
    },
    /// Density fell below 0 (vacuum, `rho = 0`, is valid).
    #[error("density out of range at t = {t} s in cell {cell}: rho = {value} veh/m")]
    BadDensity {
        /// Time \[s\].
        t: f64,
        /// Cell index (0-based).
        cell: usize,
        /// The density [veh/m].
        value: f64,
    },
    /// The velocity `v = w - p(rho)` fell below 0: the state left the ARZ invariant region
    /// (`w >= p(rho)`), which the first-order scheme keeps under the CFL condition.
    #[error(
        "negative velocity at t = {t} s in cell {cell}: v = {value} m/s (the state left w >= p(rho))"
    )]
    NegativeVelocity {
        /// Time \[s\].
        t: f64,
        /// Cell index (0-based).
        cell: usize,
        /// The velocity [m/s].
        value: f64,
    },
    /// Invalid construction parameters.
    #[error("invalid plant setting {field} = {value}: {rule}")]
    Setting {
        /// Field name.
        field: &'static str,
        /// Value.
        value: f64,
        /// Rule.
        rule: &'static str,
    },
}
