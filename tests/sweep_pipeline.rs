//! The sweep pipeline end to end through the real binary: run, shards, threads, resume after
//! SIGKILL, merge refusals, status, and the smoke sweep itself.

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::*;
use ipva::arrow::array::{Array, StringArray, UInt64Array};

#[test]
fn run_writes_one_row_per_point_and_maps() {
    let dir = temp_dir("run_rows");
    let spec = write(&dir, "s.toml", &small_spec("rows", ""));
    run_ok(&dir, &["run", "s.toml"]);
    let _ = spec;
    let out = dir.join("results/rows");
    let points = read(&out.join("points.parquet"));
    assert_eq!(points.num_rows(), 9);
    let keys = points.column_by_name("key").unwrap();
    let keys = keys.as_any().downcast_ref::<StringArray>().unwrap();
    let unique: BTreeSet<_> = (0..9).map(|i| keys.value(i)).collect();
    assert_eq!(unique.len(), 9, "point keys are unique");
    for column in [
        "eta",
        "d",
        "xi_e",
        "power_harvested_norm_se",
        "power_harvested_plain",
        "power_harvested_plain_se",
        "controls",
        "road_handling_index_norm",
        "curvature_se",
        "phi_histogram",
        "non_finite",
        "seed",
        "scheme",
        "engine_version",
    ] {
        assert!(points.column_by_name(column).is_some(), "missing `{column}`");
    }
    let map = read(&out.join("bifurcation_map.parquet"));
    assert_eq!(map.num_rows(), 9);
    let surfaces = read(&out.join("surfaces.parquet"));
    assert_eq!(surfaces.num_rows(), 27, "3 quantities x 9 cells");
    let hash = metadata(&out.join("points.parquet"), "ipva.spec_hash").unwrap();
    assert_eq!(hash.len(), 16);
    let spec_text = metadata(&out.join("points.parquet"), "ipva.spec").unwrap();
    assert!(spec_text.contains("name = \"rows\""));
    let units = metadata(&out.join("points.parquet"), "ipva.units").unwrap();
    assert!(units.contains("\"power_harvested_watts\":\"W\""), "{units}");
    // The shard file stays after the merge; its checkpoints are removed once it is written.
    assert!(out.join("shards/shard-0000-of-0001.parquet").exists());
    assert!(!out.join("shards/shard-0000-of-0001.ckpt").exists());
}

#[test]
fn shards_and_threads_give_identical_values() {
    let dir = temp_dir("identical");
    write(&dir, "one.toml", &small_spec("same", ""));
    write(&dir, "three.toml", &small_spec("same", "shards = 3"));
    run_ok(&dir, &["run", "one.toml", "--out", "one-t1", "--threads", "1"]);
    run_ok(&dir, &["run", "one.toml", "--out", "one-t2", "--threads", "2"]);
    for i in 0..3 {
        let shard = format!("{i}/3");
        run_ok(&dir, &["run", "three.toml", "--out", "three", "--shard", &shard]);
    }
    assert!(!dir.join("three/points.parquet").exists(), "--shard does not merge");
    run_ok(&dir, &["merge", "three"]);
    let reference = read(&dir.join("one-t1/points.parquet"));
    assert_eq!(reference.num_rows(), 9);
    for other in ["one-t2", "three"] {
        assert_same_values(&reference, &read(&dir.join(other).join("points.parquet")));
    }
    assert_same_values(
        &read(&dir.join("one-t1/bifurcation_map.parquet")),
        &read(&dir.join("three/bifurcation_map.parquet")),
    );
}

/// Point indices that a run's log says it computed.
fn computed(log: &str) -> BTreeSet<usize> {
    log.lines()
        .filter(|l| l.contains(" computed in "))
        .filter_map(|l| {
            let rest = l.split(" index ").nth(1)?;
            rest.split_whitespace().next()?.parse().ok()
        })
        .collect()
}

fn checkpoints(dir: &Path) -> BTreeSet<usize> {
    std::fs::read_dir(dir).map_or_else(
        |_| BTreeSet::new(),
        |d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("point-"))
                .filter_map(|n| n[6..12].parse().ok())
                .collect()
        },
    )
}

