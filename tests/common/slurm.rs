//! Helpers of the real-SLURM tests (tests/slurm.rs, tests/slurm_boundary.rs): whether a
//! controller answers (a loud SKIPPED otherwise, a failure under `IPVA_REQUIRE_SLURM=1`), waiting
//! for a sweep's jobs with an early failure once none is queued, and the jobs' logs.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use super::stderr;

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The names of the entries of `dir` (none if it cannot be read).
pub fn checkpoints(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|entries| entries.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default()
}

pub fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

/// Whether a SLURM controller answers; otherwise print a loud SKIPPED (or fail when required).
pub fn slurm_or_skip(test: &str) -> bool {
    let why = if !on_path("sbatch") || !on_path("squeue") || !on_path("scontrol") {
        Some("sbatch/squeue/scontrol are not on PATH".to_string())
    } else {
        let ping = Command::new("timeout").args(["20", "scontrol", "ping"]).output();
        match ping {
            Ok(out) if out.status.success() && stdout(&out).contains("UP") => None,
            Ok(out) => Some(format!("no SLURM controller answers `scontrol ping`: {}{}", stdout(&out), stderr(&out))),
            Err(e) => Some(format!("scontrol ping could not run: {e}")),
        }
    };
    let Some(why) = why else {
        return true;
    };
    if std::env::var("IPVA_REQUIRE_SLURM").is_ok_and(|v| v == "1") {
        panic!("{test}: IPVA_REQUIRE_SLURM=1 but {why}");
    }
    // Written to stderr directly, not with eprintln!, so that the test harness does not capture it.
    let bar = "=".repeat(76);
    let _ = writeln!(
        std::io::stderr(),
        "\n{bar}\nSKIPPED: {test}: {why}. Start one with slurm/ci-start.sh (as .ci/run does).\n{bar}\n"
    );
    false
}

/// Wait until `done()` holds for a sweep on the real cluster, failing as soon as it cannot any
/// more: when every job recorded in `DIR/slurm/jobs.tsv` has left the queue, on two looks a
/// second apart (a next-stage job appends the jobs it submits before it ends), the outputs
/// those jobs would have written will not come, and the logs say why at once instead of after
/// `limit`.
pub fn wait_for(cluster: &Path, what: &str, limit: Duration, done: impl Fn() -> bool) {
    let started = Instant::now();
    let mut idle_looks = 0;
    let mut last_look = Instant::now();
    while !done() {
        let jobs = std::fs::read_to_string(cluster.join("slurm/jobs.tsv")).unwrap_or_default();
        assert!(started.elapsed() < limit, "{what} after {limit:?}:\n{jobs}\n{}", logs(cluster));
        if last_look.elapsed() >= Duration::from_secs(1) {
            last_look = Instant::now();
            let ids: Vec<&str> = jobs.lines().skip(1).filter_map(|l| l.split('\t').nth(1)).collect();
            // Every queued job's (array) id, rather than `squeue -j IDS`, whose answer for a list
            // with an id the controller no longer knows is not a list of the others.
            let all = stdout(&Command::new("squeue").args(["-h", "-r", "-o", "%F"]).output().unwrap());
            let queued = all.lines().any(|id| ids.contains(&id.trim()));
            idle_looks = if ids.is_empty() || queued { 0 } else { idle_looks + 1 };
            assert!(idle_looks < 2 || done(), "{what}: every job has left the queue:\n{jobs}\n{}", logs(cluster));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every log file of a sweep's jobs, for a failure message.
pub fn logs(dir: &Path) -> String {
    let mut text = String::new();
    for name in checkpoints(&dir.join("slurm/logs")) {
        text += &format!(
            "---- {name}\n{}\n",
            std::fs::read_to_string(dir.join("slurm/logs").join(&name)).unwrap_or_default()
        );
    }
    text
}
