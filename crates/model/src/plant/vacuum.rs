//! Vacuum (`rho -> 0`) is a valid ARZ state (Aw & Rascle 2000; Lebacque, Mammar & Haj-Salem
//! 2007 solve the Riemann problems with vacuum): an empty road is ordinary traffic.
//!
//! At vacuum `w = m/rho` is undefined and `m/rho` computed from rounded `m` and `rho` is
//! meaningless. Cells with `rho <= rho_vac = 1e-12 rho_m` (4e-13 vehicles in a 2.5 m cell) are
//! treated as vacuum in the velocity only:
//!
//! ```text
//!   v_i = m_i/rho_i - p(rho_i)    if rho_i >  rho_vac
//!   v_i = v_f                      if rho_i <= rho_vac   (vacuum moves at the free speed: w = v_f)
//! ```
//! so that the HLL flux against a vacuum cell is the upwind demand of the occupied side (a
//! vacuum with `v = 0` would act as a wall). The state itself is never changed: the fluxes still
//! telescope, so vehicles are conserved exactly, and a vacuum cell's flux `rho v_f` is at most
//! `rho_vac v_f`. The invariant-region test `v >= 0` is waived in vacuum cells (their `v` is
//! `v_f`), and `rho = 0` is admissible.

use super::pressure::Pressure;

/// `rho_vac / rho_m`.
pub(super) const VACUUM_FRACTION: f64 = 1e-12;

/// The cell velocity of the module header: `m/rho - p(rho)`, or `v_f` at vacuum (a select, so
/// loops vectorize; `0/0` in a vacuum cell is computed and discarded).
#[inline(always)]
pub(super) fn velocity<P: Pressure>(pr: P, rho: f64, m: f64, rho_vac: f64, v_f: f64) -> f64 {
    let v = m / rho - pr.p(rho);
    if rho > rho_vac { v } else { v_f }
}
