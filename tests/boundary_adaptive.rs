//! `[prune] method = "boundary"` through the real binary, on the exact model's plane
//! (`langevin-circle`, κ₁ × κ₂), whose class boundary is known: the window-fit curvature's zero
//! (`linear::circle::window_fit_boundary`, near κ₂ = −κ₁/4). The filled map against the exact
//! classes off the band; the same bits across threads, shards and a kill + resume; bad keys
//! refused with file:line; `ipva plan` and `ipva status` per stage.

mod common;

use std::path::Path;

use common::*;

/// A 17 × 17 plane, κ₁ from 1 to 5 and κ₂ from −3 to 1 in steps of 0.25, the boundary
/// crossing it from κ₂ ≈ −0.3 to −1.3: sequential ensembles to 1024 realizations at τ = 100
/// (first looks at 64, the strategy's first cap).
fn spec(name: &str, shards: usize, prune: &str) -> String {
    format!(
        r#"name = "{name}"
model = "langevin-circle"
seed = 11
shards = {shards}

[[axis]]
key = "kappa_1"
linear = {{ start = 1.0, stop = 5.0, num = 17 }}

[[axis]]
key = "kappa_2"
linear = {{ start = -3.0, stop = 1.0, num = 17 }}

[ensemble]
realizations = 1024
adaptive = {{ first = 64, z = 3.0 }}
t_end = 100.0
burn_in = 10.0
dt = 0.02

[prune]
method = "boundary"
{prune}
"#
    )
}

const PRUNE: &str = "stride = 4\nband = 0.5\naudit = 0.2\nbudget = 120000";

/// The exact class of each cell of the 17 × 17 plane (plan order, κ₂ fastest).
fn exact_classes() -> Vec<&'static str> {
    circle_plane_exact(17).0
}

fn count(v: &[String], what: &str) -> usize {
    v.iter().filter(|s| *s == what).count()
}

