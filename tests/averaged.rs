//! `[method] kind = "averaged"`: a sweep of the real binary writes one detector row per point
//! (no Monte Carlo), and bad keys are refused with file:line before any work starts.

mod common;

use common::*;

const SPEC: &str = r#"name = "averaged"
model = "quarter-car"

[fixed]
eta = 0.97
table = "table-3.3"

[[axis]]
key = "xi_e"
values = [0.03, 0.15]

[ensemble]
t_end = 600.0
burn_in = 100.0

[method]
kind = "averaged"
"#;

/// On the class-F map's smallest d (results/ch3-class-f-map, d = 0.02 and 0.0305) Monte Carlo
/// is clearly bimodal at xi_e = 0.03 and monomodal at 0.15; the detector's rows say so.
#[test]
fn averaged_sweep_writes_detector_rows() {
    let dir = temp_dir("averaged_rows");
    let text = SPEC.replace("eta = 0.97", "eta = 0.97\nd = 0.0305");
    write(&dir, "avg.toml", &text);
    run_ok(&dir, &["run", "avg.toml", "--out", "out"]);
    let batch = read(&dir.join("out/points.parquet"));
    assert_eq!(texts(&batch, "pdf_class"), ["bimodal", "monomodal"]);
    assert_eq!(texts(&batch, "method"), ["averaged", "averaged"]);
    let curvature = floats(&batch, "curvature");
    assert!(curvature[0] > 0.0 && curvature[1] < -10.0, "{curvature:?}");
    // The detector is deterministic: its curvatures are pinned as this test computes them,
    // 0.262416985218619 and −17.8527493250742, to 1e-9 relative (direct
    // quadrature and linear solves, rounding only; the mesh error, ~4e-4, is checked against a
    // finer mesh in `detect::averaged::tests`).
    for (c, want) in curvature.iter().zip([0.262416985218619, -17.8527493250742]) {
        assert!((c - want).abs() <= 1e-9 * want.abs(), "curvature {c} moved from {want}");
    }
    for column in ["curvature_stationary", "density_at_zero", "cos_phi", "fast_angle_variance", "drift_margin"] {
        assert!(floats(&batch, column).iter().all(|x| x.is_finite()), "{column}");
    }
    let confident = batch.column_by_name("confident").expect("confident column");
    assert_eq!(confident.len(), 2);
    assert!(batch.column_by_name("peak_angles").is_some());
}

#[test]
fn averaged_refuses_a_reference() {
    let dir = temp_dir("averaged_reference");
    let text = format!("{SPEC}reference = {{ eta = 0.3 }}\n");
    write(&dir, "bad.toml", &text);
    let out = run(&dir, &["run", "bad.toml", "--out", "out"]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("bad.toml:18:") && err.contains("method.reference"), "{err}");
    assert!(!dir.join("out").exists());
}

#[test]
fn averaged_refuses_an_unknown_key() {
    let dir = temp_dir("averaged_unknown_key");
    let text = format!("{SPEC}horizon = 5\n");
    write(&dir, "bad.toml", &text);
    let out = run(&dir, &["run", "bad.toml", "--out", "out"]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("bad.toml:") && err.contains("horizon"), "{err}");
    assert!(!dir.join("out").exists());
}
