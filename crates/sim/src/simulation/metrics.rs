//! Running accounts the summary needs, updated once per loop step: the traffic impact
//! (vehicle-hours on the road and in the queue, the largest queue, the densest last cell, the
//! vehicles out) and the alarms of the decision rule.

use rampguard_model::ArzPlant;

/// Running sums of the traffic impact.
#[derive(Debug, Clone, Copy, Default)]
pub struct ImpactAccumulator {
    /// `sum (vehicles on the road) dt` [veh s].
    pub road_veh_s: f64,
    /// `sum queue dt` [veh s].
    pub queue_veh_s: f64,
    /// Largest queue \[veh\].
    pub max_queue: f64,
    /// Largest density of the last cell [veh/m].
    pub max_rho_last: f64,
    /// Vehicles that left at the outlet.
    pub outflow_veh: f64,
    /// Time the applied command sat at `u_min` \[s\].
    pub at_u_min_s: f64,
    /// Time the applied command sat at `u_max` \[s\].
    pub at_u_max_s: f64,
    /// Time the inflow demand `q_s + U` was negative \[s\].
    pub inflow_clipped_s: f64,
    /// Time metered (the steps the plant advanced) \[s\].
    pub metered_s: f64,
}

impl ImpactAccumulator {
    /// Adds the state at one sample, held over the loop step `dt`
    /// (`road += N(t) dt`, `queue += Q(t) dt`; `N` from the plant's running account, not a sum
    /// over the cells).
    #[inline]
    pub fn observe(&mut self, plant: &ArzPlant, dt: f64) {
        self.road_veh_s += plant.vehicles_accounted() * dt;
        self.queue_veh_s += plant.queue() * dt;
        self.max_queue = self.max_queue.max(plant.queue());
        let rho = plant.rho();
        self.max_rho_last = self.max_rho_last.max(rho[rho.len() - 1]);
    }

    /// Adds one step `dt` of the meter: the applied command `u` against the bounds (the law's
    /// clamp returns the bound itself, so equality is exact) and the demand `q_demand`.
    #[inline]
    pub fn observe_meter(
        &mut self,
        u: f64,
        q_demand: f64,
        bounds: (Option<f64>, Option<f64>),
        dt: f64,
    ) {
        self.metered_s += dt;
        if bounds.0 == Some(u) {
            self.at_u_min_s += dt;
        }
        if bounds.1 == Some(u) {
            self.at_u_max_s += dt;
        }
        if q_demand < 0.0 {
            self.inflow_clipped_s += dt;
        }
    }
}