/// The strategy's map against the exact classes: every cell the boundary filled (its Monte
/// Carlo neighbours all agree, it lies outside every crossing's interval) has its exact class,
/// as has every determined Monte Carlo cell; the band holds only cells next to the exact
/// boundary; the whole spends less than the uniform sequential map of the same plane; the
/// audit ran on filled cells. A determined Monte Carlo class is
/// wrong with probability below 0.3 % (the sequential test's per-look threshold, 3 SE
/// Bonferroni-adjusted), a filled class only if its neighbours are all wrong alike.
#[test]
fn boundary_map_equals_the_exact_classes_off_the_band_for_less_work() {
    let dir = temp_dir("boundary_exact");
    write(&dir, "b.toml", &spec("b", 2, PRUNE));
    let uniform = spec("u", 2, PRUNE).replace("[prune]\nmethod = \"boundary\"\n", "").replace(PRUNE, "");
    write(&dir, "u.toml", &uniform);
    let plan = String::from_utf8_lossy(&run_ok(&dir, &["plan", "b.toml"]).stdout).into_owned();
    assert!(plan.contains("pruned (boundary, band 0.5 cells") && plan.contains("at most 1600 realizations"), "{plan}");
    assert!(plan.contains("budget: 120000 realizations"), "{plan}");
    let log = stderr(&run_ok(&dir, &["run", "b.toml"]));
    assert!(log.contains("coarse stage, 25 of 289 points at cap 64") && log.contains("audit stage"), "{log}");
    assert!(log.contains("boundary: ") && log.contains("audit: the boundary's fill agrees"), "{log}");
    run_ok(&dir, &["run", "u.toml"]);
    let b = read(&dir.join("results/b/points.parquet"));
    let u = read(&dir.join("results/u/points.parquet"));
    assert_eq!(b.num_rows(), 289, "one row per target cell");
    let exact = exact_classes();
    let (class, source) = (texts(&b, "pdf_class"), texts(&b, "class_source"));
    let filled = count(&source, "boundary") + count(&source, "boundary-surface");
    let band = count(&source, "boundary-band");
    let computed = count(&source, "monte-carlo");
    eprintln!(
        "{computed} cells by Monte Carlo, {filled} filled ({} by the local surface), {band} in the band, {} unresolved",
        count(&source, "boundary-surface"),
        count(&source, "unresolved")
    );
    // A regression bound, not a physics claim (those are the class equalities below and the
    // realization count): the strategy left 93 of the 289 cells to the fill with per-line
    // intervals and leaves 95 with the pooled ones (14 of 21 crossings narrower than the band
    // against 7, 0 band cells in both), and a change that fills fewer than a quarter has lost
    // what the strategy is for.
    assert!(filled >= 289 / 4, "the boundary filled only {filled} cells");
    for k in 0..289 {
        match source[k].as_str() {
            "boundary" | "boundary-surface" => {
                assert_eq!(class[k], exact[k], "filled cell {k} ({}) against the exact class", source[k])
            }
            "boundary-band" => assert_eq!(class[k], "boundary-band"),
            "monte-carlo" if class[k] != "undetermined" => {
                assert_eq!(class[k], exact[k], "Monte Carlo cell {k} against the exact class")
            }
            "monte-carlo" | "unresolved" => {}
            other => panic!("cell {k}: class_source {other}"),
        }
    }
    // The band lies along the exact boundary: each band cell is within two cells along κ₂ of
    // a change of the exact class.
    for k in (0..289).filter(|&k| source[k] == "boundary-band") {
        let (i, j) = (k / 17, k % 17);
        let near = (j.saturating_sub(2)..(j + 3).min(17)).any(|m| exact[i * 17 + m] != exact[k]);
        assert!(near, "band cell ({i}, {j}) far from the exact boundary");
    }
    let spent = |t: &ipva::arrow::record_batch::RecordBatch| -> f64 { floats_or_u64(t, "realizations") };
    let (cost, reference) = (spent(&b), spent(&u));
    eprintln!("realizations in the final rows: boundary {cost}, uniform {reference}");
    assert!(cost < reference, "the boundary map's rows hold {cost} realizations, the uniform map's {reference}");
    // The audit ran Monte Carlo on filled cells; where it decided, it agrees with the exact class.
    let audit = b.column_by_name("boundary_audit").expect("boundary_audit");
    let audit = audit.as_any().downcast_ref::<ipva::arrow::array::BooleanArray>().unwrap();
    let before = texts(&b, "boundary_class");
    let audited: Vec<usize> = (0..289).filter(|&k| audit.value(k)).collect();
    assert!(!audited.is_empty(), "the audit ran");
    for &k in &audited {
        assert_eq!(source[k], "monte-carlo");
        assert_eq!(before[k], exact[k], "audited cell {k}: the fill's class");
    }
    let status = String::from_utf8_lossy(&run_ok(&dir, &["status", "results/b"]).stdout).into_owned();
    assert!(
        status.contains("stage coarse") && status.contains("stage refine-2") && status.contains("stage audit"),
        "{status}"
    );
    // The merge's boundaries.parquet is written from the filled map's Monte Carlo cells.
    assert!(dir.join("results/b/boundaries.parquet").exists());
    assert!(dir.join("results/b/plots/bifurcation_map.png").exists());
}

/// The sum of an integer column.
fn floats_or_u64(t: &ipva::arrow::record_batch::RecordBatch, name: &str) -> f64 {
    use ipva::arrow::array::{Array, UInt64Array};
    let c = t.column_by_name(name).unwrap().as_any().downcast_ref::<UInt64Array>().unwrap();
    (0..c.len()).filter(|&i| !c.is_null(i)).map(|i| c.value(i) as f64).sum()
}

