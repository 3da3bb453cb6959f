//! `[prune] method = "boundary"` on a real SLURM (`slurm/ci-start.sh` starts one, `.ci/run`
//! does): each of its stages — how many follows from the rows — is a dependent array whose
//! follower submits the next, and the merged map equals `ipva run` of the same spec to the bit.
//! Without a controller it prints `SKIPPED: ...` and passes, unless `IPVA_REQUIRE_SLURM=1`
//! (tests/common/slurm.rs).

mod common;

use std::path::Path;
use std::time::Duration;

use common::slurm::*;
use common::*;

/// The stage names of the array jobs in `DIR/slurm/jobs.tsv`, in order.
fn array_stages(cluster: &Path) -> Vec<String> {
    let jobs = std::fs::read_to_string(cluster.join("slurm/jobs.tsv")).unwrap_or_default();
    jobs.lines()
        .map(|l| l.split('\t').collect::<Vec<_>>())
        .filter(|f| f.first() == Some(&"array"))
        .filter_map(|f| f.get(6).map(|s| s.to_string()))
        .collect()
}

/// A 9 × 9 exact-model plane (κ₁ × κ₂) by the boundary strategy, two shards a stage.
fn spec() -> String {
    r#"name = "bslurm"
model = "langevin-circle"
seed = 3
shards = 2

[[axis]]
key = "kappa_1"
linear = { start = 1.0, stop = 5.0, num = 9 }

[[axis]]
key = "kappa_2"
linear = { start = -3.0, stop = 1.0, num = 9 }

[ensemble]
realizations = 512
adaptive = { first = 32, z = 3.0 }
t_end = 60.0
burn_in = 10.0
dt = 0.02

[prune]
method = "boundary"
stride = 4
audit = 0.2
budget = 20000
"#
    .to_string()
}

#[test]
fn slurm_boundary_stages_run_stage_after_stage_identical_to_a_local_run() {
    if !slurm_or_skip("slurm_boundary_stages_run_stage_after_stage_identical_to_a_local_run") {
        return;
    }
    let dir = temp_dir("slurm_boundary");
    write(&dir, "b.toml", &spec());
    let text = stdout(&run_ok(&dir, &["slurm", "submit", "b.toml", "--out", "cluster", "--time", "10:00"]));
    assert!(text.contains("stage coarse:") && text.contains("stage job: "), "{text}");
    let cluster = dir.join("cluster");
    // While the stages are queued or running, status says so and advises no resubmission.
    let waiting = stdout(&run(&dir, &["status", "cluster"]));
    if !cluster.join("merge.json").exists() {
        assert!(waiting.contains("waiting: ") && !waiting.contains("resubmit:"), "{waiting}");
    }
    // The merge record is written last, after every output of the merge job.
    wait_for(&cluster, "the merged boundary map", Duration::from_secs(900), || cluster.join("merge.json").exists());
    std::thread::sleep(Duration::from_secs(2));
    let stages = array_stages(&cluster);
    assert!(
        stages.first().map(String::as_str) == Some("coarse") && stages.iter().any(|s| s.starts_with("refine-")),
        "the stages' arrays: {stages:?}"
    );

    run_ok(&dir, &["run", "b.toml", "--out", "local"]);
    assert_same_values(&read(&dir.join("local/points.parquet")), &read(&cluster.join("points.parquet")));
    let status = stdout(&run_ok(&dir, &["status", "cluster"]));
    assert!(
        status.contains("stage coarse:") && status.contains("stage audit:") && status.contains("merged:"),
        "{status}"
    );
    // Each stage's follower logs as the stage job it is; only the final merge as the merge job.
    let logs_dir = cluster.join("slurm/logs");
    let names: Vec<String> =
        std::fs::read_dir(&logs_dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    let stage_logs: Vec<&String> = names.iter().filter(|n| n.starts_with("next_")).collect();
    assert!(!stage_logs.is_empty(), "no stage job log: {names:?}");
    for name in stage_logs {
        let text = std::fs::read_to_string(logs_dir.join(name)).unwrap();
        assert!(text.contains("[ipva] stage job "), "{name}: {text}");
    }
}
