//! Atomic file writes: write under a temporary name in the same directory, flush to disk
//! (or, for a file whose loss costs only a recomputation, leave that to the kernel), rename
//! into place. A reader (or a merge after a crash) sees the old file or the whole new one,
//! never a prefix.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::Cause;
use super::error::{FileError, Result, at};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary name next to `path`, unique to this process and call: `.tmp-<name>-<pid>-<n>`.
/// Names starting with `.tmp` are ignored by every reader and by git.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".tmp-{name}-{}-{n}", std::process::id()))
}

/// How far an atomic write goes before the rename.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Flushed to disk (`fsync`): the file survives a crash of the machine.
    Disk,
    /// Left in the page cache: the file survives its writer being killed (SIGKILL, the OOM
    /// killer, a time limit), since the kernel holds it, and is written back within the
    /// dirty-page expiry (`vm.dirty_expire_centisecs`, 30 s by default). After a crash of the
    /// machine it may be missing, empty or truncated under its final name, so it is for files
    /// a reader checks and can do without: a point's checkpoint, whose checksum and keys are
    /// checked before use and whose point is otherwise recomputed. An `fsync` costs a journal
    /// commit, which for cheap points was most of a shard's wall time.
    Cache,
}

/// Write a file atomically with `fill`, creating its directory if needed, flushed to disk.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut File) -> Result<(), Cause>) -> Result<()> {
    write_durable(path, Durability::Disk, fill)
}

/// Write a file atomically with `fill` as far as `durability` says, creating its directory if
/// needed.
pub fn write_durable(
    path: &Path,
    durability: Durability,
    fill: impl FnOnce(&mut File) -> Result<(), Cause>,
) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(at("creating", dir))?;
    }
    let tmp = temp_path(path);
    let result = (|| {
        let mut file = File::create(&tmp).map_err(at("creating", &tmp))?;
        fill(&mut file).map_err(at("writing", path))?;
        file.flush().map_err(at("writing", &tmp))?;
        if durability == Durability::Disk {
            file.sync_all().map_err(at("flushing", &tmp))?;
        }
        std::fs::rename(&tmp, path).map_err(at("renaming into place", &tmp))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| match limit(&e) {
        Some(why) => FileError::Limit { why, path: path.to_path_buf(), cause: Box::new(e) },
        None => e,
    })
}

/// What a failed write ran into, when it is a limit of the machine rather than of ipva.
fn limit(e: &FileError) -> Option<&'static str> {
    match e.os_code()? {
        libc::EFBIG => {
            Some("the file size limit was reached (`ulimit -f`; raise it, then rerun: finished points are kept)")
        }
        libc::ENOSPC => Some("the disk is full (free space, then rerun: finished points are kept)"),
        libc::EDQUOT => Some("the disk quota is exhausted (free space, then rerun: finished points are kept)"),
        _ => None,
    }
}

/// Write bytes atomically.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |f| Ok(f.write_all(bytes)?))
}

/// Write bytes atomically unless the file there holds exactly these bytes: then leave it (its
/// bytes and modification time), so that redrawing or re-summarizing a reproduced result keeps
/// a checkout clean. Whether it was written.
pub fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<bool> {
    if std::fs::read(path).is_ok_and(|old| old == bytes) {
        return Ok(false);
    }
    write(path, bytes).map(|()| true)
}
