//! Bad sweep specs fail before any work starts, naming file:line, the key and what is
//! allowed. Each case runs the real binary (`ipva run --out DIR`) and checks that DIR was
//! never created.

mod common;

use common::*;

const GOOD: &str = r#"name = "bad"
model = "quarter-car"

[fixed]
eta = 0.9
table = "table-3.3"

[[axis]]
key = "d"
values = [0.1, 0.2]

[ensemble]
realizations = 16
t_end = 20.0
burn_in = 10.0
"#;

/// Run `ipva run` on a spec; assert it fails before creating the output directory, with a
/// message containing every needle. Returns the message.
fn refused(case: &str, text: &str, needles: &[&str]) -> String {
    let dir = temp_dir(&format!("bad_{case}"));
    write(&dir, "bad.toml", text);
    let out = run(&dir, &["run", "bad.toml", "--out", "out"]);
    let err = stderr(&out);
    assert!(!out.status.success(), "{case}: accepted\n{err}");
    assert!(!err.contains("panicked"), "{case}: panicked\n{err}");
    for needle in needles {
        assert!(err.contains(needle), "{case}: expected {needle:?} in\n{err}");
    }
    assert!(!dir.join("out").exists(), "{case}: output directory created");
    err
}

#[test]
fn the_good_spec_is_accepted() {
    let dir = temp_dir("bad_control");
    write(&dir, "bad.toml", GOOD);
    run_ok(&dir, &["plan", "bad.toml"]);
}

#[test]
fn toml_syntax_error() {
    let text = GOOD.replace("eta = 0.9", "eta = 0.9 0.1");
    refused("syntax", &text, &["bad.toml:5:", "eta"]);
}

#[test]
fn unknown_key() {
    let text = GOOD.replace("realizations = 16", "realisations = 16");
    refused(
        "unknown_key",
        &text,
        &["bad.toml:13:", "unknown field `realisations`", "expected one of", "`realizations`"],
    );
}

#[test]
fn wrong_type() {
    let text = GOOD.replace("realizations = 16", "realizations = \"many\"");
    refused("wrong_type", &text, &["bad.toml:13:", "`realizations`", "invalid type: string \"many\", expected u64"]);
    let text = GOOD.replace("eta = 0.9", "eta = \"high\"");
    refused("wrong_type_param", &text, &["bad.toml:5:", "`eta`", "expected a number"]);
}

#[test]
fn empty_axis() {
    let text = GOOD.replace("values = [0.1, 0.2]", "values = []");
    refused("empty_values", &text, &["bad.toml:10:", "`d`", "empty axis", "at least one value"]);
    let text = GOOD.replace("values = [0.1, 0.2]", "linear = { start = 0.1, stop = 0.2, num = 0 }");
    refused("empty_range", &text, &["bad.toml:10:", "`d`", "empty axis"]);
}

#[test]
fn eta_at_or_above_one() {
    let text = GOOD.replace("eta = 0.9", "eta = 1.0");
    refused("eta_fixed", &text, &["bad.toml:5:", "`eta` = 1 is out of range", "allowed (0, 1)"]);
    // On an axis the message also names the grid point.
    let text = GOOD
        .replace("eta = 0.9\n", "")
        .replace("key = \"d\"\nvalues = [0.1, 0.2]", "key = \"eta\"\nlinear = { start = 0.5, stop = 1.0, num = 3 }");
    refused("eta_axis", &text, &["bad.toml:9:", "`eta` = 1 is out of range", "allowed (0, 1)", "eta = 1"]);
}

#[test]
fn negative_damping() {
    let text = GOOD.replace("eta = 0.9", "eta = 0.9\nxi_e = -0.1");
    refused("negative_damping", &text, &["bad.toml:6:", "`xi_e` = -0.1 is out of range", "allowed [0, 10]"]);
}

#[test]
fn unknown_model() {
    let text = GOOD.replace("model = \"quarter-car\"", "model = \"half-car\"");
    refused(
        "unknown_model",
        &text,
        &["bad.toml:2:", "`model`", "unknown model \"half-car\"", "allowed: sdof, sdof-harvester, quarter-car"],
    );
}

