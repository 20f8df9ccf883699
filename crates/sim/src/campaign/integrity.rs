//! What makes two campaign directories comparable: the resolved spec (everything the cases
//! depend on), its hash, the code version, and a field-by-field comparison of two `spec.json`.

use std::collections::BTreeMap;

use rampguard_schema::SpecFile;
use serde_json::{Map, Value};

use super::CampaignError;
use super::spec::{CampaignSpec, Seeds};
use crate::scenario::ScenarioError;

/// The code version: the crate version and the git commit it was built from (`unknown` when the
/// build had no git), e.g. `0.1.0+3f2a...`, with `-dirty.<hash of git diff HEAD>` when tracked
/// files differed from that commit at build time (the code is then not the commit's).
pub fn code_version() -> String {
    let diff = env!("RAMPGUARD_GIT_DIRTY");
    let dirty = if diff.is_empty() {
        String::new()
    } else {
        format!("-dirty.{diff}")
    };
    format!(
        "{}+{}{dirty}",
        env!("CARGO_PKG_VERSION"),
        env!("RAMPGUARD_GIT_COMMIT")
    )
}

/// FNV-1a 64 of `bytes` (stable across platforms and releases: a fixed, documented function).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Everything the cases of `spec` depend on, as JSON: the base scenario with every override and
/// the calibration applied (its `seed` and `name` replaced by the campaign's), then `runs` (a
/// seed count) or `seeds` (a list), `axes` (path and values, in case order), `sample`,
/// `group_by`, `calibration_runs` and `far`. Two specs with the same value run the same cases.
pub fn resolved(spec: &CampaignSpec) -> Result<Value, CampaignError> {
    let mut sc = spec.base_scenario()?;
    sc.seed = spec.seed;
    sc.name = spec.name.clone();
    let v = serde_json::to_value(&sc).map_err(|e| ScenarioError::Serialize(e.to_string()))?;
    let Value::Object(mut m) = v else {
        return Err(ScenarioError::Serialize("the scenario is not a table".into()).into());
    };
    match &spec.seeds {
        Seeds::Count(n) => m.insert("runs".into(), Value::from(*n)),
        Seeds::List(l) => m.insert("seeds".into(), Value::from(l.clone())),
    };
    let axes: Vec<Value> = spec
        .axes
        .iter()
        .map(|(k, vals)| {
            let mut a = Map::new();
            a.insert("path".into(), Value::from(k.clone()));
            a.insert("values".into(), Value::from(vals.clone()));
            Value::Object(a)
        })
        .collect();
    m.insert("axes".into(), Value::Array(axes));
    m.insert("sample".into(), Value::from(spec.sample));
    m.insert("group_by".into(), Value::from(spec.group_by.clone()));
    m.insert(
        "calibration_runs".into(),
        Value::from(spec.calibration_runs),
    );
    m.insert("far".into(), Value::from(spec.far));
    Ok(Value::Object(m))
}

/// The spec hash: FNV-1a 64 (16 hex digits) of the code version, a newline, and the compact JSON
/// text of `resolved`. Equal for equal inputs on every machine; any changed field or commit
/// changes it (up to hash collisions).
pub fn spec_hash(resolved: &Value, version: &str) -> String {
    let text = format!("{version}\n{resolved}");
    format!("{:016x}", fnv1a64(text.as_bytes()))
}

/// The `spec.json` of `spec` run as `shard` (whole campaign: `None`), with its resolved spec,
/// version and hash (`limited` false: the engine sets it).
pub fn spec_file(
    spec: &CampaignSpec,
    shard: Option<(usize, usize)>,
) -> Result<SpecFile, CampaignError> {
    let resolved = resolved(spec)?;
    let version = code_version();
    Ok(SpecFile {
        name: spec.name.clone(),
        base: spec.base.clone(),
        seed: spec.seed,
        cases: spec.cases().len(),
        axes: spec.axes.iter().map(|(k, _)| k.clone()).collect(),
        group_by: spec.group_by.clone(),
        detector: spec.scenario(0, false)?.detector.kind.name().to_string(),
        spec_hash: Some(spec_hash(&resolved, &version)),
        version: Some(version),
        resolved: Some(resolved),
        shard,
        limited: false,
    })
}

/// The cases of the campaign a `spec.json` describes (all of them, in index order), rebuilt
/// from its `resolved` spec (the campaign seed, `runs` or `seeds`, the axes and `sample`), so
/// that `merge` can check each shard's records against the cases they claim to be. `None`
/// when the file has no resolved spec (an older version wrote it) or it does not read.
pub fn spec_cases(sf: &SpecFile) -> Option<(CampaignSpec, Vec<super::spec::Case>)> {
    let r = sf.resolved.as_ref()?;
    let seed = match r.get("seed")? {
        Value::Number(n) => n.as_u64()?,
        Value::String(t) => t.parse().ok()?,
        _ => return None,
    };
    let seeds = match (r.get("runs"), r.get("seeds")) {
        (Some(n), _) => Seeds::Count(n.as_u64()?),
        (None, Some(Value::Array(l))) => {
            Seeds::List(l.iter().map(Value::as_u64).collect::<Option<Vec<u64>>>()?)
        }
        _ => return None,
    };
    let axes = r
        .get("axes")?
        .as_array()?
        .iter()
        .map(|a| {
            let path = a.get("path")?.as_str()?.to_string();
            let values = a
                .get("values")?
                .as_array()?
                .iter()
                .map(|v| v.as_str().map(str::to_string))
                .collect::<Option<Vec<String>>>()?;
            Some((path, values))
        })
        .collect::<Option<Vec<_>>>()?;
    let sample = match r.get("sample") {
        None | Some(Value::Null) => None,
        Some(v) => Some(usize::try_from(v.as_u64()?).ok()?),
    };
    let spec = CampaignSpec {
        name: sf.name.clone(),
        base: sf.base.clone(),
        base_text: String::new(),
        sets: Vec::new(),
        decision: None,
        seed,
        seeds,
        axes,
        sample,
        group_by: sf.group_by.clone(),
        calibration_runs: 0,
        far: 0.0,
    };
    spec.check_size("spec.json").ok()?;
    let cases = spec.cases();
    (cases.len() == sf.cases).then_some((spec, cases))
}

