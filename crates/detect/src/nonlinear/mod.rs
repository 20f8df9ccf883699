//! The nonlinear residual generator (`detector.kind = "nonlinear"`): a bank of estimators on the
//! nonlinear ARZ model, one per hypothesis, that assimilate every sensor, and a sequential
//! generalized likelihood-ratio (GLR) statistic.
//!
//! **Hypotheses.** `H0`: the meter applies the intended law `U_sigma`. `H_{m,s}`: from time `s`
//! on it applies the law `U_m` of a mode `m != sigma` (an FDI to `m`, or anything that delivers
//! `m`). `H_prev`: from the supervisor's switch `t_sw` (whose time the monitor sees) it still
//! applies the previous mode's law (a blocked switch, DoS). Under a hypothesis with law `m` the
//! inlet demand of a sample is `d_m = max(0, q_s + U_m(y_meas))` ([`RampLaw`]; with the physical
//! meter, the mainline plus the release [`ReleaseLaw`] gives, capped by what the ramp holds); `y_meas` is the
//! outlet-flow reading, or, without one, the intended law inverted from `U_sigma`.
//!
//! **Estimators.** Every estimator is an [`rampguard_model::ArzPlant`] on its own grid
//! (`dx`, default 20 m, first order): the plant's boundaries, so a free-flow pocket at the inlet,
//! a queue behind the density cap and the outlet condition `rho(L) = rho*` appear in the
//! estimate. The loop's samples are grouped into blocks of `B` samples (`block_s`, default
//! 0.5 s); over a block each estimator advances with the block-mean demand of its law, and its
//! block-mean predicted readings `yhat` (the mean over its internal steps of the observation
//! model, [`observe`]) are compared with the block-mean readings `z`. After the comparison each
//! estimator is corrected by its own innovation (output injection, [`ObservationMap::nudge`]):
//! the cells that produce each reading move by `nudge` (0.3) of what cancels the innovation.
//!
//! - The **tracker** ([`tracker`]) is the `H0` filter: three nudged variants at `vhat_f` and
//!   `vhat_f +- 2` m/s, of which the one with the lowest recent Huber score (30 s memory, 5 nats
//!   hysteresis, chosen before the block is seen) is `H0`'s prediction `yhat_0`; every 10 s the
//!   worst restarts from the selected one, on the other branch of the inlet when its first cell
//!   is within 4 m/s of the branch switch (the two branches carry the same flux, and a flow
//!   sensor cannot tell them apart in steady state). `vhat_f` is fitted on a grid of five
//!   open-loop copies over `v_f,nominal +- 2.5` m/s restarted from the selected variant every
//!   150 s (multiple shooting; least squares with interpolation between neighbours).
//! - A **fork** of law `m` starts at a block boundary `s_f` as a clone of the selected variant
//!   and is then driven by `d_m`, nudged by its own innovations, and follows `vhat_f` like its
//!   parent: a fork and its parent are bit-identical until the law changes something. Forks of
//!   every `m != sigma` start every `max(5 s, 0.1 x_first / v*_min)` (`x_first` the sensor
//!   nearest the inlet); at a switch `sigma_old -> sigma_new` one `H_prev` fork of law
//!   `sigma_old` starts at the switch's block.
//! - At a switch the traffic mode changed `identification_delay` earlier. The tracker is rewound
//!   to the last snapshot (every 5 s) before `t_sw - D`, given the new mode's diagram (density
//!   and speed kept, as the plant does) and `v_f` grid at `t_sw - D`, and the logged blocks are
//!   replayed up to the switch (forks included). Nothing emitted before is changed: the replay
//!   only repairs the state the next samples are compared with.
//!
//! **Likelihood.** With `u_c = (z_c - yhat_c)/s_c` the standardized innovation of channel `c`,
//! the innovation density of every hypothesis is Huber's least favourable density,
//! `-log f(u) = rho_k(u) = u^2/2` for `|u| <= k`, `k |u| - k^2/2` beyond (`k = 2`): Gaussian in
//! its core, exponential in its tails (the exact ratio under the uniform measurement noise is
//! degenerate, and the model's timing errors at regime switches are heavy-tailed). The stated
//! variance, the same under every hypothesis, is
//! ```text
//!   s_c^2 = z_c^2 (nu_c^2/B + e_m^2) + floor_c^2 + (timing_s dz_c/dt)^2,
//! ```
//! the noise of a block mean (`nu_c^2` one sample's relative noise variance), a relative model
//! error `e_m = 1 %`, a floor, and a timing jitter of 1 s times the denoised rate of change of the
//! readings ([`observe`]). Blocks and channels are taken independent. The log-likelihood ratio
//! of fork `f` over the blocks since its start is
//! ```text
//!   Lambda_f(t) = sum_{b: s_f < t_b <= t} sum_c ( rho_k(u_c,b^0) - rho_k(u_c,b^f) ),
//! ```
//! `u^0` the selected variant's innovations, `u^f` the fork's.
//!
//! **Statistic.** For each alternative `a` (a mode `m`, or `previous`) the GLR over the change
//! times held, `S_a(t) = max(0, max_{f in a} Lambda_f(t))`, and `r(t) = max_a S_a(t)` with `best`
//! the most likely alternative (`previous` wins a tie with the pre-switch mode's law, which is the
//! same law). `S_a` is the CUSUM of the known-law alternatives `H_{m,s}` against `H0`
//! maximized over `s` on the fork grid (a fork older than `fork_max_age_s` = 250 s, or refuted
//! with `Lambda_f < -refute` = -50, is dropped). At an exact equilibrium without noise every
//! innovation of `H0` is zero and `rho_k(0) - rho_k(u^f) <= 0`: `r = 0`. The statistic is
//! updated at the end of each block and held over the block's samples, so an input changed at
//! sample `n` changes no output before `n`. The decision rule `threshold` on `r` is a GLR-CUSUM
//! test of "some other law" against "the intended law".
//!
//! **Guards.** Non-finite inputs are refused with [`crate::DetectError::NonFiniteInput`], an
//! unknown mode with [`crate::DetectError::BadInput`]. A variant or grid copy that breaks down
//! numerically restarts from a healthy one (its own diagram kept), a fork that does is dropped, a
//! non-finite ratio is never accumulated; corrections keep densities in `[1e-3 rho_m, rho_cap]`
//! and speeds `>= 0`: no NaN reaches the decision.
//!
//! Every default was first measured in a stand-alone lab on development seeds (since deleted:
//! the campaigns of docs/VALIDATION.md, on the simulation's own loop, are the figures of
//! record); none was chosen from the documented case studies' attacked runs alone.

mod balance;
mod bank;
mod faults;
mod law;
pub mod observe;
mod pool;
mod settings;
pub mod tracker;

pub use bank::{Diagnostics, Family, NonlinearBank};
pub use law::{ModeModel, RampLaw, ReleaseLaw};
pub use observe::{ChannelNoise, NoiseKind, ObservationMap};
pub use settings::NonlinearSettings;
