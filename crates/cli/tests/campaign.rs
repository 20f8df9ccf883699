//! `rampguard campaign` and `rampguard merge` refuse to mix results: exit 2 naming the
//! directory and the reason; bad cases.jsonl lines are reported on stderr.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rampguard(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rampguard"))
        .args(args)
        .output()
        .expect("binary runs")
}

fn tmp_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("rampguard-cli-camp-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `campaign fdi --runs 4` on coarse, short numerics into `out`, then `extra`.
fn campaign(out: &Path, extra: &[&str]) -> Output {
    let out = out.display().to_string();
    let mut a = vec![
        "campaign",
        "fdi",
        "--runs",
        "4",
        "--no-plots",
        "--out",
        &out,
    ];
    for s in [
        "numerics.t_end=200",
        "numerics.dx=20",
        "numerics.order=1",
        "attack.onset_s=150",
        "decision.warmup_s=100",
    ] {
        a.extend(["--set", s]);
    }
    a.extend(extra);
    rampguard(&a)
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn campaign_refusals_exit_2_and_bad_lines_are_reported() {
    let d = tmp_dir("refuse");
    let o = campaign(&d, &["--set", "decision.threshold=0.14", "--limit", "2"]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    // resume with another threshold: refused, the field and both values named
    let o = campaign(&d, &["--set", "decision.threshold=0.05", "--resume"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "--resume: {} differs at decision.threshold (0.14 there, 0.05 here)",
            d.join("spec.json").display()
        )),
        "{err}"
    );
    // the same spec without --resume: refused, suggesting --resume or --force
    let o = campaign(&d, &["--set", "decision.threshold=0.14"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--resume") && err.contains("--force"), "{err}");
    // --resume and --force exclude each other
    let o = campaign(&d, &["--resume", "--force"]);
    assert_eq!(o.status.code(), Some(2));
    // a truncated last line: reported and cut, the resume completes
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(d.join("cases.jsonl"))
            .unwrap();
        f.write_all(b"{\"index\": 3, \"ax").unwrap();
    }
    let o = campaign(&d, &["--set", "decision.threshold=0.14", "--resume"]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("cut 1 bad line(s) (1 unreadable"), "{err}");
    assert!(out.contains("4 of 4 cases recorded"), "{out}");
    let cj = std::fs::read_to_string(d.join("campaign.json")).unwrap();
    assert!(cj.contains("\"bad_lines\": 1"), "{cj}");
    // another spec with --force replaces it
    let o = campaign(&d, &["--set", "decision.threshold=0.05", "--force"]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn merge_refusals_name_the_shard_and_exit_2() {
    let s1 = tmp_dir("s1");
    let s2 = tmp_dir("s2");
    let out = tmp_dir("merged");
    for (d, sh) in [(&s1, "1/2"), (&s2, "2/2")] {
        let o = campaign(d, &["--shard", sh]);
        let (stdout, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{err}");
        // the held-out operating point is printed beside the scenario's own threshold
        for line in [
            "at the scenario's own decision rule and threshold",
            "operating point: threshold",
            "alarmed (the evaluated runs' nominal twins)",
        ] {
            assert!(stdout.contains(line), "{stdout} lacks {line}");
        }
    }
    let (p1, p2, po) = (
        s1.display().to_string(),
        s2.display().to_string(),
        out.display().to_string(),
    );
    for (args, names) in [
        (vec![&p1[..], &p2, &p1], vec![&p1[..], "both shard 1/2"]),
        (vec![&p1[..]], vec!["shard 2/2", "missing", "--partial"]),
        (
            vec![&p1[..], &p2, "--out", &p1],
            vec![&p1[..], "is one of the shard"],
        ),
    ] {
        let mut a = vec!["merge"];
        a.extend(args.iter().copied());
        if !a.contains(&"--out") {
            a.extend(["--out", &po]);
        }
        let o = rampguard(&a);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        for n in names {
            assert!(err.contains(n), "{a:?}: {err} lacks {n}");
        }
    }
    // --partial merges what there is, and says so
    let o = rampguard(&["merge", &p1, "--out", &po, "--partial"]);
    let (stdout, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(stdout.contains("partial"), "{stdout}");
    let cj = std::fs::read_to_string(out.join("campaign.json")).unwrap();
    assert!(cj.contains("\"partial\": true"), "{cj}");
    // both shards: complete
    let o = rampguard(&["merge", &p1, &p2, "--out", &po]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let cj = std::fs::read_to_string(out.join("campaign.json")).unwrap();
    assert!(cj.contains("\"partial\": false"), "{cj}");
    // into a directory with another campaign (shard 2/2 is another spec: its shard): refused,
    // exit 2, the directory untouched; --force replaces it
    let before = std::fs::read_to_string(s2.join("cases.jsonl")).unwrap();
    let other = tmp_dir("other");
    let o = campaign(&other, &["--shard", "1/3"]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let pother = other.display().to_string();
    let o = rampguard(&["merge", &p1, &p2, "--out", &pother]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("holds another campaign") && err.contains("--force"),
        "{err}"
    );
    assert!(other.join("spec.json").exists());
    let o = rampguard(&["merge", &p1, &p2, "--out", &pother, "--force"]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let cj = std::fs::read_to_string(other.join("campaign.json")).unwrap();
    assert!(cj.contains("\"partial\": false"), "{cj}");
    assert_eq!(
        std::fs::read_to_string(s2.join("cases.jsonl")).unwrap(),
        before
    );
    for d in [s1, s2, out, other] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The paper's threshold on the paper's FDI detects "every" run when alarms before the causal
/// bound count; the printout and campaign.json lead with the causal figures, and keep the
/// paper's view labelled as such.
#[test]
fn the_causal_figures_lead_and_the_papers_view_is_labelled() {
    let d = tmp_dir("honest");
    let o = campaign(&d, &["--set", "decision.threshold=0.02"]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let at = |needle: &str| {
        out.find(needle)
            .unwrap_or_else(|| panic!("{out} lacks {needle}"))
    };
    assert!(
        at("causal: the first alarm at or after the measured causal bound")
            < at("paper's view detection")
    );
    assert!(at("  detection   ") < at("paper's view"));
    // the causal operating characteristic is not a ROC: it has no area (issue 24)
    assert!(!out.contains("causal AUC"), "{out}");
    let cj = std::fs::read_to_string(d.join("campaign.json")).unwrap();
    let key = |k: &str| {
        cj.find(&format!("\"{k}\":"))
            .unwrap_or_else(|| panic!("campaign.json lacks {k}"))
    };
    assert!(key("causal_detection") < key("detection"));
    assert!(key("causal_delay_s") < key("delay_s"));
    assert!(!cj.contains("auc_causal"));
    let _ = std::fs::remove_dir_all(&d);
}
