//! The text of `timeseries.csv` and `fields.csv`, row by row, appended to a byte buffer: one
//! formatting for the in-memory writer ([`super::write_outputs`]) and the streaming one
//! ([`super::RunStream`]), so both write the same bytes.

use rampguard_detect::Hypothesis;

use crate::simulation::{FieldSample, RunResult, Sample};

/// The header row of `fields.csv`.
pub const FIELDS_HEADER: &str = "t,x,rho,q,v\n";

/// Appends a number: its shortest round-trip text, as Rust's `{}` of `f64` writes it (`1`,
/// `0.5`, `0.0000001`, `12345678901234567000`; through [`super::num::push_f64`]); a non-finite
/// value (never expected) as an empty cell.
#[inline]
pub(crate) fn push_num(out: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        super::num::push_f64(out, v);
    }
}

/// Appends an unsigned integer (a mode id) in decimal.
#[inline]
fn push_u32(out: &mut Vec<u8>, v: u32) {
    let mut digits = [0u8; 10];
    let mut i = digits.len();
    let mut v = v;
    loop {
        i -= 1;
        digits[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.extend_from_slice(&digits[i..]);
}

/// Appends the header row of `timeseries.csv`: the loop's signals, then with detection
/// (`detect`) `r, r_stat`, the generator's `components` (`zeta_1..zeta_m` for the backstepping
/// bank), `best_detector, alarm`, then one column per sensor channel (`flow_1000m`, ...).
pub fn timeseries_header(
    out: &mut Vec<u8>,
    detect: bool,
    components: &[String],
    channels: &[String],
) {
    out.extend_from_slice(
        b"t,alpha,sigma,sigma_applied,q_s,u_nominal,u_applied,q_in,y,y_meas,queue",
    );
    if detect {
        out.extend_from_slice(b",r,r_stat");
        for c in components {
            out.push(b',');
            out.extend_from_slice(c.as_bytes());
        }
        out.extend_from_slice(b",best_detector,alarm");
    }
    for c in channels {
        out.push(b',');
        out.extend_from_slice(c.as_bytes());
    }
    out.push(b'\n');
}

/// Appends one row of `timeseries.csv`.
pub fn timeseries_row(out: &mut Vec<u8>, s: &Sample) {
    let g = &s.signals;
    push_num(out, g.t);
    out.push(b',');
    push_u32(out, g.alpha);
    out.push(b',');
    push_u32(out, g.sigma);
    out.push(b',');
    push_u32(out, g.sigma_applied);
    for v in [
        g.q_s,
        g.u_nominal,
        g.u_applied,
        g.q_in,
        g.y,
        g.y_meas,
        s.queue,
    ] {
        out.push(b',');
        push_num(out, v);
    }
    if let Some(d) = &s.detection {
        out.push(b',');
        push_num(out, d.r);
        out.push(b',');
        push_num(out, d.r_stat);
        for z in &d.zeta {
            out.push(b',');
            push_num(out, *z);
        }
        out.push(b',');
        match d.best_detector {
            Hypothesis::Mode(m) => push_u32(out, m),
            Hypothesis::Previous => out.extend_from_slice(b"previous"),
        }
        out.extend_from_slice(if d.alarm { b",1" } else { b",0" });
    }
    for v in &s.readings {
        out.push(b',');
        push_num(out, *v);
    }
    out.push(b'\n');
}

/// Appends one row of `fields.csv`.
pub fn field_row(out: &mut Vec<u8>, s: &FieldSample) {
    push_num(out, s.t);
    for v in [s.x, s.rho, s.q, s.v] {
        out.push(b',');
        push_num(out, v);
    }
    out.push(b'\n');
}

/// The whole `timeseries.csv` of `result` (with detection columns when any sample has them).
pub fn timeseries_csv(result: &RunResult) -> String {
    let detect = result.timeseries.iter().any(|s| s.detection.is_some());
    let mut out = Vec::with_capacity(64 + result.timeseries.len() * 160);
    timeseries_header(&mut out, detect, &result.components, &result.channels);
    for s in &result.timeseries {
        timeseries_row(&mut out, s);
    }
    String::from_utf8(out).unwrap_or_default()
}

/// The whole `fields.csv` of `fields`.
pub fn fields_csv(fields: &[FieldSample]) -> String {
    let mut out = Vec::with_capacity(FIELDS_HEADER.len() + fields.len() * 64);
    out.extend_from_slice(FIELDS_HEADER.as_bytes());
    for s in fields {
        field_row(&mut out, s);
    }
    String::from_utf8(out).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integers_and_hypotheses_are_written_as_display_writes_them() {
        for v in [0u32, 1, 9, 10, 99, 100, 12345, u32::MAX] {
            let mut out = Vec::new();
            push_u32(&mut out, v);
            assert_eq!(String::from_utf8(out).unwrap(), v.to_string());
        }
        for h in [Hypothesis::Mode(3), Hypothesis::Previous] {
            let mut s = Sample {
                signals: crate::simulation::Signals {
                    t: 0.5,
                    alpha: 1,
                    sigma: 2,
                    sigma_applied: 3,
                    q_s: 1.0,
                    u_nominal: -0.25,
                    u_applied: 1e-7,
                    q_in: 0.75,
                    y: 0.84,
                    y_meas: f64::NAN,
                },
                queue: 12.0,
                readings: vec![0.1, 2.0],
                detection: None,
            };
            s.detection = Some(crate::simulation::DetectionSample {
                r: 0.3,
                r_stat: 4.0,
                zeta: vec![1.5],
                best_detector: h,
                alarm: true,
            });
            let mut out = Vec::new();
            timeseries_row(&mut out, &s);
            assert_eq!(
                String::from_utf8(out).unwrap(),
                format!("0.5,1,2,3,1,-0.25,0.0000001,0.75,0.84,,12,0.3,4,1.5,{h},1,0.1,2\n")
            );
        }
    }
}