/// One field in which two specs differ: its path (`decision.threshold`, `runs`, `axes[0].path`,
/// `version`, ...) and its JSON text in each (`absent` where it is missing).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDiff {
    /// The field's path.
    pub field: String,
    /// Its value in the existing directory.
    pub there: String,
    /// Its value in the new spec.
    pub here: String,
}

/// How two specs differ: the first differing field and the paths of the others (empty: none).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SpecDiff {
    /// Every differing field, in path order, the version last.
    pub fields: Vec<FieldDiff>,
}

impl std::fmt::Display for SpecDiff {
    /// `decision.threshold (0.14 there, 0.05 here)`, then `and N more: a, b, ...` (at most 5
    /// names).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let Some(d) = self.fields.first() else {
            return write!(f, "nothing");
        };
        write!(f, "{} ({} there, {} here)", d.field, d.there, d.here)?;
        let rest = &self.fields[1..];
        if !rest.is_empty() {
            let names: Vec<&str> = rest.iter().take(5).map(|d| d.field.as_str()).collect();
            let etc = if rest.len() > 5 { ", ..." } else { "" };
            write!(f, " and {} more: {}{etc}", rest.len(), names.join(", "))?;
        }
        Ok(())
    }
}

impl SpecDiff {
    /// No field differs.
    pub fn is_empty(&self) -> bool {
        self.fields.is_empty()
    }
}

/// The leaves of `v` by path (`a.b`, `a[2]`), each as its compact JSON text.
fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&p, x, out);
            }
        }
        Value::Array(a) if !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), x, out);
            }
        }
        leaf => {
            out.insert(prefix.to_string(), leaf.to_string());
        }
    }
}

/// Compares the resolved specs and versions of `there` (an existing directory's `spec.json`)
/// and `here` field by field. A spec without a resolved part (an older version's) differs at
/// `spec_hash`. The shard and `limited` are not compared (see the callers).
pub fn differences(there: &SpecFile, here: &SpecFile) -> SpecDiff {
    let mut fields = Vec::new();
    match (&there.resolved, &here.resolved) {
        (Some(a), Some(b)) => {
            let (mut fa, mut fb) = (BTreeMap::new(), BTreeMap::new());
            flatten("", a, &mut fa);
            flatten("", b, &mut fb);
            let keys: std::collections::BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
            for k in keys {
                let (x, y) = (fa.get(k), fb.get(k));
                if x != y {
                    let show = |v: Option<&String>| v.cloned().unwrap_or_else(|| "absent".into());
                    fields.push(FieldDiff {
                        field: k.clone(),
                        there: show(x),
                        here: show(y),
                    });
                }
            }
        }
        _ => {
            if there.spec_hash != here.spec_hash {
                let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "absent".into());
                fields.push(FieldDiff {
                    field: "spec_hash".into(),
                    there: show(&there.spec_hash),
                    here: show(&here.spec_hash),
                });
            }
        }
    }
    if there.version != here.version {
        let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "absent".into());
        fields.push(FieldDiff {
            field: "version".into(),
            there: show(&there.version),
            here: show(&here.version),
        });
    }
    SpecDiff { fields }
}

/// `i/n`, or `none` for the whole campaign.
pub(crate) fn shard_text(s: Option<(usize, usize)>) -> String {
    s.map_or_else(|| "none".to_string(), |(i, n)| format!("{i}/{n}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_matches_the_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn differences_name_the_field_and_both_values() {
        let sets = |t: &str| vec!["numerics.t_end=200".to_string(), t.to_string()];
        let a = CampaignSpec::from_scenario("fdi", 4, &sets("decision.threshold=0.14")).unwrap();
        let b = CampaignSpec::from_scenario("fdi", 4, &sets("decision.threshold=0.05")).unwrap();
        let (sa, sb) = (spec_file(&a, None).unwrap(), spec_file(&b, None).unwrap());
        assert_ne!(sa.spec_hash, sb.spec_hash);
        let d = differences(&sa, &sb);
        assert_eq!(
            d.to_string(),
            "decision.threshold (0.14 there, 0.05 here)",
            "{d:?}"
        );
        let again = spec_file(&a, Some((1, 2))).unwrap();
        assert_eq!(again.spec_hash, sa.spec_hash, "the shard is not hashed");
        assert!(differences(&sa, &again).is_empty());
        let c = CampaignSpec::from_scenario("fdi", 5, &sets("decision.threshold=0.14")).unwrap();
        let d = differences(&sa, &spec_file(&c, None).unwrap());
        assert_eq!(d.to_string(), "runs (4 there, 5 here)");
    }
}
