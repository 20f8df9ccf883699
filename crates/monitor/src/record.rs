//! Reading one line of the feed: a header ([`InputsHeader`]: a JSON object with the key
//! `"rampguard"`) or a record (`{"t":..,"sigma":..,"u_nominal":..,"q_s":..,<channel>:..}`, see
//! [`rampguard_operator::feed`]).
//!
//! Rules of a record: `t`, `u_nominal`, `q_s` are finite numbers, `sigma` an admissible mode id
//! (an integer, `3` or `3.0`, in `1..=m`), each given once; a sensor channel is a finite number,
//! or absent or `null` (the monitor then holds its last value); other keys are ignored. A line
//! that breaks a rule is refused with the field at fault. A number outside the plausible range
//! of its quantity ([`Ranges`]) is refused as `implausible`.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt;

use serde::de::{self, DeserializeSeed, MapAccess, Visitor};
use serde::{Deserialize, Serialize};

use rampguard_operator::feed::InputsHeader;
use rampguard_operator::feed::key;

/// Why a line was refused (the `kind` of its error line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RefusalKind {
    /// Not a JSON object (syntax, encoding, trailing text).
    Json,
    /// A field is missing, mistyped, out of range or given twice.
    Field,
    /// `t` is not after the previous record's.
    Backwards,
    /// `t` is less than half a loop period after the previous record's.
    Early,
    /// A header that does not fit (after the first record, or not matching the scenario).
    Header,
    /// The detector broke down on the record (it is reset).
    Detector,
    /// The line exceeds the length limit.
    TooLong,
    /// A value outside the plausible range of its quantity (a flow of 1e300 veh/s).
    Implausible,
    /// `t` left the feed's clock (a jump ahead beyond the longest gap, or a time too large for
    /// the loop period to be resolved), and the records after it did not confirm a new clock.
    Jump,
}

impl RefusalKind {
    /// Every kind, in the order of the end line's counts.
    pub const ALL: [RefusalKind; 9] = [
        RefusalKind::Json,
        RefusalKind::Field,
        RefusalKind::Backwards,
        RefusalKind::Early,
        RefusalKind::Header,
        RefusalKind::Detector,
        RefusalKind::TooLong,
        RefusalKind::Implausible,
        RefusalKind::Jump,
    ];

    /// The name in error lines.
    pub fn name(self) -> &'static str {
        match self {
            RefusalKind::Json => "json",
            RefusalKind::Field => "field",
            RefusalKind::Backwards => "backwards",
            RefusalKind::Early => "early",
            RefusalKind::Header => "header",
            RefusalKind::Detector => "detector",
            RefusalKind::TooLong => "too_long",
            RefusalKind::Implausible => "implausible",
            RefusalKind::Jump => "jump",
        }
    }
}

/// A refused line: why, the field at fault (if one is), and a message with the numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct Refusal {
    /// What kind of problem.
    pub kind: RefusalKind,
    /// The field at fault (`t`, `q_s`, `flow_1000m`, `channels`, ...), if one is.
    pub field: Option<String>,
    /// What is wrong, with the values.
    pub message: String,
}

impl Refusal {
    /// A refusal of `kind` blaming `field`.
    pub fn field(kind: RefusalKind, field: &str, message: impl Into<String>) -> Self {
        Self {
            kind,
            field: Some(field.to_string()),
            message: message.into(),
        }
    }
}

/// One record as read.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Record {
    /// Time \[s\].
    pub t: f64,
    /// The supervisor's intended mode.
    pub sigma: u32,
    /// The command it expects the meter to apply [veh/s].
    pub u_nominal: f64,
    /// Mainline demand [veh/s].
    pub q_s: f64,
    /// With the physical meter: the most the ramp can release over the step [veh/s] (the
    /// optional key `ramp_cap`; `None`: absent).
    pub ramp_cap: Option<f64>,
    /// Each channel's value, in channel order (`None`: absent or null).
    pub readings: Vec<Option<f64>>,
}

