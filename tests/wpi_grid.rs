//! `ipva wpi SPEC`: the WPI detector over a sweep's grid into `wpi_map.parquet`, compared
//! with the sweep's Monte Carlo classes where they are there, and `[wpi]` keys checked
//! with their location.

mod common;

use common::*;
use ipva::arrow::array::{Array, BooleanArray, Int8Array};

const SPEC: &str = r#"name = "wpi"
model = "quarter-car"
seed = 3
[fixed]
table = "table-3.2"
road_class = "C"
V = 31.3
mu_r = 0.1521
[[axis]]
key = "eta"
values = [0.5, 0.7, 0.9]
[ensemble]
realizations = 256
t_end = 300.0
[wpi]
tau_f = 40.0
"#;

#[test]
fn wpi_over_a_grid_writes_one_row_per_point_beside_monte_carlo() {
    let dir = temp_dir("wpi_grid");
    write(&dir, "s.toml", SPEC);
    run_ok(&dir, &["run", "s.toml"]);
    let out = run_ok(&dir, &["wpi", "s.toml"]);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("agreement with Monte Carlo"), "{text}");
    let map = read(&dir.join("results/wpi/wpi_map.parquet"));
    assert_eq!(map.num_rows(), 3);
    assert_eq!(floats(&map, "eta"), vec![0.5, 0.7, 0.9]);
    let converged = map.column_by_name("converged").unwrap().as_any().downcast_ref::<BooleanArray>().unwrap();
    assert!((0..3).all(|i| converged.value(i)), "every point of a short line converges");
    let sign = map.column_by_name("wpi_sign").unwrap().as_any().downcast_ref::<Int8Array>().unwrap();
    let curvature = floats(&map, "curvature_over_p");
    for (i, c) in curvature.iter().enumerate() {
        // The sign is the sign of S'² − S'' (eq. 3.24).
        assert_eq!(i8::from(*c > 0.0) - i8::from(*c < 0.0), sign.value(i));
    }
    assert_eq!(texts(&map, "bc"), vec!["seed"; 3]);
    assert_eq!(texts(&map, "mc_class").len(), 3);
    assert!(floats(&map, "horizon").iter().all(|h| *h > 0.0 && *h <= 40.0), "[wpi] tau_f = 40 is used");
    assert!(map.column_by_name("agrees").is_some());
}

#[test]
fn wpi_keys_are_checked_with_their_location() {
    let dir = temp_dir("wpi_bad");
    write(&dir, "s.toml", &SPEC.replace("tau_f = 40.0", "tau_f = -1.0"));
    let out = run(&dir, &["wpi", "s.toml"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("s.toml:16:") && err.contains("wpi.tau_f") && err.contains("a horizon > 0"), "{err}");
    write(&dir, "t.toml", &SPEC.replace("tau_f = 40.0", "tauf = 40.0"));
    let err = stderr(&run(&dir, &["plan", "t.toml"]));
    assert!(err.contains("wpi.tauf") && err.contains("allowed: bc, tau_f"), "{err}");
    let sdof = "name = \"s\"\nmodel = \"sdof\"\n[[axis]]\nkey = \"eta\"\nvalues = [0.5]\n";
    write(&dir, "u.toml", sdof);
    let err = stderr(&run(&dir, &["wpi", "u.toml"]));
    assert!(err.contains("for the quarter car"), "{err}");
}
