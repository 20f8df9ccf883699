//! Sets `RAMPGUARD_GIT_COMMIT` to the commit the source tree is, from the first of:
//! 1. `RAMPGUARD_GIT_COMMIT` in the build's environment (a packager who knows it);
//! 2. `git rev-parse HEAD` of the source tree;
//! 3. the file `git-commit` next to this script, which `git archive` fills in (it is marked
//!    `export-subst` in `.gitattributes`: `$Format:%H$` becomes the commit), so a tarball made
//!    by `git archive` (or a forge's download) without `.git` still knows its commit;
//! 4. `unknown` (the build never fails for want of git).
//!
//! Reruns when HEAD moves (a commit, a checkout) or the variable changes.

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (!s.is_empty()).then_some(s)
}

/// A full commit hash (40 hexadecimal digits, or 64 in a SHA-256 repository).
fn is_commit(c: &str) -> bool {
    matches!(c.len(), 40 | 64) && c.chars().all(|ch| ch.is_ascii_hexdigit())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=git-commit");
    println!("cargo:rerun-if-env-changed=RAMPGUARD_GIT_COMMIT");
    let exported = || {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("git-commit");
        Some(std::fs::read_to_string(path).ok()?.trim().to_string())
    };
    let commit = std::env::var("RAMPGUARD_GIT_COMMIT")
        .ok()
        .filter(|c| is_commit(c))
        .or_else(|| git(&["rev-parse", "HEAD"]).filter(|c| is_commit(c)))
        .or_else(|| exported().filter(|c| is_commit(c)))
        .unwrap_or_else(|| "unknown".to_string());
    // HEAD (a checkout), its reflog (a commit on this worktree) and the branch's ref file (a
    // commit, also without a reflog); refs live in the common dir of a worktree
    let mut watch = Vec::new();
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        watch.push(Path::new(&dir).join("HEAD"));
        watch.push(Path::new(&dir).join("logs/HEAD"));
    }
    if let (Some(common), Some(r)) = (
        git(&["rev-parse", "--path-format=absolute", "--git-common-dir"]),
        git(&["rev-parse", "--symbolic-full-name", "HEAD"]),
    ) && r.starts_with("refs/")
    {
        watch.push(Path::new(&common).join(r));
    }
    for p in watch.iter().filter(|p| p.exists()) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    println!("cargo:rustc-env=RAMPGUARD_GIT_COMMIT={commit}");
}
