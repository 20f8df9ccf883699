//! The nonlinear residual generator (`detector.kind = "nonlinear"`): a bank of estimators on the
//! nonlinear ARZ model, one per hypothesis, that assimilate every sensor, and a sequential
//! generalized likelihood-ratio (GLR) statistic.
//!
//! **Hypotheses.** `H0`: the meter applies the intended law `U_sigma`. `H_{m,s}`: from time `s`
//! on it applies the law `U_m` of mode `m != sigma` (an FDI to `m`, or anything that delivers
//! `m`). `H_prev`: from the supervisor's switch `t_sw` (whose time the monitor sees) it still
//! applies the previous mode's law (a blocked switch, DoS). Under a hypothesis with law `m` the
//! inlet demand of a sample is `d_m = max(0, q_s + U_m(y_meas))`; the demand enters the
//! estimator's inlet with the plant's ramp queue and density cap.
//!
//! **Estimators.** Every estimator is an [`rampguard_model::ArzPlant`] on its own grid
//! (`dx`, default 10 m, the plant's scheme): the same boundaries as the plant, so a free-flow
//! pocket at the inlet, a queue behind the cap and the outlet condition `rho(L) = rho*` appear in
//! the estimate. The loop's samples are grouped into blocks of `B` samples (`block_s`); over a
//! block each estimator advances with the block-mean demand of its law, and its block-mean
//! predicted readings `yhat` (the mean over its internal steps of the observation model
//! [`observe`]) are compared with the block-mean readings `z`.
//!
//! - The **tracker** (`H0`) is a bank of copies over a grid of free-flow speeds `v_f,g` about the
//!   intended mode's nominal `v_f` (the plant's offset is unknown); a least-squares fit over all
//!   past blocks picks the segment `[g, g+1]` and the position `a` that explain the readings best
//!   (joint state-parameter estimation on a `v_f` grid, [`tracker`]). The `H0` prediction is
//!   `yhat_0 = yhat_g + a (yhat_{g+1} - yhat_g)`. Every copy assimilates every channel through
//!   this fit; none is an open-loop copy at the nominal `v_f`.
//! - A **fork** `f` of law `m` starts at a block boundary `s_f` as a copy of the tracker's best
//!   copy `p_f` and is then driven by `d_m`. Its *signature* is `Delta_f = yhat_f - yhat_{p_f}`:
//!   what law `m` since `s_f` changes in the readings, computed with the same model from the same
//!   state, so the `v_f` error and the discretization error of the parent cancel. Forks of every
//!   `m != sigma` start every `fork_every_s`; at a switch `sigma_old -> sigma_new` one `H_prev` fork
//!   of law `sigma_old` starts at the switch's block.
//! - At a switch the traffic mode changed `identification_delay` earlier. The tracker is rewound
//!   to the snapshot before `t_sw - D`, given the new mode's diagram (density and speed kept, as
//!   the plant does) and `v_f` grid at `t_sw - D`, and the logged blocks are replayed up to the
//!   switch (forks included). Nothing emitted before is changed: the replay only repairs the
//!   state the next samples are compared with.
//!
//! **Likelihood.** Innovations are Gaussian: `z_b = yhat_0,b + Delta_f,b + eps_b` under the fork's
//! hypothesis, `z_b = yhat_0,b + eps_b` under `H0`, with `eps_b ~ N(0, diag(s_c^2))` independent
//! across blocks and channels, `s_c^2 = z_c^2 (nu_c^2/B + e_m^2) + floor_c^2` (the noise of a block
//! mean plus a relative model error `e_m`, [`observe`]). The exact ratio under uniform noise is
//! degenerate (it is infinite or undefined wherever the supports differ); this one is not. The
//! log-likelihood ratio of fork `f` over the blocks since its start is
//! ```text
//!   Lambda_f(t) = sum_{b: s_f < t_b <= t} sum_c ( e_c,b Delta_f,c,b - Delta_f,c,b^2 / 2 ) / s_c,b^2,
//!   e_b = z_b - yhat_0,b.
//! ```
//!
//! **Statistic.** For each alternative `a` (a mode `m`, or `previous`) the GLR over the change
//! times still held, `S_a(t) = max(0, max_{f in a} Lambda_f(t))`, and `r(t) = max_a S_a(t)` with
//! `best` the most likely alternative. `S_a` is the CUSUM of the known-signature alternatives
//! `H_{m,s}` against `H0` maximized over `s` on the fork grid (a fork older than
//! `fork_max_age_s`, or refuted with `Lambda_f < -refute`, is dropped). At an exact equilibrium
//! without noise `e = 0` and every increment is `-Delta^2/2 s^2 <= 0`: `r = 0`. The statistic is
//! updated at the end of each block and held over the block's samples, so an input changed at
//! sample `n` changes no output before `n`. The decision rule `threshold` on `r` is a GLR-CUSUM
//! test of "some other law" against "the intended law".
//!
//! **Guards.** Non-finite inputs are refused with [`crate::DetectError::NonFiniteInput`]. A
//! tracker copy that breaks down numerically is restored from its nearest healthy neighbour (its
//! own diagram kept), a fork that does is dropped, a non-finite ratio is never accumulated: no
//! NaN reaches the decision.

mod bank;
mod law;
pub mod observe;
mod settings;
pub mod tracker;

pub use bank::{Diagnostics, Family, NonlinearBank};
pub use law::{ModeModel, RampLaw};
pub use observe::{ChannelNoise, NoiseKind, ObservationMap};
pub use settings::NonlinearSettings;
