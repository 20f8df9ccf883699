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
    ("day", include_str!("../../../scenarios/day.toml")),
    (
        "day-sensors",
        include_str!("../../../scenarios/day-sensors.toml"),
    ),
];

/// The presets that simulate a whole day (24 h): tests run them shortened
/// (`numerics.t_end`), never in full.
pub const DAY_PRESETS: &[&str] = &["day", "day-sensors"];

/// The preset names, the default first.
pub fn names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// The presets `name` is probably a misspelling of: those at the smallest edit distance
/// (optimal string alignment, case ignored: one insertion, deletion, substitution or
/// transposition of neighbours each) when it is at most 2 and under half of `name`'s length;
/// empty when `name` is a preset or near none.
pub fn suggest(name: &str) -> Vec<&'static str> {
    if get(name).is_some() {
        return Vec::new();
    }
    let lower = name.to_lowercase();
    let scored: Vec<(usize, &'static str)> = names()
        .into_iter()
        .map(|n| (edit_distance(&lower, n), n))
        .filter(|&(d, _)| d <= 2 && 2 * d < lower.chars().count())
        .collect();
    let Some(best) = scored.iter().map(|s| s.0).min() else {
        return Vec::new();
    };
    scored
        .into_iter()
        .filter(|s| s.0 == best)
        .map(|s| s.1)
        .collect()
}

/// The optimal-string-alignment distance of `a` and `b` (Levenshtein plus the transposition of
/// two neighbours), over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = v;
        }
    }
    d[a.len()][b.len()]
}

/// The TOML text of preset `name`.
pub fn get(name: &str) -> Option<&'static str> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}
