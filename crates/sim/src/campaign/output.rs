//! A campaign directory's files: `cases.csv` and `roc.csv` (and Parquet with the feature) built
//! once as typed tables, `campaign.json`, and the merge of shard directories.

use std::collections::BTreeSet;
use std::path::Path;

use rampguard_schema::{
    CampaignCalibration, CampaignReport, CaseRecord, RocPoint, SpecFile, Timings,
};

use super::engine::{CampaignRun, OPERATING_POINT_FILE};

use super::record::read_records;
use super::stats::{group_name, statistics};
use super::{CampaignError, io_err};
use crate::table::{Column, Table};

/// The `cases.csv` table (and `cases.parquet`): one row per record, sorted by index; every
/// column deterministic except `wall_s`. Column names are the CSV header.
pub fn cases_table(sf: &SpecFile, records: &[CaseRecord]) -> Table {
    let mut recs: Vec<&CaseRecord> = records.iter().collect();
    recs.sort_by_key(|r| r.index);
    let axis =
        |r: &CaseRecord, a: &str| r.axes.iter().find(|(k, _)| k == a).map(|(_, v)| v.clone());
    let count = |n: usize| i64::try_from(n).unwrap_or(i64::MAX);
    let mut cols = vec![
        Column::int("case", recs.iter().map(|r| count(r.index))),
        Column::text(
            "group",
            recs.iter().map(|r| {
                let group: Vec<(String, String)> = sf
                    .group_by
                    .iter()
                    .map(|g| (g.clone(), axis(r, g).unwrap_or_default()))
                    .collect();
                group_name(&group)
            }),
        ),
    ];
    for a in &sf.axes {
        cols.push(Column::text_opt(a, recs.iter().map(|r| axis(r, a))));
    }
    let f = |name: &str, get: fn(&CaseRecord) -> Option<f64>| {
        Column::float_opt(name, recs.iter().map(|r| get(r)))
    };
    let n = |name: &str, get: fn(&CaseRecord) -> usize| {
        Column::int(name, recs.iter().map(|r| count(get(r))))
    };
    cols.extend([
        n("seed_index", |r| r.seed_index),
        Column::uint("seed", recs.iter().map(|r| r.seed)),
        Column::text("attack", recs.iter().map(|r| r.attack.clone())),
        Column::text_opt("error", recs.iter().map(|r| r.error.clone())),
        f("effective_s", |r| r.effective_s),
        Column::bool("detected", recs.iter().map(|r| r.detected)),
        f("first_alarm_s", |r| r.first_alarm_s),
        f("delay_s", |r| r.delay_s),
        f("first_causal_alarm_s", |r| r.first_causal_alarm_s),
        f("causal_delay_s", |r| r.causal_delay_s),
        n("false_alarms", |r| r.false_alarms),
        n("twin_alarms", |r| r.twin_alarms),
        Column::uint("twin_samples", recs.iter().map(|r| r.twin_samples)),
        Column::uint(
            "twin_samples_alarmed",
            recs.iter().map(|r| r.twin_samples_alarmed),
        ),
        f("twin_max_r", |r| r.twin_max_r),
        f("twin_max_r_window", |r| r.twin_max_r_window),
        f("attacked_max_r", |r| r.attacked_max_r),
        f("attacked_max_r_causal", |r| r.attacked_max_r_causal),
        f("extra_vehicle_hours", |r| r.extra_vehicle_hours),
        f("max_queue_veh", |r| r.max_queue_veh),
        f("twin_max_queue_veh", |r| r.twin_max_queue_veh),
        f("conservation_error", |r| r.conservation_error),
        f("earliest_visible_s", |r| r.earliest_visible_s),
        f("nominal_transport_s", |r| r.nominal_transport_s),
        f("attacked_max_r_pre_bound", |r| r.attacked_max_r_pre_bound),
        n("alarms_before_bound", |r| r.alarms_before_bound),
        Column::bool("causal_detected", recs.iter().map(|r| r.causal_detected)),
        Column::text_opt(
            "hypothesis",
            recs.iter().map(|r| r.hypothesis.map(|h| h.to_string())),
        ),
        Column::bool_opt(
            "hypothesis_correct",
            recs.iter().map(|r| r.hypothesis_correct),
        ),
        Column::bool_opt("op_detected", recs.iter().map(|r| r.op_detected)),
        f("op_delay_s", |r| r.op_delay_s),
        f("op_delay_after_bound_s", |r| r.op_delay_after_bound_s),
        Column::bool_opt("op_twin_alarm", recs.iter().map(|r| r.op_twin_alarm)),
        Column::bool_opt("op_isolated", recs.iter().map(|r| r.op_isolated)),
        Column::float("wall_s", recs.iter().map(|r| r.wall_s), Some(6)),
    ]);
    Table { columns: cols }
}

/// `cases.csv` text: [`cases_table`] as CSV.
pub fn cases_csv(sf: &SpecFile, records: &[CaseRecord]) -> String {
    cases_table(sf, records).to_csv()
}

/// The `roc.csv` table (and `roc.parquet`):
/// `threshold,fpr,tpr,causal_detection,early_alarm,fpr_window` ([`RocPoint`]).
pub fn roc_table(points: &[RocPoint]) -> Table {
    let col =
        |name: &str, get: fn(&RocPoint) -> f64| Column::float(name, points.iter().map(get), None);
    Table {
        columns: vec![
            col("threshold", |p| p.threshold),
            col("fpr", |p| p.fpr),
            col("tpr", |p| p.tpr),
            col("causal_detection", |p| p.causal_detection),
            col("early_alarm", |p| p.early_alarm),
            col("fpr_window", |p| p.fpr_window),
        ],
    }
}

