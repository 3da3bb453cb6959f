//! `ipva slurm submit` and SIGTERM handling through the real binary.
//!
//! Always run: the scripts of `--dry-run` (SBATCH lines, array range, dependency), the refusals
//! that come before anything is submitted, and a shard stopped by SIGTERM that resumes
//! bit-identically. Against a real SLURM (`slurm/ci-start.sh` starts one): the smoke sweep
//! submitted as an array job and merged equals `ipva run` of it to the bit, and a task cancelled
//! mid-run with `scancel` and resubmitted with the printed command gives the same result. Without
//! a controller those print `SKIPPED: ...` and pass, unless `IPVA_REQUIRE_SLURM=1`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::slurm::*;
use common::*;

/// A 3-shard quarter-car spec with a `[slurm]` section.
fn slurm_spec(name: &str, slurm: &str) -> String {
    format!("{}\n[slurm]\n{slurm}\n", small_spec(name, "shards = 3"))
}

#[test]
fn dry_run_shows_sbatch_lines_array_range_and_dependency() {
    let dir = temp_dir("slurm_dry_run");
    let spec = slurm_spec(
        "dry",
        "partition = \"short\"\ntime = \"0:30:00\"\ncpus_per_task = 2\nmax_concurrent = 2\nextra = [\"#SBATCH --qos=low\"]\nmodules = [\"gcc/12\"]",
    );
    write(&dir, "s.toml", &spec);
    // Flags override the spec's [slurm] defaults; --dry-run needs no sbatch.
    let out = run_ok(
        &dir,
        &[
            "slurm",
            "submit",
            "s.toml",
            "--dry-run",
            "--out",
            "res",
            "--mem",
            "2G",
            "--time",
            "1:00:00",
            "--account",
            "lab",
        ],
    );
    let text = stdout(&out);
    let res = dir.join("res");
    let logs = res.join("slurm/logs");
    for line in [
        "#SBATCH --job-name=dry".to_string(),
        "#SBATCH --array=0-2%2".to_string(),
        format!("#SBATCH --output={}/task_%A_%a.out", logs.display()),
        "#SBATCH --signal=B:TERM@60".to_string(),
        "#SBATCH --open-mode=append".to_string(),
        "#SBATCH --cpus-per-task=2".to_string(),
        "#SBATCH --partition=short".to_string(),
        "#SBATCH --account=lab".to_string(),
        "#SBATCH --time=1:00:00".to_string(),
        "#SBATCH --mem=2G".to_string(),
        "#SBATCH --qos=low".to_string(),
        "module load gcc/12".to_string(),
        "#SBATCH --job-name=m.dry".to_string(),
        format!("#SBATCH --output={}/merge_%j.out", logs.display()),
        "TASK=$(( ${1:-0} + SLURM_ARRAY_TASK_ID ))".to_string(),
        format!(
            "exec {} run {}/spec.toml --out {} --shard \"$FIRST-$LAST/3\" --threads \"${{SLURM_CPUS_PER_TASK:-2}}\"",
            env!("CARGO_BIN_EXE_ipva"),
            res.display(),
            res.display()
        ),
        format!("exec {} merge {}", env!("CARGO_BIN_EXE_ipva"), res.display()),
        format!("sbatch --parsable {}/slurm/array.sbatch", res.display()),
        format!(
            "sbatch --parsable --dependency=afterok:<array job id> --kill-on-invalid-dep=yes {}/slurm/merge.sbatch",
            res.display()
        ),
    ] {
        assert!(text.lines().any(|l| l == line), "missing line {line:?} in:\n{text}");
    }
    // The merge job asks for one CPU, not the tasks' two.
    let merge = std::fs::read_to_string(res.join("slurm/merge.sbatch")).unwrap();
    assert!(merge.contains("#SBATCH --cpus-per-task=1") && !merge.contains("--array"), "{merge}");
    let array = std::fs::read_to_string(res.join("slurm/array.sbatch")).unwrap();
    assert!(array.starts_with("#!/bin/bash\n") && text.contains(&array), "the printed script is the written one");
    assert!(res.join("spec.toml").exists() && logs.is_dir());
    assert!(!res.join("slurm/jobs.tsv").exists(), "--dry-run submits nothing");
    assert!(!res.join("slurm/options.json").exists(), "--dry-run keeps no options for --resume");
}

