//! Shared helpers for the report tests: synthetic run, campaign and design directories, and
//! small parsers for the files that come out.
#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub const L: f64 = 1000.0;
pub const T_END: usize = 400;
pub const T_MODE: f64 = 150.0; // alpha 2 -> 1 (rain)
pub const T_EFF: f64 = 150.0; // DoS effective: sigma_applied stays 2
pub const T_SWITCH: f64 = 185.0; // supervisor commands 1
pub const J: f64 = 0.04;

/// A fresh, unique directory under the system temp dir.
pub fn fresh_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let d = std::env::temp_dir().join(format!(
        "rampguard-report-{tag}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn summary(detection: bool) -> String {
    let det = if detection {
        format!(
            r#","detection": {{"rule": "persistence(3)", "threshold": {J}, "first_alarm_s": 322.0, "delay_s": 172.0, "alarms_before_effective": 0, "detected": true}}"#
        )
    } else {
        String::new()
    };
    format!(
        r#"{{
  "scenario": "dos-synthetic",
  "seed": 42,
  "numerics": {{"dx": 20.0, "dt": 0.5, "order": 2, "cfl": 0.8}},
  "modes": [
    {{"id": 1, "v_f": 24.0, "rho_star": 0.12, "v_star": 6.0, "q_star": 0.72, "p_star": 18.0, "h": 0.33, "l": 0.5, "c": 0.66, "lambda1": 6.0, "lambda2": -12.0, "equilibrium_gap": 0.0, "k": 1.8, "k_crit": 3.88}},
    {{"id": 2, "v_f": 28.0, "rho_star": 0.12, "v_star": 7.0, "q_star": 0.84, "p_star": 21.0, "h": 0.33, "l": 0.5, "c": 0.66, "lambda1": 7.0, "lambda2": -14.0, "equilibrium_gap": 0.0, "k": 1.64, "k_crit": 2.66}}
  ],
  "conservation": {{"vehicles_start": 120.0, "vehicles_end": 131.5, "inflow": 340.2, "outflow": 328.7, "queue_start": 0.0, "queue_end": 0.0, "source": 0.0, "relative_error": 3.1e-15}},
  "attack": {{"kind": "DenialOfSwitching", "onset_s": 140.0, "effective_s": {T_EFF}}}{det},
  "impact": {{"peak_density_veh_per_km": 171.2, "min_spacing_m": 5.8}},
  "supervisor_switches": [{{"t": {T_SWITCH}, "from": 2, "to": 1}}],
  "warnings": ["synthetic data: <not> from a simulation & only for tests"]
}}"#
    )
}

pub fn timeseries(detection: bool) -> String {
    let mut s =
        String::from("t,alpha,sigma,sigma_applied,q_s,u_nominal,u_applied,q_in,y,y_meas,queue");
    if detection {
        s.push_str(",r,r_stat,zeta_1,zeta_2,best_detector,alarm");
    }
    s.push('\n');
    let t_vis = T_EFF + L / 6.0;
    for i in 0..=T_END {
        let t = i as f64;
        let alpha = if t < T_MODE { 2 } else { 1 };
        let sigma = if t < T_SWITCH { 2 } else { 1 };
        let sigma_applied = if t < T_EFF { sigma } else { 2 };
        let q_s = 0.6;
        let u_nom = if sigma == 2 { 0.24 } else { 0.12 } + 0.01 * (t / 30.0).sin();
        let u_app = if sigma_applied == 2 { 0.24 } else { 0.12 } + 0.01 * (t / 30.0).sin();
        let q_in = q_s + u_app;
        let y = 0.84 + 0.05 * ((t - T_MODE) / 40.0).tanh().max(0.0);
        let noise = 0.01 * ((t * 12.9898).sin() * 43758.5453).fract();
        let queue = 3.0 + 2.0 * (t / 50.0).sin().abs();
        write!(
            s,
            "{t},{alpha},{sigma},{sigma_applied},{q_s},{u_nom},{u_app},{q_in},{y},{},{queue}",
            y + noise
        )
        .unwrap();
        if detection {
            let z1 = 0.005 * (t / 7.0).sin() + if t > t_vis { 0.002 * (t - t_vis) } else { 0.0 };
            let z2 =
                0.08 + 0.01 * (t / 11.0).cos() + if t > t_vis { 0.001 * (t - t_vis) } else { 0.0 };
            let r = z1.abs().min(z2.abs());
            let r_stat = if t > t_vis { r * 1.1 } else { r * 0.9 };
            let best = if z1.abs() <= z2.abs() { 1 } else { 2 };
            let alarm = i32::from(r_stat > J);
            write!(s, ",{r},{r_stat},{z1},{z2},{best},{alarm}").unwrap();
        }
        s.push('\n');
    }
    s
}

