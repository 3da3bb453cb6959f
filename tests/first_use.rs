//! What a hostile or a new user tries first: extreme parameter values, a mesh too fine to
//! allocate, a nonsense point. Each is refused at once with the key and the allowed range,
//! never a hang, an abort or a number that means nothing. The real binary runs each case under
//! a watchdog far above the refusal's time (a refusal takes well under a second; the watchdog
//! allows 60 s, so a loaded machine cannot fail these tests, while a hang still does).

mod common;

use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use common::*;

/// How long a refusal may take before the case counts as a hang.
const WATCHDOG: Duration = Duration::from_secs(60);

/// Run ipva with `args` in `cwd`, killed after [`WATCHDOG`] (then the test fails: a hang).
fn run_bounded(cwd: &Path, args: &[&str]) -> Output {
    let mut child = ipva().args(args).current_dir(cwd).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let started = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > WATCHDOG {
            child.kill().unwrap();
            let _ = child.wait();
            panic!("ipva {args:?} still running after {WATCHDOG:?}: it hangs");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// `ipva args` fails (not a crash, not a hang) with every needle in its message.
fn refused(cwd: &Path, args: &[&str], needles: &[&str]) -> String {
    let out = run_bounded(cwd, args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "ipva {args:?}: expected a refusal (exit 1)\n{err}");
    assert!(!err.contains("panicked") && !err.contains("memory allocation"), "ipva {args:?}:\n{err}");
    for needle in needles {
        assert!(err.contains(needle), "ipva {args:?}: expected {needle:?} in\n{err}");
    }
    err
}

const SHORT: [&str; 6] = ["--realizations", "8", "--t-end", "4", "--burn-in", "1"];

#[test]
fn extreme_parameters_are_refused_with_their_range() {
    let dir = temp_dir("first_use_extreme");
    let cases = [
        ("mu_r=1e308", "`mu_r` = 1e308 is out of range: allowed (0, 100]"),
        ("u=1e308", "`u` = 1e308 is out of range: allowed (0, 100]"),
        ("v=1e308", "`v` = 1e308 is out of range: allowed (0, 100]"),
        ("xi=1e308", "`xi` = 1e308 is out of range: allowed [0, 10]"),
        ("xi_e=1e308", "`xi_e` = 1e308 is out of range: allowed [0, 10]"),
        ("xi_p=1e308", "`xi_p` = 1e308 is out of range: allowed [0, 1000000]"),
        ("xi_f=1e300", "`xi_f` = 1e300 is out of range: allowed [0, 10]"),
        ("alpha=1e30", "`alpha` = 1e30 is out of range: allowed [0, 100]"),
        ("mu_r=1e10", "`mu_r` = 1e10 is out of range"),
    ];
    for (set, needle) in cases {
        let mut args = vec!["point", "--set", set];
        args.extend(SHORT);
        let err = refused(&dir, &args, &["--set", needle]);
        assert!(err.len() < 400, "{set}: a short message, not a 300-digit number:\n{err}");
    }
    // The same in a spec's [fixed] table: file:line, the key and the range.
    let spec = small_spec("extreme", "").replace("eta = 0.97", "eta = 0.97\nmu_r = 1e308");
    write(&dir, "extreme.toml", &spec);
    for command in ["plan", "run"] {
        refused(&dir, &[command, "extreme.toml"], &["extreme.toml:8:", "`mu_r` = 1e308", "allowed (0, 100]"]);
    }
    assert!(!dir.join("results").exists(), "the refused run created its results directory");
}

/// At the top of every range the step check answers (a run, or a refusal of dt naming the
/// stable step in a few digits), never spins.
#[test]
fn the_edges_of_the_ranges_answer() {
    let dir = temp_dir("first_use_edges");
    for set in ["mu_r=100", "u=100", "v=100", "xi=10", "xi_e=10", "xi_p=10", "xi_f=10", "alpha=100", "mu_g=100"] {
        let mut args = vec!["point", "--set", set, "--max-non-finite", "1"];
        args.extend(SHORT);
        let out = run_bounded(&dir, &args);
        let err = stderr(&out);
        if !out.status.success() {
            assert!(err.contains("--dt 0.02: too large"), "{set}: the flag named:\n{err}");
            assert!(!err.contains("0.0000") && !err.contains("dt <= 0\n"), "{set}: the stable step hidden:\n{err}");
        }
    }
    // alpha = 1e30 was accepted and told to "use dt <= 0.0000"; at its bound the advice has digits.
    let mut args = vec!["point", "--set", "v=100"];
    args.extend(SHORT);
    refused(&dir, &args, &["heun is unstable above dt = 0.006", "use dt <= 0.003"]);
}

#[test]
fn a_nonsense_point_fails_as_a_sweep_point_would() {
    let dir = temp_dir("first_use_nonsense");
    // d at its bound makes some realizations overflow in this short run: the point refuses them
    // as `max_non_finite` = 0 (the default) says, and prints no table with them.
    let mut args = vec!["point", "--set", "d=1000"];
    args.extend(SHORT);
    let err = refused(&dir, &args, &["realizations went non-finite", "max_non_finite = 0", "--max-non-finite"]);
    assert!(!err.contains("scheme = \"heun\""), "heun suggested to a heun run:\n{err}");
    // Allowed explicitly, the same point prints its table with the excluded count.
    args.extend(["--max-non-finite", "1"]);
    let out = run_bounded(&dir, &args);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("non-finite)"), "{text}");
    // No benchmark is negative.
    let bench = text.lines().find(|l| l.starts_with("linear benchmark")).unwrap();
    assert!(!bench.contains("=-"), "{bench}");
}

#[test]
fn a_point_prints_its_parameters_in_a_few_digits() {
    let dir = temp_dir("first_use_digits");
    let mut args = vec!["point", "--set", "table=table-3.3"];
    args.extend(SHORT);
    let out = run_bounded(&dir, &args);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with("parameters:")).unwrap();
    assert!(line.contains(" u=0.14 "), "{line}");
    assert!(line.split_whitespace().all(|kv| kv.len() < 24), "{line}");
}

