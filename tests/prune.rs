//! `[prune] method = "mc-refine"`: a coarse Monte Carlo pass refined near class changes gives
//! the unpruned map's classes for less work, and every computed cell is bit-identical to the
//! same cell of the unpruned sweep.

mod common;

use common::*;

/// Fig. 2.7a's plane (sdof, eta = 0.6) above the rotation region: bimodal at moderate pivot
/// damping, monomodal above ξp ≈ 0.05 — one class boundary across a 14 x 9 grid.
fn spec(name: &str, prune: &str) -> String {
    format!(
        r#"name = "{name}"
model = "sdof"
seed = 9
shards = 3
[fixed]
eta = 0.6
mu_r = 0.3
xi = 0.02
[[axis]]
key = "xi_p"
linear = {{ start = 0.015, stop = 0.08, num = 14 }}
[[axis]]
key = "D"
linear = {{ start = 0.02, stop = 0.06, num = 9 }}
[ensemble]
realizations = 384
t_end = 500.0
burn_in = 200.0
{prune}
"#
    )
}

#[test]
fn pruned_map_matches_the_full_map_for_less_work_with_identical_cells() {
    let dir = temp_dir("prune");
    write(&dir, "full.toml", &spec("full", ""));
    write(&dir, "pruned.toml", &spec("pruned", "[prune]\nmethod = \"mc-refine\"\nstride = 4\nband = 1"));
    run_ok(&dir, &["run", "full.toml"]);
    let out = run_ok(&dir, &["run", "pruned.toml"]);
    let log = stderr(&out);
    assert!(log.contains("coarse stage") && log.contains("refine stage"), "{log}");
    let full = read(&dir.join("results/full/points.parquet"));
    let pruned = read(&dir.join("results/pruned/points.parquet"));
    assert_eq!(pruned.num_rows(), full.num_rows(), "one row per cell");
    let source = texts(&pruned, "class_source");
    let computed = source.iter().filter(|s| *s == "monte-carlo").count();
    eprintln!("pruning computed {computed} of {} cells", full.num_rows());
    assert!(computed < full.num_rows() * 7 / 10, "pruning computed {computed} of {} cells", full.num_rows());
    let (cf, cp) = (texts(&full, "pdf_class"), texts(&pruned, "pdf_class"));
    assert!(cf.iter().any(|c| c == "bimodal") && cf.iter().any(|c| c != "bimodal"), "the map has a boundary: {cf:?}");
    // The stated loss: no cell whose class both maps determine differs; a filled cell may
    // take a neighbour's class where the unpruned map's own ensemble was undetermined
    // (384 realizations leave a few such cells inside the bimodal region).
    let determined = |c: &str| c != "undetermined";
    let differ: Vec<usize> = (0..cf.len()).filter(|&i| cf[i] != cp[i]).collect();
    let contradict: Vec<usize> = differ.iter().copied().filter(|&i| determined(&cf[i]) && determined(&cp[i])).collect();
    eprintln!(
        "classes differ from the unpruned map in {} of {} cells, {} of them with both classes determined",
        differ.len(),
        cf.len(),
        contradict.len()
    );
    assert!(contradict.is_empty(), "determined classes differ at {contradict:?}: {cf:?} vs {cp:?}");
    assert!(differ.len() <= cf.len() / 10, "classes differ at {differ:?}");
    assert!(differ.iter().all(|&i| source[i] == "filled"));
    let (pf, pp) = (floats(&full, "theta_dot_ms"), floats(&pruned, "theta_dot_ms"));
    for i in 0..pf.len() {
        if source[i] == "monte-carlo" {
            assert_eq!(pf[i].to_bits(), pp[i].to_bits(), "cell {i} differs from the unpruned sweep");
        } else {
            assert!(pp[i].is_nan(), "a filled cell carries no Monte Carlo number");
        }
    }
    let map = read(&dir.join("results/pruned/bifurcation_map.parquet"));
    assert_eq!(texts(&map, "class_source"), source);
    assert!(dir.join("results/pruned/plots/bifurcation_map.png").exists());
    let status = run_ok(&dir, &["status", "results/pruned"]);
    let text = String::from_utf8_lossy(&status.stdout).into_owned();
    assert!(text.contains("stage coarse") && text.contains("stage refine"), "{text}");
    // A rerun finds everything done and merges the same values.
    run_ok(&dir, &["run", "pruned.toml"]);
    assert_same_values(&pruned, &read(&dir.join("results/pruned/points.parquet")));
}

#[test]
fn pruning_refuses_wpi_and_shards() {
    let dir = temp_dir("prune_bad");
    write(&dir, "wpi.toml", &spec("w", "[prune]\nmethod = \"wpi\""));
    let out = run(&dir, &["run", "wpi.toml"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("wpi.toml:") && err.contains("prune.method") && err.contains("mc-refine"), "{err}");
    write(&dir, "p.toml", &spec("p", "[prune]\nmethod = \"mc-refine\""));
    let out = run(&dir, &["run", "p.toml", "--shard", "0/3"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("runs as one job"), "{}", stderr(&out));
}