#[test]
fn unknown_road_class() {
    let text = GOOD
        .replace("table = \"table-3.3\"", "table = \"table-3.3\"\nroad_class = \"Q\"\nV = 5.0")
        .replace("key = \"d\"\nvalues = [0.1, 0.2]", "key = \"eta\"\nvalues = [0.5]")
        .replace("eta = 0.9\n", "");
    refused(
        "road_class",
        &text,
        &["bad.toml:6:", "`road_class`", "unknown road class \"Q\"", "one letter of ABCDEFGH"],
    );
}

#[test]
fn speed_without_physical_table() {
    let text = GOOD
        .replace("table = \"table-3.3\"", "road_class = \"F\"\nV = 5.0")
        .replace("key = \"d\"\nvalues = [0.1, 0.2]", "key = \"eta\"\nvalues = [0.5]")
        .replace("eta = 0.9\n", "");
    refused("speed_no_table", &text, &["bad.toml:6:", "`V`", "needs the physical table", "table-3.3"]);
}

#[test]
fn unknown_parameter_and_bad_shard_request() {
    let text = GOOD.replace("key = \"d\"", "key = \"zeta\"");
    refused("unknown_param", &text, &["bad.toml:9:", "unknown parameter `zeta`", "allowed: eta, mu_r"]);
    let dir = temp_dir("bad_shard");
    write(&dir, "s.toml", GOOD);
    let out = run(&dir, &["run", "s.toml", "--out", "out", "--shard", "1/3"]);
    let err = stderr(&out);
    assert!(!out.status.success() && err.contains("has 1 shards") && err.contains("--shard 0/1"), "{err}");
    assert!(!dir.join("out").exists());
}

#[test]
fn method_moments_needs_an_sdof_model() {
    let text = format!("{GOOD}\n[method]\nkind = \"moments\"\n");
    refused("moments_model", &text, &["bad.toml:18:", "method.kind", "sdof or sdof-harvester", "quarter-car"]);
}

#[test]
fn method_kind_unknown() {
    let text = format!("{GOOD}\n[method]\nkind = \"wkb\"\n");
    refused("method_kind", &text, &["bad.toml:18:", "method.kind", "allowed: monte-carlo, moments"]);
}

#[test]
fn method_reference_must_be_one_parameter_in_range() {
    let sdof = GOOD
        .replace("quarter-car", "sdof")
        .replace("table = \"table-3.3\"\n", "")
        .replace("key = \"d\"", "key = \"D\"");
    let unknown = format!("{sdof}\n[method]\nkind = \"moments\"\nreference = {{ zeta = 0.3 }}\n");
    refused("reference_unknown", &unknown, &["method.reference", "unknown parameter `zeta`", "allowed: eta"]);
    let range = format!("{sdof}\n[method]\nkind = \"moments\"\nreference = {{ eta = 1.5 }}\n");
    refused("reference_range", &range, &["method.reference", "eta = 1.5 is out of range"]);
}

#[test]
fn limit_curves_need_a_plane_of_two_model_parameters() {
    let sdof = GOOD
        .replace("quarter-car", "sdof")
        .replace("table = \"table-3.3\"\n", "")
        .replace("key = \"d\"", "key = \"D\"");
    let text = format!("{sdof}\n[method]\nlimit_curves = true\n");
    refused("curves_1d", &text, &["method.limit_curves", "exactly two axes"]);
}

/// One huge axis is refused before anything is allocated.
#[test]
fn one_huge_axis_is_refused_before_allocating() {
    let started = std::time::Instant::now();
    let text = GOOD.replace("values = [0.1, 0.2]", "linear = { start = 0.1, stop = 0.2, num = 1000000000 }");
    refused("huge_axis", &text, &["bad.toml:10:", "`d`", "num = 1000000000", "allowed: 1 to 10000000"]);
    assert!(started.elapsed() < std::time::Duration::from_secs(10), "took {:?}", started.elapsed());
}

/// Item 7: `output` stays inside the working directory, as `name` does.
#[test]
fn output_outside_the_working_directory() {
    for output in ["../../x", "/tmp/ipva-outside", "a/../../b", ""] {
        let text = format!("output = \"{output}\"\n{GOOD}");
        refused("output", &text, &["bad.toml:1:", "`output`", "allowed: a relative path inside", "--out"]);
    }
    assert!(!std::path::Path::new("/tmp/ipva-outside").exists());
    let dir = temp_dir("bad_output_ok");
    write(&dir, "s.toml", &format!("output = \"./here/sub\"\n{GOOD}"));
    run_ok(&dir, &["plan", "s.toml"]);
}