#[test]
fn a_mesh_too_fine_to_allocate_is_refused_before_anything_is_written() {
    let dir = temp_dir("first_use_mesh");
    let bound = "allowed: at most 100000";
    refused(&dir, &["wpi", "--step", "1e-9"], &["--step", "mesh of 5e10 intervals", bound]);
    refused(&dir, &["wpi", "--tau-f", "1e9"], &["--tau-f", "mesh of 2e10 intervals", bound]);
    refused(&dir, &["wpi", "--horizon-s", "1e9"], &["horizon", bound]);
    // A spec's [wpi] step: file:line and the key; no results directory, lock or checkpoint.
    let spec = small_spec("mesh", "").replace("[ensemble]", "[wpi]\nstep = 1e-9\n\n[ensemble]");
    write(&dir, "mesh.toml", &spec);
    refused(&dir, &["wpi", "mesh.toml", "--out", "out"], &["mesh.toml:", "wpi.step", bound]);
    // The flag over a good spec, and a horizon in seconds that only the table makes too long.
    write(&dir, "good.toml", &small_spec("mesh", ""));
    refused(&dir, &["wpi", "good.toml", "--out", "out", "--step", "1e-9"], &["--step", bound]);
    refused(&dir, &["wpi", "good.toml", "--out", "out", "--horizon-s", "1e9"], &["good.toml", bound]);
    assert!(!dir.join("out").exists(), "a refused wpi sweep left its results directory");
}

/// Rewrite the Parquet file at `path` with `commit` as its `ipva.git_commit`, values and every
/// other metadata entry as they were: the same results from another build.
fn stamp(path: &Path, commit: &str) {
    let (batch, mut meta) = ipva::io::table::read(path).unwrap();
    meta.insert("ipva.git_commit".into(), commit.into());
    let kv = meta.iter().map(|(k, v)| parquet::file::metadata::KeyValue::new(k.clone(), v.clone())).collect();
    let props = parquet::file::properties::WriterProperties::builder().set_key_value_metadata(Some(kv)).build();
    let file = std::fs::File::create(path).unwrap();
    let mut writer = parquet::arrow::ArrowWriter::try_new(file, batch.schema(), Some(props)).unwrap();
    writer.write(&batch).unwrap();
    writer.close().unwrap();
}

