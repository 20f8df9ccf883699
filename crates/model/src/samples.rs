//! Canonical problems shared by tests, benchmarks, examples and the CLI presets.

use crate::{Segment, TrafficMode};

/// The paper's segment: `L = 1000 m`, `rho_m = 0.16 veh/m`, `gamma = 1`, `tau = 60 s`.
pub fn paper_segment() -> Segment {
    Segment {
        length: 1000.0,
        rho_max: 0.16,
        gamma: 1.0,
        tau: 60.0,
    }
}

/// The paper's three modes made self-consistent: `v_f = 24/28/32 m/s`, `rho* = 0.12 veh/m`,
/// so that `V(rho*) = v_f/4 = 6/7/8 m/s` are exact equilibria (Table II's `v*`, `q*`).
/// See `docs/DEVIATIONS.md` (Table II lists 25/30/35 m/s, which are not equilibria).
pub fn paper_modes() -> Vec<TrafficMode> {
    [(1, "rainy", 24.0), (2, "light", 28.0), (3, "heavy", 32.0)]
        .into_iter()
        .map(|(id, name, v_f)| TrafficMode {
            id,
            name: name.into(),
            v_f,
            rho_star: 0.12,
            v_star: None,
        })
        .collect()
}

/// Table II literally: `v_f = 25/30/35 m/s` with `v* = 6/7/8 m/s` given (not equilibria).
pub fn paper_table_modes() -> Vec<TrafficMode> {
    [
        (1, "rainy", 25.0, 6.0),
        (2, "light", 30.0, 7.0),
        (3, "heavy", 35.0, 8.0),
    ]
    .into_iter()
    .map(|(id, name, v_f, v)| TrafficMode {
        id,
        name: name.into(),
        v_f,
        rho_star: 0.12,
        v_star: Some(v),
    })
    .collect()
}

/// Table II's ramp gains `k^sigma` for modes 1, 2, 3.
pub const PAPER_GAINS: [f64; 3] = [1.8, 2.4, 3.5];

/// The paper's uncertainty on the free-flow speed, `+-2.5 m/s`.
pub const PAPER_VF_UNCERTAINTY: f64 = 2.5;
