//! `ipva wpi SPEC`: the WPI detector over a sweep's grid into `wpi_map.parquet`, compared
//! with the sweep's Monte Carlo classes where they are there, and `[wpi]` keys checked
//! with their location.

mod common;

use common::*;
use ipva::arrow::array::{Array, BooleanArray, Int8Array, StringArray, UInt64Array};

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
realizations = 1024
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
    for (column, value) in
        [("sensitivity", "bvp"), ("terminal", "joint"), ("horizon_rule", "halving"), ("pseudo_states", "pontryagin")]
    {
        assert_eq!(texts(&map, column), vec![value; 3], "each choice is named in the map");
    }
    assert!(floats(&map, "horizon").iter().all(|h| *h > 0.0 && *h <= 40.0), "[wpi] tau_f = 40 is used");
    assert_agreement_is_recounted(&map, &read(&dir.join("results/wpi/points.parquet")), &text);
}

/// A nullable text column as `Option`s (`texts` reads a null as "").
fn opt_texts(batch: &ipva::arrow::record_batch::RecordBatch, name: &str) -> Vec<Option<String>> {
    let c = batch.column_by_name(name).unwrap_or_else(|| panic!("no column `{name}`"));
    let a = c.as_any().downcast_ref::<StringArray>().unwrap_or_else(|| panic!("`{name}` is not plain text"));
    (0..a.len()).map(|i| (!a.is_null(i)).then(|| a.value(i).to_string())).collect()
}

/// `agrees` recounted from each row's own columns, as `wpi::grid::write` defines it: the WPI
/// class is the kept sign's class (+1 bimodal, −1 monomodal, 0 rotation-flat; null unless the
/// point converged and the β filter kept it), `mc_class` is the Monte Carlo class of the row's
/// key, and `agrees` is whether the two are equal, null where either is undetermined (no kept
/// sign, or no Monte Carlo class or "undetermined"). The summary line on stdout must give the
/// same count. Whether WPI and Monte Carlo agree physically is not asserted.
fn assert_agreement_is_recounted(
    map: &ipva::arrow::record_batch::RecordBatch,
    points: &ipva::arrow::record_batch::RecordBatch,
    stdout: &str,
) {
    let n = map.num_rows();
    let bools = |name: &str| {
        let c = map.column_by_name(name).unwrap_or_else(|| panic!("no column `{name}`"));
        let a = c.as_any().downcast_ref::<BooleanArray>().unwrap_or_else(|| panic!("`{name}` is not bool"));
        (0..n).map(|i| (!a.is_null(i)).then(|| a.value(i))).collect::<Vec<_>>()
    };
    let (converged, kept) = (bools("converged"), bools("kept"));
    let sign = map.column_by_name("wpi_sign").unwrap().as_any().downcast_ref::<Int8Array>().unwrap();
    let wpi_class = opt_texts(map, "wpi_class");
    let mc_class = opt_texts(map, "mc_class");
    for i in 0..n {
        let want = (converged[i] == Some(true) && kept[i] == Some(true)).then(|| match sign.value(i) {
            1 => "bimodal",
            -1 => "monomodal",
            0 => "rotation-flat",
            s => panic!("row {i}: wpi_sign {s}"),
        });
        assert_eq!(
            wpi_class[i].as_deref(),
            want,
            "row {i}: wpi_class vs sign {} and kept {:?}",
            sign.value(i),
            kept[i]
        );
    }
    // mc_class is the class of the same key in the sweep's points.parquet.
    let key = |b: &ipva::arrow::record_batch::RecordBatch| {
        b.column_by_name("key_u64").unwrap().as_any().downcast_ref::<UInt64Array>().unwrap().values().to_vec()
    };
    let (map_keys, point_keys, pdf_class) = (key(map), key(points), texts(points, "pdf_class"));
    for i in 0..n {
        let j =
            point_keys.iter().position(|k| *k == map_keys[i]).unwrap_or_else(|| panic!("row {i}: key not in points"));
        assert_eq!(mc_class[i].as_deref(), Some(pdf_class[j].as_str()), "row {i}: mc_class");
    }
    let recount: Vec<Option<bool>> = (0..n)
        .map(|i| match (&wpi_class[i], &mc_class[i]) {
            (Some(w), Some(m)) if m != "undetermined" => Some(w == m),
            _ => None,
        })
        .collect();
    assert_eq!(
        bools("agrees"),
        recount,
        "agrees vs the recount from wpi_class {wpi_class:?} and mc_class {mc_class:?}"
    );
    let compared = recount.iter().flatten().count();
    let agree = recount.iter().flatten().filter(|a| **a).count();
    let line = stdout
        .lines()
        .find(|l| l.starts_with("agreement with Monte Carlo ("))
        .unwrap_or_else(|| panic!("no agreement line: {stdout}"));
    // 1024 realizations (not 256) so that Monte Carlo determines the class of the point the
    // β filter keeps: without one compared row the count would be vacuous.
    assert!(compared > 0, "no row compared, the recount says nothing: {line}");
    let counts: Vec<&str> = line.rsplit_once("): ").expect(line).1.split_whitespace().take(3).collect();
    assert_eq!(counts, [agree.to_string().as_str(), "of", compared.to_string().as_str()], "{line}");
    if compared > 0 {
        let rate = format!("({:.0} %)", 100.0 * agree as f64 / compared as f64);
        assert!(line.ends_with(&rate), "{line} should end with {rate}");
    } else {
        assert!(!line.contains('%'), "{line}");
    }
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
    assert!(err.contains("t.toml:16:") && err.contains("unknown field `tauf`, expected one of `bc`, `tau_f`"), "{err}");
    // Each new key, wrong, is refused at its line (the [wpi] table starts on line 16).
    for (bad, line, key, allowed) in [
        ("sensitivity = \"adjoint\"", 16, "wpi.sensitivity", "one of bvp, seed"),
        ("terminal = \"free\"", 16, "wpi.terminal", "one of joint, marginal"),
        ("horizon_rule = 2", 16, "wpi.horizon_rule", "one of halving, seed"),
        ("horizon_s = 0", 16, "wpi.horizon_s", "a horizon > 0 in seconds"),
        ("tau_f = 40.0\nhorizon_s = 50", 17, "wpi.horizon_s", "either tau_f"),
        ("bc = \"rest\"\nsensitivity = \"seed\"", 17, "wpi.sensitivity", "needs bc = \"seed\""),
        ("sensitivity = \"seed\"\nterminal = \"marginal\"", 16, "wpi.sensitivity", "needs terminal = \"joint\""),
        ("pseudo_states = \"lambda\"", 16, "wpi.pseudo_states", "one of pontryagin, seed"),
        ("newton_iterations = 2.5", 16, "wpi.newton_iterations", "a whole number 1..=1000"),
        ("bc = \"stationary\"\npseudo_states = \"seed\"", 17, "wpi.pseudo_states", "needs bc = \"seed\""),
    ] {
        write(&dir, "k.toml", &SPEC.replace("tau_f = 40.0", bad));
        let err = stderr(&run(&dir, &["wpi", "k.toml"]));
        assert!(err.contains(&format!("k.toml:{line}:")) && err.contains(key) && err.contains(allowed), "{bad}: {err}");
    }
    let sdof = "name = \"s\"\nmodel = \"sdof\"\n[[axis]]\nkey = \"eta\"\nvalues = [0.5]\n";
    write(&dir, "u.toml", sdof);
    let err = stderr(&run(&dir, &["wpi", "u.toml"]));
    assert!(err.contains("for the quarter car"), "{err}");
}

