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
        let file = format!("bad{n}.toml");
        write(&dir, &file, &spec("bad", 1, key));
        let out = run(&dir, &["plan", &file]);
        assert!(!out.status.success(), "{key} accepted");
        let err = stderr(&out);
        assert!(err.contains(&format!("{file}:23:")) && err.contains(name) && err.contains(allowed), "{key}: {err}");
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