/// Item 8: a t_end whose step count would saturate is refused (at once: before the fix the
/// run never ended, so the binary is given 20 s and killed after).
#[test]
fn t_end_beyond_the_step_limit() {
    let dir = temp_dir("bad_t_end_huge");
    write(&dir, "bad.toml", &GOOD.replace("t_end = 20.0", "t_end = 1e300"));
    let mut child = ipva()
        .args(["run", "bad.toml", "--out", "out"])
        .current_dir(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > std::time::Duration::from_secs(20) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("t_end = 1e300 was accepted: the run was still going after 20 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    for needle in ["bad.toml:14:", "`t_end`", "steps per realization", "allowed: at most 1e9"] {
        assert!(err.contains(needle), "expected {needle:?} in\n{err}");
    }
    assert!(!dir.join("out").exists());
}

/// Item 9: each message names the right key and the real minimum or value.
#[test]
fn error_wording_names_the_right_key_and_range() {
    let text = GOOD.replace("realizations = 16", "realizations = -5");
    let err = refused("neg_realizations", &text, &["bad.toml:13:", "`realizations`", "a whole number >= 2"]);
    assert!(!err.contains(">= 0"), "{err}");
    let text = format!("shards = -1\n{GOOD}");
    refused("neg_shards", &text, &["bad.toml:1:", "`shards`", "a whole number >= 1"]);
    let text = GOOD.replace("values = [0.1, 0.2]", "linear = { start = 0.1, stop = 0.2, num = 2.5 }");
    let err = refused("fractional_num", &text, &["bad.toml:10:", "`num`"]);
    assert!(!err.contains("`linear`"), "{err}");
    let text = GOOD.replace("values = [0.1, 0.2]", "linear = { start = 0.1, stop = inf, num = 3 }");
    let err = refused("inf_stop", &text, &["bad.toml:10:", "`d`", "to inf", "finite start and stop"]);
    assert!(!err.contains("NaN"), "{err}");
    let text = GOOD.replace("name = \"bad\"\n", "");
    let err = refused("missing_name", &text, &["`name`", "missing field `name`"]);
    assert!(!err.contains("`model`"), "{err}");
    let big =
        |key: &str| format!("\n[[axis]]\nkey = \"{key}\"\nlinear = {{ start = 0.1, stop = 0.2, num = 100000 }}\n");
    let text = format!("{}{}{}{}", GOOD.replace("eta = 0.9\n", ""), big("eta"), big("mu_r"), big("xi_e"));
    let err = refused("huge_grid", &text, &["the axes give 2000000000000000 points", "at most 10000000"]);
    assert!(!err.contains("18446744073709551615"), "{err}");
    let text = format!("{}{}{}{}{}", GOOD.replace("eta = 0.9\n", ""), big("eta"), big("mu_r"), big("xi_e"), big("xi"));
    refused("huge_grid_u64", &text, &["the axes give 200000000000000000000 points"]);
    let text = GOOD.replace("realizations = 16", "realizations = 1");
    let err = refused("ensemble_not_at_point", &text, &["`realizations` = 1", "at least 2"]);
    assert!(!err.contains("at grid point"), "{err}");
}

/// Item 9: the echoed source line is safe on a terminal and of bounded length.
#[test]
fn the_echoed_source_line_is_printable_and_short() {
    let text = GOOD.replace("eta = 0.9", "eta = 0.9 \u{1b}[2J\u{1b}]0;title\u{7}\0");
    let err = refused("escapes", &text, &["bad.toml:5:", "\\u{1b}"]);
    assert!(!err.contains('\u{1b}') && !err.contains('\0') && !err.contains('\u{7}'), "{err:?}");
    let long = "x".repeat(200_000);
    let text = GOOD.replace("eta = 0.9", &format!("eta = 0.9 {long}"));
    let err = refused("long_line", &text, &["bad.toml:5:", "…"]);
    assert!(err.len() < 2_000, "{} bytes of error", err.len());
}