/// One file of a results directory as found: its bytes and its modification time.
type Found = (std::path::PathBuf, Vec<u8>, std::time::SystemTime);

/// Every file of a results directory but its shards (and temporaries), with its bytes and
/// modification time.
fn outputs(dir: &Path) -> Vec<Found> {
    let mut files = Vec::new();
    for folder in [dir.to_path_buf(), dir.join("plots")] {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let path = entry.unwrap().path();
            let hidden = path.file_name().is_some_and(|n| n.to_string_lossy().starts_with('.'));
            if path.is_file() && !hidden {
                let modified = std::fs::metadata(&path).unwrap().modified().unwrap();
                files.push((path.clone(), std::fs::read(&path).unwrap(), modified));
            }
        }
    }
    files.sort();
    files
}

fn names(files: &[Found]) -> Vec<std::path::PathBuf> {
    files.iter().map(|(p, _, _)| p.clone()).collect()
}

/// The README's first command reruns a sweep whose results are committed: where it reproduces
/// them (only the build differs), it leaves every file as it was, bytes and modification time
/// (the merged tables, `merge.json`, the pictures, `summary.md`), so the checkout stays clean
/// and the log says so; a changed value rewrites every file.
#[test]
fn a_rerun_that_reproduces_the_results_leaves_their_files_alone() {
    let dir = temp_dir("first_use_clean");
    write(&dir, "quick.toml", &quick_spec("quick", "shards = 2"));
    run_ok(&dir, &["run", "quick.toml", "--out", "out"]);
    let out = dir.join("out");
    for file in ["points.parquet", "bifurcation_map.parquet", "surfaces.parquet"] {
        stamp(&out.join(file), "an-older-build");
    }
    // The committed state: the record lists the files as they are.
    run_ok(&dir, &["merge", "out"]);
    run_ok(&dir, &["report", "out"]);
    let before = outputs(&out);
    for file in ["merge.json", "summary.md", "bifurcation_map.png"] {
        assert!(before.iter().any(|(p, _, _)| p.ends_with(file)), "{file} missing: {:?}", names(&before));
    }
    // Past the file system's timestamp resolution, so that a rewrite shows in the mtime.
    std::thread::sleep(std::time::Duration::from_millis(20));
    let rerun = run_ok(&dir, &["run", "quick.toml", "--out", "out"]);
    assert!(stderr(&rerun).contains("out: unchanged, kept"), "{}", stderr(&rerun));
    run_ok(&dir, &["merge", "out"]);
    run_ok(&dir, &["report", "out"]);
    let after = outputs(&out);
    assert_eq!(names(&after), names(&before), "files added or removed");
    for ((path, old, old_time), (_, new, new_time)) in before.iter().zip(&after) {
        assert!(old == new, "{} rewritten", path.display());
        assert_eq!(old_time, new_time, "{} touched", path.display());
    }
    assert_eq!(metadata(&out.join("points.parquet"), "ipva.git_commit").as_deref(), Some("an-older-build"));
    // A changed value is written: the spec's seed changes every number, so every file.
    std::fs::remove_file(out.join("spec.toml")).unwrap();
    std::fs::remove_dir_all(out.join("shards")).unwrap();
    write(&dir, "quick.toml", &quick_spec("quick", "shards = 2").replace("seed = 7", "seed = 8"));
    let changed = run_ok(&dir, &["run", "quick.toml", "--out", "out"]);
    assert!(!stderr(&changed).contains("kept"), "{}", stderr(&changed));
    run_ok(&dir, &["report", "out"]);
    let rewritten = outputs(&out);
    assert_eq!(names(&rewritten), names(&before), "files added or removed");
    for ((path, old, old_time), (_, new, new_time)) in before.iter().zip(&rewritten) {
        assert!(old != new && old_time != new_time, "{} kept although the seed changed", path.display());
    }
    assert_ne!(metadata(&out.join("points.parquet"), "ipva.git_commit").as_deref(), Some("an-older-build"));
}
