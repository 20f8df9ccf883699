//! `rampguard presets [NAME]`: list the presets, or print one as TOML.

use rampguard_sim::{DEFAULT_PRESET, Scenario, ScenarioError, presets};

use crate::failure::Failure;
use crate::print::{Out, say};

pub fn presets(name: Option<String>) -> Result<(), Failure> {
    let mut o = Out::stdout();
    match name {
        Some(n) => {
            let text =
                presets::get(&n).ok_or_else(|| Failure::from(ScenarioError::unknown_preset(&n)))?;
            o.text(format_args!("{text}"));
        }
        None => {
            for n in presets::names() {
                let s = Scenario::load(n)?;
                let default = if n == DEFAULT_PRESET {
                    " (default)"
                } else {
                    ""
                };
                say!(o, "{n:<12} {}{default}", s.description);
            }
        }
    }
    o.finish()
}
