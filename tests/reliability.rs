//! A damaged or shared results directory never gives a silently wrong number: each
//! test runs the real binary the way a careless or hostile user would.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;

/// The small sweep, slow enough (about a second a point) to be caught mid-run.
fn slow_spec(name: &str, extra: &str) -> String {
    small_spec(name, extra).replace("realizations = 48", "realizations = 96").replace("t_end = 150.0", "t_end = 800.0")
}

fn spawn(dir: &Path, args: &[&str], log: &str) -> Child {
    let log = std::fs::File::create(dir.join(log)).unwrap();
    ipva().args(args).current_dir(dir).stderr(Stdio::from(log)).stdout(Stdio::null()).spawn().unwrap()
}

/// Files in `dir` whose names start with `prefix`, sorted.
fn files(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> =
        std::fs::read_dir(dir).map(|d| d.filter_map(Result::ok).map(|e| e.path()).collect()).unwrap_or_default();
    out.retain(|p| p.file_name().unwrap().to_string_lossy().starts_with(prefix));
    out.sort();
    out
}

/// Every file under `dir` whose name starts with `.tmp`.
fn temps(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().filter_map(Result::ok) {
        let path = e.path();
        if path.is_dir() {
            out.extend(temps(&path));
        } else if e.file_name().to_string_lossy().starts_with(".tmp") {
            out.push(path);
        }
    }
    out
}