#[test]
fn killed_shard_resumes_only_unfinished_points_bit_identically() {
    let dir = temp_dir("resume");
    let spec = small_spec("resume", "")
        .replace("realizations = 48", "realizations = 96")
        .replace("t_end = 150.0", "t_end = 800.0");
    write(&dir, "s.toml", &spec);
    let log = std::fs::File::create(dir.join("killed.log")).unwrap();
    let mut child = ipva()
        .args(["run", "s.toml", "--out", "killed", "--threads", "2"])
        .current_dir(&dir)
        .stderr(Stdio::from(log))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let ckpt = dir.join("killed/shards/shard-0000-of-0001.ckpt");
    let started = Instant::now();
    while checkpoints(&ckpt).is_empty() {
        assert!(started.elapsed() < Duration::from_secs(60), "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "run ended before it could be killed");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let done = checkpoints(&ckpt);
    assert!(!done.is_empty() && done.len() < 9, "killed mid-run: {done:?}");
    assert!(!dir.join("killed/shards/shard-0000-of-0001.parquet").exists());

    let status = run(&dir, &["status", "killed"]);
    assert_eq!(status.status.code(), Some(1), "interrupted: incomplete");
    let status = String::from_utf8_lossy(&status.stdout).into_owned();
    assert!(status.contains("partial") && status.contains("--shard 0/1"), "{status}");

    let rerun = run_ok(&dir, &["run", "s.toml", "--out", "killed", "--threads", "2"]);
    let log = stderr(&rerun);
    assert!(log.contains(&format!("resuming: {} of 9 points already checkpointed", done.len())), "{log}");
    let all: BTreeSet<usize> = (0..9).collect();
    let expected: BTreeSet<usize> = all.difference(&done).copied().collect();
    assert_eq!(computed(&log), expected, "only unfinished points are recomputed");

    run_ok(&dir, &["run", "s.toml", "--out", "whole", "--threads", "1"]);
    assert_same_values(&read(&dir.join("whole/points.parquet")), &read(&dir.join("killed/points.parquet")));
}

#[test]
fn merge_refuses_missing_shards_naming_them() {
    let dir = temp_dir("missing");
    write(&dir, "s.toml", &small_spec("gaps", "shards = 3"));
    run_ok(&dir, &["run", "s.toml", "--out", "out", "--shard", "0/3"]);
    run_ok(&dir, &["run", "s.toml", "--out", "out", "--shard", "2/3"]);
    let out = run(&dir, &["merge", "out"]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("1 of 3 shards missing (1/3)"), "{err}");
    assert!(err.contains("ipva run out/spec.toml --out out --shard 1/3"), "{err}");
    assert!(!dir.join("out/points.parquet").exists());
    let status = run(&dir, &["status", "out"]);
    assert_eq!(status.status.code(), Some(1), "a missing shard: incomplete");
    let status = String::from_utf8_lossy(&status.stdout).into_owned();
    assert!(status.contains("shard 1/3: missing") && status.contains("shard 0/3: done"), "{status}");
}

#[test]
fn merge_refuses_shards_of_another_spec_naming_them() {
    let dir = temp_dir("foreign");
    write(&dir, "a.toml", &small_spec("mix", "shards = 2"));
    write(&dir, "b.toml", &small_spec("mix", "shards = 2").replace("seed = 7", "seed = 8"));
    run_ok(&dir, &["run", "a.toml", "--out", "a"]);
    run_ok(&dir, &["run", "b.toml", "--out", "b", "--shard", "1/2"]);
    // Another spec cannot write into a's directory...
    let refused = run(&dir, &["run", "b.toml", "--out", "a", "--shard", "1/2"]);
    assert!(!refused.status.success());
    assert!(stderr(&refused).contains("holds results of a different sweep"), "{}", stderr(&refused));
    // ...but a copied file is caught by merge.
    let name = "shard-0001-of-0002.parquet";
    std::fs::copy(dir.join("b/shards").join(name), dir.join("a/shards").join(name)).unwrap();
    let out = run(&dir, &["merge", "a"]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("different spec") && err.contains(name) && err.contains("b.toml"), "{err}");
    let key = |t: &ipva::arrow::record_batch::RecordBatch| {
        t.column_by_name("key_u64").unwrap().as_any().downcast_ref::<UInt64Array>().unwrap().len()
    };
    // The earlier merged table of a no longer describes its shards: it is moved aside, whole,
    // so that nothing takes it for the current result.
    assert!(!dir.join("a/points.parquet").exists());
    assert!(err.contains("points.parquet.stale"), "{err}");
    assert_eq!(key(&read(&dir.join("a/points.parquet.stale"))), 9);
}

#[test]
fn smoke_sweep_runs_under_a_minute_with_a_class_boundary() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = temp_dir("smoke");
    let started = Instant::now();
    let spec = root.join("sweeps/smoke.toml");
    run_ok(&dir, &["run", spec.to_str().unwrap(), "--out", "smoke"]);
    let secs = started.elapsed().as_secs_f64();
    // The budget is for a machine whose 2 cores are ours; when other work oversubscribes it
    // (load average above the core count), wall time says nothing about ipva, so say so loudly.
    let load: f64 = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next()?.parse().ok())
        .unwrap_or(0.0);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    if secs >= 60.0 && load > cores + 1.0 {
        eprintln!("TIMING NOT CHECKED: smoke sweep took {secs:.1} s with load average {load:.1} on {cores} cores");
    } else {
        assert!(secs < 60.0, "smoke sweep took {secs:.1} s (load average {load:.1})");
    }
    let points = read(&dir.join("smoke/points.parquet"));
    assert_eq!(points.num_rows(), 16);
    let map = read(&dir.join("smoke/bifurcation_map.parquet"));
    let classes = texts(&map, "pdf_class");
    let set: BTreeSet<&str> = classes.iter().map(String::as_str).collect();
    for class in ["monomodal", "bimodal", "rotation-flat"] {
        assert!(set.contains(class), "smoke map lacks {class}: {set:?}");
    }
    eprintln!("smoke sweep: {secs:.1} s, classes {set:?}");
}