/// The plausible range `[lo, hi]` of every number a record carries: what a sensor of the road
/// can read, widened by its noise, and what the supervisor and the demand can send. A value
/// outside is refused (`implausible`): fed to the detector it would blind it (a flow of 1e300
/// latches an alarm with a statistic of 1e297).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ranges {
    /// Per channel, in channel order.
    pub channels: Vec<(f64, f64)>,
    /// The mainline demand `q_s` [veh/s].
    pub q_s: (f64, f64),
    /// The intended command `u_nominal` [veh/s].
    pub u_nominal: (f64, f64),
}

impl Ranges {
    /// The ranges of a road of jam density `rho_max` [veh/m] whose speeds stay below `v_max`
    /// [m/s] (the largest `v_f` and its offset), read by channels of `quantity` with relative
    /// noise `level` each, under a meter of largest gain `k_max` and command bounds
    /// `u_bounds`:
    /// - a reading of `x <= x_max` (flow `rho_max v_max`, speed `v_max`, density `rho_max`)
    ///   with noise `x (1 + e)`: `[-2 x_max max(0, w - 1), 2 x_max (1 + w)]`, `w = 6 level`
    ///   (the whole support of uniform noise, six standard deviations of Gaussian noise), and
    ///   a factor 2 on the physical bound, the margin of the Gymnasium observation space;
    /// - `q_s` within the flow range, either sign (a demand model's offset may go below 0);
    /// - `u_nominal` within `u_bounds` when the meter clamps, else
    ///   `+-(1 + k_max)` times the flow range.
    pub fn new(
        rho_max: f64,
        v_max: f64,
        channels: &[(rampguard_model::Quantity, f64)],
        k_max: f64,
        u_bounds: (Option<f64>, Option<f64>),
    ) -> Ranges {
        use rampguard_model::Quantity;
        let flow = 2.0 * rho_max * v_max;
        let range = |x_max: f64, level: f64| {
            let w = 6.0 * level;
            (-2.0 * x_max * (w - 1.0).max(0.0), 2.0 * x_max * (1.0 + w))
        };
        let u = (1.0 + k_max) * flow;
        Ranges {
            channels: channels
                .iter()
                .map(|&(q, level)| match q {
                    Quantity::Flow => range(rho_max * v_max, level),
                    Quantity::Speed => range(v_max, level),
                    Quantity::Density => range(rho_max, level),
                })
                .collect(),
            q_s: (-flow, flow),
            u_nominal: (u_bounds.0.unwrap_or(-u), u_bounds.1.unwrap_or(u)),
        }
    }
}

/// What a line is.
#[derive(Debug, Clone, PartialEq)]
pub enum Line {
    /// A header.
    Header(InputsHeader),
    /// A record, in [`Parser::record`].
    Record,
}

/// A field's value as given: a number, null, or something else (named for the message).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scalar {
    /// A JSON number (or a Python int or float).
    Number(f64),
    /// `null` (Python `None`).
    Null,
    /// Anything else: what it is (`a string`, `a boolean`, ...).
    Other(&'static str),
}

/// Parses the lines of one feed, or builds records field by field ([`Parser::begin`],
/// [`Parser::field`], [`Parser::finish`]): one set of rules for JSON lines and Python dicts.
#[derive(Debug, Clone)]
pub struct Parser {
    channels: HashMap<String, usize>,
    n_modes: u32,
    record: Record,
    /// `t`, `sigma`, `u_nominal`, `q_s` seen in the record being built
    seen: [bool; 4],
    seen_channel: Vec<bool>,
    /// plausible ranges (none: every finite number is taken)
    ranges: Option<Ranges>,
}

const REQUIRED: [&str; 4] = [key::T, key::SIGMA, key::U_NOMINAL, key::Q_S];

impl Parser {
    /// A parser of records with sensor `channels` (in channel order) and `n_modes` modes.
    pub fn new(channels: &[String], n_modes: u32) -> Self {
        Self {
            channels: channels
                .iter()
                .enumerate()
                .map(|(i, c)| (c.clone(), i))
                .collect(),
            n_modes,
            record: Record {
                readings: vec![None; channels.len()],
                ..Record::default()
            },
            seen: [false; 4],
            seen_channel: vec![false; channels.len()],
            ranges: None,
        }
    }

