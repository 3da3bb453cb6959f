//! Records the git commit the engine is built from (`IPVA_GIT_COMMIT`, read by `io::git_commit`)
//! so every Parquet file can name it, with `+dirty` where the sources built differ from it.
//! Outside a git checkout nothing is set.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if let Some(commit) = git(&["rev-parse", "HEAD"]) {
        // A build from a tree whose sources differ from that commit is not that commit's engine:
        // it says so, so that results name the code that made them.
        let built = ["src", "build.rs", "Cargo.toml", "Cargo.lock"];
        let status = git(&[&["status", "--porcelain", "--untracked-files=no", "--"][..], &built].concat());
        let dirty = status.is_some_and(|s| !s.is_empty());
        println!("cargo:rustc-env=IPVA_GIT_COMMIT={commit}{}", if dirty { "+dirty" } else { "" });
        for path in built {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    // Rebuild when HEAD moves: HEAD itself, and the branch it points to.
    let mut watched = vec!["HEAD".to_string()];
    watched.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for name in watched {
        if let Some(path) = git(&["rev-parse", "--git-path", &name]) {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
