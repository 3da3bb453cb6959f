//! Refusals that name what the user wrote: the command line's flags, not the
//! spec's keys; the rule's own bad value before a default's; the minimum a key really has; a
//! table where a table is wanted; a dangling `--out` link and an impossible `--time`.

mod common;

use common::*;

fn refused(dir: &std::path::Path, args: &[&str]) -> String {
    let out = run(dir, args);
    assert!(!out.status.success(), "{args:?} was accepted");
    stderr(&out)
}

const POINT: [&str; 7] = ["point", "--realizations", "8", "--t-end", "4", "--burn-in", "1"];

#[test]
fn point_flags_are_named_as_flags_and_a_bad_z_comes_first() {
    let dir = temp_dir("messages_point");
    // A NaN significance with the default first batch (250) above the cap of 8: the NaN is the error.
    let log = refused(&dir, &[&POINT[..], &["--adaptive-z", "nan"]].concat());
    assert!(log.contains("--adaptive-z NaN") && !log.contains("first"), "{log}");
    let log = refused(&dir, &[&POINT[..], &["--adaptive-first", "1", "--adaptive-z", "3"]].concat());
    assert!(log.contains("--adaptive-first 1: allowed: 2 to realizations = 8"), "{log}");
    assert!(!log.contains("adaptive.first"), "{log}");
}

#[test]
fn spec_hints_say_what_the_key_allows() {
    let dir = temp_dir("messages_spec");
    let with = |line: &str| quick_spec("m", "").replace("dt = 0.02", &format!("dt = 0.02\n{line}"));
    write(&dir, "first.toml", &with("adaptive = { first = 2.5, z = 3.0 }"));
    let log = refused(&dir, &["plan", "first.toml"]);
    assert!(log.contains("first.toml:") && log.contains("a whole number >= 2"), "{log}");
    write(&dir, "table.toml", &with("adaptive = true"));
    let log = refused(&dir, &["plan", "table.toml"]);
    assert!(log.contains("`adaptive`") && log.contains("a table {") && !log.contains("model parameters"), "{log}");
}

#[test]
fn a_dangling_out_link_and_an_impossible_time_are_named() {
    let dir = temp_dir("messages_paths");
    write(&dir, "s.toml", &quick_spec("m", ""));
    std::os::unix::fs::symlink(dir.join("gone/away"), dir.join("out")).unwrap();
    let log = refused(&dir, &["run", "s.toml", "--out", "out"]);
    assert!(log.contains("--out out: a symbolic link to") && log.contains("does not exist"), "{log}");
    assert!(!log.contains("File exists"), "{log}");
    let log = refused(&dir, &["slurm", "submit", "s.toml", "--time", "25:99:99", "--dry-run"]);
    assert!(log.contains("--time") && log.contains("allowed 00 to 59"), "{log}");
}

/// `ipva status` exits 0 merged, 1 incomplete, 3 for a directory it cannot read, and the
/// table of every code is in `--help` (`ipva --help`, `ipva status --help`).
#[test]
fn exit_codes_are_distinct_and_documented() {
    let dir = temp_dir("messages_exit");
    write(&dir, "s.toml", &quick_spec("m", "shards = 2"));
    run_ok(&dir, &["run", "s.toml", "--shard", "0/2"]);
    let code = |args: &[&str]| run(&dir, args).status.code();
    assert_eq!(code(&["status", "results/m"]), Some(1), "incomplete");
    assert_eq!(code(&["status", "nowhere"]), Some(3), "unreadable");
    std::fs::write(dir.join("results/m/spec.toml"), "not = [toml").unwrap();
    assert_eq!(code(&["status", "results/m"]), Some(3), "spec unreadable");
    write(&dir, "t.toml", &quick_spec("t", ""));
    run_ok(&dir, &["run", "t.toml"]);
    assert_eq!(code(&["status", "results/t"]), Some(0), "merged");
    let help = |args: &[&str]| String::from_utf8_lossy(&run_ok(&dir, args).stdout).into_owned();
    let top = help(&["--help"]);
    assert!(top.contains("Exit codes:") && top.contains("128 + n") && top.contains("status only"), "{top}");
    let status = help(&["status", "--help"]);
    for line in ["0  every shard done", "1  incomplete", "2  failed", "3  the directory cannot be read"] {
        assert!(status.contains(line), "{line}: {status}");
    }
}
