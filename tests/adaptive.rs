//! Sequential ensembles through the real binary: bit-identical whatever the threads, shards,
//! chunks and restarts; a point that stopped at n equals a fixed run of n; bad `adaptive`
//! keys refused with file:line and the allowed range.

mod common;

use std::collections::HashMap;
use std::time::{Duration, Instant};

use common::*;
use ipva::arrow::array::{Array, UInt64Array};
use ipva::arrow::record_batch::RecordBatch;

/// The 3 x 3 smoke-like grid with a cap of 512 realizations, looks at 32, 64, ..., 512.
fn adaptive_spec(name: &str, extra: &str) -> String {
    small_spec(name, extra)
        .replace("realizations = 48", "realizations = 512\nadaptive = { first = 32, z = 3.0 }")
        .replace("t_end = 150.0", "t_end = 250.0")
}

fn counts(batch: &RecordBatch, name: &str) -> Vec<u64> {
    let c = batch.column_by_name(name).unwrap_or_else(|| panic!("no column `{name}`"));
    let a = c.as_any().downcast_ref::<UInt64Array>().unwrap_or_else(|| panic!("`{name}` is not u64"));
    (0..a.len()).map(|i| a.value(i)).collect()
}

#[test]
fn sequential_sweep_is_bit_identical_across_threads_shards_and_chunks() {
    let dir = temp_dir("adaptive_identical");
    write(&dir, "one.toml", &adaptive_spec("seq", ""));
    write(&dir, "three.toml", &adaptive_spec("seq", "shards = 3"));
    write(&dir, "chunk.toml", &adaptive_spec("seq", "").replace("dt = 0.02", "dt = 0.02\nchunk = 5\nlanes = 4"));
    let out = run_ok(&dir, &["run", "one.toml", "--out", "one-t1", "--threads", "1"]);
    let log = stderr(&out);
    assert!(log.contains("sequential: "), "the log says how points stopped:\n{log}");
    run_ok(&dir, &["run", "one.toml", "--out", "one-t2", "--threads", "2"]);
    run_ok(&dir, &["run", "chunk.toml", "--out", "chunk", "--threads", "2"]);
    for i in 0..3 {
        run_ok(&dir, &["run", "three.toml", "--out", "three", "--shard", &format!("{i}/3"), "--threads", "2"]);
    }
    run_ok(&dir, &["merge", "three"]);
    let reference = read(&dir.join("one-t1/points.parquet"));
    for other in ["one-t2", "chunk", "three"] {
        assert_same_values(&reference, &read(&dir.join(other).join("points.parquet")));
    }
    // The sweep really is sequential: some points stop early, every count is a look.
    let used = counts(&reference, "realizations_used");
    assert_eq!(used, counts(&reference, "realizations"));
    assert!(used.iter().all(|n| [32, 64, 128, 256, 512].contains(n)), "{used:?}");
    assert!(used.iter().any(|&n| n < 512), "no point stopped before the cap: {used:?}");
    let reasons = texts(&reference, "stop_reason");
    for (n, reason) in used.iter().zip(&reasons) {
        match reason.as_str() {
            "cap" => assert_eq!(*n, 512),
            other => assert_eq!(other, "class-decided"),
        }
    }
    run_ok(&dir, &["report", "one-t1"]);
    let summary = std::fs::read_to_string(dir.join("one-t1/summary.md")).unwrap();
    assert!(summary.contains("| sequential | stopped: "), "{summary}");
}