#[test]
fn dry_run_splits_tasks_beyond_max_array_size_and_runs_ranges() {
    let dir = temp_dir("slurm_dry_split");
    write(&dir, "s.toml", &small_spec("split", "shards = 9"));
    // No controller here: SLURM's default MaxArraySize (1001) holds 5 tasks of 2 shards in one array.
    let empty = dir.join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();
    let args = ["slurm", "submit", "s.toml", "--dry-run", "--out", "res", "--shards-per-task", "2"];
    let out = run_with_path(&dir, &empty.display().to_string(), &args);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("SLURM's default 1001 assumed"), "{text}");
    assert!(text.contains("#SBATCH --array=0-4\n"), "{text}");
    assert!(text.contains("FIRST=$(( TASK * 2 ))") && text.contains("if (( LAST > 8 )); then LAST=8; fi"), "{text}");
    // A task's command runs its range of shards in turn; a range is checked like one shard.
    let err = stderr(&run(&dir, &["run", "s.toml", "--out", "res", "--shard", "3-9/9"]));
    assert!(err.contains("--shard 3-9/9") && err.contains("A-B/N"), "{err}");
    let run_range = run_ok(&dir, &["run", "s.toml", "--out", "res", "--shard", "7-8/9"]);
    assert!(stderr(&run_range).contains("shard 7-8/9: done"), "{}", stderr(&run_range));
    assert!(dir.join("res/shards/shard-0007-of-0009.parquet").exists());
    assert!(dir.join("res/shards/shard-0008-of-0009.parquet").exists());
    let bad = stderr(&run(&dir, &["slurm", "submit", "s.toml", "--dry-run", "--job-name", "much-too-long"]));
    assert!(bad.contains("--job-name") && bad.contains("at most 8 characters"), "{bad}");
}

/// A directory with fake `sbatch` and `squeue` that record their calls in `calls.log`.
fn fake_slurm(dir: &Path) -> PathBuf {
    let bin = dir.join("fake-bin");
    std::fs::create_dir_all(&bin).unwrap();
    for tool in ["sbatch", "squeue"] {
        let path = bin.join(tool);
        std::fs::write(&path, format!("#!/bin/sh\necho \"{tool} $*\" >> '{}/calls.log'\necho 42\n", dir.display()))
            .unwrap();
        Command::new("chmod").arg("+x").arg(&path).status().unwrap();
    }
    bin
}

fn run_with_path(dir: &Path, path: &str, args: &[&str]) -> Output {
    ipva().args(args).current_dir(dir).env("PATH", path).output().unwrap()
}

