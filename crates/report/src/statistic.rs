//! What a run's detection statistic is, by the detector kind that made it
//! (`summary.detection.detector`): its name, its formula and its unit, as the plots and the
//! page label it.
//!
//! - `backstepping` (the paper's bank): `r = min_j |zeta_j|`, the smallest observer output
//!   error, a flow [veh/s]; its components are the `zeta_j` columns.
//! - `nonlinear` (the hypothesis bank): `r = max_a S_a`, the GLR-CUSUM over the alternatives `a`
//!   (a mode's law, or the previous mode's), a log-likelihood ratio (natural log, no unit); its
//!   components are the `llr_*` columns, one `S_a` each.

use rampguard_detect::DetectorKind;

/// The statistic of one detector kind (`None`: a summary that does not name its detector).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Statistic(pub Option<DetectorKind>);

impl Statistic {
    /// The statistic of the detector named `detector` in `summary.json` (an unknown or empty
    /// name gives the generic labels).
    pub fn of(detector: &str) -> Self {
        Self(
            DetectorKind::all()
                .into_iter()
                .find(|k| k.name() == detector),
        )
    }

    /// The legend label of `r`, with its formula.
    pub fn label(self) -> &'static str {
        match self.0 {
            Some(DetectorKind::Backstepping) => "residual r = min\u{2c7c} |\u{3b6}\u{2c7c}|",
            Some(DetectorKind::Nonlinear) => {
                "GLR statistic r = max\u{2090} S\u{2090} (log-likelihood ratio)"
            }
            None => "detection statistic r",
        }
    }

    /// The unit of `r` and of the threshold, as the page shows it in brackets.
    pub fn unit(self) -> &'static str {
        match self.0 {
            Some(DetectorKind::Backstepping) => "veh/s",
            Some(DetectorKind::Nonlinear) => "log-likelihood ratio",
            None => "as r",
        }
    }

    /// The y-axis description of a panel of `r`.
    pub fn axis(self) -> String {
        match self.0 {
            Some(DetectorKind::Backstepping) => "residual r [veh/s]".into(),
            Some(DetectorKind::Nonlinear) => "GLR statistic r [log-likelihood ratio]".into(),
            None => "detection statistic r".into(),
        }
    }

    /// The timeseries column prefix of the components and the caption and axis of their panel.
    pub fn components(self) -> Option<Components> {
        match self.0 {
            Some(DetectorKind::Backstepping) | None => Some(Components {
                prefix: "zeta_",
                caption: "Observer output errors |\u{3b6}\u{2c7c}| of the detector bank",
                axis: "|\u{3b6}\u{2c7c}| [veh/s]",
                absolute: true,
            }),
            Some(DetectorKind::Nonlinear) => Some(Components {
                prefix: "llr_",
                caption: "GLR statistic S\u{2090} per alternative law a (r is the largest)",
                axis: "S\u{2090} [log-likelihood ratio]",
                absolute: false,
            }),
        }
    }
}

/// The component columns of a statistic and how their panel is labelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Components {
    /// Column prefix (`zeta_`, `llr_`).
    pub prefix: &'static str,
    /// Panel caption.
    pub caption: &'static str,
    /// y-axis description.
    pub axis: &'static str,
    /// Plot the absolute values (the observer errors are signed; `r` is the smallest size).
    pub absolute: bool,
}

/// The legend label of component column `name` (after its prefix): `|ζ₁| (detector 1)` for
/// `zeta_1`, `S(mode 2)` for `llr_mode2`, `S(previous)` for `llr_previous`.
pub fn component_label(c: &Components, name: &str) -> String {
    if c.absolute {
        match name.parse::<usize>() {
            Ok(j) => format!("|\u{3b6}{}| (detector {j})", crate::format::subscript(j)),
            Err(_) => format!("|{}{name}|", c.prefix),
        }
    } else {
        match name.strip_prefix("mode") {
            Some(id) => format!("S(mode {id})"),
            None => format!("S({name})"),
        }
    }
}
