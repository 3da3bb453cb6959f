//! Whether a results directory is merged: every output of its last merge written whole.
//!
//! A merge writes its outputs one after the other (`points.parquet`, then the map and the
//! surfaces, the limit curves, the spectra), each atomically. A merge stopped between two of
//! them (SIGTERM, SLURM's time limit, a full disk) or refused leaves outputs that do not
//! belong together, and an earlier `points.parquet` that looks current. So the merge keeps a
//! record, `DIR/merge.json`:
//!
//! - [`begin`], before the first output: the state `writing`, the outputs the merge means to
//!   write, none written yet (an earlier record is replaced, so a stopped or refused merge
//!   never leaves a directory that still says merged); it also removes the `.tmp-*` files of
//!   merges that were killed (their process is gone);
//! - [`wrote`], after each output: its name, size and checksum added;
//! - [`finish`], after the last: the state `complete`.
//!
//! [`check`] reads it: [`Completeness::Complete`] only for a `complete` record whose outputs
//! are all there with the recorded sizes; otherwise what is missing. `ipva status`, `report`
//! and `plot` call it and refuse the directory (saying which outputs are missing) unless it is
//! complete. A directory with a `points.parquet` and no record at all was merged before ipva
//! kept records, and counts as complete.
//!
//! For tests, `IPVA_TEST_STOP_MERGE_AFTER=<file name>` (e.g. `points.parquet`, or `begin` for
//! before the first output) makes the merge end as SIGTERM ends it, right after it has
//! recorded that output: the one deterministic way to stop a merge between two outputs.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ResultsDir;
use crate::io::FileError;
use crate::io::error::{Result, at};
use crate::sweep_spec::Plan;

/// A command that reads merged outputs, refused: what is wrong and the command that redoes it.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct NotMerged(String);

/// The environment variable that stops a merge after the named output (tests only).
pub const STOP_AFTER_ENV: &str = "IPVA_TEST_STOP_MERGE_AFTER";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum State {
    Writing,
    Complete,
}

/// One output as written: its file name in the directory, size and checksum.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct Output {
    file: String,
    bytes: u64,
    /// The `ipva.checksum` of a Parquet output's values (none for other files).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    checksum: Option<String>,
}

/// `merge.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct Record {
    state: State,
    spec_hash: String,
    /// What the merge means to write (the outputs every merge of this plan writes).
    expected: Vec<String>,
    written: Vec<Output>,
}

/// What [`check`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Completeness {
    /// Every output of the last merge is there as it was written.
    Complete,
    /// No merge has written anything here yet.
    NotMerged,
    /// The last merge did not finish, or an output changed since: why, and the outputs
    /// missing or changed.
    Incomplete { why: String, missing: Vec<String> },
}

impl Completeness {
    pub fn is_complete(&self) -> bool {
        *self == Completeness::Complete
    }

    /// A refusal for a command that reads the merged outputs, or `Ok` when they are complete.
    pub fn require(&self, dir: &Path) -> std::result::Result<(), NotMerged> {
        match self {
            Completeness::Complete => Ok(()),
            Completeness::NotMerged => Err(NotMerged(format!(
                "{}: not merged yet (no {}); merge it first: ipva merge {}",
                dir.display(),
                super::POINTS_FILE,
                dir.display()
            ))),
            Completeness::Incomplete { .. } => Err(NotMerged(self.describe(dir))),
        }
    }

    /// One line for a user: what is wrong and the command that redoes it.
    pub fn describe(&self, dir: &Path) -> String {
        match self {
            Completeness::Complete => format!("merged: {}", ResultsDir::new(dir).points().display()),
            Completeness::NotMerged => format!("not merged yet; merge with: ipva merge {}", dir.display()),
            Completeness::Incomplete { why, missing } => format!(
                "{}: the merge is incomplete ({why}); not written: {}; redo it with: ipva merge {}",
                dir.display(),
                missing.join(", "),
                dir.display()
            ),
        }
    }
}

fn record_path(dir: &Path) -> PathBuf {
    ResultsDir::new(dir).merge_record()
}

