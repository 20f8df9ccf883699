//! Campaign directories cannot silently mix results: resume refuses another spec (naming the
//! field), a directory of a campaign is not overwritten without `force`, and merge takes shards
//! `1..=n` of one spec exactly once, complete, unless `partial`.

use std::path::{Path, PathBuf};

use rampguard_sim::campaign::{
    CampaignError, CampaignSpec, RunOptions, finalize, merge, merge_shards, run_campaign,
};

/// Coarse, short numerics: the cases take milliseconds.
const FAST: [&str; 6] = [
    "numerics.t_end=200",
    "numerics.dx=20",
    "numerics.order=1",
    "attack.onset_s=150",
    "decision.warmup_s=100",
    "decision.threshold=0.14",
];

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rampguard-integrity-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A campaign of `runs` seeds of `base` (no `seed` key: the campaign seed is the scenario's),
/// two calibration twins, the fast overrides and then `extra`.
fn spec(base: &str, runs: u64, extra: &[&str]) -> CampaignSpec {
    let text = format!("base = \"{base}\"\ncalibration_runs = 2\n[axes]\nseeds = {runs}\n");
    let sets: Vec<String> = FAST.iter().chain(extra).map(ToString::to_string).collect();
    CampaignSpec::from_toml(&text, None, &sets).unwrap()
}

fn opts() -> RunOptions {
    RunOptions {
        threads: Some(1),
        ..RunOptions::default()
    }
}

fn resume() -> RunOptions {
    RunOptions {
        resume: true,
        ..opts()
    }
}

fn shard(i: usize, n: usize, limit: Option<usize>) -> RunOptions {
    RunOptions {
        shard: Some((i, n)),
        limit,
        ..opts()
    }
}

fn run(s: &CampaignSpec, d: &Path, o: &RunOptions) -> Result<(), CampaignError> {
    let r = run_campaign(s, d, o, None)?;
    finalize(d, r.timings)?;
    Ok(())
}

#[test]
fn resume_refuses_another_spec_naming_the_field() {
    let d = tmp("resume");
    let s = spec("fdi", 4, &[]);
    let first = RunOptions {
        limit: Some(2),
        ..opts()
    };
    run(&s, &d, &first).unwrap();
    let spec_json = std::fs::read_to_string(d.join("spec.json")).unwrap();
    assert!(spec_json.contains("\"spec_hash\"") && spec_json.contains("\"version\""));
    assert!(spec_json.contains("\"limited\": true"), "{spec_json}");
    let lines = std::fs::read_to_string(d.join("cases.jsonl")).unwrap();
    assert!(lines.lines().all(|l| l.contains("\"spec_hash\"")));

    let refused = |other: &CampaignSpec, o: &RunOptions| {
        let e = run_campaign(other, &d, o, None).expect_err("refused");
        assert!(
            matches!(e, CampaignError::ResumeDiffers { .. }),
            "{e:?}: {e}"
        );
        e.to_string()
    };
    let e = refused(&spec("fdi", 4, &["decision.threshold=0.05"]), &resume());
    let want = format!(
        "--resume: {} differs at decision.threshold (0.14 there, 0.05 here)",
        d.join("spec.json").display()
    );
    assert_eq!(e, want);
    let e = refused(&spec("dos", 4, &[]), &resume());
    assert!(
        e.contains("attack.kind (\"fdi\" there, \"dos\" here)"),
        "{e}"
    );
    let e = refused(&spec("fdi", 4, &["seed=2"]), &resume());
    assert!(e.contains("differs at seed (1 there, 2 here)"), "{e}");
    let e = refused(&spec("fdi", 2, &[]), &resume());
    assert!(e.contains("differs at runs (4 there, 2 here)"), "{e}");
    let other_shard = RunOptions {
        shard: Some((1, 2)),
        ..resume()
    };
    let e = refused(&s, &other_shard);
    assert!(e.contains("shard (none there, 1/2 here)"), "{e}");
    // nothing was touched by the refusals
    assert_eq!(
        std::fs::read_to_string(d.join("spec.json")).unwrap(),
        spec_json
    );
    assert_eq!(
        std::fs::read_to_string(d.join("cases.jsonl")).unwrap(),
        lines
    );

    // a line of another spec hash is refused too
    let foreign = lines
        .lines()
        .next()
        .unwrap()
        .replace("\"index\":0", "\"index\":3");
    let h = foreign.split("\"spec_hash\":\"").nth(1).unwrap()[..16].to_string();
    let foreign = foreign.replace(&h, "0123456789abcdef");
    std::fs::write(d.join("cases.jsonl"), format!("{lines}{foreign}\n")).unwrap();
    let e = run_campaign(&s, &d, &resume(), None).expect_err("foreign line");
    assert!(
        matches!(e, CampaignError::ForeignRecord { index: 3, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("0123456789abcdef"), "{e}");
    std::fs::write(d.join("cases.jsonl"), &lines).unwrap();

    // the same spec resumes and completes; limited no more
    let r = run_campaign(&s, &d, &resume(), None).unwrap();
    assert_eq!((r.skipped, r.timings.cases, r.limited), (2, 2, false));
    let spec_json = std::fs::read_to_string(d.join("spec.json")).unwrap();
    assert!(!spec_json.contains("limited"), "{spec_json}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_campaign_directory_is_replaced_only_with_force() {
    let d = tmp("force");
    let s = spec("fdi", 2, &[]);
    run(&s, &d, &opts()).unwrap();
    let before = std::fs::read_to_string(d.join("cases.jsonl")).unwrap();
    let e = run_campaign(&s, &d, &opts(), None).expect_err("same spec");
    assert!(matches!(e, CampaignError::SameCampaign { .. }), "{e:?}");
    assert!(
        e.to_string().contains("--resume") && e.to_string().contains("--force"),
        "{e}"
    );
    let other = spec("fdi", 2, &["decision.threshold=0.05"]);
    let e = run_campaign(&other, &d, &opts(), None).expect_err("other spec");
    assert!(matches!(e, CampaignError::OtherCampaign { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("decision.threshold (0.14 there, 0.05 here)"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("cases.jsonl")).unwrap(),
        before
    );
    // --force clears what a campaign wrote (and only that), then runs every case
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    let force = RunOptions {
        force: true,
        ..opts()
    };
    let r = run_campaign(&other, &d, &force, None).unwrap();
    assert_eq!((r.skipped, r.timings.cases), (0, 2));
    finalize(&d, r.timings).unwrap();
    assert!(d.join("notes.txt").exists());
    let spec_json = std::fs::read_to_string(d.join("spec.json")).unwrap();
    assert!(spec_json.contains("0.05"), "{spec_json}");
    // cases.jsonl without spec.json: whose cases? refused without force
    std::fs::remove_file(d.join("spec.json")).unwrap();
    let e = run_campaign(&other, &d, &resume(), None).expect_err("no spec");
    assert!(matches!(e, CampaignError::NoSpec { .. }), "{e:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn merge_takes_each_shard_of_one_spec_exactly_once() {
    let s = spec("fdi", 4, &[]);
    let full = tmp("m-full");
    run(&s, &full, &opts()).unwrap();
    let s1 = tmp("m-s1");
    let s2 = tmp("m-s2");
    run(&s, &s1, &shard(1, 2, None)).unwrap();
    run(&s, &s2, &shard(2, 2, Some(1))).unwrap();
    let out = tmp("m-out");
    let name = |e: CampaignError| e.to_string();

    // a shard stopped at --limit
    let e = merge(&[s1.clone(), s2.clone()], &out).unwrap_err();
    assert!(matches!(e, CampaignError::LimitedShard { .. }), "{e:?}");
    let e = name(e);
    assert!(
        e.contains(&s2.display().to_string()) && e.contains("--limit"),
        "{e}"
    );
    assert!(!out.exists(), "a refused merge writes nothing");
    // the partial merge says so
    let rep = merge_shards(&[s1.clone(), s2.clone()], &out, true, false).unwrap();
    assert!(rep.partial);
    assert_eq!((rep.cases, rep.cases_total), (3, 4));
    let cj = std::fs::read_to_string(out.join("campaign.json")).unwrap();
    assert!(cj.contains("\"partial\": true"), "{cj}");
    let _ = std::fs::remove_dir_all(&out);
    let r = run_campaign(
        &s,
        &s2,
        &RunOptions {
            resume: true,
            ..shard(2, 2, None)
        },
        None,
    )
    .unwrap();
    finalize(&s2, r.timings).unwrap();

    // a duplicate shard, a missing shard, another n, another spec, the output among the inputs
    let e = merge(&[s1.clone(), s2.clone(), s1.clone()], &out).unwrap_err();
    assert!(
        matches!(e, CampaignError::DuplicateShard { shard: (1, 2), .. }),
        "{e:?}"
    );
    let e = merge(std::slice::from_ref(&s1), &out).unwrap_err();
    assert!(
        matches!(&e, CampaignError::MissingShards { missing, n: 2 } if missing == &[2]),
        "{e:?}"
    );
    assert!(name(e).contains("2/2"));
    let t3 = tmp("m-t3");
    run(&s, &t3, &shard(2, 3, None)).unwrap();
    let e = merge(&[s1.clone(), t3.clone()], &out).unwrap_err();
    assert!(
        matches!(
            e,
            CampaignError::ShardCount {
                n: 3,
                first_n: 2,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(name(e).contains(&t3.display().to_string()));
    let o2 = tmp("m-o2");
    run(
        &spec("fdi", 4, &["decision.threshold=0.05"]),
        &o2,
        &shard(2, 2, None),
    )
    .unwrap();
    let e = merge(&[s1.clone(), o2.clone()], &out).unwrap_err();
    assert!(matches!(e, CampaignError::ShardSpecDiffers { .. }), "{e:?}");
    let e = name(e);
    assert!(
        e.contains(&o2.display().to_string())
            && e.contains("decision.threshold (0.05 there, 0.14 here)"),
        "{e}"
    );
    let e = merge(&[s1.clone(), s2.clone()], &s2.join(".")).unwrap_err();
    assert!(matches!(e, CampaignError::OutputIsInput { .. }), "{e:?}");

    // the complete merge equals the unsharded campaign (timings aside) and is not partial
    let rep = merge(&[s2.clone(), s1.clone()], &out).unwrap();
    assert!(!rep.partial);
    let json = |d: &Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("campaign.json")).unwrap())
                .unwrap();
        v.as_object_mut().unwrap().remove("timings");
        v
    };
    assert_eq!(json(&out), json(&full));

    // merged again into its own directory: replaced; into another campaign's: refused, naming
    // the differing field, and the other campaign is left as it was, unless --force
    merge(&[s1.clone(), s2.clone()], &out).unwrap();
    assert_eq!(json(&out), json(&full));
    let before = std::fs::read_to_string(o2.join("spec.json")).unwrap();
    let e = merge(&[s1.clone(), s2.clone()], &o2).unwrap_err();
    assert!(matches!(e, CampaignError::OtherCampaign { .. }), "{e:?}");
    let e = name(e);
    assert!(
        e.contains("decision.threshold (0.05 there, 0.14 here)") && e.contains("--force"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(o2.join("spec.json")).unwrap(),
        before
    );
    let rep = merge_shards(&[s1.clone(), s2.clone()], &o2, false, true).unwrap();
    assert!(!rep.partial);
    assert_eq!(json(&o2), json(&full));
    for d in [full, s1, s2, out, t3, o2] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Every file of `dir` (name, bytes), the lock file aside.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file())
        .map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            (name, std::fs::read(e.path()).unwrap())
        })
        .filter(|(n, _)| !n.starts_with('.'))
        .collect();
    v.sort();
    v
}

/// Two twin shapes (the noise axis), two seeds each: cases 0, 1 are the first shape.
fn two_shapes() -> CampaignSpec {
    let text = "base = \"fdi\"\ncalibration_runs = 2\n[axes]\nseeds = 2\n\
                \"uncertainty.noise.level\" = [0.01, 0.02]\n";
    let sets: Vec<String> = FAST.iter().map(ToString::to_string).collect();
    CampaignSpec::from_toml(text, None, &sets).unwrap()
}

#[test]
fn a_resume_leaves_a_finished_campaign_as_it_was_and_calibrates_every_shape() {
    let s = two_shapes();
    let full = tmp("r-full");
    run(&s, &full, &opts()).unwrap();
    let before = files(&full);
    assert!(before.iter().any(|(n, _)| n == "campaign.json"));
    // resumed when finished: nothing runs and every file stays byte for byte
    let r = run_campaign(&s, &full, &resume(), None).unwrap();
    assert!(r.complete && r.timings.cases == 0);
    let rep = rampguard_sim::campaign::finalize_run(&full, &r).unwrap();
    assert_eq!(files(&full), before);
    assert_eq!(
        rep.calibration.len(),
        2,
        "both operating points are read back"
    );
    // stopped after the first shape's cases: the resume calibrates both shapes again, so the
    // operating points and the statistics are those of the uninterrupted campaign
    let part = tmp("r-part");
    run(
        &s,
        &part,
        &RunOptions {
            limit: Some(2),
            ..opts()
        },
    )
    .unwrap();
    let r = run_campaign(&s, &part, &resume(), None).unwrap();
    assert!(!r.complete && r.timings.cases == 2);
    rampguard_sim::campaign::finalize_run(&part, &r).unwrap();
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(
        read(&part, "operating-point.json"),
        read(&full, "operating-point.json")
    );
    let json = |d: &Path| {
        let mut v: serde_json::Value = serde_json::from_str(&read(d, "campaign.json")).unwrap();
        v.as_object_mut().unwrap().remove("timings");
        v
    };
    assert_eq!(json(&part), json(&full));
    for d in [full, part] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn records_that_are_not_their_cases_are_cut_on_resume_and_left_out_of_a_merge() {
    let s = spec("fdi", 4, &[]);
    let full = tmp("x-full");
    run(&s, &full, &opts()).unwrap();
    let s1 = tmp("x-s1");
    let s2 = tmp("x-s2");
    run(&s, &s1, &shard(1, 2, None)).unwrap();
    run(&s, &s2, &shard(2, 2, None)).unwrap();
    let jsonl = |d: &Path| std::fs::read_to_string(d.join("cases.jsonl")).unwrap();
    let clean = jsonl(&s1);
    let first = clean.lines().next().unwrap().to_string();
    let of_s2 = jsonl(&s2).lines().next().unwrap().to_string();
    let mut v: serde_json::Value = serde_json::from_str(&first).unwrap();
    v["index"] = 99.into();
    let outside = v.to_string();
    let mut v: serde_json::Value = serde_json::from_str(&first).unwrap();
    v["seed"] = 12345.into();
    let wrong_seed = v.to_string();
    // case 0 with another seed first: it must not replace the real case 0
    let dirty = format!("{wrong_seed}\n{clean}{first}\n{of_s2}\n{outside}\n");
    std::fs::write(s1.join("cases.jsonl"), &dirty).unwrap();
    // the merge leaves the four lines out, counts them, and equals the unsharded campaign
    let out = tmp("x-out");
    let rep = merge(&[s1.clone(), s2.clone()], &out).unwrap();
    assert_eq!(rep.bad_lines, 4);
    let strip = |d: &Path| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("campaign.json")).unwrap())
                .unwrap();
        for k in ["timings", "bad_lines"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    assert_eq!(strip(&out), strip(&full));
    // a resume cuts them away (atomically) and counts them
    let r = run_campaign(
        &s,
        &s1,
        &RunOptions {
            resume: true,
            ..shard(1, 2, None)
        },
        None,
    )
    .unwrap();
    assert_eq!((r.bad_lines, r.timings.cases), (4, 0));
    assert!(
        r.bad_reasons.contains("1 a case recorded twice")
            && r.bad_reasons.contains("2 an index outside")
            && r.bad_reasons.contains("1 a seed"),
        "{}",
        r.bad_reasons
    );
    assert_eq!(jsonl(&s1), clean);
    for d in [full, s1, s2, out] {
        let _ = std::fs::remove_dir_all(d);
    }
}