#[test]
fn derived_and_physical_axes_fill_their_columns() {
    let dir = temp_dir("derived");
    let spec = r#"name = "derived"
model = "quarter-car"
[fixed]
eta = 0.97
table = "table-3.3"
road_class = "F"

[reference.xi_e_bif]
by = "d"
at = [0.02, 0.5, 1.0]
values = [0.045, 0.04, 0.06]

[[axis]]
key = "V"
values = [2.0, 5.0]

[[axis]]
key = "xi_e"
fraction_of = "xi_e_bif"
values = [0.5, 1.5]

[ensemble]
realizations = 16
t_end = 30.0
burn_in = 10.0
"#;
    write(&dir, "d.toml", spec);
    run_ok(&dir, &["run", "d.toml"]);
    let points = read(&dir.join("results/derived/points.parquet"));
    let f = |name: &str| {
        let c = points.column_by_name(name).unwrap_or_else(|| panic!("no `{name}`"));
        c.as_any().downcast_ref::<ipva::arrow::array::Float64Array>().unwrap().values().to_vec()
    };
    assert_eq!(f("speed_m_s"), vec![2.0, 2.0, 5.0, 5.0]);
    assert_eq!(f("xi_e_fraction"), vec![0.5, 1.5, 0.5, 1.5]);
    let (d, xi_e, reference) = (f("d"), f("xi_e"), f("xi_e_reference"));
    // Class F at 5 m/s with table 3.3 gives d ~ 0.75 (ch. 3.4); the reference is linear in d.
    assert!((d[2] - 0.75).abs() < 0.01 && (d[0] - 0.3).abs() < 0.01, "{d:?}");
    for i in 0..4 {
        let expected = 0.045 + (d[i] - 0.02) / (0.5 - 0.02) * (0.04 - 0.045);
        let expected = if d[i] > 0.5 { 0.04 + (d[i] - 0.5) / 0.5 * 0.02 } else { expected };
        assert!((reference[i] - expected).abs() < 1e-12, "{i}: {reference:?}");
        assert_eq!(xi_e[i], f("xi_e_fraction")[i] * reference[i]);
    }
    let map = read(&dir.join("results/derived/bifurcation_map.parquet"));
    for c in ["speed_m_s", "xi_e_fraction", "xi_e", "speed_m_s_index", "boundary"] {
        assert!(map.column_by_name(c).is_some(), "map lacks `{c}`");
    }
}