pub fn fields() -> String {
    let mut s = String::from("t,x,rho,q,v\n");
    for it in 0..=(T_END / 2) {
        let t = 2.0 * it as f64;
        for ix in 0..=50 {
            let x = 20.0 * ix as f64;
            // A congestion wave entering at x = 0 after the attack, travelling downstream.
            let front = (t - T_EFF) * 6.0;
            let bump = if t > T_EFF && x < front {
                0.04 * (-(x / 400.0)).exp()
            } else {
                0.0
            };
            let rho = 0.12 + bump + 0.003 * (x / 130.0 + t / 45.0).sin();
            let v = 28.0 * (1.0 - rho / 0.16) + 0.5;
            writeln!(s, "{t},{x},{rho},{},{v}", rho * v).unwrap();
        }
    }
    s
}

pub fn write_run(dir: &Path, detection: bool, with_fields: bool) {
    std::fs::write(dir.join("summary.json"), summary(detection)).unwrap();
    std::fs::write(dir.join("timeseries.csv"), timeseries(detection)).unwrap();
    if with_fields {
        std::fs::write(dir.join("fields.csv"), fields()).unwrap();
    }
}

pub fn png_size(bytes: &[u8]) -> Option<(u32, u32)> {
    const MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    if bytes.len() < 24 || bytes[..8] != MAGIC || &bytes[12..16] != b"IHDR" {
        return None;
    }
    let w = u32::from_be_bytes(bytes[16..20].try_into().ok()?);
    let h = u32::from_be_bytes(bytes[20..24].try_into().ok()?);
    Some((w, h))
}

pub fn img_srcs(html: &str) -> Vec<String> {
    html.match_indices("<img src=\"")
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            rest[..rest.find('"').unwrap()].to_string()
        })
        .collect()
}

/// Every `<polyline ... points="...">` with its stroke colour and parsed points.
pub fn polylines(svg: &str) -> Vec<(String, Vec<(f64, f64)>)> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let i = tag.find(&key)? + key.len();
        Some(tag[i..i + tag[i..].find('"')?].to_string())
    };
    svg.match_indices("<polyline")
        .filter_map(|(i, _)| {
            let tag = &svg[i..i + svg[i..].find("/>")?];
            let stroke = attr(tag, "stroke")?;
            let pts = attr(tag, "points")?
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            Some((stroke, pts))
        })
        .collect()
}

/// Groups of the synthetic campaign: (name, cases, detected, delay centre [s], L/v* [s]).
pub const GROUPS: [(&str, usize, usize, f64, Option<f64>); 3] = [
    ("dos-rain", 40, 36, 210.0, Some(1000.0 / 6.0)),
    ("fdi-ramp", 40, 31, 120.0, Some(1000.0 / 7.0)),
    ("no-attack", 30, 0, 0.0, None),
];

