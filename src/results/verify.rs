//! Whether a checkpoint or shard file on disk holds what its name claims, for this plan: it
//! reads, its values match their checksum, it was written for this spec (same hash), and
//! its rows are the points its name says (a checkpoint's key and index are in its file name; a
//! shard holds its planned points, each once, in order). Every read of a checkpoint or a
//! shard goes through here, so a damaged file is recomputed (or refused) and named, never
//! used.

use std::path::Path;

use crate::arrow::array::UInt64Array;
use crate::arrow::record_batch::RecordBatch;

use crate::io::table::{self, Meta};
use crate::shard::ShardId;
use crate::sweep_spec::{Plan, PlannedPoint};

/// What a checkpoint or shard file turned out to be.
#[derive(Debug)]
pub enum FileVerdict {
    /// Whole, for this spec and exactly these points.
    Good(RecordBatch, Meta),
    /// Whole, but written for another spec (its hash and the spec file it names).
    Foreign { hash: String, from: String },
    /// Not to be trusted: why.
    Damaged(String),
}

impl FileVerdict {
    pub fn is_good(&self) -> bool {
        matches!(self, FileVerdict::Good(..))
    }
}

/// Check a file against the plan and the points it should hold, in order: each a plan
/// position and key (all a merge knows of a point it did not resolve).
fn check(plan: &Plan, path: &Path, points: &[(usize, u64)]) -> FileVerdict {
    let (batch, meta) = match table::read_verified(path) {
        Ok(read) => read,
        Err(damage) => return FileVerdict::Damaged(damage.to_string()),
    };
    let hash = meta.get("ipva.spec_hash").map_or("none", String::as_str);
    if hash != plan.hash_hex() {
        let from = meta.get("ipva.spec_file").cloned().unwrap_or_else(|| "?".into());
        return FileVerdict::Foreign { hash: hash.to_string(), from };
    }
    let column = |name: &str| table::column::<UInt64Array>(&batch, name).map(|c| c.values().to_vec());
    let (Ok(keys), Ok(indices)) = (column("key_u64"), column("point_index")) else {
        return FileVerdict::Damaged("it has no `key_u64` and `point_index` columns".into());
    };
    let want_keys: Vec<u64> = points.iter().map(|&(_, key)| key).collect();
    let want_indices: Vec<u64> = points.iter().map(|&(index, _)| index as u64).collect();
    if keys.len() != want_keys.len() {
        return FileVerdict::Damaged(format!("it holds {} rows for {} planned points", keys.len(), want_keys.len()));
    }
    let wrong = (0..keys.len()).find(|&r| keys[r] != want_keys[r] || indices[r] != want_indices[r]);
    if let Some(r) = wrong {
        return FileVerdict::Damaged(format!(
            "row {r} holds point {} (key {:016x}) where its name and the plan say point {} (key {:016x})",
            indices[r], keys[r], want_indices[r], want_keys[r]
        ));
    }
    FileVerdict::Good(batch, meta)
}

/// The checkpoint of one point (`point-IIIIII-KKKKKKKKKKKKKKKK.parquet`).
pub fn checkpoint(plan: &Plan, path: &Path, point: &PlannedPoint) -> FileVerdict {
    check(plan, path, &[(point.index, point.key)])
}

/// The shard file of shard `id` (its points need not be resolved: their keys are checked).
pub fn shard(plan: &Plan, id: ShardId, path: &Path) -> FileVerdict {
    let points: Vec<(usize, u64)> = plan.shard_keys(id).collect();
    check(plan, path, &points)
}

/// What the footer of shard `id`'s file says, without reading its values: cheap enough for
/// `ipva status` over thousands of shards. It must be whole (a truncated file has no footer),
/// written for this spec and hold one row per planned point; the values' checksum and the rows'
/// keys are checked where the rows are used (`run`, `merge`). Its metadata, or the verdict.
pub fn shard_footer(plan: &Plan, id: ShardId, path: &Path) -> Result<Meta, FileVerdict> {
    let (rows, meta) = crate::io::stream::footer(path).map_err(|e| {
        let causes = e.causes();
        FileVerdict::Damaged(format!("it cannot be read ({})", causes.join(": ")))
    })?;
    let hash = meta.get("ipva.spec_hash").map_or("none", String::as_str);
    if hash != plan.hash_hex() {
        let from = meta.get("ipva.spec_file").cloned().unwrap_or_else(|| "?".into());
        return Err(FileVerdict::Foreign { hash: hash.to_string(), from });
    }
    let planned = plan.shard_len(id) as u64;
    if rows != planned {
        return Err(FileVerdict::Damaged(format!("it holds {rows} rows for {planned} planned points")));
    }
    if !meta.contains_key(crate::io::checksum::KEY) {
        return Err(FileVerdict::Damaged(crate::io::checksum::Damage::NoChecksum.to_string()));
    }
    Ok(meta)
}
