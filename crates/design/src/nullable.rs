//! A serde `with` module for numbers that may be non-finite: NaN or an infinity is written as
//! `null` (JSON has no NaN), and `null` is read back as NaN, so a report that holds one
//! round-trips through `design.json` instead of failing to deserialize.
//!
//! ```
//! #[derive(serde::Serialize, serde::Deserialize)]
//! struct S {
//!     #[serde(with = "rampguard_design::nullable")]
//!     x: f64,
//! }
//! let text = serde_json::to_string(&S { x: f64::NAN }).unwrap();
//! assert_eq!(text, r#"{"x":null}"#);
//! let back: S = serde_json::from_str(&text).unwrap();
//! assert!(back.x.is_nan());
//! ```

use serde::{Deserialize, Deserializer, Serializer};

/// Writes a finite `v` as a number, anything else as `null`.
pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else {
        s.serialize_none()
    }
}

/// Reads a number, or `null` as NaN.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}