/// Every point that stopped at n has exactly the statistics of a fixed run of n realizations.
#[test]
fn a_point_stopped_at_n_equals_a_fixed_run_of_n() {
    let dir = temp_dir("adaptive_fixed_n");
    write(&dir, "seq.toml", &adaptive_spec("seq", ""));
    run_ok(&dir, &["run", "seq.toml", "--out", "seq"]);
    let seq = read(&dir.join("seq/points.parquet"));
    let used = counts(&seq, "realizations_used");
    let keys = counts(&seq, "key_u64");
    let mut by_n: HashMap<u64, Vec<usize>> = HashMap::new();
    for (row, &n) in used.iter().enumerate() {
        by_n.entry(n).or_default().push(row);
    }
    // The same grid, seed and settings without `adaptive`, at each n that occurred.
    let mut compared = 0;
    for (n, rows) in by_n {
        let fixed_spec = adaptive_spec("seq", "")
            .replace("realizations = 512\nadaptive = { first = 32, z = 3.0 }", &format!("realizations = {n}"));
        write(&dir, &format!("fixed-{n}.toml"), &fixed_spec);
        run_ok(&dir, &["run", &format!("fixed-{n}.toml"), "--out", &format!("fixed-{n}")]);
        let fixed = read(&dir.join(format!("fixed-{n}/points.parquet")));
        let fixed_keys = counts(&fixed, "key_u64");
        for &row in &rows {
            let other = fixed_keys.iter().position(|k| *k == keys[row]).expect("same keys");
            for field in fixed.schema().fields() {
                let name = field.name();
                // The class is decided at the per-look threshold, not the fixed run's z; the
                // run key and spec hash name the settings, which differ by design.
                if ["pdf_class", "class_code", "run_key", "spec_hash"].contains(&name.as_str()) {
                    continue;
                }
                let a = seq.column_by_name(name).unwrap_or_else(|| panic!("no `{name}` in the sequential rows"));
                let b = fixed.column_by_name(name).unwrap();
                assert!(a.slice(row, 1).as_ref() == b.slice(other, 1).as_ref(), "`{name}` differs at n = {n}");
            }
            compared += 1;
        }
    }
    assert_eq!(compared, 9);
}