#[test]
fn one_dimensional_sdof_sweep_writes_points_only() {
    let dir = temp_dir("sdof");
    let spec = r#"name = "ch2"
model = "sdof"
[[axis]]
key = "eta"
values = [0.5, 0.8]
[ensemble]
realizations = 16
t_end = 60.0
burn_in = 10.0
"#;
    write(&dir, "s.toml", spec);
    run_ok(&dir, &["run", "s.toml"]);
    let points = read(&dir.join("results/ch2/points.parquet"));
    assert_eq!(points.num_rows(), 2);
    assert!(points.column_by_name("theta_dot_ms_norm").is_some());
    assert!(!dir.join("results/ch2/bifurcation_map.parquet").exists());
}

#[test]
fn plan_shows_points_shards_and_an_estimate() {
    let dir = temp_dir("plan");
    write(&dir, "s.toml", &small_spec("planned", "shards = 3"));
    let out = run_ok(&dir, &["plan", "s.toml"]);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    for needle in [
        "points: 9, shards: 3",
        "shard 0/3: points 0..=2 (3 points)",
        "shard 2/3: points 6..=8 (3 points)",
        "48 realizations x 7500 steps",
        "realization-steps/s",
        "estimated wall time",
    ] {
        assert!(text.contains(needle), "plan lacks {needle:?}:\n{text}");
    }
    assert!(!dir.join("results").exists(), "plan writes nothing");
}

#[test]
fn a_point_without_a_stable_benchmark_is_kept_with_nan_normalization_and_a_warning() {
    let dir = temp_dir("nobench");
    // xi = xi_f = 0 makes the optimal linear benchmark undamped: no stationary law to normalize
    // by. The point's own statistics are still valid; its normalized columns must be NaN and
    // its warnings must say why (no silent numbers), and the sweep must not lose the point.
    let spec = r#"name = "nobench"
model = "quarter-car"
[[axis]]
key = "xi"
values = [0.02, 0.0]
[ensemble]
realizations = 8
t_end = 20.0
burn_in = 5.0
"#;
    write(&dir, "s.toml", spec);
    run_ok(&dir, &["run", "s.toml"]);
    let batch = read(&dir.join("results/nobench/points.parquet"));
    assert_eq!(batch.num_rows(), 2);
    let norm = batch
        .column_by_name("power_harvested_norm")
        .unwrap()
        .as_any()
        .downcast_ref::<ipva::arrow::array::Float64Array>()
        .unwrap();
    let raw = batch
        .column_by_name("power_harvested")
        .unwrap()
        .as_any()
        .downcast_ref::<ipva::arrow::array::Float64Array>()
        .unwrap();
    assert!(norm.value(0).is_finite() && norm.value(1).is_nan(), "{norm:?}");
    assert!(raw.value(1).is_finite() && raw.value(1) > 0.0);
    let warnings = texts(&batch, "warnings")[1].clone();
    assert!(warnings.contains("no optimal linear benchmark"), "{warnings}");
}

