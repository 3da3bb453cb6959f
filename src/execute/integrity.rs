//! The executor's guards against a damaged or shared results directory: checkpoints that
//! fail their checks are named and recomputed, a damaged shard file is set aside, temporary
//! files of runs that are gone are removed, and a point with too many non-finite
//! realizations fails instead of becoming a number (`[ensemble] max_non_finite`).

use std::path::{Path, PathBuf};

use crate::arrow::array::UInt64Array;
use crate::arrow::record_batch::RecordBatch;

use crate::io::table;
use crate::results::verify::{self, FileVerdict};
use crate::shard::ShardId;
use crate::sweep_spec::{Plan, PlannedPoint};

/// Whether a point's checkpoint can be used; a file that cannot is named in a warning, and
/// its point is recomputed (the new checkpoint replaces it atomically).
pub fn checkpoint_usable(plan: &Plan, path: &Path, point: &PlannedPoint, label: &str) -> bool {
    if !path.exists() {
        return false;
    }
    let why = match verify::checkpoint(plan, path, point) {
        FileVerdict::Good(..) => return true,
        FileVerdict::Foreign { hash, .. } => format!("it was written for spec hash {hash}, not {}", plan.hash_hex()),
        FileVerdict::Damaged(why) => why,
    };
    eprintln!(
        "[ipva] {label}: warning: checkpoint {} is unusable: {why}; recomputing point {}",
        path.display(),
        point.index
    );
    false
}

/// Where a damaged shard file is set aside: `<name>.damaged`, which no reader takes for a shard.
pub fn damaged_name(file: &Path) -> PathBuf {
    let mut name = file.file_name().unwrap_or_default().to_os_string();
    name.push(".damaged");
    file.with_file_name(name)
}

/// Set a damaged shard file aside (kept for inspection) so that the shard is recomputed.
pub fn set_aside(file: &Path, label: &str, why: &str) -> Result<(), String> {
    let aside = damaged_name(file);
    std::fs::rename(file, &aside).map_err(|e| format!("moving {} to {}: {e}", file.display(), aside.display()))?;
    eprintln!(
        "[ipva] {label}: warning: shard file {} is damaged: {why}; moved it to {} and recomputing the shard",
        file.display(),
        aside.display()
    );
    Ok(())
}

/// Remove the temporary files (`.tmp-*`) a run of shard `id` that is gone left behind: those in
/// its checkpoint directory and those of its own files in the shard directory. Called with
/// the shard's lock held, so no live run is writing them.
pub fn remove_stale_temps(plan: &Plan, id: ShardId, label: &str) {
    let dir = crate::results::shards_of(plan);
    let own = [id.file_name(), id.failed_marker(), id.stopped_marker()].map(|n| format!(".tmp-{n}-"));
    let mut removed = Vec::new();
    let mut sweep = |dir: &Path, keep: &dyn Fn(&str) -> bool| {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.filter_map(Result::ok) {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(".tmp-") && !keep(&name) && std::fs::remove_file(e.path()).is_ok() {
                removed.push(e.path());
            }
        }
    };
    sweep(&dir.checkpoints(id), &|_| false);
    sweep(&dir, &|name| !own.iter().any(|p| name.starts_with(p.as_str())));
    if !removed.is_empty() {
        let names: Vec<String> = removed.iter().map(|p| p.display().to_string()).collect();
        eprintln!("[ipva] {label}: removed {} temporary file(s) of an earlier run: {}", names.len(), names.join(", "));
    }
}

/// The non-finite and total realizations of a one-row Monte Carlo table (None for tables
/// without them, such as the moment method's).
pub fn non_finite(batch: &RecordBatch) -> Option<(u64, u64)> {
    let nf = table::column::<UInt64Array>(batch, "non_finite").ok()?;
    let total = table::column::<UInt64Array>(batch, "realizations").ok()?;
    Some((nf.values().iter().sum(), total.values().iter().sum()))
}

/// Why a point's row is refused: more of its realizations went non-finite than the spec's
/// `max_non_finite` allows.
pub fn too_many_non_finite(plan: &Plan, batch: &RecordBatch) -> Option<String> {
    let (nf, total) = non_finite(batch)?;
    non_finite_refusal(nf, total, plan.max_non_finite, plan.settings.scheme)
}

/// Why `nf` non-finite realizations of `total` are too many for `max_non_finite` (the
/// largest fraction allowed) with `scheme`, or `None` when they are not.
pub fn non_finite_refusal(
    nf: u64,
    total: u64,
    max_non_finite: f64,
    scheme: crate::integrate::Scheme,
) -> Option<String> {
    if nf == 0 || nf as f64 <= max_non_finite * total as f64 {
        return None;
    }
    let heun = if scheme == crate::integrate::Scheme::Heun { "" } else { " (or use scheme = \"heun\")" };
    Some(format!(
        "{nf} of {total} realizations went non-finite ({:.1} %), more than [ensemble] max_non_finite = {max_non_finite} allows; \
         their exclusion would bias the statistics. Lower dt{heun}, or raise max_non_finite",
        100.0 * nf as f64 / total as f64,
    ))
}

/// For the run log: how many realizations of the point were dropped, if any.
pub fn non_finite_note(batch: &RecordBatch) -> String {
    match non_finite(batch) {
        Some((nf, total)) if nf > 0 => format!(", {nf} of {total} realizations non-finite (excluded)"),
        _ => String::new(),
    }
}
