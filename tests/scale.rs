//! A three-axis sweep through the commands a large sweep goes through: its shards run as packed
//! task ranges (`--shard A-B/N`, what a SLURM task of `--shards-per-task` runs) and merged by
//! `ipva merge`, whose plan resolves no point (it checks the shards' keys), must give the same
//! `points.parquet` and `boundaries.parquet` as one `ipva run` of the whole sweep, to the bit.
//! Against a real SLURM (`slurm/ci-start.sh`, `MaxArraySize=4`): the same sweep submitted with
//! `--shards-per-task 2` needs more array indices than one array holds, and the merged results
//! equal the local run's. Without a controller that test prints `SKIPPED: ...` and passes, unless
//! `IPVA_REQUIRE_SLURM=1`. Trivial ensembles: these test the engine around the Monte Carlo.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::slurm::*;
use common::*;

/// A 3 x 3 x 3 (eta, d, xi_e) quarter-car sweep in 9 shards of 3 points, 8 short realizations a
/// point.
fn cube_spec(name: &str) -> String {
    format!(
        r#"name = "{name}"
model = "quarter-car"
seed = 11
shards = 9

[fixed]
table = "table-3.3"

[[axis]]
key = "eta"
linear = {{ start = 0.8, stop = 0.98, num = 3 }}

[[axis]]
key = "d"
log = {{ start = 0.02, stop = 0.3, num = 3 }}

[[axis]]
key = "xi_e"
linear = {{ start = 0.01, stop = 0.08, num = 3 }}

[ensemble]
realizations = 8
t_end = 20.0
burn_in = 5.0
dt = 0.02
"#
    )
}

/// The files of a merged 3-D sweep that must be equal to the bit wherever it ran.
const MERGED: [&str; 2] = ["points.parquet", "boundaries.parquet"];

fn assert_same_merge(a: &Path, b: &Path) {
    for file in MERGED {
        assert_same_values(&read(&a.join(file)), &read(&b.join(file)));
    }
}

#[test]
fn a_three_axis_sweep_run_as_packed_task_ranges_merges_identical_to_a_whole_run() {
    let dir = temp_dir("scale_cube_ranges");
    write(&dir, "s.toml", &cube_spec("cube"));
    run_ok(&dir, &["run", "s.toml", "--out", "whole"]);
    // Two shards a task, as `--shards-per-task 2` packs them: 0-1, 2-3, 4-5, 6-7 and 8-8.
    for range in ["0-1/9", "2-3/9", "4-5/9", "6-7/9", "8-8/9"] {
        run_ok(&dir, &["run", "s.toml", "--out", "packed", "--shard", range, "--threads", "1"]);
    }
    let merged = stdout(&run_ok(&dir, &["merge", "packed"]));
    assert!(merged.contains("27 rows ->"), "{merged}");
    let points = read(&dir.join("packed/points.parquet"));
    let index = points.column_by_name("point_index").unwrap();
    let index = index.as_any().downcast_ref::<ipva::arrow::array::UInt64Array>().unwrap();
    assert_eq!(index.values().to_vec(), (0..27).collect::<Vec<u64>>(), "rows in plan order");
    assert_same_merge(&dir.join("whole"), &dir.join("packed"));
    // A 3-D sweep has no map and no surfaces.
    assert!(!dir.join("packed/bifurcation_map.parquet").exists());

    // Past a count of crossings `boundaries.parquet` is written a batch at a time (so the merge's
    // memory does not grow with them): the same values, under the streamed file's checksum.
    let whole = read(&dir.join("whole/boundaries.parquet"));
    assert!(whole.num_rows() >= 2, "the cube has {} crossings", whole.num_rows());
    std::fs::remove_file(dir.join("packed/boundaries.parquet")).unwrap();
    let spilled = ipva().args(["merge", "packed"]).current_dir(&dir).env("IPVA_BOUNDARY_SPILL_ROWS", "1").output();
    assert!(spilled.as_ref().is_ok_and(|o| o.status.success()), "{spilled:?}");
    assert_same_values(&whole, &read(&dir.join("packed/boundaries.parquet")));
    let checksum = metadata(&dir.join("packed/boundaries.parquet"), "ipva.checksum").unwrap_or_default();
    assert!(checksum.starts_with("fnv1a64-columns:"), "{checksum}");
    assert!(
        metadata(&dir.join("whole/boundaries.parquet"), "ipva.checksum")
            .is_some_and(|c| c.starts_with("fnv1a64-values:"))
    );
    // The lines are located a slab of the grid at a time (a few index values of the first axis
    // other than the line's, so the cells held do not grow with the grid): slabs of one index
    // value give the same file, checksum and all, as the whole cube at once.
    std::fs::remove_file(dir.join("packed/boundaries.parquet")).unwrap();
    let slabs = ipva().args(["merge", "packed"]).current_dir(&dir).env("IPVA_BOUNDARY_SLAB_CELLS", "1").output();
    assert!(slabs.as_ref().is_ok_and(|o| o.status.success()), "{slabs:?}");
    assert_same_values(&whole, &read(&dir.join("packed/boundaries.parquet")));
    assert_eq!(
        metadata(&dir.join("packed/boundaries.parquet"), "ipva.checksum"),
        metadata(&dir.join("whole/boundaries.parquet"), "ipva.checksum")
    );

    // A shard file whose rows are not the planned points is refused by the merge, which knows
    // the points by their keys alone: shard 3's file put in the place of shard 4's.
    let shards = dir.join("packed/shards");
    std::fs::copy(shards.join("shard-0003-of-0009.parquet"), shards.join("shard-0004-of-0009.parquet")).unwrap();
    let refused = run(&dir, &["merge", "packed"]);
    let err = stderr(&refused);
    assert!(!refused.status.success(), "{err}");
    assert!(err.contains("shard-0004-of-0009.parquet") && err.contains("--shard 4/9"), "{err}");
}