/// The files of a finished campaign directory (`cases.jsonl`, then what [`write_outputs`]
/// writes, which depends on the `parquet` feature).
pub const OUTPUT_FILES: &[&str] = &[
    "cases.jsonl",
    "cases.csv",
    "campaign.json",
    "roc.csv",
    #[cfg(feature = "parquet")]
    "cases.parquet",
    #[cfg(feature = "parquet")]
    "roc.parquet",
];

/// Writes `cases.csv`, `campaign.json` and `roc.csv` into `out` from `records`
/// (duplicated indices: the first record wins); with the `parquet` feature also
/// `cases.parquet` and `roc.parquet` (the same tables, typed). See [`OUTPUT_FILES`].
pub fn write_outputs(
    out: &Path,
    sf: &SpecFile,
    records: &[CaseRecord],
    timings: Timings,
    calibration: Vec<CampaignCalibration>,
) -> Result<CampaignReport, CampaignError> {
    write_outputs_marked(out, sf, records, timings, calibration, Marks::default())
}

/// What `campaign.json` says about the completeness of its records.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Marks {
    /// Not every case has a record (`merge --partial`).
    pub partial: bool,
    /// Bad `cases.jsonl` lines cut away (or left out) by this invocation.
    pub bad_lines: usize,
}

/// [`write_outputs`], with `campaign.json`'s `partial` and `bad_lines` set from `marks`.
pub fn write_outputs_marked(
    out: &Path,
    sf: &SpecFile,
    records: &[CaseRecord],
    timings: Timings,
    calibration: Vec<CampaignCalibration>,
    marks: Marks,
) -> Result<CampaignReport, CampaignError> {
    std::fs::create_dir_all(out).map_err(|e| io_err("create", out, e))?;
    let mut seen = BTreeSet::new();
    let mut recs: Vec<CaseRecord> = records
        .iter()
        .filter(|r| seen.insert(r.index))
        .cloned()
        .collect();
    recs.sort_by_key(|r| r.index);
    let mut rep = statistics(sf, &recs, timings, calibration);
    rep.partial = marks.partial;
    rep.bad_lines = marks.bad_lines;
    let w = |name: &str, text: String| -> Result<(), CampaignError> {
        let p = out.join(name);
        crate::fsio::write_atomic(&p, text).map_err(|e| io_err("write", &p, e))
    };
    let cases = cases_table(sf, &recs);
    w("cases.csv", cases.to_csv())?;
    w(
        "campaign.json",
        serde_json::to_string_pretty(&rep).unwrap_or_default() + "\n",
    )?;
    let roc = roc_table(&rep.roc);
    w("roc.csv", roc.to_csv())?;
    #[cfg(feature = "parquet")]
    for (name, t) in [("cases.parquet", &cases), ("roc.parquet", &roc)] {
        let p = out.join(name);
        t.write_parquet(&p).map_err(|e| io_err("write", &p, e))?;
    }
    if !out.join("spec.json").exists() {
        w(
            "spec.json",
            serde_json::to_string_pretty(sf).unwrap_or_default() + "\n",
        )?;
    }
    Ok(rep)
}

/// Writes the outputs of a campaign directory from its `cases.jsonl` (records read back, so a
/// run, a resumed run and a merge give the same files), with the directory locked.
pub fn finalize(dir: &Path, timings: Timings) -> Result<CampaignReport, CampaignError> {
    finalize_marked(dir, timings, 0)
}

/// [`finalize`] after [`super::run_campaign`]: its timings, and its cut bad lines counted in
/// `campaign.json`'s `bad_lines`. A run that found the campaign complete
/// ([`CampaignRun::complete`]) writes nothing: its `campaign.json` is read back as it is.
pub fn finalize_run(dir: &Path, run: &CampaignRun) -> Result<CampaignReport, CampaignError> {
    if run.complete {
        let p = dir.join("campaign.json");
        let t = std::fs::read_to_string(&p).map_err(|e| io_err("read", &p, e))?;
        return serde_json::from_str(&t).map_err(|e| io_err("parse", &p, e));
    }
    finalize_marked(dir, run.timings, run.bad_lines)
}

fn finalize_marked(
    dir: &Path,
    timings: Timings,
    bad_lines: usize,
) -> Result<CampaignReport, CampaignError> {
    let _lock = crate::fsio::DirLock::acquire(dir)?;
    let sf = read_spec(dir)?;
    let recs = read_records(dir)?;
    let cal = read_operating_points(dir)?;
    let marks = Marks {
        partial: false,
        bad_lines,
    };
    write_outputs_marked(dir, &sf, &recs, timings, cal, marks)
}

/// The operating points of a campaign directory (none when the file is absent).
pub fn read_operating_points(dir: &Path) -> Result<Vec<CampaignCalibration>, CampaignError> {
    let p = dir.join(OPERATING_POINT_FILE);
    if !p.exists() {
        return Ok(Vec::new());
    }
    let t = std::fs::read_to_string(&p).map_err(|e| io_err("read", &p, e))?;
    serde_json::from_str(&t).map_err(|e| io_err("parse", &p, e))
}

pub(crate) fn read_spec(dir: &Path) -> Result<SpecFile, CampaignError> {
    let p = dir.join("spec.json");
    let t = std::fs::read_to_string(&p).map_err(|e| io_err("read", &p, e))?;
    serde_json::from_str(&t).map_err(|e| io_err("parse", &p, e))
}