/// Wait until `ready`; on a timeout the child is killed (never left running) and the test fails.
fn wait_for(what: &str, child: &mut Child, ready: impl Fn() -> bool) {
    let started = Instant::now();
    while !ready() {
        assert!(child.try_wait().unwrap().is_none(), "{what}: the run ended first");
        if started.elapsed() > Duration::from_secs(90) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: timed out");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Wait for a child at most `limit`; kill it (and fail) if it is still running then.
fn wait_at_most(child: &mut Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn code(out: &Output) -> Option<i32> {
    out.status.code()
}

/// All rows of a Parquet file, or None where the parquet crate cannot decode it.
fn try_read(path: &Path) -> Option<ipva::arrow::record_batch::RecordBatch> {
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let builder = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path).ok()?).ok()?;
    let schema = builder.schema().clone();
    let batches: Vec<_> = builder.build().ok()?.collect::<Result<_, _>>().ok()?;
    ipva::arrow::compute::concat_batches(&schema, &batches).ok()
}

/// Flip one bit of `file` where the result still decodes but holds other values (a silent
/// corruption, as a bad disk or a bad copy makes); returns the offset.
fn flip_a_bit_that_still_decodes(file: &Path) -> usize {
    let original = std::fs::read(file).unwrap();
    let reference = read(file);
    let scratch = file.with_extension("scratch");
    for offset in 4..original.len() - 8 {
        for bit in [0x01u8, 0x10, 0x80] {
            let mut bytes = original.clone();
            bytes[offset] ^= bit;
            std::fs::write(&scratch, &bytes).unwrap();
            if let Some(batch) = try_read(&scratch)
                && batch.schema() == reference.schema()
                && batch != reference
            {
                std::fs::remove_file(&scratch).unwrap();
                std::fs::write(file, &bytes).unwrap();
                return offset;
            }
        }
    }
    panic!("no silent bit flip found in {}", file.display());
}

/// A bit-flipped checkpoint (and a truncated one) is named and recomputed; the merged
/// values are those of an undamaged run, bit for bit.
#[test]
fn bit_flipped_and_truncated_checkpoints_are_named_and_recomputed() {
    let dir = temp_dir("rel_bitflip");
    write(&dir, "s.toml", &slow_spec("flip", ""));
    let mut child = spawn(&dir, &["run", "s.toml", "--out", "partial", "--threads", "2"], "partial.log");
    let ckpt = dir.join("partial/shards/shard-0000-of-0001.ckpt");
    wait_for("two checkpoints", &mut child, || files(&ckpt, "point-").len() >= 2);
    child.kill().unwrap();
    child.wait().unwrap();
    let points = files(&ckpt, "point-");
    let offset = flip_a_bit_that_still_decodes(&points[0]);
    let length = std::fs::metadata(&points[1]).unwrap().len();
    std::fs::OpenOptions::new().write(true).open(&points[1]).unwrap().set_len(length / 2).unwrap();

    let rerun = run_ok(&dir, &["run", "s.toml", "--out", "partial", "--threads", "2"]);
    let log = stderr(&rerun);
    for (p, why) in [(&points[0], "do not match their checksum"), (&points[1], "cannot be read")] {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let line = log.lines().find(|l| l.contains(&format!("shard-0000-of-0001.ckpt/{name}")));
        let line = line.unwrap_or_else(|| panic!("no warning naming {} (bit flip at {offset}):\n{log}", p.display()));
        assert!(line.contains("warning") && line.contains(why) && line.contains("recomputing point"), "{line}");
    }
    run_ok(&dir, &["run", "s.toml", "--out", "whole", "--threads", "2"]);
    assert_same_values(&read(&dir.join("whole/points.parquet")), &read(&dir.join("partial/points.parquet")));
    let checksum = metadata(&dir.join("whole/shards/shard-0000-of-0001.parquet"), "ipva.checksum").unwrap();
    assert!(checksum.starts_with("fnv1a64-values:"), "{checksum}");
}

/// A truncated shard file is reported as damaged (status exit 2), a merge
/// refuses it and moves the earlier points.parquet away, and the suggested rerun recomputes it.
#[test]
fn a_damaged_shard_is_refused_set_aside_and_recomputed() {
    let dir = temp_dir("rel_shard");
    write(&dir, "s.toml", &small_spec("dmg", "shards = 2"));
    run_ok(&dir, &["run", "s.toml", "--out", "out"]);
    let status = run(&dir, &["status", "out"]);
    assert_eq!(code(&status), Some(0), "complete: {}", stdout(&status));
    let good = read(&dir.join("out/points.parquet"));
    let shard = dir.join("out/shards/shard-0001-of-0002.parquet");
    let length = std::fs::metadata(&shard).unwrap().len();
    std::fs::OpenOptions::new().write(true).open(&shard).unwrap().set_len(length - 100).unwrap();

    let status = run(&dir, &["status", "out"]);
    let text = stdout(&status);
    assert_eq!(code(&status), Some(2), "a damaged shard is a failure:\n{text}");
    assert!(text.contains("shard 1/2: failed") && text.contains("is damaged"), "{text}");
    assert!(!text.contains("not written for this spec"), "{text}");
    assert!(text.contains("ipva run out/spec.toml --out out --shard 1/2"), "{text}");

    let merge = run(&dir, &["merge", "out"]);
    let err = stderr(&merge);
    assert!(!merge.status.success() && err.contains("damaged") && err.contains("--shard 1/2"), "{err}");
    assert!(!dir.join("out/points.parquet").exists(), "the outdated points.parquet stays in place");
    assert!(dir.join("out/points.parquet.stale").exists() && err.contains("points.parquet.stale"), "{err}");

    let rerun = run_ok(&dir, &["run", "out/spec.toml", "--out", "out", "--shard", "1/2"]);
    let log = stderr(&rerun);
    assert!(log.contains("is damaged") && log.contains("recomputing the shard"), "{log}");
    assert!(dir.join("out/shards/shard-0001-of-0002.parquet.damaged").exists());
    run_ok(&dir, &["merge", "out"]);
    assert_same_values(&good, &read(&dir.join("out/points.parquet")));
}

/// A second run of the same shard refuses at once, naming the first; `status` tells
/// a running shard from one whose run was killed; a stale lock is removed.
#[test]
fn two_runs_of_one_shard_cannot_collide_and_status_knows_running_from_dead() {
    let dir = temp_dir("rel_lock");
    write(&dir, "s.toml", &slow_spec("lock", ""));
    let mut first = spawn(&dir, &["run", "s.toml", "--out", "out", "--threads", "1"], "first.log");
    let lock = dir.join("out/shards/shard-0000-of-0001.lock");
    wait_for("the lock", &mut first, || std::fs::read_to_string(&lock).is_ok_and(|t| t.contains("started=")));
    // A second run into the same directory now waits for this one (tests/prune.rs,
    // two_runs_into_one_directory_both_finish_every_stage); here only status is asked.
    let status = run(&dir, &["status", "out"]);
    assert_eq!(code(&status), Some(1), "running is incomplete");
    assert!(stdout(&status).contains(&format!("running (PID {}", first.id())), "{}", stdout(&status));

    // Killed: the lock stays, but its process is gone.
    let ckpt = dir.join("out/shards/shard-0000-of-0001.ckpt");
    wait_for("a checkpoint", &mut first, || !files(&ckpt, "point-").is_empty());
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(lock.exists());
    let status = run(&dir, &["status", "out"]);
    let text = stdout(&status);
    assert_eq!(code(&status), Some(1), "{text}");
    assert!(text.contains("interrupted") && text.contains("is gone") && !text.contains("running ("), "{text}");
    let rerun = run_ok(&dir, &["run", "s.toml", "--out", "out", "--threads", "2"]);
    assert!(stderr(&rerun).contains("removing the stale lock"), "{}", stderr(&rerun));
    assert!(!lock.exists() && !ckpt.exists());
    assert_eq!(code(&run(&dir, &["status", "out"])), Some(0));
}

/// A file size limit is an error naming the file and the limit, not a silent death by
/// SIGXFSZ; no temporary file stays, status says failed, and stale temporaries are removed.
#[test]
fn a_file_size_limit_is_an_error_and_leaves_no_temporary_files() {
    let dir = temp_dir("rel_xfsz");
    write(&dir, "s.toml", &small_spec("xfsz", ""));
    let bin = env!("CARGO_BIN_EXE_ipva");
    let out = std::process::Command::new("bash")
        .args(["-c", "ulimit -f 60; exec \"$0\" run s.toml --out out", bin])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(code(&out), Some(1), "exit code (153 is death by SIGXFSZ):\n{err}");
    assert!(err.contains("file size limit") && err.contains("ulimit -f"), "{err}");
    assert!(temps(&dir.join("out")).is_empty(), "{:?}", temps(&dir.join("out")));
    let status = run(&dir, &["status", "out"]);
    assert_eq!(code(&status), Some(2), "{}", stdout(&status));
    assert!(stdout(&status).contains("failed"), "{}", stdout(&status));

    // Temporary files of a run that is gone are removed by the next run of the shard.
    let shards = dir.join("out/shards");
    std::fs::create_dir_all(shards.join("shard-0000-of-0001.ckpt")).unwrap();
    write(&shards, ".tmp-shard-0000-of-0001.parquet-4194300-0", "partial");
    write(&shards.join("shard-0000-of-0001.ckpt"), ".tmp-point-000001-0000000000000000.parquet-4194300-3", "x");
    let rerun = run_ok(&dir, &["run", "s.toml", "--out", "out"]);
    assert!(stderr(&rerun).contains("removed 2 temporary file(s)"), "{}", stderr(&rerun));
    assert!(temps(&dir.join("out")).is_empty());
    assert_eq!(code(&run(&dir, &["status", "out"])), Some(0));
}

/// SIGTERM stops a run within a very long realization, with the `.stopped` marker.
#[test]
fn sigterm_stops_within_a_long_realization() {
    let dir = temp_dir("rel_sigterm");
    let spec = small_spec("long", "")
        .replace("realizations = 48", "realizations = 2")
        .replace("t_end = 150.0", "t_end = 4000000.0");
    write(&dir, "s.toml", &spec);
    let mut child = spawn(&dir, &["run", "s.toml", "--out", "out", "--threads", "1"], "long.log");
    let lock = dir.join("out/shards/shard-0000-of-0001.lock");
    wait_for("the run to start", &mut child, || lock.exists());
    std::thread::sleep(Duration::from_millis(1500));
    let kill = std::process::Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let status = wait_at_most(&mut child, Duration::from_secs(15), "after SIGTERM");
    let log = std::fs::read_to_string(dir.join("long.log")).unwrap();
    assert_eq!(status.code(), Some(143), "{log}");
    assert!(log.contains("stopped by SIGTERM"), "{log}");
    assert!(dir.join("out/shards/shard-0000-of-0001.stopped").exists());
    assert!(!lock.exists(), "the lock is released on a stop");

    // Two SIGTERMs at once: the second exits at once, and still leaves the marker.
    std::fs::remove_file(dir.join("out/shards/shard-0000-of-0001.stopped")).unwrap();
    let mut child = spawn(&dir, &["run", "s.toml", "--out", "out", "--threads", "1"], "twice.log");
    wait_for("the rerun to start", &mut child, || lock.exists());
    std::thread::sleep(Duration::from_millis(500));
    let pid = child.id().to_string();
    let kill = std::process::Command::new("sh").args(["-c", &format!("kill -TERM {pid}; kill -TERM {pid}")]).status();
    assert!(kill.unwrap().success());
    let status = wait_at_most(&mut child, Duration::from_secs(15), "after two SIGTERMs");
    let log = std::fs::read_to_string(dir.join("twice.log")).unwrap();
    assert_eq!(status.code(), Some(143), "{log}");
    let marker = std::fs::read_to_string(dir.join("out/shards/shard-0000-of-0001.stopped"));
    assert!(marker.is_ok_and(|m| m.contains("stopped by")), "{log}");
}

/// An unreadable spec copy is reported as unreadable, not as missing.
#[test]
fn an_unreadable_spec_copy_is_not_called_missing() {
    let dir = temp_dir("rel_spec_copy");
    std::fs::create_dir_all(dir.join("out/spec.toml")).unwrap();
    let out = run(&dir, &["status", "out"]);
    let err = stderr(&out);
    assert!(!out.status.success() && err.contains("cannot read the spec copy out/spec.toml"), "{err}");
    assert!(!err.contains("missing"), "{err}");
    std::fs::remove_dir(dir.join("out/spec.toml")).unwrap();
    std::fs::write(dir.join("out/spec.toml"), b"name = \"\xff\xfe\"\n").unwrap();
    let err = stderr(&run(&dir, &["merge", "out"]));
    assert!(err.contains("cannot read the spec copy") && err.contains("UTF-8"), "{err}");
}

/// A point where realizations blow up fails by default (`max_non_finite = 0`), naming
/// the count; allowed by the spec, the count reaches the run log, `status` and `summary.md`.
#[test]
fn non_finite_realizations_fail_a_point_or_are_reported_everywhere() {
    let dir = temp_dir("rel_non_finite");
    // At dt = 0.2 (within the stability limit), 3 of 64 realizations of this point blow up.
    let blowing = r#"name = "nf"
model = "quarter-car"
seed = 1

[fixed]
eta = 0.97
table = "table-3.3"
d = 0.5

[[axis]]
key = "xi_e"
values = [0.08]

[ensemble]
realizations = 64
t_end = 400.0
burn_in = 100.0
dt = 0.2
"#
    .to_string();
    write(&dir, "s.toml", &blowing);
    let out = run(&dir, &["run", "s.toml", "--out", "strict"]);
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("realizations went non-finite") && err.contains("max_non_finite = 0"), "{err}");
    assert!(!dir.join("strict/points.parquet").exists());
    assert_eq!(code(&run(&dir, &["status", "strict"])), Some(2));

    let lenient = blowing.replace("[ensemble]", "[ensemble]\nmax_non_finite = 1.0");
    write(&dir, "l.toml", &lenient);
    let out = run_ok(&dir, &["run", "l.toml", "--out", "lenient"]);
    let log = stderr(&out);
    assert!(log.contains("realizations non-finite (excluded)"), "{log}");
    let status = stdout(&run_ok(&dir, &["status", "lenient"]));
    assert!(status.contains("realizations non-finite, excluded"), "{status}");
    run_ok(&dir, &["report", "lenient"]);
    let summary = std::fs::read_to_string(dir.join("lenient/summary.md")).unwrap();
    assert!(summary.contains("| non-finite realizations |"), "{summary}");
}
