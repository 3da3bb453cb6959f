//! A results directory counts as merged only when every output of its last merge is written
//! (`DIR/merge.json`, `results::merged`). A merge stopped between two outputs (SIGTERM, at each
//! output in turn, by the documented test hook `IPVA_TEST_STOP_MERGE_AFTER`), stopped by a full
//! disk (a small tmpfs, where this machine lets the test mount one), or refused, leaves a
//! directory that `ipva status` calls incomplete (exit 1, naming what was not written) and that
//! `ipva report` and `ipva plot` refuse; the next merge redoes it, removing the temporary files
//! of killed merges.

mod common;

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::Output;

use common::*;

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `status`, `report` and `plot` on an incompletely merged `out`: incomplete (1), and refusals
/// naming every output in `not_written`; the summary and the pictures are left as they were.
fn refused_everywhere(dir: &Path, not_written: &[&str]) {
    let out_dir = dir.join("out");
    let summary = std::fs::read(out_dir.join("summary.md")).ok();
    let map_png = std::fs::read(out_dir.join("plots/bifurcation_map.png")).ok();
    let status = run(dir, &["status", "out"]);
    let text = stdout(&status);
    assert_eq!(status.status.code(), Some(1), "status of an incomplete merge:\n{text}{}", stderr(&status));
    assert!(text.contains("the merge is incomplete") && !text.contains("merged: "), "{text}");
    for what in ["report", "plot"] {
        let out = run(dir, &[what, "out"]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{what} read an incomplete merge:\n{}", stdout(&out));
        assert!(err.contains("the merge is incomplete") && err.contains("ipva merge out"), "{what}:\n{err}");
        for file in not_written {
            assert!(err.contains(file) && text.contains(file), "{what}: {file} not named:\n{err}\n{text}");
        }
    }
    assert_eq!(std::fs::read(out_dir.join("summary.md")).ok(), summary, "report rewrote the summary");
    assert_eq!(std::fs::read(out_dir.join("plots/bifurcation_map.png")).ok(), map_png, "plot redrew the map");
}

fn merged_again(dir: &Path) {
    run_ok(dir, &["merge", "out"]);
    let status = run(dir, &["status", "out"]);
    assert_eq!(status.status.code(), Some(0), "{}", stdout(&status));
    assert!(stdout(&status).contains("merged: "), "{}", stdout(&status));
    run_ok(dir, &["report", "out"]);
    run_ok(dir, &["plot", "out", "--what", "map"]);
}

#[test]
fn a_merge_stopped_at_each_output_is_not_taken_for_merged() {
    let dir = temp_dir("stale_sigterm");
    write(&dir, "quick.toml", &quick_spec("quick", "shards = 2"));
    run_ok(&dir, &["run", "quick.toml", "--out", "out"]);
    run_ok(&dir, &["report", "out"]);
    let reference = read(&dir.join("out/points.parquet"));
    let cases: [(&str, &[&str]); 3] = [
        ("begin", &["points.parquet", "bifurcation_map.parquet", "surfaces.parquet"]),
        ("points.parquet", &["bifurcation_map.parquet", "surfaces.parquet"]),
        ("bifurcation_map.parquet", &["surfaces.parquet"]),
    ];
    for (step, not_written) in cases {
        let out =
            ipva().args(["merge", "out"]).current_dir(&dir).env("IPVA_TEST_STOP_MERGE_AFTER", step).output().unwrap();
        assert_eq!(out.status.signal(), Some(15), "{step}: the merge was not stopped by SIGTERM: {}", stderr(&out));
        refused_everywhere(&dir, not_written);
        merged_again(&dir);
        assert_same_values(&reference, &read(&dir.join("out/points.parquet")));
    }
}

#[test]
fn the_next_merge_removes_what_killed_merges_left() {
    let dir = temp_dir("stale_tmp");
    write(&dir, "quick.toml", &quick_spec("quick", ""));
    run_ok(&dir, &["run", "quick.toml", "--out", "out"]);
    // A merge killed with SIGKILL leaves its temporary file: a process that is gone.
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let orphans = [
        dir.join(format!("out/.tmp-points.parquet-{dead}-0")),
        dir.join(format!("out/plots/.tmp-bifurcation_map.png-{dead}-4")),
    ];
    for orphan in &orphans {
        std::fs::write(orphan, b"half a file").unwrap();
    }
    run_ok(&dir, &["merge", "out"]);
    for orphan in &orphans {
        assert!(!orphan.exists(), "{} left behind", orphan.display());
    }
}

#[test]
fn a_refused_merge_of_a_pruned_sweep_leaves_no_current_looking_table() {
    let dir = temp_dir("stale_pruned");
    let spec = quick_spec("pruned", "shards = 2\n[prune]\nmethod = \"mc-refine\"\nstride = 2\nband = 1")
        .replace("values = [0.02, 0.09, 0.2]", "values = [0.02, 0.05, 0.09, 0.14, 0.2]")
        .replace("num = 3 }", "num = 5 }");
    write(&dir, "pruned.toml", &spec);
    run_ok(&dir, &["run", "pruned.toml", "--out", "out"]);
    assert!(dir.join("out/points.parquet").exists());
    // A shard of the coarse stage lost: the merge is refused.
    let coarse = dir.join("out/shards/coarse");
    let shard = std::fs::read_dir(&coarse)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "parquet"))
        .unwrap();
    std::fs::remove_file(&shard).unwrap();
    let out = run(&dir, &["merge", "out"]);
    assert!(!out.status.success(), "merge with a shard missing");
    assert!(!dir.join("out/points.parquet").exists(), "the old table still looks current");
    assert!(dir.join("out/points.parquet.stale").exists(), "the old table was not set aside");
    let status = run(&dir, &["status", "out"]);
    assert_eq!(status.status.code(), Some(1), "{}", stdout(&status));
    assert!(stdout(&status).contains("the merge is incomplete"), "{}", stdout(&status));
    for what in ["report", "plot"] {
        let out = run(&dir, &[what, "out"]);
        assert!(!out.status.success(), "{what} read the old table:\n{}", stdout(&out));
    }
}