    /// The parser with the plausible ranges of `ranges` (one per channel) enforced.
    pub fn with_ranges(mut self, ranges: Ranges) -> Self {
        self.ranges = (ranges.channels.len() == self.seen_channel.len()).then_some(ranges);
        self
    }

    /// `v` of `key` within `range`, else an `implausible` refusal.
    fn plausible(key: &str, v: f64, range: Option<(f64, f64)>) -> Result<f64, Refusal> {
        match range {
            Some((lo, hi)) if !(lo <= v && v <= hi) => Err(Refusal::field(
                RefusalKind::Implausible,
                key,
                format!(
                    "{key} = {v} is outside its plausible range [{lo}, {hi}] (what the road's \
                     sensors, demand and meter can give): refused"
                ),
            )),
            _ => Ok(v),
        }
    }

    /// The last record built.
    pub fn record(&self) -> &Record {
        &self.record
    }

    /// Starts a record.
    pub fn begin(&mut self) {
        self.record.readings.fill(None);
        self.record.ramp_cap = None;
        self.seen = [false; 4];
        self.seen_channel.fill(false);
    }

    /// Takes the field `key` of the record being built (rules in the module doc; unknown keys
    /// are ignored).
    pub fn field(&mut self, key: &str, value: Scalar) -> Result<(), Refusal> {
        let bad = |rule: String| Refusal::field(RefusalKind::Field, key, format!("{key} {rule}"));
        if let Some(i) = REQUIRED.iter().position(|k| *k == key) {
            if self.seen[i] {
                return Err(bad("is given twice".into()));
            }
            let v = match value {
                Scalar::Number(v) if v.is_finite() => v,
                Scalar::Number(v) => return Err(bad(format!("must be finite, is {v}"))),
                Scalar::Null => return Err(bad("must be a number, is null".into())),
                Scalar::Other(what) => return Err(bad(format!("must be a number, is {what}"))),
            };
            let range = self.ranges.as_ref().and_then(|r| match i {
                2 => Some(r.u_nominal),
                3 => Some(r.q_s),
                _ => None,
            });
            let v = Self::plausible(key, v, range)?;
            match i {
                0 => self.record.t = v,
                1 => {
                    if !(v.fract() == 0.0 && v >= 1.0 && v <= f64::from(self.n_modes)) {
                        return Err(bad(format!(
                            "must be an admissible mode id (an integer in 1..={}), is {v}",
                            self.n_modes
                        )));
                    }
                    self.record.sigma = v as u32;
                }
                2 => self.record.u_nominal = v,
                _ => self.record.q_s = v,
            }
            self.seen[i] = true;
        } else if key == key::RAMP_CAP {
            if self.record.ramp_cap.is_some() {
                return Err(bad("is given twice".into()));
            }
            self.record.ramp_cap = match value {
                Scalar::Number(v) if v.is_finite() && v >= 0.0 => Some(v),
                Scalar::Number(v) => return Err(bad(format!("must be finite and >= 0, is {v}"))),
                Scalar::Null => None,
                Scalar::Other(what) => {
                    return Err(bad(format!("must be a number or null, is {what}")));
                }
            };
        } else if let Some(&c) = self.channels.get(key) {
            if self.seen_channel[c] {
                return Err(bad("is given twice".into()));
            }
            self.seen_channel[c] = true;
            let range = self.ranges.as_ref().map(|r| r.channels[c]);
            self.record.readings[c] = match value {
                Scalar::Number(v) if v.is_finite() => Some(Self::plausible(key, v, range)?),
                Scalar::Number(v) => return Err(bad(format!("must be finite, is {v}"))),
                Scalar::Null => None,
                Scalar::Other(what) => {
                    return Err(bad(format!("must be a number or null, is {what}")));
                }
            };
        }
        Ok(())
    }