/// `MaxArraySize` of the running controller.
fn max_array_size() -> usize {
    let config = stdout(&Command::new("scontrol").args(["show", "config"]).output().unwrap());
    config
        .lines()
        .find_map(|l| l.split_once('=').filter(|(k, _)| k.trim() == "MaxArraySize").map(|(_, v)| v.trim().to_string()))
        .and_then(|v| v.parse().ok())
        .expect("MaxArraySize in scontrol show config")
}

#[test]
fn slurm_three_axis_sweep_packed_beyond_max_array_size_equals_a_local_run() {
    if !slurm_or_skip("slurm_three_axis_sweep_packed_beyond_max_array_size_equals_a_local_run") {
        return;
    }
    let max_array = max_array_size();
    // 9 shards, 2 a task: 5 tasks, more than one array holds on the CI cluster.
    assert!(max_array < 5, "slurm/ci-start.sh sets MaxArraySize low for this test; it is {max_array}");
    let dir = temp_dir("scale_cube_slurm");
    write(&dir, "s.toml", &cube_spec("cube"));
    let started = Instant::now();
    let out =
        run_ok(&dir, &["slurm", "submit", "s.toml", "--out", "cluster", "--shards-per-task", "2", "--time", "10:00"]);
    let text = stdout(&out);
    eprintln!("{text}");
    let arrays = text.lines().filter(|l| l.starts_with("array job: ")).count();
    assert_eq!(arrays, 5usize.div_ceil(max_array), "{text}");
    let merge = text.lines().find_map(|l| l.strip_prefix("merge job: ")).and_then(|r| r.split_whitespace().next());
    let merge = merge.unwrap_or_else(|| panic!("no merge job in:\n{text}")).to_string();
    let cluster = dir.join("cluster");
    // Merged once the merge job has left the queue (it writes its outputs, then the plots).
    let queued = || !stdout(&Command::new("squeue").args(["-h", "-j", &merge]).output().unwrap()).trim().is_empty();
    wait_for(&cluster, "the packed 3-D sweep is not merged", Duration::from_secs(600), || {
        cluster.join("boundaries.parquet").exists() && !queued()
    });
    eprintln!("SLURM: 3-D sweep, 5 packed tasks in {arrays} arrays, in {:.1} s", started.elapsed().as_secs_f64());
    let log = logs(&cluster);
    assert!(log.contains("(shards 0-1 of 9)") && log.contains("(shards 8-8 of 9)"), "{log}");
    let status = stdout(&run_ok(&dir, &["status", "cluster"]));
    assert!(status.contains("9 of 9 shards done") && status.contains("merged:"), "{status}");

    run_ok(&dir, &["run", "s.toml", "--out", "local"]);
    assert_same_merge(&dir.join("local"), &cluster);
}