/// The same spec gives the same bits with one thread or two, one shard or three, and after
/// a run killed mid-way and resumed.
#[test]
fn boundary_map_is_bit_identical_across_threads_shards_and_resume() {
    let dir = temp_dir("boundary_bits");
    let small = "stride = 4\naudit = 0.2\nbudget = 60000";
    write(&dir, "one.toml", &spec("s", 1, small));
    write(&dir, "three.toml", &spec("s", 3, small));
    run_ok(&dir, &["run", "one.toml", "--out", "t1", "--threads", "1"]);
    run_ok(&dir, &["run", "one.toml", "--out", "t2", "--threads", "2"]);
    run_ok(&dir, &["run", "three.toml", "--out", "three"]);
    let mut child = spawn_quiet(&dir, &["run", "three.toml", "--out", "killed"]);
    wait_for_stage(&dir.join("killed"), "refine-2");
    child.kill().unwrap();
    child.wait().unwrap();
    run_ok(&dir, &["run", "three.toml", "--out", "killed"]);
    let reference = read(&dir.join("t1/points.parquet"));
    for other in ["t2", "three", "killed"] {
        assert_same_values(&reference, &read(&dir.join(other).join("points.parquet")));
    }
}

/// Wait until a stage's shard directory appears (the run is past its earlier stages).
fn wait_for_stage(dir: &Path, stage: &str) {
    let start = std::time::Instant::now();
    while !dir.join("shards").join(stage).exists() {
        assert!(start.elapsed().as_secs() < 120, "stage {stage} never started in {}", dir.display());
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// `ipva plan` refuses the spec `text`, written as `file` in `dir`, at `file:line` with an
/// error that says each of `says` (the key, the allowed values).
fn assert_refused(dir: &Path, file: &str, text: &str, line: usize, says: &[&str]) {
    write(dir, file, text);
    let out = run(dir, &["plan", file]);
    assert!(!out.status.success(), "{file} accepted: {text}");
    let err = stderr(&out);
    assert!(err.contains(&format!("{file}:{line}:")) && says.iter().all(|s| err.contains(s)), "{file}: {err}");
}

/// Bad keys are refused with file:line, the key and the allowed range.
#[test]
fn boundary_keys_are_refused_with_file_line_and_range() {
    let dir = temp_dir("boundary_bad_keys");
    let cases = [
        ("band = 0.0", "prune.band", "above 0 and at most 16"),
        ("band = -1", "prune.band", "above 0 and at most 16"),
        ("band = \"wide\"", "prune.band", "above 0 and at most 16"),
        ("stride = 3", "prune.stride", "2, 4, 8, 16 or 32"),
        ("audit = 1.5", "prune.audit", "0 to 1"),
        ("budget = 1000", "prune.budget", "25 lattice cells x 64 realizations = 1600; allowed: at least 1600"),
    ];
    for (n, (key, name, allowed)) in cases.iter().enumerate() {
        assert_refused(&dir, &format!("bad{n}.toml"), &spec("bad", 1, key), 23, &[name, allowed]);
    }
    // A grid without an axis of three values has no boundary to locate.
    let flat = spec("flat", 1, "").replace("num = 17 }", "num = 2 }");
    write(&dir, "flat.toml", &flat);
    let err = stderr(&run(&dir, &["plan", "flat.toml"]));
    assert!(err.contains("flat.toml:21:") && err.contains("an axis of at least 3 values"), "{err}");
    // Common noise would need the batch covariance in the strategy's fits.
    let common = spec("common", 1, "").replace("dt = 0.02", "dt = 0.02\ncommon_noise = \"sweep\"");
    write(&dir, "common.toml", &common);
    let err = stderr(&run(&dir, &["plan", "common.toml"]));
    assert!(err.contains("common.toml:") && err.contains("common_noise = \"off\""), "{err}");
    // budget belongs to boundary alone.
    let other = spec("other", 1, "").replace("method = \"boundary\"", "method = \"mc-refine\"\nbudget = 5");
    write(&dir, "other.toml", &other);
    let err = stderr(&run(&dir, &["plan", "other.toml"]));
    assert!(
        err.contains("other.toml:") && err.contains("prune.budget") && err.contains("applies to another method"),
        "{err}"
    );
}

/// The per-line crossings and the local surface's (`ipva::boundary::surface`) on the committed
/// uniform 30 × 30 class-F map (`results/ch3-class-f-map-30`, every cell by sequential Monte
/// Carlo), in grid cells: (crossings, bounded intervals, median half-width of the bounded ones,
/// intervals narrower than half a cell, crossings the surface located).
fn class_f_crossings(pool: Option<ipva::boundary::Pool>) -> (usize, usize, f64, usize, usize) {
    use ipva::arrow::array::{Array, Float64Array, UInt64Array};
    use ipva::boundary::{Field, Settings, surface};
    use ipva::ensemble::pdf::PdfClass;
    let t = read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("results/ch3-class-f-map-30/points.parquet"));
    let column = |name: &str| -> Vec<f64> {
        let c = t.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap().clone();
        (0..c.len()).map(|i| if c.is_null(i) { f64::NAN } else { c.value(i) }).collect()
    };
    let index = |values: &[f64]| -> Vec<usize> {
        let mut distinct = values.to_vec();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        assert_eq!(distinct.len(), 30);
        values.iter().map(|v| distinct.iter().position(|d| d == v).unwrap()).collect()
    };
    let (d, xi) = (index(&column("d")), index(&column("xi_e")));
    let (curvature, se) = (column("curvature"), column("curvature_se"));
    let classes = texts(&t, "pdf_class");
    let used = t.column_by_name("realizations").unwrap().as_any().downcast_ref::<UInt64Array>().unwrap().clone();
    let mut field = (vec![f64::NAN; 900], vec![f64::NAN; 900], vec![PdfClass::Undetermined; 900], vec![0; 900]);
    for r in 0..t.num_rows() {
        let k = d[r] * 30 + xi[r];
        field.0[k] = curvature[r];
        field.1[k] = se[r] * se[r];
        field.2[k] = PdfClass::from_name(&classes[r]).unwrap_or(PdfClass::Undetermined);
        field.3[k] = used.value(r);
    }
    let positions = vec![(0..30).map(f64::from).collect::<Vec<f64>>(); 2];
    let field = Field {
        lengths: &[30, 30],
        positions: &positions,
        curvature: &field.0,
        variance: &field.1,
        class: &field.2,
        realizations: &field.3,
    };
    let found = surface::locate_grid(&field, &Settings::default(), pool).unwrap();
    let odd: Vec<_> = found.iter().filter(|g| !g.crossing.sign_changes.is_multiple_of(2)).collect();
    let mut half: Vec<f64> = odd
        .iter()
        .filter(|g| g.crossing.lower.is_finite() && g.crossing.upper.is_finite())
        .map(|g| 0.5 * (g.crossing.upper - g.crossing.lower))
        .collect();
    half.sort_by(f64::total_cmp);
    let narrow = half.iter().filter(|&&h| 2.0 * h < 0.5).count();
    let pooled = odd.iter().filter(|g| g.crossing.method == surface::METHOD).count();
    (odd.len(), half.len(), half[half.len() / 2], narrow, pooled)
}

/// On the committed class-F map's rows the surface locates most crossings and narrows their
/// median interval against the per-line one at the same data (measured: docs/boundary-adaptive.md).
#[test]
fn pooled_crossings_of_the_class_f_map_are_narrower() {
    let single = class_f_crossings(None);
    let pooled = class_f_crossings(Some(ipva::boundary::Pool::default()));
    eprintln!("per line (crossings, bounded, median half-width, narrower than 0.5, pooled): {single:?}");
    eprintln!("pooled: {pooled:?}");
    assert_eq!(single.0, pooled.0, "the same crossings");
    assert!(pooled.2 < 0.8 * single.2, "median half-width pooled {pooled:?}, per line {single:?}");
    assert!(pooled.3 > single.3 && 2 * pooled.4 > pooled.0, "pooled {pooled:?}, per line {single:?}");
}

/// Fig. 2.7a's plane (sdof, η = 0.6; `common::sdof_plane_spec`, 17 ξp × 9 D values) by the
/// boundary strategy, with `start` given as `start` (e.g. `start = "averaged"`) or absent: the
/// averaged detector predicts a class change across it (bimodal at small ξp, monomodal above),
/// so its start has finer cells to add. Sequential ensembles to 512 realizations, first cap 64.
fn detector_spec(name: &str, shards: usize, start: &str) -> String {
    let prune = format!(
        "adaptive = {{ first = 64, z = 3.0 }}\n[prune]\nmethod = \"boundary\"\nstride = 4\naudit = 0.1\nbudget = 30000\n{start}"
    );
    sdof_plane_spec(name, shards, 17, "linear = { start = 0.02, stop = 0.06, num = 9 }", (512, 500.0, 200.0), &prune)
}

/// The detector start end to end: a detector stage (no realizations), a coarse stage of the
/// stride lattice and the detector's finer cells, the lattice start's stages after it; every
/// class is Monte Carlo's or the fill's from Monte Carlo neighbours (never the detector's,
/// whose columns sit beside the rows), including cells where the detector predicted the other
/// class; a cell both starts computed at the same cap is the same row, bit for bit (the
/// unstaged sweep's streams); `ipva plan` and `ipva status` name the detector stage.
#[test]
fn detector_start_runs_end_to_end_and_monte_carlo_decides_every_class() {
    let dir = temp_dir("boundary_detector");
    write(&dir, "lattice.toml", &detector_spec("lattice", 2, ""));
    write(&dir, "detector.toml", &detector_spec("detector", 2, "start = \"averaged\""));
    let plan = String::from_utf8_lossy(&run_ok(&dir, &["plan", "detector.toml"]).stdout).into_owned();
    assert!(plan.contains("start = \"averaged\": a detector stage first") && plan.contains("spacing-2"), "{plan}");
    let log = stderr(&run_ok(&dir, &["run", "detector.toml"]));
    assert!(log.contains("detector stage, the averaged detector on 153 points (no realizations)"), "{log}");
    let coarse = log.lines().find(|l| l.contains("coarse stage, ")).unwrap_or_default().to_string();
    assert!(coarse.contains("at cap 64: the stride-4 lattice's 15 and "), "{log}");
    assert!(!coarse.contains(" and 0 cells"), "the detector predicted no class change: {coarse}");
    run_ok(&dir, &["run", "lattice.toml"]);
    let d = read(&dir.join("results/detector/points.parquet"));
    let l = read(&dir.join("results/lattice/points.parquet"));
    assert_eq!(d.num_rows(), 153, "one row per target cell");
    let (class, source, stage) = (texts(&d, "pdf_class"), texts(&d, "class_source"), texts(&d, "boundary_stage"));
    let predicted = texts(&d, "averaged_class");
    let allowed = ["monte-carlo", "boundary", "boundary-surface", "boundary-band", "unresolved"];
    assert!(source.iter().all(|s| allowed.contains(&s.as_str())), "{source:?}");
    assert!(stage.iter().all(|s| s != "detector"), "no cell's row is the detector's");
    let used = read_u64(&d, "realizations");
    let mc: Vec<usize> = (0..153).filter(|&k| source[k] == "monte-carlo").collect();
    assert!(mc.iter().all(|&k| used[k] > 0), "every Monte Carlo cell ran realizations");
    let overruled = mc.iter().filter(|&&k| class[k] != "undetermined" && class[k] != predicted[k]).count();
    eprintln!("{} cells by Monte Carlo, {overruled} of them determined against the detector's class", mc.len());
    assert!(overruled > 0, "Monte Carlo never disagreed with the detector: nothing shows who decides");
    // The same cell at the same cap in both runs: the same row.
    let (cap_d, cap_l) = (read_u64(&d, "realizations_cap"), read_u64(&l, "realizations_cap"));
    let source_l = texts(&l, "class_source");
    let (theta_d, theta_l) = (floats(&d, "theta_dot_ms"), floats(&l, "theta_dot_ms"));
    let both: Vec<usize> =
        mc.iter().copied().filter(|&k| source_l[k] == "monte-carlo" && cap_d[k] == cap_l[k]).collect();
    assert!(both.len() > 15, "only {} cells in common", both.len());
    for &k in &both {
        assert_eq!(theta_d[k].to_bits(), theta_l[k].to_bits(), "cell {k}");
    }
    let status = String::from_utf8_lossy(&run_ok(&dir, &["status", "results/detector"]).stdout).into_owned();
    assert!(status.contains("stage detector: 153 points") && status.contains("stage coarse"), "{status}");
}

/// A u64 column by name, nulls as 0.
fn read_u64(t: &ipva::arrow::record_batch::RecordBatch, name: &str) -> Vec<u64> {
    use ipva::arrow::array::{Array, UInt64Array};
    let c = t.column_by_name(name).unwrap().as_any().downcast_ref::<UInt64Array>().unwrap();
    (0..c.len()).map(|i| if c.is_null(i) { 0 } else { c.value(i) }).collect()
}

/// The detector start gives the same bits with one shard and one thread or three shards and
/// two threads.
#[test]
fn detector_start_is_bit_identical_across_threads_and_shards() {
    let dir = temp_dir("boundary_detector_bits");
    write(&dir, "one.toml", &detector_spec("s", 1, "start = \"averaged\""));
    write(&dir, "three.toml", &detector_spec("s", 3, "start = \"averaged\""));
    run_ok(&dir, &["run", "one.toml", "--out", "one", "--threads", "1"]);
    run_ok(&dir, &["run", "three.toml", "--out", "three", "--threads", "2"]);
    assert_same_values(&read(&dir.join("one/points.parquet")), &read(&dir.join("three/points.parquet")));
}

/// The detector start's keys refused with file:line and the allowed values; the default start
/// leaves the committed boundary studies' spec hashes (their merge records') as they were.
#[test]
fn detector_start_keys_are_refused_and_the_default_is_unchanged() {
    let dir = temp_dir("boundary_detector_keys");
    let sdof = [
        ("start = \"wpi\"", "prune.start", "allowed: \"lattice\""),
        (
            "start = \"averaged\"\nstart_spacing = 3",
            "prune.start_spacing",
            "allowed: 1, 2 (a power of two below the stride 4",
        ),
        ("start = \"averaged\"\nstart_spacing = 4", "prune.start_spacing", "allowed: 1, 2"),
        ("start_spacing = 1", "prune.start_spacing", "applies to start = \"averaged\" alone"),
    ];
    for (n, (key, name, allowed)) in sdof.iter().enumerate() {
        let line = 25 + key.lines().count() - 1;
        assert_refused(&dir, &format!("bad{n}.toml"), &detector_spec("bad", 1, key), line, &[name, allowed]);
    }
    // The exact model has no pendulum for the averaged detector to reduce.
    let circle = spec("circle", 1, "start = \"averaged\"");
    assert_refused(&dir, "circle.toml", &circle, 23, &["prune.start", "langevin-circle", "allowed: \"lattice\""]);
    let other = spec("other", 1, "").replace("method = \"boundary\"", "method = \"mc-refine\"\nstart = \"averaged\"");
    assert_refused(&dir, "other.toml", &other, 23, &["prune.start", "applies to another method"]);
    // `start = "lattice"` is the default, and the default is the strategy as committed.
    let hash = |dir: &Path| -> String {
        let status = String::from_utf8_lossy(&run(dir, &["status", "."]).stdout).into_owned();
        status.split("spec hash ").nth(1).and_then(|s| s.split_whitespace().next()).unwrap_or_default().to_string()
    };
    for study in ["ch3-class-f-map-30-boundary", "ch3-class-f-map-100-boundary"] {
        let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("results").join(study);
        let record = std::fs::read_to_string(committed.join("merge.json")).unwrap();
        assert!(record.contains(&format!("\"spec_hash\": \"{}\"", hash(&committed))), "{study}: {record}");
        let explicit = dir.join(study);
        std::fs::create_dir_all(&explicit).unwrap();
        let text = std::fs::read_to_string(committed.join("spec.toml")).unwrap();
        let lattice = text.replace("\nmethod = \"boundary\"", "\nmethod = \"boundary\"\nstart = \"lattice\"");
        assert_ne!(lattice, text, "{study}: no [prune] method line");
        write(&explicit, "spec.toml", &lattice);
        assert_eq!(hash(&explicit), hash(&committed), "{study}: start = \"lattice\" changes the hash");
    }
}