/// A synthetic `campaign.json` (with or without `roc`).
pub fn campaign_json(with_roc: bool) -> String {
    let mut groups = Vec::new();
    for (i, (name, cases, det, centre, tt)) in GROUPS.iter().enumerate() {
        let rate = *det as f64 / *cases as f64;
        let far = [0.05, 0.075, 0.1][i];
        let delay = if *det > 0 {
            format!(
                r#"{{"min": {}, "p10": {}, "p50": {centre}, "p90": {}, "max": {}}}"#,
                centre - 40.0,
                centre - 25.0,
                centre + 30.0,
                centre + 55.0
            )
        } else {
            r#"{"min": null, "p10": null, "p50": null, "p90": null, "max": null}"#.into()
        };
        let tt = tt
            .map(|t| format!(r#", "transport_time_s": {t}"#))
            .unwrap_or_default();
        groups.push(format!(
            r#"{{"name": "{name}", "cases": {cases}, "detection_rate": {{"value": {rate}, "lo": {}, "hi": {}}}, "per_run_far": {{"value": {far}, "lo": {}, "hi": {}}}, "delay_s": {delay}, "misses": {}{tt}}}"#,
            (rate - 0.12).max(0.0),
            (rate + 0.08).min(1.0),
            (far - 0.04f64).max(0.0),
            far + 0.09,
            cases - det
        ));
    }
    let roc = if with_roc {
        let pts: Vec<String> = (0..=12)
            .map(|i| {
                let thr = 0.2 - 0.015 * i as f64;
                let fpr = (i as f64 / 12.0).powf(1.6);
                let tpr = 1.0 - (1.0 - fpr).powf(4.0);
                let tprc = 1.0 - (1.0 - fpr).powf(2.5);
                format!(
                    r#"{{"threshold": {thr}, "fpr": {fpr}, "tpr": {tpr}, "tpr_causal": {tprc}}}"#
                )
            })
            .collect();
        format!(
            r#""roc": [{}], "auc": 0.8, "auc_causal": 0.714,"#,
            pts.join(", ")
        )
    } else {
        String::new()
    };
    format!(
        r#"{{"name": "synthetic-campaign", "seed": 7, "groups": [{}], {roc} "timings": {{"cases": 110, "simulations": 220, "wall_s": 12.5, "cases_per_second": 8.8, "threads": 2}}}}"#,
        groups.join(", ")
    )
}

/// A synthetic `cases.csv`: one row per case, `delay_s` empty for misses.
pub fn cases_csv() -> String {
    let mut s = String::from("case,group,seed,detected,delay_s\n");
    let mut id = 0;
    for (name, cases, det, centre, _) in GROUPS {
        for i in 0..cases {
            let delay = if i < det {
                // Deterministic spread around the centre, skewed to the right.
                let u = ((i as f64 * 0.618_034).fract() - 0.5) * 2.0;
                format!("{}", centre + 40.0 * u + 15.0 * u * u)
            } else {
                String::new()
            };
            writeln!(s, "{id},{name},{},{},{delay}", 100 + i, u8::from(i < det)).unwrap();
            id += 1;
        }
    }
    s
}

/// Writes `campaign.json` and (optionally) `cases.csv` into `dir`.
pub fn write_campaign(dir: &Path, with_roc: bool, with_cases: bool) {
    std::fs::write(dir.join("campaign.json"), campaign_json(with_roc)).unwrap();
    if with_cases {
        std::fs::write(dir.join("cases.csv"), cases_csv()).unwrap();
    }
}

/// Synthetic modes: (id, name, k, k_crit_negative, vf_low, vf_high, Re s* at k).
pub const MODES: [(u32, &str, f64, f64, f64, f64, f64); 3] = [
    (1, "rainy", 1.8, 3.88, 5.19, 3.04, -0.0036),
    (2, "nominal", 1.64, 2.66, 3.2, 2.3, -0.0051),
    (3, "sunny", 1.5, 2.1, 2.6, 1.8, -0.0047),
];

/// The synthetic Re s*(k): crosses zero at k_crit.
pub fn locus_re(k: f64, kc: f64, re_at: f64, k_at: f64) -> f64 {
    // Linear through (k_at, re_at) and (kc, 0).
    re_at * (kc - k) / (kc - k_at)
}

/// A synthetic `design.json`; `root_locus` on the modes listed in `locus_for`.
pub fn design_json(locus_for: &[u32]) -> String {
    let modes: Vec<String> = MODES
        .iter()
        .map(|&(id, name, k, kc, lo, hi, re)| {
            let locus = if locus_for.contains(&id) {
                let pts: Vec<String> = (0..=40)
                    .map(|i| {
                        let kk = 5.0 * i as f64 / 40.0;
                        format!(r#"{{"k": {kk}, "re": {}}}"#, locus_re(kk, kc, re, k))
                    })
                    .collect();
                format!(r#", "root_locus": [{}]"#, pts.join(", "))
            } else {
                String::new()
            };
            format!(
                r#"{{"id": {id}, "name": "{name}", "k": {k}, "k_crit_negative": {kc}, "k_crit_positive": 1.0, "k_crit_negative_vf_low": {lo}, "k_crit_negative_vf_high": {hi}, "rightmost_eigenvalue": {{"re": {re}, "im": 0.0105}}, "spectral_abscissa": {re}, "stable": true, "sign": "Negative", "notes": []{locus}}}"#
            )
        })
        .collect();
    let mut theorem = Vec::new();
    for a in 1..=3 {
        for j in 1..=3 {
            for (cond, verdict) in [
                ("es_aurs", "fails"),
                ("robustness", if a == j { "holds" } else { "inconclusive" }),
                ("sensitivity", "fails"),
            ] {
                let margin = if verdict == "holds" { "0.0125" } else { "null" };
                theorem.push(format!(
                    r#"{{"alpha": {a}, "j": {j}, "condition": "{cond}", "verdict": "{verdict}", "reason": "synthetic <reason> for {cond} & pair", "margin": {margin}, "mu": null}}"#
                ));
            }
        }
    }
    let indices: Vec<String> = (1..=3)
        .map(|j| {
            format!(
                r#"{{"j": {j}, "cells": 100, "settling_time_s": 250.0, "discrete_abscissa": -0.0267, "robustness_gain": 38.4, "robustness_peak_omega": 0.0242, "sensitivity_index": 0.152, "sensitivity_omega": 0.0377, "dc_attack_gain": 0.1849, "dc_attack_gain_expected": 0.1865}}"#
            )
        })
        .collect();
    format!(
        r#"{{"sdp_enabled": false, "inputs": {{"sign": "Negative", "lambda": 0.0, "vf_half_width": 2.5, "detector_dx": 10.0}}, "modes": [{}], "theorem": [{}], "indices": [{}], "docs": "Theorem 1 as implemented: synthetic."}}"#,
        modes.join(", "),
        theorem.join(", "),
        indices.join(", ")
    )
}

/// Checks that `path` is an SVG of width `w` with a closing tag; returns its text.
pub fn assert_svg(path: &Path, w: u32) -> String {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let head = s.trim_start();
    assert!(
        head.starts_with("<svg") || head.starts_with("<?xml"),
        "{}",
        path.display()
    );
    assert!(s.trim_end().ends_with("</svg>"), "{}", path.display());
    assert!(s.contains(&format!("width=\"{w}\"")), "{}", path.display());
    s
}

/// Every `<img src>` of the page at `html` exists relative to it; returns the sources.
pub fn assert_img_refs_exist(html: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(html).unwrap();
    let srcs = img_srcs(&text);
    for s in &srcs {
        assert!(s.starts_with("plots/"), "{s}");
        assert!(html.parent().unwrap().join(s).is_file(), "missing {s}");
    }
    srcs
}
