//! The preset scenarios, embedded from `scenarios/*.toml`.
//!
//! Each file is a complete scenario carrying the paper's three (equilibrium) modes, segment and
//! ramp gains; the comments in each file explain its choices.

/// The preset run when none is named: case study II (FDI) watched by a loop detector at 100 m
/// and the outlet, with the nonlinear detector, the one that finds the attack (README's table);
/// `fdi` is the same case with the paper's outlet-only backstepping bank.
pub const DEFAULT_PRESET: &str = "fdi-sensors";

const PRESETS: &[(&str, &str)] = &[
    (
        "fdi-sensors",
        include_str!("../../../scenarios/fdi-sensors.toml"),
    ),
    ("fdi", include_str!("../../../scenarios/fdi.toml")),
    ("dos", include_str!("../../../scenarios/dos.toml")),
    ("nominal", include_str!("../../../scenarios/nominal.toml")),
    ("rain", include_str!("../../../scenarios/rain.toml")),
    (
        "equilibrium",
        include_str!("../../../scenarios/equilibrium.toml"),
    ),
    ("mode1", include_str!("../../../scenarios/mode1.toml")),
    ("mode2", include_str!("../../../scenarios/mode2.toml")),
    ("mode3", include_str!("../../../scenarios/mode3.toml")),
    (
        "paper-table",
        include_str!("../../../scenarios/paper-table.toml"),
    ),
    (
        "dos-sensors",
        include_str!("../../../scenarios/dos-sensors.toml"),
    ),
];

/// The preset names, the default first.
pub fn names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// The TOML text of preset `name`.
pub fn get(name: &str) -> Option<&'static str> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}
