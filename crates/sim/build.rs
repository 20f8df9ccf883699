//! Sets `RAMPGUARD_GIT_COMMIT` to `git rev-parse HEAD` of the source tree, or `unknown` when git
//! or the repository is not there (the build never fails for want of git). Reruns when HEAD
//! moves (a commit, a checkout).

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

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let commit = git(&["rev-parse", "HEAD"])
        .filter(|c| c.chars().all(|ch| ch.is_ascii_hexdigit()))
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