#[test]
fn killed_sequential_sweep_resumes_bit_identically() {
    let dir = temp_dir("adaptive_resume");
    let spec = adaptive_spec("resume", "").replace("t_end = 250.0", "t_end = 500.0");
    write(&dir, "s.toml", &spec);
    let mut child = spawn_quiet(&dir, &["run", "s.toml", "--out", "killed", "--threads", "2"]);
    let ckpt = dir.join("killed/shards/shard-0000-of-0001.ckpt");
    let started = Instant::now();
    let done = |d: &std::path::Path| std::fs::read_dir(d).map_or(0, |d| d.count());
    while done(&ckpt) == 0 {
        assert!(started.elapsed() < Duration::from_secs(120), "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "run ended before it could be killed");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!dir.join("killed/shards/shard-0000-of-0001.parquet").exists(), "killed before the end");
    run_ok(&dir, &["run", "s.toml", "--out", "killed", "--threads", "2"]);
    run_ok(&dir, &["run", "s.toml", "--out", "whole", "--threads", "1"]);
    assert_same_values(&read(&dir.join("whole/points.parquet")), &read(&dir.join("killed/points.parquet")));
}

#[test]
fn bad_adaptive_keys_are_refused_with_file_line_and_range() {
    let cases: [(&str, &str, &[&str]); 10] = [
        ("first_one", "adaptive = { first = 1, z = 3.0 }", &["s.toml:", "`adaptive.first`", "2 to realizations = 512"]),
        ("first_over_cap", "adaptive = { first = 1000, z = 3.0 }", &["s.toml:", "`adaptive.first`", "(the cap)"]),
        ("z_zero", "adaptive = { first = 32, z = 0.0 }", &["s.toml:", "`adaptive.z`", "(0, 10]"]),
        ("z_negative", "adaptive = { first = 32, z = -2.0 }", &["s.toml:", "`adaptive.z`", "(0, 10]"]),
        (
            "unknown_metric",
            "adaptive = { first = 32, metric = \"power_harvestd\", rel_se = 0.01 }",
            &["s.toml:", "`adaptive.metric`", "power_harvested"],
        ),
        ("rel_se_alone", "adaptive = { first = 32, z = 3.0, rel_se = 0.01 }", &["s.toml:", "`adaptive.rel_se`"]),
        ("no_rule", "adaptive = { first = 32 }", &["s.toml:", "`adaptive`", "no stopping rule"]),
        (
            "futility_high",
            "adaptive = { first = 32, z = 3.0, futility = 0.7 }",
            &["s.toml:", "`adaptive.futility`", "(0, 0.5]"],
        ),
        (
            "futility_with_metric",
            "adaptive = { first = 32, z = 3.0, metric = \"power_harvested\", rel_se = 0.01, futility = 0.05 }",
            &["s.toml:", "`adaptive.futility`", "class rule alone"],
        ),
        (
            "futility_without_z",
            "adaptive = { first = 32, metric = \"power_harvested\", rel_se = 0.01, futility = 0.05 }",
            &["s.toml:", "`adaptive.futility`"],
        ),
    ];
    for (case, line, needles) in cases {
        let dir = temp_dir(&format!("adaptive_bad_{case}"));
        let spec = adaptive_spec("bad", "").replace("adaptive = { first = 32, z = 3.0 }", line);
        write(&dir, "s.toml", &spec);
        let out = run(&dir, &["run", "s.toml", "--out", "out"]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{case}: accepted");
        assert!(!err.contains("panicked"), "{case}: {err}");
        let at = format!("s.toml:{}:", spec.lines().position(|l| l.starts_with("adaptive")).unwrap() + 1);
        assert!(err.contains(&at), "{case}: expected {at} in\n{err}");
        for needle in needles {
            assert!(err.contains(needle), "{case}: expected {needle:?} in\n{err}");
        }
        assert!(!dir.join("out").exists(), "{case}: output directory created");
    }
}

/// Futility only adds stops: a point it stops is undetermined and stopped no later than
/// without it; every other point is exactly the point of the run without futility (same
/// realizations, same values). A point that hit the cap without futility and whose chance of
/// being decided was small stops early.
#[test]
fn futility_stops_hopeless_points_early_and_changes_no_decided_one() {
    let dir = temp_dir("adaptive_futility");
    write(&dir, "plain.toml", &adaptive_spec("seq", ""));
    let futile = adaptive_spec("seq", "").replace("z = 3.0 }", "z = 3.0, futility = 0.2 }");
    write(&dir, "futile.toml", &futile);
    run_ok(&dir, &["run", "plain.toml", "--out", "plain"]);
    run_ok(&dir, &["run", "futile.toml", "--out", "futile"]);
    let (plain, fut) = (read(&dir.join("plain/points.parquet")), read(&dir.join("futile/points.parquet")));
    let (n0, n1) = (counts(&plain, "realizations_used"), counts(&fut, "realizations_used"));
    let (r0, r1) = (texts(&plain, "stop_reason"), texts(&fut, "stop_reason"));
    let (c0, c1) = (texts(&plain, "pdf_class"), texts(&fut, "pdf_class"));
    let z0 = floats(&plain, "curvature_z");
    let (z1, threshold) = (floats(&fut, "curvature_z"), floats(&fut, "z_threshold"));
    let mut stopped = 0;
    for i in 0..n0.len() {
        if r1[i] == "futile" {
            stopped += 1;
            // The predictive chance of clearing the threshold at the cap, from the row alone.
            let (ratio, phi) = (512.0 / n1[i] as f64, |x: f64| 0.5 * libm_erfc(x / 2f64.sqrt()));
            let (mean, sd) = (z1[i].abs() * ratio.sqrt(), (ratio - 1.0).sqrt());
            let chance = phi((threshold[i] - mean) / sd) + phi((threshold[i] + mean) / sd);
            assert!(chance < 0.2, "point {i} stopped as futile with a chance of {chance}");
            assert!(
                n1[i] < 512 && n1[i] <= n0[i] && c1[i] == "undetermined",
                "point {i}: {} {} {}",
                n1[i],
                n0[i],
                c1[i]
            );
        } else {
            assert_eq!((n1[i], &r1[i], &c1[i]), (n0[i], &r0[i], &c0[i]), "point {i}");
            let (a, b) = (floats(&plain, "theta_dot_ms")[i], floats(&fut, "theta_dot_ms")[i]);
            assert_eq!(a.to_bits(), b.to_bits(), "point {i}");
        }
    }
    // Without rotation the flat label is excluded at once, so the curvature alone decides.
    let turns = floats(&plain, "full_turn_fraction");
    let hopeless = (0..n0.len()).filter(|&i| r0[i] == "cap" && z0[i].abs() < 1.0 && turns[i] == 0.0).count();
    eprintln!("futility stopped {stopped} points; {hopeless} hit the cap at |z| < 1 without rotation without it");
    assert!(stopped >= hopeless.min(1), "a point at the cap with |z| < 1 should have stopped early");
    // On this grid two points stop as futile at 128 (one of them the cap would have decided:
    // the price of futility, about its level of the stopped points).
    assert!(stopped >= 1, "futility = 0.2 stopped no point");
    let log = stderr(&run_ok(&dir, &["report", "futile"]));
    assert!(!log.contains("panicked"));
}

/// A shard with a failed point says once how its sequential points stopped: at dt = 0.2 the
/// point at xi_e = 0.08 loses 3 of 64 realizations to overflow and fails
/// (`max_non_finite = 0`), the one at xi_e = 0.1 runs to its cap.
#[test]
fn a_shard_with_a_failed_point_tallies_its_sequential_points_once() {
    let dir = temp_dir("adaptive_tally_once");
    let spec = r#"name = "tally"
model = "quarter-car"
seed = 1

[fixed]
eta = 0.97
table = "table-3.3"
d = 0.5

[[axis]]
key = "xi_e"
values = [0.08, 0.1]

[ensemble]
realizations = 64
adaptive = { first = 16, z = 3.0 }
t_end = 400.0
burn_in = 100.0
dt = 0.2
"#;
    write(&dir, "s.toml", spec);
    let out = run(&dir, &["run", "s.toml", "--out", "out"]);
    let log = stderr(&out);
    assert!(!out.status.success() && log.contains("1 of 2 points failed"), "{log}");
    assert_eq!(log.matches("sequential: ").count(), 1, "{log}");
    assert!(log.contains("sequential: 1 cap; 64 of 64 realizations"), "{log}");
}

#[test]
fn point_stops_sequentially_and_says_so() {
    let dir = temp_dir("adaptive_point");
    let args = [
        "point",
        "--set",
        "eta=0.9",
        "--realizations",
        "2048",
        "--adaptive-first",
        "64",
        "--adaptive-z",
        "3",
        "--t-end",
        "300",
        "--json",
    ];
    let out = run_ok(&dir, &args);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let used = json["ensemble"]["realizations"].as_u64().unwrap();
    assert_eq!(json["sequential"]["cap"].as_u64(), Some(2048));
    // Table 3.1 at eta = 0.9 is clearly bimodal (ch. 3): decided long before the cap.
    assert_eq!(json["pdf"]["class"], "bimodal", "{json}");
    assert_eq!(json["sequential"]["stop_reason"], "class-decided");
    assert!(used < 2048 && [64, 128, 256, 512, 1024].contains(&used), "{used}");
}

/// erfc (Abramowitz & Stegun 7.1.26, absolute error below 1.5e-7), independent of ipva's own.
fn libm_erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let r = poly * (-z * z).exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// `ipva plan` on a sequential spec projects the expected cost from a pilot of every point's
/// first batch. The projection is an expectation and each point's stop is random, so it can
/// only be held to the run within a factor; point 0's first batch alone (the estimate before)
/// was off by 5x on the class-F map.
#[test]
fn plan_projects_a_sequential_sweep_from_every_points_first_batch() {
    let dir = temp_dir("adaptive_plan_pilot");
    write(&dir, "s.toml", &adaptive_spec("pilot", ""));
    let plan = String::from_utf8_lossy(&run_ok(&dir, &["plan", "s.toml"]).stdout).to_string();
    let line =
        plan.lines().find(|l| l.contains("expected, from the first batch of")).unwrap_or_else(|| panic!("{plan}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = |w: &str| words.iter().position(|x| *x == w).unwrap_or_else(|| panic!("no `{w}` in {line}"));
    let (sampled, points) = (words[at("of") + 1], words[at("points") - 1]);
    assert_eq!(sampled, points, "a small grid is piloted whole: {line}");
    let projected: f64 = words[at("realizations") - 1].parse().unwrap_or_else(|_| panic!("{line}"));
    assert!((32.0..=512.0).contains(&projected), "between the first batch and the cap: {line}");
    run_ok(&dir, &["run", "s.toml", "--out", "out"]);
    let spent = counts(&read(&dir.join("out/points.parquet")), "realizations");
    let mean = spent.iter().sum::<u64>() as f64 / spent.len() as f64;
    assert!(projected / mean < 3.0 && mean / projected < 3.0, "projected {projected}, spent {mean} per point");
}