/// Spectra requested in a spec reach the output twice: as list columns of `points.parquet`
/// and in long format as `spectra.parquet`. Each PSD's area is the signal's mean square
/// (Parseval, up to the Hann window's leakage), and the benchmark's exact PSD integrates to
/// the benchmark's mean square (up to the tail beyond Nyquist, ω/ω0 = π/0.1 ≈ 31).
#[test]
fn spectra_reach_points_and_spectra_parquet_with_the_right_areas() {
    use ipva::arrow::array::{Float64Array, ListArray};
    let dir = temp_dir("spectra");
    let spec = r#"name = "psd"
model = "quarter-car"
seed = 11
shards = 2
[fixed]
table = "table-3.2"
road_class = "C"
V = 31.3
[[axis]]
key = "eta"
values = [0.5, 0.9]
[ensemble]
realizations = 128
t_end = 300.0
burn_in = 50.0
psd_segment = 1024
psd_interval = 0.1
"#;
    write(&dir, "s.toml", spec);
    run_ok(&dir, &["run", "s.toml"]);
    let out = dir.join("results/psd");
    let points = read(&out.join("points.parquet"));
    let spectra = read(&out.join("spectra.parquet"));
    assert!(out.join("plots/psd_generator_velocity.png").exists());
    let list = |c: &str, row: usize| -> Vec<f64> {
        let l = points.column_by_name(c).unwrap().as_any().downcast_ref::<ListArray>().unwrap();
        l.value(row).as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()
    };
    let (keys, quantity) = (texts(&spectra, "key"), texts(&spectra, "quantity"));
    let (omega, psd, linear) =
        (floats(&spectra, "omega_over_omega0"), floats(&spectra, "psd"), floats(&spectra, "psd_linear"));
    let point_keys = texts(&points, "key");
    let ms = floats(&points, "generator_velocity_ms");
    let ms_norm = floats(&points, "generator_velocity_ms_norm");
    for (row, key) in point_keys.iter().enumerate() {
        let rows: Vec<usize> =
            (0..keys.len()).filter(|&r| keys[r] == *key && quantity[r] == "generator_velocity").collect();
        assert_eq!(rows.len(), 513, "one row per bin of a 1024-sample segment");
        let bins: Vec<f64> = rows.iter().map(|&r| omega[r]).collect();
        assert_eq!(bins, list("psd_omega_over_omega0", row));
        let long: Vec<f64> = rows.iter().map(|&r| psd[r]).collect();
        assert_eq!(long, list("psd_generator_velocity", row), "long format equals the list column");
        let dw = bins[1] - bins[0];
        let area = |v: &[f64]| v.iter().sum::<f64>() * dw;
        let mc = area(&long);
        assert!((mc / ms[row] - 1.0).abs() < 0.05, "point {key}: PSD area {mc} vs mean square {}", ms[row]);
        let exact: Vec<f64> = rows.iter().map(|&r| linear[r]).collect();
        let bench = ms[row] / ms_norm[row];
        assert!((area(&exact) / bench - 1.0).abs() < 0.02, "point {key}: exact PSD area {} vs {bench}", area(&exact));
        // That 2 % is the quadrature of the exact PSD on the segment's 513 bins (width 0.061 ω0,
        // cut at Nyquist, 31.4 ω0), which misses the Lyapunov mean square by +1.41 % at eta =
        // 0.5 and −0.92 % at 0.9. Both are deterministic (no
        // Monte Carlo in them): pinned to 1e-9 relative of the ratio.
        let pinned = [1.0140957071992829, 0.9908083933216139][row];
        assert!(
            (area(&exact) / bench / pinned - 1.0).abs() < 1e-9,
            "point {key}: exact PSD area / benchmark {} moved from {pinned}",
            area(&exact) / bench
        );
    }
}

/// `ipva bench SPEC` prints the spec's own path as the `sweep` row (the rate `ipva plan`
/// estimates from), described by its scheme, noise, step and observation interval.
#[test]
fn bench_prints_the_sweep_path_of_a_spec() {
    let dir = common::temp_dir("bench-sweep");
    common::write(
        &dir,
        "s.toml",
        &common::small_spec("bench-sweep", "").replace("dt = 0.02", "dt = 0.02\nsample_interval = 0.1"),
    );
    let out = common::run_ok(&dir, &["bench", "s.toml", "--seconds", "0.05", "--lanes", "4", "--simd", "portable"]);
    let text = String::from_utf8_lossy(&out.stdout);
    let row =
        text.lines().find(|l| l.trim_start().starts_with("sweep ")).unwrap_or_else(|| panic!("no sweep row:\n{text}"));
    let rate: f64 = row.split_whitespace().nth(2).and_then(|r| r.parse().ok()).expect("a rate in the sweep row");
    assert!(rate.is_finite() && rate > 0.0, "{row}");
    // The spec leaves `lanes` and `simd` to the defaults: the widest instruction set this CPU
    // has, at its width (16 on AVX-512, 8 on AVX2).
    let lanes = ipva::ensemble::default_lanes(ipva::ensemble::Simd::Auto);
    assert!(
        text.contains(&format!(
            "scheme heun, noise three-point, dt 0.02, {lanes} lanes, observed every 5 steps, 180 bins"
        )),
        "{text}"
    );
}