fn read(dir: &Path) -> Result<Option<Record>> {
    let path = record_path(dir);
    match std::fs::read_to_string(&path) {
        Ok(text) => Ok(Some(serde_json::from_str(&text).map_err(at("reading", &path))?)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(FileError::at("reading", &path, e)),
    }
}

fn store(dir: &Path, record: &Record) -> Result<()> {
    let text = serde_json::to_string_pretty(record).map_err(at("writing", &record_path(dir)))? + "\n";
    crate::io::atomic::write(&record_path(dir), text.as_bytes())
}

/// The outputs every merge of `plan` writes: the points table, and for a 2-D sweep the map and
/// the surfaces, and the limit curves where `[method]` asks for them. (The spectra depend on
/// the columns the points have; they are recorded when written.)
fn expected(plan: &Plan, dir: &Path) -> Vec<String> {
    let results = ResultsDir::new(dir);
    let mut files = vec![results.points()];
    if plan.axes.len() == 2 {
        files.extend([results.map(), results.surfaces()]);
    }
    if plan.method.limit_curves.is_some() {
        files.push(results.limit_curves());
    }
    files.iter().map(|p| file_name(p)).collect()
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Before a merge writes anything: the directory no longer counts as merged, and the temporary
/// files of killed merges are removed.
pub fn begin(plan: &Plan, dir: &Path) -> Result<()> {
    let results = ResultsDir::new(dir);
    for folder in [results.root().to_path_buf(), results.plots()] {
        remove_orphaned_temporaries(&folder);
    }
    let record = Record {
        state: State::Writing,
        spec_hash: plan.hash_hex(),
        expected: expected(plan, dir),
        written: Vec::new(),
    };
    // The earlier record stays linked under a temporary name: [`finish`] puts it back when the
    // merge recorded the same outputs (a killed merge leaves it for the next `begin` to remove).
    let kept = kept_record_path(dir);
    let _ = std::fs::remove_file(&kept);
    let _ = std::fs::hard_link(record_path(dir), &kept);
    store(dir, &record)?;
    stop_here_in_tests("begin");
    Ok(())
}

/// After the merge has written `path` (a file in `dir`) whole.
pub fn wrote(dir: &Path, path: &Path) -> Result<()> {
    let no_record = || FileError::at("updating", &record_path(dir), "a merge output recorded without a merge record");
    let mut record = read(dir)?.ok_or_else(no_record)?;
    let bytes = std::fs::metadata(path).map_err(at("reading", path))?.len();
    let checksum = crate::io::stream::footer(path).ok().and_then(|(_, m)| m.get(crate::io::checksum::KEY).cloned());
    let name = file_name(path);
    record.written.retain(|o| o.file != name);
    record.written.push(Output { file: name.clone(), bytes, checksum });
    store(dir, &record)?;
    stop_here_in_tests(&name);
    Ok(())
}

/// After the merge's last output: the directory is merged. A record that says what the one
/// before the merge said (the same outputs, sizes and checksums) is that one, left as it was.
pub fn finish(dir: &Path) -> Result<()> {
    let no_record = || FileError::at("updating", &record_path(dir), "a merge finished without a merge record");
    let mut record = read(dir)?.ok_or_else(no_record)?;
    record.state = State::Complete;
    let kept = kept_record_path(dir);
    let earlier = std::fs::read_to_string(&kept).ok().and_then(|text| serde_json::from_str::<Record>(&text).ok());
    if earlier.as_ref() == Some(&record) && std::fs::rename(&kept, record_path(dir)).is_ok() {
        return Ok(());
    }
    let _ = std::fs::remove_file(&kept);
    store(dir, &record)
}

/// Where [`begin`] keeps the earlier record: a temporary name of this process
/// ([`crate::io::atomic::temp_path`]'s pattern, so that a killed merge's is removed).
fn kept_record_path(dir: &Path) -> PathBuf {
    let record = record_path(dir);
    let name = file_name(&record);
    record.with_file_name(format!(".tmp-{name}-{}-kept", std::process::id()))
}

/// Whether the outputs of the directory's last merge are all there, as written.
pub fn check(dir: &Path) -> Completeness {
    let points = ResultsDir::new(dir).points();
    let record = match read(dir) {
        Ok(Some(record)) => record,
        // Merged before ipva kept records: the points table stands for the merge.
        Ok(None) => return if points.exists() { Completeness::Complete } else { Completeness::NotMerged },
        Err(e) => {
            let why = crate::io::error_chain(&e);
            return Completeness::Incomplete { why, missing: vec![file_name(&record_path(dir))] };
        }
    };
    let mut missing: Vec<String> = Vec::new();
    for output in &record.written {
        match std::fs::metadata(dir.join(&output.file)) {
            Ok(m) if m.len() == output.bytes => {}
            Ok(m) => {
                missing.push(format!("{} (changed: {} bytes, {} when merged)", output.file, m.len(), output.bytes))
            }
            Err(_) => missing.push(format!("{} (removed)", output.file)),
        }
    }
    if record.state == State::Writing {
        let written: Vec<&str> = record.written.iter().map(|o| o.file.as_str()).collect();
        missing.extend(record.expected.iter().filter(|f| !written.contains(&f.as_str())).cloned());
        if missing.is_empty() {
            missing.push("the merge's last outputs".into());
        }
        let why = if written.is_empty() {
            "the last merge was refused or stopped before it wrote an output".to_string()
        } else {
            format!("the last merge stopped after {}", written.join(", "))
        };
        return Completeness::Incomplete { why, missing };
    }
    if missing.is_empty() {
        Completeness::Complete
    } else {
        Completeness::Incomplete { why: "outputs changed since the merge".into(), missing }
    }
}

/// Remove the `.tmp-<name>-<pid>-<n>` files ([`crate::io::atomic::temp_path`]) in `folder`
/// whose process is gone: what a killed merge or plot left. Only where `/proc` says which
/// processes live (elsewhere nothing is removed).
fn remove_orphaned_temporaries(folder: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(folder) else { return };
    for entry in entries.filter_map(|e| e.ok()) {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix(".tmp-") else { continue };
        let mut fields = rest.rsplitn(3, '-');
        let (Some(_n), Some(pid), Some(_)) = (fields.next(), fields.next(), fields.next()) else { continue };
        let Ok(pid) = pid.parse::<u32>() else { continue };
        if pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The test hook of [`STOP_AFTER_ENV`]: end the process as SIGTERM's default action does.
fn stop_here_in_tests(step: &str) {
    if std::env::var(STOP_AFTER_ENV).is_ok_and(|v| v == step) {
        let _ = signal_hook::low_level::emulate_default_handler(signal_hook::consts::SIGTERM);
        std::process::exit(128 + signal_hook::consts::SIGTERM);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orphaned_temporaries_go_and_live_ones_stay() {
        let dir = std::env::temp_dir().join(format!("ipva-merged-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A process that has ended: its pid names no live process (until it is reused).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let orphan = dir.join(format!(".tmp-points.parquet-{dead}-0"));
        let ours = dir.join(format!(".tmp-bifurcation_map.parquet-{}-3", std::process::id()));
        let other = dir.join(".tmp-notes");
        for f in [&orphan, &ours, &other] {
            std::fs::write(f, b"x").unwrap();
        }
        remove_orphaned_temporaries(&dir);
        assert!(!orphan.exists() && ours.exists() && other.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
