//! `[method] kind = "moments"` and `limit_curves`: the moment-equation detector run from a
//! sweep spec, checked against the seed's fig. 2.7a reading and against Monte Carlo.

mod common;

use common::*;
use ipva::arrow::array::UInt32Array;
use ipva::arrow::record_batch::RecordBatch;

/// The xi_p values where the polylines of `limit_curves.parquet` cross D = `level`.
fn crossings(curves: &RecordBatch, level: f64) -> Vec<f64> {
    let id = curves.column_by_name("curve").unwrap().as_any().downcast_ref::<UInt32Array>().unwrap();
    let (x, y) = (floats(curves, "x"), floats(curves, "y"));
    let mut out = Vec::new();
    for r in 1..x.len() {
        if id.value(r) == id.value(r - 1) && (y[r - 1] - level) * (y[r] - level) <= 0.0 && y[r] != y[r - 1] {
            out.push(x[r - 1] + (x[r] - x[r - 1]) * (level - y[r - 1]) / (y[r] - y[r - 1]));
        }
    }
    out.sort_by(f64::total_cmp);
    out
}

/// Fig. 2.7a (mu_r = 0.3, xi = 0.02, eta = 0.6): on D = 0.05 the seed reads the limit-point
/// curve at xi_p ≈ 0.01 and ≈ 0.04, bimodal between. The sweep's curve must cross there
/// (within 15 % of the seed's graphical reading), and its per-point verdicts must agree:
/// bimodal inside, monomodal outside.
#[test]
fn moment_sweep_reproduces_fig_2_7a_on_d_0_05() {
    let dir = temp_dir("moments_sweep");
    let spec = r#"name = "fig27a"
model = "sdof"
shards = 2
[fixed]
eta = 0.6
mu_r = 0.3
xi = 0.02
[[axis]]
key = "xi_p"
values = [0.004, 0.025, 0.06]
[[axis]]
key = "D"
values = [0.03, 0.05, 0.09]
[method]
kind = "moments"
reference = { eta = 0.3 }
"#;
    write(&dir, "s.toml", spec);
    run_ok(&dir, &["run", "s.toml"]);
    let out = dir.join("results/fig27a");
    let points = read(&out.join("points.parquet"));
    let (xi_p, d, class) = (floats(&points, "xi_p"), floats(&points, "D"), texts(&points, "pdf_class"));
    let at = |x: f64, y: f64| {
        let i = (0..xi_p.len()).find(|&i| xi_p[i] == x && d[i] == y).unwrap();
        class[i].as_str()
    };
    assert_eq!(at(0.025, 0.05), "bimodal");
    assert_eq!(at(0.025, 0.03), "bimodal");
    assert_eq!(at(0.004, 0.05), "monomodal");
    assert_eq!(at(0.06, 0.05), "monomodal");
    assert_eq!(at(0.025, 0.09), "monomodal", "beyond the nose of the curve (D ≈ 0.068)");
    let curves = read(&out.join("limit_curves.parquet"));
    let cross = crossings(&curves, 0.05);
    assert_eq!(cross.len(), 2, "two limit points on D = 0.05: {cross:?}");
    assert!((cross[0] / 0.01 - 1.0).abs() < 0.15, "lower limit point {}", cross[0]);
    assert!((cross[1] / 0.04 - 1.0).abs() < 0.15, "upper limit point {}", cross[1]);
    // Against the limit points on D = 0.05 bisected to 1e-10 (`critical_values`, pinned in
    // `detect::moments::tests::fig_2_7a_limit_points_in_xi_p`): the polyline is a chord of the
    // curve between traced points (each on it to ~1e-8 of the box), so it misses by the chord's
    // sagitta, |Δ²x|/8 over the traced points around the crossing: 3.1e-6 (3.1e-4 relative)
    // at the lower and 6.4e-7 (1.7e-5 relative) at the upper point, where the crossings are
    // 2.0e-6 and 2.6e-7 off. Bounds 5e-4 and 5e-5 relative.
    for (x, exact, rel) in [(cross[0], 0.00996480870743593, 5e-4), (cross[1], 0.0385250152458747, 5e-5)] {
        assert!((x / exact - 1.0).abs() < rel, "limit point {x} vs bisected {exact}");
    }
    assert!(out.join("plots/bifurcation_map.png").exists());
    let map = read(&out.join("bifurcation_map.parquet"));
    assert_eq!(map.num_rows(), 9);
    assert!(!out.join("surfaces.parquet").exists(), "no Monte Carlo metrics, no surfaces");
}

/// A Monte Carlo sweep with `limit_curves = true` gets the curves beside its map: Monte Carlo
/// well inside the moment method's region is bimodal, well outside monomodal.
#[test]
fn monte_carlo_map_with_moment_curves_agrees_away_from_the_curve() {
    let dir = temp_dir("moments_overlay");
    let spec = r#"name = "overlay"
model = "sdof"
seed = 4
[fixed]
eta = 0.6
mu_r = 0.3
xi = 0.02
[[axis]]
key = "xi_p"
values = [0.025, 0.1]
[[axis]]
key = "D"
values = [0.03, 0.05]
[ensemble]
realizations = 1024
t_end = 700.0
burn_in = 300.0
[method]
limit_curves = true
"#;
    write(&dir, "s.toml", spec);
    run_ok(&dir, &["run", "s.toml"]);
    let out = dir.join("results/overlay");
    assert!(out.join("limit_curves.parquet").exists());
    let points = read(&out.join("points.parquet"));
    let (xi_p, d, class) = (floats(&points, "xi_p"), floats(&points, "D"), texts(&points, "pdf_class"));
    for i in 0..xi_p.len() {
        let inside = xi_p[i] == 0.025;
        let want = if inside { "bimodal" } else { "monomodal" };
        assert_eq!(class[i], want, "Monte Carlo at xi_p = {}, D = {}", xi_p[i], d[i]);
    }
}
