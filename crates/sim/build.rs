//! Sets `RAMPGUARD_GIT_COMMIT` to the commit the source tree is, from the first of:
//! 1. `RAMPGUARD_GIT_COMMIT` in the build's environment (a packager who knows it);
//! 2. `git rev-parse HEAD` of the source tree;
//! 3. the file `git-commit` next to this script, which `git archive` fills in (it is marked
//!    `export-subst` in `.gitattributes`: `$Format:%H$` becomes the commit), so a tarball made
//!    by `git archive` (or a forge's download) without `.git` still knows its commit;
//! 4. `unknown` (the build never fails for want of git).
//!
//! Sets `RAMPGUARD_GIT_DIRTY` to the FNV-1a 64 (hex) of `git diff HEAD` when the commit came
//! from git and tracked files differ from it, else to the empty string: the code is then not
//! the commit's, and `code_version()` says so (`-dirty.<hash>`), so that nothing keyed by the
//! version (the shared calibration cache) takes results of other code for this code's.
//!
//! Reruns when HEAD moves (a commit, a checkout), the variable changes, or a file under the
//! workspace's `crates/` changes (for the dirty flag).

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
    let given = std::env::var("RAMPGUARD_GIT_COMMIT")
        .ok()
        .filter(|c| is_commit(c));
    let from_git = git(&["rev-parse", "HEAD"]).filter(|c| is_commit(c));
    let dirty = if given.is_none() && from_git.is_some() {
        git(&["diff", "HEAD", "--no-ext-diff", "--no-color"]).map(|d| {
            let mut h: u64 = 0xcbf2_9ce4_8422_2325;
            for b in d.bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
            format!("{h:016x}")
        })
    } else {
        None
    };
    let commit = given
        .or(from_git)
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
    // the workspace's sources and manifests: an edit changes the dirty hash
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for p in ["crates", "Cargo.toml", "Cargo.lock"] {
        watch.push(root.join(p));
    }
    for p in watch.iter().filter(|p| p.exists()) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    println!("cargo:rustc-env=RAMPGUARD_GIT_COMMIT={commit}");
    println!(
        "cargo:rustc-env=RAMPGUARD_GIT_DIRTY={}",
        dirty.unwrap_or_default()
    );
}
