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
}