/// The WPI stage runs in the executor: shards of whole lines, so a rerun from scratch with one
/// thread, and a resume of a finished stage, give the same values (all but wall `seconds`).
#[test]
fn wpi_lines_give_the_same_values_for_any_threads_and_after_a_rerun() {
    let dir = temp_dir("wpi_lines");
    let spec = SPEC
        .replace("values = [0.5, 0.7, 0.9]", "values = [0.6, 0.8]")
        .replace("[[axis]]\nkey = \"eta\"", "[[axis]]\nkey = \"d\"\nvalues = [0.75, 0.8]\n[[axis]]\nkey = \"eta\"")
        .replace("tau_f = 40.0", "tau_f = 10.0");
    write(&dir, "s.toml", &spec);
    run_ok(&dir, &["wpi", "s.toml"]);
    let path = dir.join("results/wpi/wpi_map.parquet");
    let columns = ["wpi_value", "beta", "curvature_over_p", "action", "horizon"];
    let first: Vec<Vec<f64>> = columns.iter().map(|c| floats(&read(&path), c)).collect();
    assert_eq!(read(&path).num_rows(), 4);
    // Resumed with every point done: nothing is recomputed, and the map is written again.
    let out = run_ok(&dir, &["wpi", "s.toml"]);
    assert!(stderr(&out).contains("already complete"), "{}", stderr(&out));
    // From scratch, on one thread.
    std::fs::remove_dir_all(dir.join("results/wpi/shards/wpi")).unwrap();
    let out = ipva().current_dir(&dir).args(["wpi", "s.toml"]).env("RAYON_NUM_THREADS", "1").output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let again: Vec<Vec<f64>> = columns.iter().map(|c| floats(&read(&path), c)).collect();
    for (c, (a, b)) in columns.iter().zip(first.iter().zip(&again)) {
        let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "{c}: {a:?} vs {b:?}");
    }
    assert_eq!(texts(&read(&path), "key").len(), 4);
}

/// `horizon_s` and the seed's sensitivity over a grid: the horizon is τ_f = ω₀ t of table 3.2
/// (ω₀ = 15.5955 rad/s) before any shortening, the map names the choices, and S' and S'' are
/// written beside β so that a reader can recompute the curvature S'² − S''.
#[test]
fn seed_sensitivity_and_a_horizon_in_seconds_over_a_grid() {
    let dir = temp_dir("wpi_seconds");
    let spec = SPEC
        .replace("tau_f = 40.0", "horizon_s = 0.5\nsensitivity = \"seed\"\nhorizon_rule = \"seed\"")
        .replace("values = [0.5, 0.7, 0.9]", "values = [0.7, 0.9]");
    write(&dir, "s.toml", &spec);
    let out = run_ok(&dir, &["wpi", "s.toml"]);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("no Monte Carlo results"), "{text}");
    let map = read(&dir.join("results/wpi/wpi_map.parquet"));
    assert_eq!(texts(&map, "sensitivity"), vec!["seed"; 2]);
    assert_eq!(texts(&map, "horizon_rule"), vec!["seed"; 2]);
    assert_eq!(floats(&map, "horizon_s"), vec![0.5; 2]);
    let tau = 0.5 * (90963.0f64 / 374.0).sqrt();
    let horizons = floats(&map, "horizon");
    assert!(horizons.iter().all(|h| *h > 0.0 && *h <= tau + 1e-9), "{horizons:?} against {tau}");
    assert!((horizons[0] - tau).abs() < 1e-9, "a short horizon needs no shortening: {horizons:?}");
    let (ds, d2s, curvature) = (floats(&map, "ds"), floats(&map, "d2s"), floats(&map, "curvature_over_p"));
    for i in 0..2 {
        let recomputed = ds[i] * ds[i] - d2s[i];
        assert!((recomputed - curvature[i]).abs() <= 1e-12 * curvature[i].abs().max(1e-300), "{i}");
    }
}
