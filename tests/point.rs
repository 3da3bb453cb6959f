//! `ipva point` end to end: the seed's published numbers, and clear errors on bad input.

use std::process::Command;

use serde_json::Value;

fn ipva(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ipva")).args(args).output().expect("run ipva")
}

fn point(args: &[&str]) -> Value {
    let mut all = vec!["point", "--json"];
    all.extend_from_slice(args);
    let out = ipva(&all);
    assert!(out.status.success(), "ipva {all:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON output")
}

fn normalized(v: &Value, metric: &str) -> f64 {
    v["metrics"][metric]["normalized"].as_f64().unwrap_or_else(|| panic!("{metric} has no normalized value"))
}

fn class(v: &Value) -> String {
    v["pdf"]["class"].as_str().unwrap().to_string()
}

/// Ch. 3.3 (fig. 3.4, table 3.1): at eta = 0.9 the harvested power is ~1.4 x the optimal
/// linear benchmark, the RMS sprung acceleration and the road-handling index ~0.4 x, and the
/// PDF of phi is bimodal; at eta = 0.5 it is monomodal.
#[test]
fn chapter_3_base_case() {
    let v = point(&["--set", "eta=0.9"]);
    let power = normalized(&v, "power_harvested");
    assert!((1.36..=1.44).contains(&power), "harvested power ratio {power}");
    let accel = normalized(&v, "sprung_acceleration_rms");
    assert!((0.33..=0.45).contains(&accel), "RMS acceleration ratio {accel}");
    let rhi = normalized(&v, "road_handling_index");
    assert!((0.33..=0.45).contains(&rhi), "road-handling ratio {rhi}");
    assert_eq!(class(&v), "bimodal");
    // The optimal linear benchmark is the seed's 21.09 W (table 3.1/3.2, eq. 3.33, 3.41).
    let watts = v["metrics"]["power_harvested_watts"]["value"].as_f64().unwrap() / power;
    assert!((watts - 21.09).abs() < 0.05, "optimal linear harvested power {watts} W");
    // The benchmark is a closed form, not Monte Carlo: pinned to 21.1168501697382 W (its value
    // here and in `linear::benchmark::tests`, 0.11 % above the seed's
    // 21.0932) to 1e-12 relative; value / normalized returns it up to a few ulps.
    assert!((watts - 21.1168501697382).abs() < 1e-12 * 21.12, "optimal linear harvested power {watts} W moved");
    assert_eq!(class(&point(&["--set", "eta=0.5"])), "monomodal");
}

/// Ch. 2 (fig. 2.2a, 2.5): mu_r = 0.3, xi = 0.02, xi_p = 0.07, D = 0.02: monomodal at
/// eta = 0.55, bimodal at 0.75, and <theta'^2> at eta = 0.65 below half the linear D/(2(xi+xi_p)).
#[test]
fn chapter_2_bifurcation_and_suppression() {
    assert_eq!(class(&point(&["--model", "sdof", "--set", "eta=0.55"])), "monomodal");
    assert_eq!(class(&point(&["--model", "sdof", "--set", "eta=0.75"])), "bimodal");
    let v = point(&["--model", "sdof", "--set", "eta=0.65"]);
    let ms = &v["metrics"]["theta_dot_ms"];
    let linear = 0.02 / (2.0 * (0.02 + 0.07));
    let (value, se) = (ms["value"].as_f64().unwrap(), ms["se"].as_f64().unwrap());
    assert!(value + 3.0 * se < 0.5 * linear, "<theta'^2> = {value} +- {se} vs half of {linear}");
}

/// Bad input: one line on stderr naming the key and the allowed range, exit code 1.
#[test]
fn bad_input_is_refused_with_the_key_and_range() {
    let cases: [(&[&str], &[&str]); 7] = [
        (&["--set", "zeta=0.1"], &["unknown parameter `zeta`", "xi_e"]),
        (&["--set", "eta=1.0"], &["`eta`", "(0, 1)"]),
        (&["--set", "xi_e=-0.01"], &["`xi_e`", "[0, 10]"]),
        (&["--dt", "1.5"], &["--dt 1.5", "too large for the fastest mode", "use dt <="]),
        (&["--realizations", "0"], &["--realizations 0", "at least 2"]),
        (&["--model", "car"], &["--model car", "quarter-car"]),
        (&["--set", "V=5"], &["`V`", "physical table"]),
    ];
    for (args, expected) in cases {
        let mut all = vec!["point"];
        all.extend_from_slice(args);
        let out = ipva(&all);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: one line expected, got {stderr}");
        for e in expected {
            assert!(stderr.contains(e), "{args:?}: {stderr:?} lacks {e:?}");
        }
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// Invariant 2 (streaming): memory does not grow with t_end. A run 50 times longer may use
/// at most 2 MiB more peak memory (nothing per step is stored).
#[test]
fn memory_is_independent_of_t_end() {
    if !std::path::Path::new("/proc/self/status").exists() {
        eprintln!("SKIPPED: memory_is_independent_of_t_end needs Linux /proc");
        return;
    }
    let rss = |t_end: &str| {
        let v = point(&["--realizations", "64", "--burn-in", "10", "--t-end", t_end, "--threads", "2"]);
        v["peak_rss_kib"].as_u64().expect("peak_rss_kib")
    };
    let (short, long) = (rss("200"), rss("10000"));
    assert!(long <= short + 2048, "peak RSS {short} KiB at t_end 200 but {long} KiB at t_end 10000");
}