    /// Ends the record being built: every required field must have been given.
    pub fn finish(&mut self) -> Result<&Record, Refusal> {
        if let Some(i) = self.seen.iter().position(|s| !s) {
            let k = REQUIRED[i];
            return Err(Refusal::field(
                RefusalKind::Field,
                k,
                format!("{k} is missing"),
            ));
        }
        Ok(&self.record)
    }

    /// Parses `text` (one line, without its newline): a header, or a record into
    /// [`Parser::record`].
    pub fn parse(&mut self, text: &str) -> Result<Line, Refusal> {
        let json = |e: serde_json::Error| Refusal {
            kind: RefusalKind::Json,
            field: None,
            message: format!("not a JSON object: {}", e),
        };
        if text.contains("\"rampguard\"") {
            let value: serde_json::Value = serde_json::from_str(text).map_err(json)?;
            if value.get(key::HEADER).is_some() {
                return serde_json::from_value(value)
                    .map(Line::Header)
                    .map_err(|e| {
                        Refusal::field(RefusalKind::Header, key::HEADER, format!("bad header: {e}"))
                    });
            }
        }
        self.begin();
        let mut refusal = None;
        let mut de = serde_json::Deserializer::from_str(text);
        let result = RecordSeed {
            parser: self,
            refusal: &mut refusal,
        }
        .deserialize(&mut de)
        .and_then(|()| de.end());
        match (result, refusal) {
            (_, Some(r)) => Err(r),
            (Err(e), None) => Err(json(e)),
            (Ok(()), None) => self.finish().map(|_| Line::Record),
        }
    }
}

struct RecordSeed<'a> {
    parser: &'a mut Parser,
    /// the rule a field broke
    refusal: &'a mut Option<Refusal>,
}

impl<'de> DeserializeSeed<'de> for RecordSeed<'_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for RecordSeed<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(
            "a record object {\"t\": .., \"sigma\": .., \"u_nominal\": .., \"q_s\": .., ...}",
        )
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        while let Some(Key(k)) = map.next_key::<Key<'de>>()? {
            let v = match map.next_value::<Scalar>() {
                Ok(v) => v,
                Err(e) => {
                    let message = format!("{k}: {e}");
                    *self.refusal = Some(Refusal::field(RefusalKind::Field, &k, message));
                    return Err(e);
                }
            };
            if let Err(r) = self.parser.field(&k, v) {
                *self.refusal = Some(r);
                return Err(de::Error::custom("refused"));
            }
        }
        Ok(())
    }
}

/// A map key, borrowed from the line when it has no escapes.
struct Key<'de>(Cow<'de, str>);

impl<'de> Deserialize<'de> for Key<'de> {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Key<'de>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a key")
            }
            fn visit_borrowed_str<E>(self, v: &'de str) -> Result<Key<'de>, E> {
                Ok(Key(Cow::Borrowed(v)))
            }
            fn visit_str<E>(self, v: &str) -> Result<Key<'de>, E> {
                Ok(Key(Cow::Owned(v.to_string())))
            }
        }
        d.deserialize_str(V)
    }
}

impl<'de> Deserialize<'de> for Scalar {
    /// Classifies the value by its raw JSON text; a number is parsed from its text,
    /// correctly rounded.
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw = <&'de serde_json::value::RawValue>::deserialize(d)?;
        Ok(Scalar::of_json(raw.get()))
    }
}

impl Scalar {
    /// The scalar of one JSON value's text (already checked as JSON).
    pub fn of_json(text: &str) -> Scalar {
        let t = text.trim();
        match t.as_bytes().first() {
            Some(b'n') => Scalar::Null,
            Some(b't' | b'f') => Scalar::Other("a boolean"),
            Some(b'"') => Scalar::Other("a string"),
            Some(b'[') => Scalar::Other("an array"),
            Some(b'{') => Scalar::Other("an object"),
            _ => t
                .parse()
                .map_or(Scalar::Other("not a number"), Scalar::Number),
        }
    }
}
