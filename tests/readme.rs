//! The README's examples run as written: its `ipva plot results/smoke ... --points KEYS` names
//! points that results/smoke holds.

mod common;

use common::*;

#[test]
fn readme_points_example_names_points_of_the_committed_smoke_sweep() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let line = readme.lines().find(|l| l.starts_with("ipva plot results/smoke") && l.contains("--points")).unwrap();
    let keys = line.split("--points").nth(1).unwrap().split_whitespace().next().unwrap();
    let dir = temp_dir("readme_points");
    let copy = dir.join("smoke");
    std::fs::create_dir_all(&copy).unwrap();
    for file in ["points.parquet", "spec.toml"] {
        std::fs::copy(root.join("results/smoke").join(file), copy.join(file)).unwrap();
    }
    run_ok(&dir, &["plot", "smoke", "--what", "pdf", "--points", keys]);
    assert!(copy.join("plots/phi_pdf.png").exists());
}

/// summary.md's `command` row reproduces the run: a sweep run with `--out` says so.
#[test]
fn summary_command_keeps_out() {
    let dir = temp_dir("readme_out");
    write(&dir, "s.toml", &quick_spec("q", ""));
    run_ok(&dir, &["run", "s.toml", "--out", "elsewhere"]);
    run_ok(&dir, &["report", "elsewhere"]);
    let summary = std::fs::read_to_string(dir.join("elsewhere/summary.md")).unwrap();
    assert!(summary.contains("| command | `ipva run s.toml --out elsewhere` |"), "{summary}");
}
