//! # rampguard-design
//!
//! Design checks of the detector bank, from plain inputs (no dependency on the sim crate):
//!
//! 1. closed-loop stability of each mode under the ramp law (rightmost root, critical gains of
//!    both signs, also about the equilibria of `v_f -+ dv_f`), via `rampguard_model::stability`;
//! 2. Theorem 1 of the paper, literally, for every pair `(alpha, j)`: structural verdicts without
//!    a solver, an SDP search of the free `mu` behind the `sdp` feature (`sdp`);
//! 3. measured indices of the matched detectors on the discretized error system ([`indices`]);
//! 4. a report ([`DesignReport`], `design.json`, `design.md`).

pub mod indices;
pub mod nullable;
#[cfg(feature = "sdp")]
pub mod sdp;
pub mod theorem;

// The system OpenBLAS that clarabel's SDP cone links against.
#[cfg(feature = "sdp")]
extern crate openblas_src as _;

use std::collections::BTreeMap;
use std::path::Path;

use rampguard_detect::GainKind;
use rampguard_model::stability::{RootSearch, critical_gain, rightmost_root, spectral_abscissa};
use rampguard_model::{FeedbackSign, ModeConstants, Segment, TrafficMode};
use serde::{Deserialize, Serialize};

pub use indices::{ErrorSystem, Indices, measure};
pub use theorem::{Mu, PairConstants, Verdict};

/// Errors of the design report.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// Invalid model input.
    #[error(transparent)]
    Model(#[from] rampguard_model::ModelError),
    /// Stability analysis failed.
    #[error(transparent)]
    Stability(#[from] rampguard_model::StabilityError),
    /// One ramp gain per mode is needed.
    #[error("gains has {gains} entries for {modes} modes")]
    GainCount {
        /// Gains given.
        gains: usize,
        /// Modes given.
        modes: usize,
    },
    /// The detector grid for the measured indices.
    #[error("detector_dx = {dx} must be finite and > 0")]
    DetectorDx {
        /// The cell size given \[m\].
        dx: f64,
    },
    /// The report could not be serialized.
    #[error("design.json: {0}")]
    Json(#[from] serde_json::Error),
    /// Writing the report failed.
    #[error("writing {path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
}

/// Settings of the Theorem 1 search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchSettings {
    /// Grid of `mu1` (enters only `0 <= mu1 k3 <= Ups7`).
    pub mu1: Vec<f64>,
    /// Grid of `mu2`, as multiples of `v~ = v*/L` [1/s].
    pub mu2_over_v: Vec<f64>,
    /// Grid of `mu3`.
    pub mu3: Vec<f64>,
    /// Grid of `mu15`, `mu16`, `mu20` (they enter `Lambda_2` through reciprocals).
    pub mu_recip: Vec<f64>,
    /// Lower bound imposed on every other free `mu_i` (the theorem only asks `mu_i > 0`).
    pub mu_floor: f64,
    /// Upper bound on `Upsilon_6` in the sensitivity search.
    pub ups6_cap: f64,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            mu1: vec![1e-2, 1.0, 1e2],
            mu2_over_v: vec![0.01, 0.1, 1.0],
            mu3: vec![1e-2, 1.0, 1e2],
            mu_recip: vec![0.1, 10.0],
            mu_floor: 1e-4,
            ups6_cap: 1e3,
        }
    }
}

/// Plain inputs of [`design_report`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignInputs {
    /// The segment.
    pub segment: Segment,
    /// The admissible modes.
    pub modes: Vec<TrafficMode>,
    /// Ramp gain `k` of each mode (same order as `modes`).
    pub gains: Vec<f64>,
    /// Sign of the ramp feedback.
    pub sign: FeedbackSign,
    /// Free-flow speed uncertainty `dv_f` [m/s] (critical gains also about `v_f -+ dv_f`).
    pub vf_half_width: f64,
    /// Detector grid width \[m\] for the measured indices.
    pub detector_dx: f64,
    /// Observer gains.
    pub kind: GainKind,
    /// Target boundary coefficient `lambda`.
    pub lambda: f64,
    /// Theorem 1 search settings.
    pub search: SearchSettings,
}

