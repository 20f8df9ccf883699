//! Exact Riemann solver of the homogeneous ARZ system (`tau -> infinity`), states without vacuum.
//!
//! ARZ is a Temple-class system: `w = v + p(rho)` is constant across the 1-wave and `v` across
//! the 2-wave (a contact at speed `v`). From `(rho_L, v_L) | (rho_R, v_R)` the middle state has
//! `v_M = v_R`, `p(rho_M) = w_L - v_R`. The 1-wave is a shock with speed
//! `s = (rho_M v_M - rho_L v_L)/(rho_M - rho_L)` when `rho_M > rho_L`, otherwise a rarefaction
//! in which `lambda1 = w_L - (1 + gamma) p = xi`, i.e. `p = (w_L - xi)/(1 + gamma)`.

use crate::FundamentalDiagram;

/// A primitive state `(rho, v)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Density [veh/m].
    pub rho: f64,
    /// Velocity [m/s].
    pub v: f64,
}

/// The kind of the 1-wave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FirstWave {
    /// `rho_M > rho_L`: a shock at `speed`.
    Shock {
        /// Shock speed [m/s].
        speed: f64,
    },
    /// `rho_M < rho_L`: a rarefaction fan between `head` and `tail` speeds.
    Rarefaction {
        /// Leftmost speed `lambda1(L)`.
        head: f64,
        /// Rightmost speed `lambda1(M)`.
        tail: f64,
    },
    /// `rho_M = rho_L`: no 1-wave.
    None,
}

/// The self-similar exact solution of one Riemann problem.
#[derive(Debug, Clone, Copy)]
pub struct RiemannSolution {
    fd: FundamentalDiagram,
    left: State,
    middle: State,
    right: State,
    w_l: f64,
    first: FirstWave,
}

impl RiemannSolution {
    /// Solves the problem; `None` when the middle state would be vacuum (`w_L <= v_R`).
    pub fn new(fd: FundamentalDiagram, left: State, right: State) -> Option<Self> {
        let w_l = left.v + fd.pressure(left.rho);
        let p_m = w_l - right.v;
        if p_m <= 0.0 {
            return None;
        }
        let rho_m = fd.density_of_pressure(p_m);
        let middle = State {
            rho: rho_m,
            v: right.v,
        };
        let rel = (rho_m - left.rho).abs() / left.rho;
        let first = if rel < 1e-14 {
            FirstWave::None
        } else if rho_m > left.rho {
            FirstWave::Shock {
                speed: (rho_m * middle.v - left.rho * left.v) / (rho_m - left.rho),
            }
        } else {
            FirstWave::Rarefaction {
                head: left.v - fd.gamma * fd.pressure(left.rho),
                tail: middle.v - fd.gamma * p_m,
            }
        };
        Some(Self {
            fd,
            left,
            middle,
            right,
            w_l,
            first,
        })
    }

    /// The middle state.
    pub fn middle(&self) -> State {
        self.middle
    }

    /// The 1-wave.
    pub fn first_wave(&self) -> FirstWave {
        self.first
    }

    /// The state at `xi = (x - x0)/t`.
    pub fn sample(&self, xi: f64) -> State {
        if xi >= self.right.v {
            return self.right;
        }
        match self.first {
            FirstWave::None => self.middle,
            FirstWave::Shock { speed } => {
                if xi < speed {
                    self.left
                } else {
                    self.middle
                }
            }
            FirstWave::Rarefaction { head, tail } => {
                if xi <= head {
                    self.left
                } else if xi >= tail {
                    self.middle
                } else {
                    let p = (self.w_l - xi) / (1.0 + self.fd.gamma);
                    State {
                        rho: self.fd.density_of_pressure(p),
                        v: self.w_l - p,
                    }
                }
            }
        }
    }

    /// The exact cell average of `rho` over `[a, b]` at time `t` from a jump at `x0`
    /// (midpoint rule on 64 sub-intervals inside fans; exact elsewhere up to the jump).
    pub fn cell_average_rho(&self, a: f64, b: f64, x0: f64, t: f64) -> f64 {
        let k = 64;
        let h = (b - a) / k as f64;
        (0..k)
            .map(|j| self.sample((a + (j as f64 + 0.5) * h - x0) / t).rho)
            .sum::<f64>()
            / k as f64
    }
}
