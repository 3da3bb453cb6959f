//! `[prune] method = "mc-refine"`: a coarse Monte Carlo pass refined near class changes gives
//! the unpruned map's classes for less work, and every computed cell is bit-identical to the
//! same cell of the unpruned sweep.

mod common;

use common::*;

/// Fig. 2.7a's plane (sdof, eta = 0.6) above the rotation region: bimodal at moderate pivot
/// damping, monomodal above ξp ≈ 0.05 — one class boundary across a 14 x 9 grid.
///
/// 768 realizations a cell: with 384, a quarter of the bimodal region's cells came out
/// undetermined, scattered, each one refined with its neighbours, so the work saved was up to
/// the sample (engine 0.2's streams computed 76 cells, engine 0.3's 88). With 768 both
/// engines leave 16 of 126 undetermined and compute 76.
fn spec(name: &str, prune: &str) -> String {
    let d = "linear = { start = 0.02, stop = 0.06, num = 9 }";
    sdof_plane_spec(name, 3, 14, d, (768, 500.0, 200.0), prune)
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
    // (768 realizations still leave a few such cells inside the bimodal region).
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
    screened_map_fills_only_confident_cells(&dir, &full);
}

/// `[prune] method = "screen"` on three D columns of the same map (their values exactly the
/// full map's, so every cell has the full map's key): the averaged detector fills only cells it
/// is confident about, away from predicted changes and outside the audit; Monte Carlo cells
/// are bit-identical to the full map's; where the full map is determined, no filled cell
/// contradicts it.
fn screened_map_fills_only_confident_cells(dir: &std::path::Path, full: &ipva::arrow::record_batch::RecordBatch) {
    let d = floats(full, "D");
    let mut columns: Vec<f64> = Vec::new();
    for x in d {
        if !columns.iter().any(|c| c.to_bits() == x.to_bits()) {
            columns.push(x);
        }
    }
    let picked = format!("[{:?}, {:?}, {:?}]", columns[0], columns[4], columns[8]);
    let text = spec("screened", "[prune]\nmethod = \"screen\"\naudit = 0.2")
        .replace("linear = { start = 0.02, stop = 0.06, num = 9 }", &format!("values = {picked}"));
    assert!(text.contains(&picked));
    write(dir, "screened.toml", &text);
    let plan = run_ok(dir, &["plan", "screened.toml"]);
    assert!(
        String::from_utf8_lossy(&plan.stdout).contains("pruned (screen, audit 0.2"),
        "plan says what the screen sends to Monte Carlo"
    );
    let log = stderr(&run_ok(dir, &["run", "screened.toml"]));
    assert!(log.contains("screen stage") && log.contains("monte-carlo stage") && log.contains("screen audit"), "{log}");
    let s = read(&dir.join("results/screened/points.parquet"));
    assert_eq!(s.num_rows(), 14 * 3);
    let full_keys = texts(full, "key");
    let row_in_full: Vec<usize> =
        texts(&s, "key").iter().map(|k| full_keys.iter().position(|f| f == k).expect("a full-map cell")).collect();
    let (source, class, predicted) = (texts(&s, "class_source"), texts(&s, "pdf_class"), texts(&s, "averaged_class"));
    let reason = s.column_by_name("screen_reason").expect("screen_reason");
    let confident = s.column_by_name("averaged_confident").expect("averaged_confident");
    let confident = confident.as_any().downcast_ref::<ipva::arrow::array::BooleanArray>().expect("bool");
    let (theta, full_theta, full_class) =
        (floats(&s, "theta_dot_ms"), floats(full, "theta_dot_ms"), texts(full, "pdf_class"));
    let (mut filled, mut computed, mut checked) = (0, 0, 0);
    for i in 0..s.num_rows() {
        let j = row_in_full[i];
        if source[i] == "averaged" {
            filled += 1;
            assert!(confident.value(i) && reason.is_null(i), "cell {i}: filled only where confident and not chosen");
            assert_eq!(class[i], predicted[i]);
            assert!(theta[i].is_nan(), "a filled cell carries no Monte Carlo number");
            if full_class[j] != "undetermined" && class[i] != "undetermined" {
                checked += 1;
                assert_eq!(class[i], full_class[j], "cell {i}: the detector's confident class contradicts Monte Carlo");
            }
        } else {
            computed += 1;
            assert_eq!(source[i], "monte-carlo");
            assert!(!reason.is_null(i));
            assert_eq!(theta[i].to_bits(), full_theta[j].to_bits(), "cell {i} differs from the full map's");
            assert_eq!(class[i], full_class[j]);
        }
        if !confident.value(i) {
            assert_eq!(source[i], "monte-carlo", "cell {i}: not confident, so Monte Carlo");
        }
    }
    eprintln!(
        "screen: {computed} cells by Monte Carlo, {filled} filled, {checked} of them checked against the full map"
    );
    assert!(filled > 0 && computed > 0, "{filled} filled, {computed} computed");
    run_ok(dir, &["report", "results/screened"]);
    let summary = std::fs::read_to_string(dir.join("results/screened/summary.md")).unwrap_or_default();
    assert!(summary.contains("pruned (screen)") && summary.contains("screen audit"), "{summary}");
    let status = String::from_utf8_lossy(&run_ok(dir, &["status", "results/screened"]).stdout).into_owned();
    assert!(status.contains("stage screen") && status.contains("stage monte-carlo"), "{status}");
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
    // The shards of a pruned sweep are those of a stage, and a later stage waits for the first.
    let out = run(&dir, &["run", "p.toml", "--shard", "0/3"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("--stage coarse") && stderr(&out).contains("ipva run p.toml"), "{}", stderr(&out));
    let out = run(&dir, &["run", "p.toml", "--stage", "refine", "--shard", "0/3"]);
    assert!(!out.status.success() && stderr(&out).contains("not done yet"), "{}", stderr(&out));
    let out = run(&dir, &["run", "p.toml", "--stage", "fine", "--shard", "0/3"]);
    assert!(!out.status.success() && stderr(&out).contains("coarse, refine"), "{}", stderr(&out));
    // Stage by stage with --threads, as SLURM tasks run them: choosing the second stage reads
    // the first on the worker threads, so --threads must be applied before that read.
    for i in 0..3 {
        run_ok(&dir, &["run", "p.toml", "--stage", "coarse", "--shard", &format!("{i}/3"), "--threads", "1"]);
    }
    let refine: Vec<_> = (1..=3)
        .map(|n| run(&dir, &["run", "p.toml", "--stage", "refine", "--shard", &format!("0/{n}"), "--threads", "1"]))
        .collect();
    assert!(refine.iter().all(|o| !stderr(o).contains("thread pool")), "{}", stderr(&refine[0]));
    assert!(refine.iter().any(|o| o.status.success()), "{}", stderr(&refine[2]));
    // Bad screen keys: each refused with its line and the allowed range; nothing is run.
    for (extra, key, line, allowed) in [
        ("method = \"screen\"\naudit = 1.5", "prune.audit", 21, "allowed: 0 to 1"),
        ("method = \"screen\"\nstride = 4", "prune.stride", 21, "remove it"),
        ("method = \"mc-refine\"\naudit = 0.1", "prune.audit", 21, "remove it"),
        ("method = \"screen\"\nband = 40", "prune.band", 21, "allowed: 0 to 16"),
    ] {
        write(&dir, "s.toml", &spec("s", &format!("[prune]\n{extra}")));
        let out = run(&dir, &["run", "s.toml"]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{extra}");
        assert!(
            err.contains(&format!("s.toml:{line}:")) && err.contains(key) && err.contains(allowed),
            "{extra}: {err}"
        );
        assert!(!dir.join("results/s").exists());
    }
    let averaged = spec("a", "[method]\nkind = \"averaged\"\n[prune]\nmethod = \"screen\"");
    write(&dir, "a.toml", &averaged);
    let out = run(&dir, &["run", "a.toml"]);
    assert!(!out.status.success() && stderr(&out).contains("runs no Monte Carlo"), "{}", stderr(&out));
}