impl DesignInputs {
    /// The paper's modes and gains, negative feedback, `dv_f = 2.5`, `dx = 10 m`, derived gains,
    /// `lambda = 0`.
    pub fn paper() -> Self {
        Self {
            segment: rampguard_model::samples::paper_segment(),
            modes: rampguard_model::samples::paper_modes(),
            gains: rampguard_model::samples::PAPER_GAINS.to_vec(),
            sign: FeedbackSign::Negative,
            vf_half_width: rampguard_model::samples::PAPER_VF_UNCERTAINTY,
            detector_dx: 10.0,
            kind: GainKind::Derived,
            lambda: 0.0,
            search: SearchSettings::default(),
        }
    }
}

/// A complex number for the JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ComplexValue {
    /// Real part (`null` in the JSON when not finite).
    #[serde(with = "nullable")]
    pub re: f64,
    /// Imaginary part (`null` in the JSON when not finite).
    #[serde(with = "nullable")]
    pub im: f64,
}

/// Per-mode entry of the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeEntry {
    /// Mode id.
    pub id: u32,
    /// Mode name.
    pub name: String,
    /// Ramp gain examined.
    pub k: f64,
    /// Critical gain, negative feedback `U = -k (y - q*)` (`null`: none below the search cap 10).
    pub k_crit_negative: Option<f64>,
    /// Critical gain, the paper's printed sign `U = +k (y - q*)`.
    pub k_crit_positive: Option<f64>,
    /// Critical gain, negative feedback, about the equilibrium of `v_f - dv_f`.
    pub k_crit_negative_vf_low: Option<f64>,
    /// Same about `v_f + dv_f`.
    pub k_crit_negative_vf_high: Option<f64>,
    /// Critical gain, paper's sign, about `v_f - dv_f`.
    pub k_crit_positive_vf_low: Option<f64>,
    /// Same about `v_f + dv_f`.
    pub k_crit_positive_vf_high: Option<f64>,
    /// Rightmost root of the characteristic function at `k` with the chosen sign [1/s].
    pub rightmost_eigenvalue: ComplexValue,
    /// Spectral abscissa (incl. the neutral chain) at `k` [1/s] (`null` in the JSON when not
    /// finite).
    #[serde(with = "nullable")]
    pub spectral_abscissa: f64,
    /// `spectral_abscissa < 0`.
    pub stable: bool,
    /// Sign used for `rightmost_eigenvalue`/`stable`.
    pub sign: FeedbackSign,
    /// The mode constants (SI).
    pub constants: ModeConstants,
    /// Rightmost real part of the characteristic roots against the gain, with the chosen sign:
    /// 13 gains from 0 to 1.5 max(k, k_crit) (the curve crosses 0 at k_crit).
    pub root_locus: Vec<LocusPoint>,
    /// Warnings (gain outside the stable range, nulls and why).
    pub notes: Vec<String>,
}

/// One point of a root locus.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocusPoint {
    /// Gain.
    pub k: f64,
    /// Spectral abscissa at `k` [1/s].
    pub re: f64,
}

/// The design report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignReport {
    /// Inputs.
    pub inputs: DesignInputs,
    /// Per mode.
    pub modes: Vec<ModeEntry>,
    /// Theorem 1 verdicts per `(alpha, j, condition)`.
    pub theorem: Vec<Verdict>,
    /// Measured indices of the matched detectors.
    pub indices: Vec<Indices>,
    /// Whether the SDP search was compiled in.
    pub sdp_enabled: bool,
    /// Every choice made to fill the paper's gaps (for docs/DEVIATIONS.md).
    pub docs: String,
}

