//! Records the commit this crate is built from (`EVAGEN_BUILD_COMMIT`, empty outside a git
//! checkout), so that a run's meta.json names the code that ran even when it is launched
//! outside the checkout. A build from a checkout whose code differs from its commit says so
//! (`<commit>-dirty`): such a binary is never taken for the commit's. The build script reruns
//! when HEAD or its branch moves, or when any of the code that goes into a binary changes.

use std::path::Path;
use std::process::Command;

/// What goes into the library and its binaries, relative to the workspace root.
const CODE: &[&str] = &[
    "Cargo.toml",
    "Cargo.lock",
    "crates/envs/Cargo.toml",
    "crates/envs/src",
    "crates/envs/data",
    "crates/evagen/Cargo.toml",
    "crates/evagen/src",
    "crates/cli/Cargo.toml",
    "crates/cli/src",
    "crates/cli/assets",
    "crates/py/Cargo.toml",
    "crates/py/src",
];

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut status =
        vec!["-C", root.to_str().unwrap(), "status", "--porcelain", "--untracked-files=all", "--"];
    status.extend(CODE);
    let commit = match (git(&["rev-parse", "HEAD"]), git(&status)) {
        (Some(c), Some(changes)) if !changes.is_empty() => format!("{c}-dirty"),
        (c, _) => c.unwrap_or_default(),
    };
    println!("cargo:rustc-env=EVAGEN_BUILD_COMMIT={commit}");
    println!("cargo:rerun-if-changed=build.rs");
    for path in CODE {
        println!("cargo:rerun-if-changed={}", root.join(path).display());
    }
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
        println!("cargo:rerun-if-changed={dir}/packed-refs");
        println!("cargo:rerun-if-changed={dir}/index");
        if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={dir}/{branch}");
        }
    }
}