#[test]
fn refusals_come_before_anything_is_submitted() {
    let dir = temp_dir("slurm_refusals");
    write(&dir, "s.toml", &small_spec("refuse", "shards = 3"));
    let empty = dir.join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();

    // No sbatch on PATH.
    let out = run_with_path(&dir, &empty.display().to_string(), &["slurm", "submit", "s.toml", "--out", "a"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("`sbatch` was not found on PATH") && err.contains("--dry-run"), "{err}");
    assert!(!dir.join("a").exists(), "nothing written without sbatch");

    let fake = fake_slurm(&dir);
    let path = format!("{}:{}", fake.display(), std::env::var("PATH").unwrap_or_default());
    // A spec error, located, naming the key and what is allowed.
    write(&dir, "bad.toml", &slurm_spec("refuse", "time = \"2h\""));
    let out = run_with_path(&dir, &path, &["slurm", "submit", "bad.toml", "--out", "b"]);
    let err = stderr(&out);
    assert!(!out.status.success() && err.contains("bad.toml:") && err.contains("`time`"), "{err}");
    assert!(err.contains("HH:MM:SS"), "{err}");
    write(&dir, "unknown.toml", &slurm_spec("refuse", "queue = \"x\""));
    let err = stderr(&run_with_path(&dir, &path, &["slurm", "submit", "unknown.toml"]));
    assert!(err.contains("unknown.toml:") && err.contains("`queue`") && err.contains("partition"), "{err}");
    // A bad flag.
    let err = stderr(&run_with_path(&dir, &path, &["slurm", "submit", "s.toml", "--max-concurrent", "0"]));
    assert!(err.contains("--max-concurrent") && err.contains(">= 1"), "{err}");
    let err = stderr(&run_with_path(&dir, &path, &["slurm", "submit", "s.toml", "--extra", "#SBATCH --array=1"]));
    assert!(err.contains("--extra") && err.contains("set by ipva"), "{err}");
    // An output directory that cannot be created (a file is in the way).
    write(&dir, "afile", "");
    let out = run_with_path(&dir, &path, &["slurm", "submit", "s.toml", "--out", "afile/out"]);
    let err = stderr(&out);
    assert!(!out.status.success() && err.contains("afile/out"), "{err}");
    assert!(
        !dir.join("calls.log").exists(),
        "sbatch was never called: {:?}",
        std::fs::read_to_string(dir.join("calls.log"))
    );

    // With everything right, the fake sbatch gets the array, then the merge with its dependency.
    let out = run_with_path(&dir, &path, &["slurm", "submit", "s.toml", "--out", "ok"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let calls = std::fs::read_to_string(dir.join("calls.log")).unwrap();
    let sbatch: Vec<&str> = calls.lines().filter(|l| l.starts_with("sbatch")).collect();
    assert_eq!(sbatch.len(), 2, "{calls}");
    assert!(sbatch[0].starts_with("sbatch --parsable ") && sbatch[0].ends_with("ok/slurm/array.sbatch"), "{calls}");
    assert!(sbatch[1].contains("--dependency=afterok:42 --kill-on-invalid-dep=yes"), "{calls}");
    let text = stdout(&out);
    assert!(
        text.contains("array job: 42") && text.contains("merge job: 42") && text.contains("squeue -j 42,42"),
        "{text}"
    );
    assert!(text.contains("ipva slurm submit --resume"), "{text}");
    assert!(dir.join("ok/slurm/options.json").exists(), "an accepted submission keeps its options");

    // A submission that SLURM refuses (here `--mem` beyond the nodes) keeps no options that
    // `--resume` would reuse.
    let failing = dir.join("failing-bin");
    std::fs::create_dir_all(&failing).unwrap();
    let refuse = "echo 'sbatch: error: Memory specification can not be satisfied' >&2; exit 1";
    for (tool, body) in [("sbatch", refuse), ("squeue", "exit 0")] {
        let path = failing.join(tool);
        std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
        Command::new("chmod").arg("+x").arg(&path).status().unwrap();
    }
    let args = ["slurm", "submit", "s.toml", "--out", "refused", "--mem", "64T"];
    let out = run_with_path(&dir, &failing.display().to_string(), &args);
    let err = stderr(&out);
    assert!(!out.status.success() && err.contains("Memory specification"), "{err}");
    assert!(dir.join("refused/slurm/array.sbatch").exists() && !dir.join("refused/slurm/options.json").exists());
}

#[test]
fn sigterm_stops_a_shard_between_points_and_resumes_bit_identically() {
    let dir = temp_dir("slurm_sigterm");
    let spec = small_spec("term", "")
        .replace("realizations = 48", "realizations = 96")
        .replace("t_end = 150.0", "t_end = 800.0");
    write(&dir, "s.toml", &spec);
    let mut child = ipva()
        .args(["run", "s.toml", "--out", "stopped", "--shard", "0/1", "--threads", "2"])
        .current_dir(&dir)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let ckpt = dir.join("stopped/shards/shard-0000-of-0001.ckpt");
    let started = Instant::now();
    while !checkpoints(&ckpt).iter().any(|n| n.starts_with("point-")) {
        assert!(started.elapsed() < Duration::from_secs(60), "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "run ended before it could be stopped");
        std::thread::sleep(Duration::from_millis(5));
    }
    let kill = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let signalled = Instant::now();
    let out = child.wait_with_output().unwrap();
    eprintln!("stopped {:.2} s after SIGTERM", signalled.elapsed().as_secs_f64());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(143), "exit 128 + SIGTERM: {err}");
    assert!(err.contains("stopped by SIGTERM") && err.contains("the point in progress was abandoned"), "{err}");
    let names = checkpoints(&ckpt);
    assert!(names.iter().all(|n| n.starts_with("point-")), "no temporary or partial file left: {names:?}");
    assert!(!names.is_empty() && names.len() < 9, "stopped mid-run: {names:?}");
    assert!(!dir.join("stopped/shards/shard-0000-of-0001.parquet").exists());
    assert!(dir.join("stopped/shards/shard-0000-of-0001.stopped").exists());

    let status = run(&dir, &["status", "stopped"]);
    assert_eq!(status.status.code(), Some(2), "a stopped shard is a failed one");
    let status = stdout(&status);
    assert!(status.contains("shard 0/1: failed: stopped by SIGTERM") && status.contains("--shard 0/1"), "{status}");

    let rerun = run_ok(&dir, &["run", "s.toml", "--out", "stopped", "--threads", "2"]);
    assert!(stderr(&rerun).contains(&format!("resuming: {} of 9 points already checkpointed", names.len())));
    assert!(!dir.join("stopped/shards/shard-0000-of-0001.stopped").exists(), "a rerun clears the marker");
    run_ok(&dir, &["run", "s.toml", "--out", "whole", "--threads", "1"]);
    assert_same_values(&read(&dir.join("whole/points.parquet")), &read(&dir.join("stopped/points.parquet")));
}

// ---- against a real SLURM ------------------------------------------------------------------

/// The real-SLURM tests share the node: one at a time.
static SLURM: Mutex<()> = Mutex::new(());

/// The job id on the line starting with `label` ("array job: 12 (...)").
fn job_id(text: &str, label: &str) -> String {
    text.lines()
        .find_map(|l| l.strip_prefix(label))
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap_or_else(|| panic!("no `{label}` line in:\n{text}"))
        .to_string()
}

/// Wait until `job` (all its tasks) has left the queue.
fn wait_gone(job: &str, limit: Duration) {
    let started = Instant::now();
    loop {
        let out = Command::new("squeue").args(["-h", "-r", "-o", "%i %T", "-j", job]).output().unwrap();
        if stdout(&out).trim().is_empty() {
            return;
        }
        assert!(started.elapsed() < limit, "job {job} still queued after {limit:?}: {}", stdout(&out));
        std::thread::sleep(Duration::from_millis(250));
    }
}

fn submit(cwd: &Path, args: &[&str]) -> (String, String) {
    let out = run_ok(cwd, args);
    let text = stdout(&out);
    eprintln!("{text}");
    (job_id(&text, "array job: "), job_id(&text, "merge job: "))
}

#[test]
fn slurm_array_of_the_smoke_sweep_merges_bit_identical_to_ipva_run() {
    if !slurm_or_skip("slurm_array_of_the_smoke_sweep_merges_bit_identical_to_ipva_run") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir("slurm_smoke");
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/smoke.toml");
    let started = Instant::now();
    let (array, merge) = submit(&dir, &["slurm", "submit", spec, "--out", "cluster", "--time", "10:00"]);
    wait_gone(&array, Duration::from_secs(600));
    wait_gone(&merge, Duration::from_secs(120));
    let cluster = dir.join("cluster");
    assert!(cluster.join("points.parquet").exists(), "the merge job left no points.parquet:\n{}", logs(&cluster));
    eprintln!("SLURM: smoke sweep submitted, run and merged in {:.1} s", started.elapsed().as_secs_f64());
    let log = logs(&cluster);
    assert!(log.contains(&format!("task {array}_0")) && log.contains(&format!("task {array}_1")), "{log}");
    assert!(log.contains("16 rows ->"), "{log}");

    run_ok(&dir, &["run", spec, "--out", "local"]);
    assert_same_values(&read(&dir.join("local/points.parquet")), &read(&cluster.join("points.parquet")));
    assert_same_values(
        &read(&dir.join("local/bifurcation_map.parquet")),
        &read(&cluster.join("bifurcation_map.parquet")),
    );
    let status = stdout(&run_ok(&dir, &["status", "cluster"]));
    assert!(status.contains("2 of 2 shards done") && status.contains("merged:"), "{status}");
}

#[test]
fn slurm_task_cancelled_mid_run_resubmits_to_the_same_result() {
    if !slurm_or_skip("slurm_task_cancelled_mid_run_resubmits_to_the_same_result") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir("slurm_cancel");
    // Two shards of 8 points, each point a few tenths of a second: long enough to cancel mid-run.
    let spec = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/smoke.toml"))
        .unwrap()
        .replace("name = \"smoke\"", "name = \"smoke-cancel\"")
        .replace("realizations = 400", "realizations = 64")
        .replace("t_end = 400.0", "t_end = 1200.0");
    write(&dir, "cancel.toml", &spec);
    let started = Instant::now();
    let (array, merge) = submit(&dir, &["slurm", "submit", "cancel.toml", "--out", "cluster", "--max-concurrent", "1"]);
    let cluster = dir.join("cluster");
    let ckpt = cluster.join("shards/shard-0000-of-0002.ckpt");
    wait_for(&cluster, "task 0 wrote no checkpoint", Duration::from_secs(300), || {
        checkpoints(&ckpt).iter().any(|n| n.starts_with("point-"))
    });
    let task = format!("{array}_0");
    // While it runs, status names the SLURM tasks (the second waits: --max-concurrent 1).
    let status = run(&dir, &["status", "cluster"]);
    assert_eq!(status.status.code(), Some(1), "running shards: incomplete");
    let status = stdout(&status);
    assert!(status.contains(&format!("shard 0/2: running (SLURM task {task},")), "{status}");
    assert!(status.contains(&format!("shard 1/2: pending (SLURM task {array}_1,")), "{status}");
    assert!(Command::new("scancel").arg(&task).status().unwrap().success());
    wait_gone(&array, Duration::from_secs(600));
    wait_gone(&merge, Duration::from_secs(60));
    let log = logs(&cluster);
    assert!(log.contains("stopped by SIGTERM"), "the task saw SIGTERM and stopped between points:\n{log}");
    assert!(!cluster.join("points.parquet").exists(), "the merge job must not run after a cancelled task");
    let kept = checkpoints(&ckpt).len();
    assert!((1..8).contains(&kept), "cancelled mid-run: {kept} checkpoints");

    let status = run(&dir, &["status", "cluster"]);
    assert_eq!(status.status.code(), Some(2), "a stopped shard is a failed one");
    let status = stdout(&status);
    eprintln!("{status}");
    assert!(status.contains("shard 0/2: failed: stopped by SIGTERM") && status.contains("shard 1/2: done"), "{status}");
    let resume = status
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("ipva slurm submit --resume "))
        .unwrap_or_else(|| panic!("no resubmission command in:\n{status}"));
    assert!(status.contains("--array=0 "), "{status}");
    let args: Vec<&str> = resume.split_whitespace().skip(1).collect();
    let (array2, merge2) = submit(&dir, &args);
    assert_ne!(array2, array);
    wait_gone(&array2, Duration::from_secs(600));
    wait_gone(&merge2, Duration::from_secs(120));
    assert!(cluster.join("points.parquet").exists(), "no merge after resubmission:\n{}", logs(&cluster));
    let log = logs(&cluster);
    assert!(log.contains(&format!("resuming: {kept} of 8 points already checkpointed")), "{log}");
    eprintln!("SLURM: cancel + resubmit + merge in {:.1} s", started.elapsed().as_secs_f64());

    run_ok(&dir, &["run", "cancel.toml", "--out", "local"]);
    assert_same_values(&read(&dir.join("local/points.parquet")), &read(&cluster.join("points.parquet")));
}

/// Every `array job: ID` line of a submission's output.
fn array_jobs(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| l.strip_prefix("array job: "))
        .filter_map(|rest| rest.split_whitespace().next())
        .map(String::from)
        .collect()
}

#[test]
fn slurm_sweep_beyond_max_array_size_runs_as_several_arrays_identical_to_a_local_run() {
    if !slurm_or_skip("slurm_sweep_beyond_max_array_size_runs_as_several_arrays_identical_to_a_local_run") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let config = stdout(&Command::new("scontrol").args(["show", "config"]).output().unwrap());
    let max_array: usize = config
        .lines()
        .find_map(|l| l.split_once('=').filter(|(k, _)| k.trim() == "MaxArraySize").map(|(_, v)| v.trim().to_string()))
        .and_then(|v| v.parse().ok())
        .expect("MaxArraySize in scontrol show config");
    assert!(max_array < 9, "slurm/ci-start.sh sets MaxArraySize low for this test; it is {max_array}");
    let dir = temp_dir("slurm_split");
    let spec = small_spec("split", "shards = 9").replace("realizations = 48", "realizations = 8");
    write(&dir, "s.toml", &spec);
    let started = Instant::now();
    // 9 one-shard tasks need 9 array indices: more than MaxArraySize. Also --mem (the CI
    // cluster declares its memory) and a job name squeue shows whole.
    let out = run_ok(&dir, &["slurm", "submit", "s.toml", "--out", "cluster", "--mem", "1G", "--time", "10:00"]);
    let text = stdout(&out);
    eprintln!("{text}");
    let arrays = array_jobs(&text);
    assert_eq!(arrays.len(), 9usize.div_ceil(max_array), "{text}");
    assert!(text.contains("accounting is off") || text.contains("sacct -j"), "{text}");
    let merge = job_id(&text, "merge job: ");
    let queued = stdout(&Command::new("squeue").args(["-h", "-o", "%j|%i", "-j", &merge]).output().unwrap());
    let status = stdout(&run(&dir, &["status", "cluster"]));
    assert!(status.contains(&format!("merge job {merge}: ")), "status shows the merge job:\n{status}");
    for job in &arrays {
        wait_gone(job, Duration::from_secs(600));
    }
    wait_gone(&merge, Duration::from_secs(120));
    let cluster = dir.join("cluster");
    assert!(cluster.join("points.parquet").exists(), "no merge:\n{}", logs(&cluster));
    let script = std::fs::read_to_string(cluster.join("slurm/array.sbatch")).unwrap();
    for line in ["#SBATCH --mem=1G", "#SBATCH --signal=B:TERM@60", "#SBATCH --open-mode=append"] {
        assert!(script.lines().any(|l| l == line), "{line} missing:\n{script}");
    }
    if !queued.trim().is_empty() {
        assert!(queued.trim().starts_with("m.split|"), "{queued}");
    }
    let status = stdout(&run_ok(&dir, &["status", "cluster"]));
    assert!(status.contains("9 of 9 shards done") && status.contains(&format!("merge job {merge}: ")), "{status}");
    let summary = std::fs::read_to_string(cluster.join("summary.md")).unwrap_or_default();
    run_ok(&dir, &["report", "cluster"]);
    let summary = std::fs::read_to_string(cluster.join("summary.md")).unwrap_or(summary);
    assert!(summary.contains("`ipva slurm submit s.toml --out cluster --mem 1G"), "{summary}");

    // Two shards per task: 5 tasks, again more than one array; then a resubmission of one shard.
    let out = run_ok(&dir, &["slurm", "submit", "s.toml", "--out", "pairs", "--shards-per-task", "2"]);
    let text = stdout(&out);
    let arrays = array_jobs(&text);
    assert_eq!(arrays.len(), 5usize.div_ceil(max_array), "{text}");
    for job in &arrays {
        wait_gone(job, Duration::from_secs(600));
    }
    wait_gone(&job_id(&text, "merge job: "), Duration::from_secs(120));
    let pairs = dir.join("pairs");
    assert!(pairs.join("points.parquet").exists(), "no merge:\n{}", logs(&pairs));
    let log = logs(&pairs);
    assert!(log.contains("(shards 8-8 of 9)") && log.contains("(shards 0-1 of 9)"), "{log}");
    std::fs::remove_file(pairs.join("shards/shard-0008-of-0009.parquet")).unwrap();
    std::fs::remove_file(pairs.join("points.parquet")).unwrap();
    let status = stdout(&run(&dir, &["status", "pairs"]));
    assert!(status.contains("shard 8/9: failed: SLURM task") || status.contains("shard 8/9: missing"), "{status}");
    let out = run_ok(&dir, &["slurm", "submit", "--resume", "pairs"]);
    let text = stdout(&out);
    let arrays = array_jobs(&text);
    assert_eq!(arrays.len(), 1, "{text}");
    if max_array <= 4 {
        assert!(text.contains("(shards 8, task ids + "), "the last task is in the second block:\n{text}");
    }
    wait_gone(&arrays[0], Duration::from_secs(600));
    wait_gone(&job_id(&text, "merge job: "), Duration::from_secs(120));
    eprintln!("SLURM: 9 shards as several arrays, twice, in {:.1} s", started.elapsed().as_secs_f64());

    run_ok(&dir, &["run", "s.toml", "--out", "local"]);
    for file in ["points.parquet", "bifurcation_map.parquet", "surfaces.parquet"] {
        let local = read(&dir.join("local").join(file));
        assert_same_values(&local, &read(&cluster.join(file)));
        assert_same_values(&local, &read(&pairs.join(file)));
    }
}

/// A screened map (`[prune] method = "screen"`) on SLURM: the screen stage's array, then a job
/// that submits the monte-carlo stage's array and its merge job, all from one `ipva slurm
/// submit`; the merged map equals `ipva run` of the same spec to the bit, and `ipva status`
/// follows both stages.
#[test]
fn slurm_screened_sweep_runs_its_stages_as_dependent_jobs_identical_to_a_local_run() {
    if !slurm_or_skip("slurm_screened_sweep_runs_its_stages_as_dependent_jobs_identical_to_a_local_run") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir("slurm_screen");
    let spec = screened_spec("scr", 96, 300.0);
    write(&dir, "s.toml", &spec);
    let out = run_ok(&dir, &["slurm", "submit", "s.toml", "--out", "cluster", "--time", "10:00"]);
    let text = stdout(&out);
    assert!(text.contains("stage screen:") && text.contains("stage job: "), "{text}");
    let cluster = dir.join("cluster");
    wait_for(&cluster, "no merged points", Duration::from_secs(600), || cluster.join("points.parquet").exists());
    // The merge job writes points.parquet before the maps: let it end.
    let jobs = std::fs::read_to_string(cluster.join("slurm/jobs.tsv")).unwrap();
    let last = jobs.lines().last().and_then(|l| l.split('\t').nth(1)).unwrap().to_string();
    wait_gone(&last, Duration::from_secs(120));
    let stages: Vec<&str> = jobs.lines().skip(1).filter_map(|l| l.split('\t').nth(6)).collect();
    assert!(stages.contains(&"screen") && stages.contains(&"monte-carlo"), "{jobs}");
    let log = logs(&cluster);
    assert!(log.contains("stage monte-carlo:") && log.contains("rows ->"), "{log}");

    run_ok(&dir, &["run", "s.toml", "--out", "local"]);
    assert_same_values(&read(&dir.join("local/points.parquet")), &read(&cluster.join("points.parquet")));
    let status = stdout(&run_ok(&dir, &["status", "cluster"]));
    assert!(status.contains("stage screen:") && status.contains("stage monte-carlo:"), "{status}");
    assert!(status.contains("merge job") && status.contains("merged:"), "{status}");
}

/// A strategy of three stages (the staged driver's test strategy) on SLURM: each stage an array
/// whose follower job submits the next stage's array (the last one's follower merges), all
/// from one `ipva slurm submit`; the merged table equals `ipva run` of the same spec to the bit.
#[test]
fn slurm_three_stage_sweep_runs_stage_after_stage_identical_to_a_local_run() {
    if !slurm_or_skip("slurm_three_stage_sweep_runs_stage_after_stage_identical_to_a_local_run") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir("slurm_three");
    write(&dir, "t.toml", &three_stage_spec("three", true, 48));
    let out = run_ok(&dir, &["slurm", "submit", "t.toml", "--out", "cluster", "--time", "10:00"]);
    let text = stdout(&out);
    assert!(text.contains("stage one:") && text.contains("stage job: "), "{text}");
    let cluster = dir.join("cluster");
    wait_for(&cluster, "no merged points", Duration::from_secs(600), || cluster.join("points.parquet").exists());
    let jobs = std::fs::read_to_string(cluster.join("slurm/jobs.tsv")).unwrap();
    let last = jobs.lines().last().and_then(|l| l.split('\t').nth(1)).unwrap().to_string();
    wait_gone(&last, Duration::from_secs(120));
    let jobs = std::fs::read_to_string(cluster.join("slurm/jobs.tsv")).unwrap();
    for stage in ["one", "two", "three"] {
        assert!(staged_job(&cluster, "array", stage).is_some(), "stage {stage} had its array:\n{jobs}");
        assert!(staged_job(&cluster, "merge", stage).is_some(), "stage {stage} had its follower:\n{jobs}");
    }
    let log = logs(&cluster);
    assert!(log.contains("stage three:") && log.contains("rows ->"), "{log}");

    run_ok(&dir, &["run", "t.toml", "--out", "local"]);
    assert_same_values(&read(&dir.join("local/points.parquet")), &read(&cluster.join("points.parquet")));
    let status = stdout(&run_ok(&dir, &["status", "cluster"]));
    assert!(["stage one:", "stage two:", "stage three:", "merged:"].iter().all(|s| status.contains(s)), "{status}");
}

/// A screened SDOF map (12 cells, 2 shards, audit 0.5) with a fixed ensemble.
fn screened_spec(name: &str, realizations: u64, t_end: f64) -> String {
    let screen = "[prune]\nmethod = \"screen\"\naudit = 0.5";
    sdof_plane_spec(name, 2, 6, "values = [0.02, 0.06]", (realizations, t_end, 100.0), screen)
}

/// The job id of the last `kind` job of `stage` in `DIR/slurm/jobs.tsv`, once there is one.
fn staged_job(cluster: &Path, kind: &str, stage: &str) -> Option<String> {
    let jobs = std::fs::read_to_string(cluster.join("slurm/jobs.tsv")).ok()?;
    jobs.lines()
        .rev()
        .map(|l| l.split('\t').collect::<Vec<_>>())
        .find(|f| f.first() == Some(&kind) && f.get(6) == Some(&stage))
        .map(|f| f[1].to_string())
}

/// A task of a screened sweep's second stage cancelled mid-run: `ipva status` shows the stage's
/// stopped shard and the resubmission; `--resume` submits only that stage's unfinished shard and
/// the merge, and the result equals `ipva run` of the spec to the bit.
#[test]
fn slurm_second_stage_task_cancelled_resumes_per_stage_to_the_same_result() {
    if !slurm_or_skip("slurm_second_stage_task_cancelled_resumes_per_stage_to_the_same_result") {
        return;
    }
    let _one = SLURM.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir("slurm_stage_cancel");
    // Monte Carlo points of about a second: long enough to cancel the stage's first task mid-run.
    write(&dir, "s.toml", &screened_spec("scrc", 384, 1500.0));
    let args = ["slurm", "submit", "s.toml", "--out", "cluster", "--max-concurrent", "1"];
    run_ok(&dir, &args);
    let cluster = dir.join("cluster");
    let ckpt = cluster.join("shards/monte-carlo/shard-0000-of-0002.ckpt");
    wait_for(&cluster, "no monte-carlo checkpoint", Duration::from_secs(300), || {
        checkpoints(&ckpt).iter().any(|n| n.starts_with("point-"))
    });
    let array = staged_job(&cluster, "array", "monte-carlo").expect("the monte-carlo array job is recorded");
    let merge = staged_job(&cluster, "merge", "monte-carlo").expect("its merge job is recorded");
    assert!(Command::new("scancel").arg(format!("{array}_0")).status().unwrap().success());
    wait_gone(&array, Duration::from_secs(600));
    wait_gone(&merge, Duration::from_secs(60));
    assert!(!cluster.join("points.parquet").exists(), "no merge after a cancelled task:\n{}", logs(&cluster));

    let status = run(&dir, &["status", "cluster"]);
    assert_eq!(status.status.code(), Some(2), "a stopped shard is a failed one");
    let status = stdout(&status);
    assert!(status.contains("stage screen:") && status.contains("2 of 2 shards done"), "{status}");
    assert!(status.contains("stopped with") && status.contains(&format!("(SLURM task {array}_0")), "{status}");
    let resume = status
        .lines()
        .find_map(|l| l.split_once("resubmit: ").map(|(_, c)| c.trim().to_string()))
        .unwrap_or_else(|| panic!("no resubmission command in:\n{status}"));
    let resume: Vec<&str> = resume.split_whitespace().skip(1).collect();
    let text = stdout(&run_ok(&dir, &resume));
    assert!(
        text.contains("stage monte-carlo:")
            && (text.contains("(shards 0,") || text.contains("(shards 0)"))
            && text.contains("merge job: "),
        "{text}"
    );
    let merge2 = job_id(&text, "merge job: ");
    wait_gone(&merge2, Duration::from_secs(600));
    assert!(cluster.join("points.parquet").exists(), "no merge after resubmission:\n{}", logs(&cluster));
    assert!(logs(&cluster).contains("resuming: "), "the shard kept its checkpointed points");

    run_ok(&dir, &["run", "s.toml", "--out", "local"]);
    assert_same_values(&read(&dir.join("local/points.parquet")), &read(&cluster.join("points.parquet")));
}