/// A full disk after `points.parquet`: the map cannot be written. Needs a tmpfs of a few
/// pages (root, and a kernel that lets the test mount one); skipped loudly otherwise.
#[test]
fn a_merge_stopped_by_a_full_disk_is_not_taken_for_merged() {
    let dir = temp_dir("stale_full_disk");
    write(&dir, "quick.toml", &quick_spec("quick", ""));
    run_ok(&dir, &["run", "quick.toml", "--out", "out"]);
    let points_bytes = std::fs::metadata(dir.join("out/points.parquet")).unwrap().len();
    let page = 4096;
    let pages = |bytes: u64| bytes.div_ceil(page);
    // Room for the spec, the shards, the record twice over and points.parquet, not the map.
    let disk = dir.join("disk");
    std::fs::create_dir_all(&disk).unwrap();
    let mount =
        std::process::Command::new("mount").args(["-t", "tmpfs", "-o", "size=64m", "tmpfs"]).arg(&disk).output();
    if !mount.as_ref().is_ok_and(|m| m.status.success()) {
        eprintln!("SKIPPED a_merge_stopped_by_a_full_disk_is_not_taken_for_merged: cannot mount a tmpfs here");
        return;
    }
    let unmount = Unmount(disk.clone());
    let copy = std::process::Command::new("cp").arg("-r").arg(dir.join("out")).arg(&disk).status().unwrap();
    assert!(copy.success());
    let out_dir = disk.join("out");
    for f in ["points.parquet", "bifurcation_map.parquet", "surfaces.parquet", "merge.json"] {
        std::fs::remove_file(out_dir.join(f)).unwrap();
    }
    // Fill the disk but for the record (a page, written twice) and the points table.
    let free = free_bytes(&disk);
    let keep = (pages(points_bytes) + 3) * page;
    std::fs::write(disk.join("filler"), vec![0u8; (free - keep) as usize]).unwrap();
    let out = run(&disk, &["merge", "out"]);
    let err = stderr(&out);
    assert!(!out.status.success(), "the merge fit on the full disk");
    assert!(err.contains("No space left on device") && err.contains("bifurcation_map.parquet"), "{err}");
    let status = run(&disk, &["status", "out"]);
    let text = stdout(&status);
    assert_eq!(status.status.code(), Some(1), "{text}");
    assert!(text.contains("stopped after points.parquet") && text.contains("not written: bifurcation_map"), "{text}");
    for what in ["report", "plot"] {
        let out = run(&disk, &[what, "out"]);
        assert!(!out.status.success(), "{what} read the table of a merge the disk stopped");
    }
    // Space again: the next merge completes.
    std::fs::remove_file(disk.join("filler")).unwrap();
    run_ok(&disk, &["merge", "out"]);
    assert_eq!(run(&disk, &["status", "out"]).status.code(), Some(0));
    drop(unmount);
}

/// Unmounts the tmpfs when the test ends, passed or not.
struct Unmount(std::path::PathBuf);
impl Drop for Unmount {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

fn free_bytes(path: &Path) -> u64 {
    let out = std::process::Command::new("df").args(["--output=avail", "-B1"]).arg(path).output().unwrap();
    String::from_utf8_lossy(&out.stdout).lines().nth(1).unwrap().trim().parse().unwrap()
}
