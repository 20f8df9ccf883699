//! Vehicle accounting: the run's [`MassBalance`] and what one step did at the boundaries
//! ([`StepReport`]). The balance law checked against them is
//! `d/dt (sum_i rho_i dx + Q) = q_demand - q(L) + integral s_rho dx`.

/// Cumulative vehicle accounting since the start of the run (all in vehicles).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct MassBalance {
    /// Vehicles on the road at the start.
    pub vehicles_start: f64,
    /// Vehicles in the ramp queue at the start.
    pub queue_start: f64,
    /// Vehicles demanded at the inlet (`integral max(q_in, 0) dt`).
    pub demanded: f64,
    /// Vehicles admitted onto the road.
    pub admitted: f64,
    /// Vehicles that left at `x = L`.
    pub outflow: f64,
    /// Vehicles added by the forcing `eta`.
    pub source: f64,
}

impl MassBalance {
    /// `|(road + queue) - (road0 + queue0) - demanded + outflow - source| / road0`.
    pub fn relative_error(&self, vehicles: f64, queue: f64) -> f64 {
        let change = (vehicles + queue) - (self.vehicles_start + self.queue_start);
        (change - self.demanded + self.outflow - self.source).abs() / self.vehicles_start
    }
}

/// What one step did at the boundaries (in vehicles over the step).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    /// Vehicles admitted at `x = 0`.
    pub admitted: f64,
    /// Vehicles that left at `x = L`.
    pub outflow: f64,
    /// True when the inlet density cap refused part of the demand.
    pub capped: bool,
    /// True when this second-order step was redone at first order to keep positivity.
    pub fallback: bool,
}