/// The choices made to fill the gaps of Theorem 1 (printed in the report).
pub const DOCS: &str = "\
Theorem 1 as implemented (rampguard-design):
- Space is nondimensionalized, x~ = x/L: L~ = 1, speeds v~ = v*/L and gamma p~ = gamma p*/L in 1/s, time in s; h, l, c, k3, tau v*/L unchanged; L^2/(tau gamma p*)^2 is the same number. The weights e^{+-x}, e^{L}, e^{2L} then live on [0, 1] (errata 7).
- xi = e^{L~} - 1 = e - 1 (the appendix's choice that makes Ups23 = 0); 'xi^j' in Ups11 is this xi.
- theta_* are plant-minus-detector mismatches: theta_c = c^alpha - c^j, theta_l = l^alpha - l^j (likewise v, h, beta, q); theta_k = theta_l - k3^j theta_c, the mismatch in the backstepped boundary condition psi(L) = lambda phi(L) + theta_k What(L) that follows from (BC_omegaErr2) with zeta = c^alpha omega(L) + theta_c What(L). For alpha = j all vanish and theta_k^2/theta_c^2 := 0 (never 0/0); theta_c = 0 != theta_k would make Ups15 infinite (robustness fails).
- lambda^{alpha,j} in Ups8 is l^alpha - c^alpha k3^j (errata 6: lambda = l - c k3); for alpha = j it is the design lambda. k3^j is the scalar of detector j (BacksteppingGains).
- ||k1^j||^2, ||k2^j||^2 are L2 norms over x~ in [0, 1] of detector j's gains (midpoint rule, 2000 cells).
- Ups16 = c^2/mu20 - 1/mu15 - 1/mu16 (appendix: mu15^-1 + mu16^-1 = c^2/mu20 - Ups16); mu20 is one more free parameter.
- Upsilon_5, Upsilon_6 are decision variables; the three conditions share no variable except mu2, mu3, so each is searched alone: robustness minimizes Ups5, sensitivity maximizes Ups6 (together: minimize Ups5 - Ups6).
- mu1 enters only the ES/AURS bound; mu2, mu3 (in Ups7, Ups8, Ups15) and mu15, mu16, mu20 (reciprocals in Ups16) are gridded; for fixed values the rest is an LMI (Ups_theta = max(...) via an epigraph variable t, exact). The theorem only asks mu_i > 0; the search imposes mu_i >= mu_floor.
- ES & AURS (0 <= mu1 k3 <= Ups7) is scalar and decided without a solver: Ups7 real needs v~ - mu2/e - c^2 e > 0 with mu2 > 0, i.e. v~ > c^2 e; then small mu1 works iff k3 >= 0.
- Sensitivity (Lambda_2 <= 0) is decided structurally: its (2,2) entry Ups17 = mu12 v~ + Ups6 + mu15 > 0 for all admissible parameters (errata 8), so no mu makes Lambda_2 negative semidefinite. (The proof's own D_2 carries -Ups6 - mu15 there: the printed Lambda_2 = B_2 - D_2 has a sign slip; not repaired here.) With the sdp feature the SDP is also run as a cross-check and must be infeasible.
- Robustness (Lambda_1 <= 0, diagonal) needs the SDP (feature sdp); without it the verdict is inconclusive. Lambda_1 only bounds Ups5 from below by the free mu's, so Ups5 scales with mu_floor: as printed the condition certifies nothing about the size of Ups5 (the reciprocal terms 1/(2 mu17), 1/(2 mu20) of Ups20 that would couple them were dropped from the theorem).
- A verdict 'holds' is re-checked by plugging the reported mu back in (eigenvalues of Lambda with nalgebra); the reported Ups5 is the optimum times (1 + 1e-3) so the certificate has a strict margin.
Measured indices (matched pair alpha = j): first-order upwind semi-discrete error system in SI units; B_eta = sqrt(n) I measures eta in L2 over x~ = x/L (gain in s); the sensitivity index is min |G_delta(i w)| over 2 pi/600 <= w <= 2 pi v*/L; the DC gain is compared with c/(1 + h lambda) (= c for lambda = 0).
";

fn mode_entry(inp: &DesignInputs, mode: &TrafficMode, k: f64) -> Result<ModeEntry, DesignError> {
    use FeedbackSign::{Negative, Paper};
    let seg = &inp.segment;
    let c0 = mode.constants(seg, 0.0)?;
    let dv = inp.vf_half_width;
    let cm = mode.constants(seg, -dv)?;
    let cp = mode.constants(seg, dv)?;
    let search = RootSearch::default();
    let rr = rightmost_root(&c0, k, inp.sign, &search)?;
    let sa = spectral_abscissa(&c0, k, inp.sign, &search)?;
    let kn = critical_gain(&c0, Negative)?;
    let kp = critical_gain(&c0, Paper)?;
    let (knl, knh) = (critical_gain(&cm, Negative)?, critical_gain(&cp, Negative)?);
    let (kpl, kph) = (critical_gain(&cm, Paper)?, critical_gain(&cp, Paper)?);
    let mut notes = Vec::new();
    for (name, v) in [
        ("k_crit_negative", kn),
        ("k_crit_positive", kp),
        ("k_crit_negative_vf_low", knl),
        ("k_crit_negative_vf_high", knh),
        ("k_crit_positive_vf_low", kpl),
        ("k_crit_positive_vf_high", kph),
    ] {
        if v.is_none() {
            notes.push(format!("{name} = null: stable for every scanned k <= 10"));
        }
    }
    let stable = sa < 0.0;
    if !stable {
        notes.push(format!(
            "gain k = {k} is OUTSIDE the stable range with sign {} (spectral abscissa {sa:.4e} >= 0)",
            inp.sign.name()
        ));
    }
    let kc = match inp.sign {
        Negative => [kn, knl, knh],
        Paper => [kp, kpl, kph],
    };
    for (lab, kcv) in ["nominal v_f", "v_f - dv_f", "v_f + dv_f"].iter().zip(kc) {
        if let Some(kc) = kcv
            && k >= kc
        {
            notes.push(format!(
                "gain k = {k} >= k_crit = {kc:.6} ({lab}, sign {}): outside the stable range",
                inp.sign.name()
            ));
        }
    }
    let k_end = 1.5
        * match inp.sign {
            Negative => kn,
            Paper => kp,
        }
        .unwrap_or(k)
        .max(k);
    let mut root_locus = Vec::with_capacity(13);
    for i in 0..13 {
        let ki = k_end * i as f64 / 12.0;
        if let Ok(re) = spectral_abscissa(&c0, ki, inp.sign, &search)
            && re.is_finite()
        {
            root_locus.push(LocusPoint { k: ki, re });
        }
    }
    Ok(ModeEntry {
        id: mode.id,
        name: mode.name.clone(),
        k,
        root_locus,
        k_crit_negative: kn,
        k_crit_positive: kp,
        k_crit_negative_vf_low: knl,
        k_crit_negative_vf_high: knh,
        k_crit_positive_vf_low: kpl,
        k_crit_positive_vf_high: kph,
        rightmost_eigenvalue: ComplexValue {
            re: rr.s.re,
            im: rr.s.im,
        },
        spectral_abscissa: sa,
        stable,
        sign: inp.sign,
        constants: c0,
        notes,
    })
}

/// Robustness verdict for one pair (SDP search when compiled with `sdp`).
pub fn robustness_verdict(p: &PairConstants, s: &SearchSettings) -> Verdict {
    if let Some(v) = theorem::robustness_structural(p) {
        return v;
    }
    #[cfg(feature = "sdp")]
    {
        robustness_search(p, s)
    }
    #[cfg(not(feature = "sdp"))]
    {
        let _ = s;
        Verdict {
            alpha: p.alpha,
            j: p.j,
            condition: "robustness".into(),
            verdict: "inconclusive".into(),
            reason: "needs the SDP search (build with --features sdp). No structural obstruction: \
                     Lambda_1 is diagonal, (1,1) = mu4 - Ups8bar needs Ups8bar > 0 (true for small mu2, mu3), \
                     the other entries only bound the free Ups5 from below"
                .into(),
            margin: None,
            mu: None,
        }
    }
}

#[cfg(feature = "sdp")]
fn robustness_search(p: &PairConstants, s: &SearchSettings) -> Verdict {
    use sdp::{ROBUST_VARS, SdpOutcome, robustness_sdp};
    let mut best: Option<(f64, Mu)> = None;
    let mut infeasible = 0usize;
    let mut failed = Vec::new();
    let mut tried = 0usize;
    for &m2 in &s.mu2_over_v {
        for &m3 in &s.mu3 {
            let mu2 = m2 * p.v;
            tried += 1;
            match robustness_sdp(p, mu2, m3, s.mu_floor) {
                SdpOutcome::Solved { x, .. } => {
                    let mut mu = Mu::uniform(1.0);
                    mu.mu[2] = mu2;
                    mu.mu[3] = m3;
                    for (name, val) in ROBUST_VARS.iter().zip(&x) {
                        if let Some(i) = name.strip_prefix("mu") {
                            let i: usize = i.parse().unwrap_or(0);
                            mu.mu[i] = val.max(s.mu_floor);
                        }
                    }
                    mu.ups5 = x[0] * (1.0 + 1e-3);
                    let Some(d) = theorem::lambda1_diag(p, &mu) else {
                        continue;
                    };
                    let mx = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    if mx <= 0.0 && best.as_ref().is_none_or(|b| mu.ups5 < b.1.ups5) {
                        best = Some((-mx, mu));
                    } else if mx > 0.0 {
                        failed.push(format!(
                            "mu2={mu2:.2e},mu3={m3:.2e}: plug-back max eig {mx:.2e} > 0"
                        ));
                    }
                }
                SdpOutcome::Infeasible => infeasible += 1,
                SdpOutcome::Failed(e) => failed.push(e),
            }
        }
    }
    let base = |verdict: &str, reason: String| Verdict {
        alpha: p.alpha,
        j: p.j,
        condition: "robustness".into(),
        verdict: verdict.into(),
        reason,
        margin: None,
        mu: None,
    };
    match best {
        Some((margin, mu)) => {
            let mut v = base(
                "holds",
                format!(
                    "SDP (clarabel) feasible on {}/{tried} grid points of (mu2, mu3); minimal Ups5 = {:.4e} \
                     with all other mu >= mu_floor = {:.1e} (Ups5 scales with mu_floor: Lambda_1 only bounds it from below); \
                     plug-back: lambda_max(Lambda_1) = {:.3e}",
                    tried - infeasible - failed.len(),
                    mu.ups5,
                    s.mu_floor,
                    -margin
                ),
            );
            v.margin = Some(margin);
            v.mu = Some(mu.to_map(&[2, 3, 4, 5, 6, 7, 8, 10, 11, 13, 14], true, false));
            v
        }
        None if infeasible == tried => base(
            "fails",
            format!(
                "SDP infeasible at every grid point of (mu2, mu3) ({tried}); (1,1) = mu4 - Ups8bar needs Ups8bar >= mu4 >= mu_floor = {:.1e} (the grid or the floor may be too coarse)",
                s.mu_floor
            ),
        ),
        None => base(
            "inconclusive",
            format!(
                "no certificate: {infeasible}/{tried} infeasible, solver trouble: {}",
                failed.join("; ")
            ),
        ),
    }
}

/// Sensitivity verdict: structural (with `sdp`, cross-checked by the SDP).
pub fn sensitivity_verdict(p: &PairConstants, s: &SearchSettings) -> Verdict {
    #[allow(unused_mut)]
    let mut v = theorem::sensitivity_structural(p);
    #[cfg(feature = "sdp")]
    {
        use sdp::{SdpOutcome, sensitivity_sdp};
        let (mut inf, mut tot, mut other) = (0usize, 0usize, Vec::new());
        for &m2 in &s.mu2_over_v {
            for &m3 in &s.mu3 {
                for &a in &s.mu_recip {
                    for &b in &s.mu_recip {
                        for &c in &s.mu_recip {
                            tot += 1;
                            match sensitivity_sdp(p, m2 * p.v, m3, a, b, c, s.mu_floor, s.ups6_cap)
                            {
                                SdpOutcome::Infeasible => inf += 1,
                                SdpOutcome::Solved { .. } => {
                                    other.push("SOLVED (contradicts the structural verdict)".into())
                                }
                                SdpOutcome::Failed(e) => other.push(e),
                            }
                        }
                    }
                }
            }
        }
        v.reason.push_str(&format!(
            ". SDP cross-check (clarabel): primal infeasible at {inf}/{tot} grid points of (mu2, mu3, mu15, mu16, mu20)"
        ));
        if !other.is_empty() {
            other.dedup();
            v.reason
                .push_str(&format!("; other outcomes: {}", other.join(", ")));
        }
    }
    #[cfg(not(feature = "sdp"))]
    let _ = s;
    v
}

/// Build the design report.
pub fn design_report(inp: &DesignInputs) -> Result<DesignReport, DesignError> {
    if inp.gains.len() != inp.modes.len() {
        return Err(DesignError::GainCount {
            gains: inp.gains.len(),
            modes: inp.modes.len(),
        });
    }
    if !(inp.detector_dx > 0.0 && inp.detector_dx.is_finite()) {
        return Err(DesignError::DetectorDx {
            dx: inp.detector_dx,
        });
    }
    let mut modes = Vec::new();
    let mut consts = Vec::new();
    for (m, &k) in inp.modes.iter().zip(&inp.gains) {
        modes.push(mode_entry(inp, m, k)?);
        consts.push(m.constants(&inp.segment, 0.0)?);
    }
    let ids: Vec<(u32, ModeConstants)> = inp
        .modes
        .iter()
        .map(|m| m.id)
        .zip(consts.iter().copied())
        .collect();
    let mut theorem = Vec::new();
    for p in PairConstants::all_pairs(&ids, inp.kind, inp.lambda) {
        theorem.push(theorem::es_aurs(&p));
        theorem.push(robustness_verdict(&p, &inp.search));
        theorem.push(sensitivity_verdict(&p, &inp.search));
    }
    let indices = inp
        .modes
        .iter()
        .zip(&consts)
        .map(|(m, c)| measure(m.id, c, inp.kind, inp.lambda, inp.detector_dx))
        .collect();
    let mut r = DesignReport {
        inputs: inp.clone(),
        modes,
        theorem,
        indices,
        sdp_enabled: cfg!(feature = "sdp"),
        docs: DOCS.to_string(),
    };
    r.sanitize();
    Ok(r)
}

impl DesignReport {
    /// Replace any non-finite number by `None` (with a note) so the JSON has no NaN/inf.
    fn sanitize(&mut self) {
        for v in &mut self.theorem {
            if let Some(m) = v.margin
                && !m.is_finite()
            {
                v.margin = None;
                v.reason.push_str(" [margin not finite: null]");
            }
            if let Some(mu) = &mut v.mu {
                mu.retain(|_, x| x.is_finite());
            }
        }
    }

    /// The JSON value of the report: the report itself (non-finite numbers as `null`, see
    /// [`nullable`]; it deserializes back into a [`DesignReport`]) plus a `units` note.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or(serde_json::Value::Null);
        v["units"] = serde_json::json!({
            "theorem": "space nondimensionalized x~ = x/L (L~ = 1, speeds in 1/s), time in s",
            "indices": "SI; robustness_gain in s with eta measured in L2 over x/L",
        });
        v
    }

    /// Markdown summary.
    pub fn to_markdown(&self) -> String {
        let f = |x: Option<f64>| x.map_or("null".to_string(), |v| format!("{v:.6}"));
        let mut s = String::from("# Design report\n\n");
        s.push_str(&format!(
            "sign {}, gain kind {}, lambda = {}, detector dx = {} m, dv_f = {} m/s, sdp = {}\n\n",
            self.inputs.sign.name(),
            self.inputs.kind.name(),
            self.inputs.lambda,
            self.inputs.detector_dx,
            self.inputs.vf_half_width,
            self.sdp_enabled
        ));
        s.push_str("## Modes\n\n| id | name | v* | h | l | c | k | k_crit (-) | k_crit (+) | k_crit (-) v_f-dv | k_crit (-) v_f+dv | rightmost root | stable |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for m in &self.modes {
            let c = &m.constants;
            s.push_str(&format!(
                "| {} | {} | {:.3} | {:.4} | {:.5} | {:.5} | {} | {} | {} | {} | {} | {:.5} {:+.5}i | {} |\n",
                m.id,
                m.name,
                c.v_star,
                c.h,
                c.l,
                c.c,
                m.k,
                f(m.k_crit_negative),
                f(m.k_crit_positive),
                f(m.k_crit_negative_vf_low),
                f(m.k_crit_negative_vf_high),
                m.rightmost_eigenvalue.re,
                m.rightmost_eigenvalue.im,
                m.stable
            ));
        }
        for m in &self.modes {
            for n in &m.notes {
                s.push_str(&format!("- mode {}: {n}\n", m.id));
            }
        }
        s.push_str("\n## Theorem 1\n\n| alpha | j | condition | verdict | margin | mu | reason |\n|---|---|---|---|---|---|---|\n");
        for v in &self.theorem {
            let mu = v.mu.as_ref().map_or("".into(), |m| {
                m.iter()
                    .map(|(k, x)| format!("{k}={x:.3e}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            });
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} |\n",
                v.alpha,
                v.j,
                v.condition,
                v.verdict,
                v.margin.map_or("".into(), |m| format!("{m:.3e}")),
                mu,
                v.reason.replace('|', "/")
            ));
        }
        s.push_str("\n## Measured indices (matched detectors)\n\n| j | cells | settling time [s] | discrete abscissa [1/s] | robustness gain [s] (peak w) | sensitivity index (w) | DC attack gain (expected) |\n|---|---|---|---|---|---|---|\n");
        for i in &self.indices {
            s.push_str(&format!(
                "| {} | {} | {:.2} | {:.5e} | {:.5} ({:.4}) | {:.5} ({:.4}) | {:.6} ({:.6}) |\n",
                i.j,
                i.cells,
                i.settling_time_s,
                i.discrete_abscissa,
                i.robustness_gain,
                i.robustness_peak_omega,
                i.sensitivity_index,
                i.sensitivity_omega,
                i.dc_attack_gain,
                i.dc_attack_gain_expected
            ));
        }
        s.push_str("\n## Choices (docs/DEVIATIONS.md)\n\n```text\n");
        s.push_str(&self.docs);
        s.push_str("```\n");
        s
    }

    /// Write `design.json` and `design.md` into `dir` (created if needed).
    pub fn write(&self, dir: &Path) -> Result<(), DesignError> {
        let io = |p: &Path| {
            let path = p.display().to_string();
            move |source| DesignError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let j = dir.join("design.json");
        let text = serde_json::to_string_pretty(&self.to_json())?;
        std::fs::write(&j, text).map_err(io(&j))?;
        let m = dir.join("design.md");
        std::fs::write(&m, self.to_markdown()).map_err(io(&m))?;
        Ok(())
    }
}

/// Map of named values, re-exported for tests.
pub type NamedValues = BTreeMap<String, f64>;
