//! Every spec in `sweeps/` keeps working: each runs end to end (run, merge, plots, report) in a
//! reduced form — 32 realizations, 100 time units after the burn-in — so CI exercises the
//! studies without their compute. The full runs are committed under `results/<study>/`.

mod common;

use std::path::Path;

use common::*;

/// The spec with a small ensemble: realizations 32, t_end = burn_in + 100; a sequential
/// ensemble keeps its rule with a first batch of 8 (looks at 8, 16, 32).
fn reduced(text: &str) -> String {
    let number = |key: &str| -> Option<f64> {
        text.lines().find_map(|l| l.trim().strip_prefix(&format!("{key} = "))?.trim().parse().ok())
    };
    let burn_in = number("burn_in").unwrap_or(100.0);
    text.lines()
        .map(|l| {
            if l.trim_start().starts_with("realizations = ") {
                "realizations = 32".to_string()
            } else if l.trim_start().starts_with("adaptive = ") {
                let first = l.find("first = ").map(|i| i + "first = ".len());
                let end = first.and_then(|i| l[i..].find(|c: char| !c.is_ascii_digit()).map(|j| i + j));
                match (first, end) {
                    (Some(i), Some(j)) => format!("{}8{}", &l[..i], &l[j..]),
                    _ => l.to_string(),
                }
            } else if l.trim_start().starts_with("t_end = ") {
                format!("t_end = {:.1}", burn_in + 100.0)
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn every_study_spec_runs_reduced_and_reports() {
    let sweeps = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps");
    let mut specs: Vec<_> = std::fs::read_dir(&sweeps)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    specs.sort();
    assert!(specs.len() >= 9, "the study specs are missing: {specs:?}");
    let dir = temp_dir("study_specs");
    for spec in specs {
        let stem = spec.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&spec).unwrap();
        assert!(text.starts_with("# "), "{stem}: the header comment says which figure it reproduces");
        let file = format!("{stem}.toml");
        write(&dir, &file, &reduced(&text));
        let out = format!("out/{stem}");
        run_ok(&dir, &["run", &file, "--out", &out]);
        let results = dir.join(&out);
        assert!(results.join("points.parquet").exists(), "{stem}: no points.parquet");
        assert!(
            results.join("plots/bifurcation_map.png").exists()
                || results.join("plots/bifurcation_curvature.png").exists(),
            "{stem}: no map"
        );
        run_ok(&dir, &["report", &out]);
        let summary = std::fs::read_to_string(results.join("summary.md")).unwrap();
        assert!(summary.contains("## P-bifurcation"), "{stem}: summary without the bifurcation section");
    }
}
