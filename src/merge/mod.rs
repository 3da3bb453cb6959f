//! Merge: every shard of a results directory into `points.parquet`, and for 2-D sweeps the
//! bifurcation map and the performance surfaces (see [`maps`]), the boundaries where the
//! curvature at φ = 0 changes sign along every line of the grid ([`boundaries`]), and the
//! spectra in long format ([`spectra`]).
//!
//! Merge trusts nothing it has not checked: every expected shard file must be there, all
//! must come from the directory's spec (same hash), and every grid point must appear exactly
//! once, in the shard the plan puts it in. Otherwise it refuses and names the shards to rerun
//! with the exact commands.

pub mod boundaries;
pub mod maps;
pub mod source;
pub mod spectra;
pub mod wpi;

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use crate::arrow::array::UInt64Array;
use crate::arrow::record_batch::RecordBatch;
use rayon::prelude::*;

use crate::io::stream::StreamWriter;
pub use source::Points;

use crate::detect::moments;
use crate::io::table::{self, Meta};
use crate::results::rerun_command;
use crate::results::verify::{self, FileVerdict};
use crate::shard::ShardId;
use crate::sweep_spec::Plan;

/// Why a merge was refused. Each message names the shards and the commands to rerun, and
/// the fields let a caller (a SLURM resubmission, say) act on them.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MergeError {
    #[error(
        "refusing to merge {dir}: these shard files come from a different spec than {spec} (hash {hash}):\n  {}\nmove them away, then rerun the shards this spec is missing",
        .files.join("\n  ")
    )]
    ForeignShards {
        dir: String,
        spec: String,
        hash: String,
        /// Each file with the hash and spec file it came from.
        files: Vec<String>,
    },
    #[error(
        "refusing to merge {dir}: {} of {total} shards missing ({}); run:\n  {}",
        .missing.len(),
        .missing.iter().map(|id| id.to_string()).collect::<Vec<_>>().join(", "),
        .commands.join("\n  ")
    )]
    MissingShards { dir: String, total: usize, missing: Vec<ShardId>, commands: Vec<String> },
    #[error(
        "refusing to merge: shard {shard} holds {rows} rows for its {planned} planned points ({missing} missing, {duplicated} duplicated, or out of order); move {file} away and rerun: {command}"
    )]
    WrongPoints {
        shard: ShardId,
        rows: usize,
        planned: usize,
        missing: usize,
        duplicated: usize,
        file: String,
        command: String,
    },
    #[error(
        "refusing to merge {dir}: these shard files are damaged:\n  {}\nrerun them (each damaged file is set aside and its shard recomputed):\n  {}",
        .files.join("\n  "),
        .commands.join("\n  ")
    )]
    Damaged {
        dir: String,
        /// Each file with what is wrong with it.
        files: Vec<String>,
        commands: Vec<String>,
    },
    #[error("refusing to merge: shard {shard} has a different column layout from shard {first}; rerun: {command}")]
    Layout { shard: ShardId, first: ShardId, command: String },
    /// A stage of a staged sweep has unfinished shards.
    #[error(
        "{dir}: the {stage} stage of this staged sweep is unfinished; finish it here with ipva run {spec} --out {dir}, or on SLURM with ipva slurm submit --resume {dir}, or shard by shard: {reason}"
    )]
    Unfinished { dir: String, stage: String, reason: Box<MergeError>, spec: String },
    /// The directory or its spec cannot be used.
    #[error(transparent)]
    Results(#[from] crate::results::ResultsError),
    /// Reading or writing failed.
    #[error("{}", crate::io::error_chain(.0.as_ref()))]
    Io(Cause),
}

type Result<T> = std::result::Result<T, MergeError>;

pub use crate::io::Cause;

/// A lower layer's error, or a message, as [`MergeError::Io`].
pub(crate) fn io(e: impl Into<Cause>) -> MergeError {
    MergeError::Io(e.into())
}

/// The files a merge wrote.
#[derive(Debug, Clone)]
pub struct Merged {
    pub points: PathBuf,
    pub rows: usize,
    /// `bifurcation_map.parquet` and `surfaces.parquet` for 2-D sweeps, and
    /// `spectra.parquet` when the sweep computed spectra.
    pub outputs: Vec<PathBuf>,
}

/// Merge the shards of a plain (unstaged) sweep whose results are in `dir`; staged sweeps are
/// merged by [`crate::prune::merge`], which writes with [`write_outputs`]. The shards are read a
/// bounded window at a time and `points.parquet` is written row group by row group, and the maps,
/// surfaces and spectra are computed from it read back the same way; `plan` need resolve no
/// point (`Scope::Shards(&[])`: the keys, 8 bytes a point, are all a merge checks), so memory
/// does not grow with the rows beyond a few bytes a cell.
pub fn merge_plan(plan: Plan, dir: &Path) -> Result<Merged> {
    crate::results::merged::begin(&plan, dir).map_err(io)?;
    let merged = merge_plan_outputs(plan, dir)?;
    crate::results::merged::finish(dir).map_err(io)?;
    Ok(merged)
}

/// [`merge_plan`]'s outputs, between the merge record's begin and finish.
fn merge_plan_outputs(mut plan: Plan, dir: &Path) -> Result<Merged> {
    let points = crate::results::ResultsDir::new(dir).points();
    // The spec file the shards were run from (not the copy in `dir`), for provenance.
    let first = crate::results::shards_of(&plan).file(plan.shard_ids()[0]);
    if let Some(file) = crate::io::stream::footer(&first).ok().and_then(|(_, m)| m.get("ipva.spec_file").cloned()) {
        plan.source.file = file;
    }
    let mut writer: Option<StreamWriter> = None;
    let mut rows = 0;
    let scanned = scan(&plan, dir, |batch, meta| {
        if writer.is_none() {
            let units = meta.get("ipva.units").cloned().unwrap_or_default();
            let meta = crate::results::rows::meta(&plan, "points", None, units);
            writer = Some(StreamWriter::create(&points, &batch.schema(), &meta)?);
        }
        rows += batch.num_rows();
        writer.as_mut().map_or(Ok(()), |w| w.write(&batch)).map_err(Cause::from)
    });
    if let Err(e) = scanned {
        drop(writer);
        retire_stale_points(dir);
        return Err(e);
    }
    writer.ok_or_else(|| io("a sweep without points"))?.finish().map_err(io)?;
    crate::results::merged::wrote(dir, &points).map_err(io)?;
    release_freed_memory();
    let outputs = derived_outputs(&plan, &Points::File(points.clone()), dir)?;
    release_freed_memory();
    Ok(Merged { points, rows, outputs })
}

/// Give the memory the allocator still holds after a phase of the merge back to the system
/// (glibc's `malloc_trim`). Each phase frees what it read, but glibc keeps the freed pages of
/// its arenas, so one phase's high-water mark would be carried into the next phase's peak.
fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free pages to the system; no live allocation moves.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// The outputs computed from the points table: for 2-D sweeps the map and the surfaces, the
/// limit curves, the spectra; each recorded in the merge record once written.
fn derived_outputs(plan: &Plan, source: &Points, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut outputs = if plan.axes.len() == 2 { maps::write(plan, source, dir)? } else { Vec::new() };
    outputs.extend(boundaries::write(dir).map_err(io)?);
    outputs.extend(limit_curves(plan, dir)?);
    outputs.extend(spectra::write(plan, source, dir).map_err(io)?);
    for path in &outputs {
        crate::results::merged::wrote(dir, path).map_err(io)?;
    }
    Ok(outputs)
}

/// After a refused merge, an earlier `points.parquet` no longer describes the shards: move it
/// to `points.parquet.stale` (no reader takes it for results) and say so.
pub fn retire_stale_points(dir: &Path) {
    let points = crate::results::ResultsDir::new(dir).points();
    if !points.exists() {
        return;
    }
    let stale = crate::results::ResultsDir::new(dir).stale_points();
    match std::fs::rename(&points, &stale) {
        Ok(()) => eprintln!(
            "[ipva] the earlier {} does not match the shards any more: moved it to {}",
            points.display(),
            stale.display()
        ),
        Err(e) => eprintln!("[ipva] could not move the outdated {} away: {e}", points.display()),
    }
}

/// Everything a merge writes from the final points table (one row per grid point).
pub fn write_outputs(plan: &Plan, all: &RecordBatch, units: String, dir: &Path) -> Result<Merged> {
    let points = crate::results::ResultsDir::new(dir).points();
    let meta = crate::results::rows::meta(plan, "points", None, units);
    table::write(&points, all, &meta).map_err(io)?;
    crate::results::merged::wrote(dir, &points).map_err(io)?;
    let outputs = derived_outputs(plan, &Points::Memory(all), dir)?;
    Ok(Merged { points, rows: all.num_rows(), outputs })
}

/// The rows of every shard of `plan` (a whole sweep, or one stage of a pruned one), checked
/// and joined in plan order, with their units and the spec file they were run from.
pub fn collect(plan: &Plan, dir: &Path) -> Result<(RecordBatch, String, Option<String>)> {
    let mut batches = Vec::new();
    let (mut units, mut spec_file) = (String::new(), None);
    scan(plan, dir, |batch, meta| {
        if batches.is_empty() {
            spec_file = meta.get("ipva.spec_file").cloned();
        }
        units = meta.get("ipva.units").cloned().unwrap_or_default();
        batches.push(batch);
        Ok(())
    })?;
    let schema = batches.first().map(RecordBatch::schema).ok_or_else(|| io("a sweep without points"))?;
    let all = crate::arrow::compute::concat_batches(&schema, &batches).map_err(io)?;
    Ok((all, units, spec_file))
}

/// Check every shard of `plan` in plan order and hand each good one's rows to `take`, until
/// the first problem; then go on checking (reading nothing more into `take`) so that the
/// refusal names every shard at fault: foreign files, damaged ones, missing ones, rows that are
/// not the planned points, a column layout unlike the first shard's.
fn scan(
    plan: &Plan,
    dir: &Path,
    mut take: impl FnMut(RecordBatch, &Meta) -> std::result::Result<(), Cause>,
) -> Result<()> {
    let shards_dir = crate::results::shards_of(plan);
    let expected = plan.shard_ids();
    let wanted: HashSet<ShardId> = expected.iter().copied().collect();
    let mut present: HashSet<ShardId> = HashSet::new();
    let mut foreign = Vec::new();
    let entries = std::fs::read_dir(&shards_dir).map_or_else(
        |_| Vec::new(),
        |d| d.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect(),
    );
    let mut names: Vec<String> =
        entries.into_iter().filter(|n| n.ends_with(".parquet") && !n.starts_with(".tmp")).collect();
    names.sort();
    for name in names {
        let Some(id) = ShardId::from_file_name(&name) else {
            continue;
        };
        if wanted.contains(&id) {
            present.insert(id);
            continue;
        }
        let path = shards_dir.join(&name);
        let (_, meta) = crate::io::stream::footer(&path).map_err(io)?;
        let hash = meta.get("ipva.spec_hash").map_or("none", |h| h.as_str());
        let from = meta.get("ipva.spec_file").map_or("?", |f| f.as_str());
        foreign.push(format!("{} (spec hash {hash}, from spec file {from})", path.display()));
    }
    let mut damaged = Vec::new();
    let mut wrong: Option<MergeError> = None;
    let mut schema: Option<(ShardId, crate::arrow::datatypes::SchemaRef)> = None;
    let to_read: Vec<ShardId> = expected.iter().copied().filter(|id| present.contains(id)).collect();
    for window in read_windows(plan, &to_read) {
        // Read and verify a window of shards in parallel, then take them in plan order: the
        // output is the same as one shard at a time, and the window bounds the rows held at
        // once. (Taking one window while reading the next gained nothing on two cores.)
        let verdicts: Vec<(ShardId, PathBuf, FileVerdict)> = window
            .par_iter()
            .map(|&id| {
                let path = shards_dir.file(id);
                let verdict = verify::shard(plan, id, &path);
                (id, path, verdict)
            })
            .collect();
        for (id, path, verdict) in verdicts {
            match verdict {
                FileVerdict::Good(batch, meta) => {
                    if let Err(e) = check_points(plan, id, &batch, dir) {
                        wrong.get_or_insert(e);
                    }
                    match &schema {
                        None => schema = Some((id, batch.schema())),
                        Some((first, s)) if *s != batch.schema() => {
                            let command = rerun_command(dir, plan.stage.as_deref(), id);
                            wrong.get_or_insert(MergeError::Layout { shard: id, first: *first, command });
                        }
                        Some(_) => {}
                    }
                    if wrong.is_none() && damaged.is_empty() && foreign.is_empty() && present.len() == expected.len() {
                        take(batch, &meta).map_err(MergeError::Io)?;
                    }
                }
                FileVerdict::Foreign { hash, from } => {
                    foreign.push(format!("{} (spec hash {hash}, from spec file {from})", path.display()));
                }
                FileVerdict::Damaged(why) => damaged.push((id, format!("{}: {why}", path.display()))),
            }
        }
    }
    if !damaged.is_empty() && foreign.is_empty() {
        return Err(MergeError::Damaged {
            dir: dir.display().to_string(),
            commands: damaged.iter().map(|(id, _)| rerun_command(dir, plan.stage.as_deref(), *id)).collect(),
            files: damaged.into_iter().map(|(_, f)| f).collect(),
        });
    }
    if !foreign.is_empty() {
        return Err(MergeError::ForeignShards {
            dir: dir.display().to_string(),
            spec: crate::results::ResultsDir::new(dir).spec_copy().display().to_string(),
            hash: plan.hash_hex(),
            files: foreign,
        });
    }
    let missing: Vec<ShardId> = expected.iter().copied().filter(|id| !present.contains(id)).collect();
    if !missing.is_empty() {
        return Err(MergeError::MissingShards {
            dir: dir.display().to_string(),
            total: expected.len(),
            commands: missing.iter().map(|id| rerun_command(dir, plan.stage.as_deref(), *id)).collect(),
            missing,
        });
    }
    wrong.map_or(Ok(()), Err)
}

/// Rows a merge reads ahead at most (the shards of one parallel window), unless a single shard
/// holds more: a few tens of MB of the widest rows.
const READ_AHEAD_ROWS: usize = 4096;
/// Shards per parallel window at most, so that a window of tiny shards stays short too.
const READ_AHEAD_SHARDS: usize = 64;

/// `ids` cut into consecutive windows of at most [`READ_AHEAD_SHARDS`] shards and (unless one
/// shard alone is larger) [`READ_AHEAD_ROWS`] planned rows.
fn read_windows<'a>(plan: &Plan, ids: &'a [ShardId]) -> Vec<&'a [ShardId]> {
    let mut windows = Vec::new();
    let (mut start, mut rows) = (0, 0);
    for (k, &id) in ids.iter().enumerate() {
        let n = plan.shard_len(id);
        if k > start && (rows + n > READ_AHEAD_ROWS || k - start >= READ_AHEAD_SHARDS) {
            windows.push(&ids[start..k]);
            (start, rows) = (k, 0);
        }
        rows += n;
    }
    if start < ids.len() {
        windows.push(&ids[start..]);
    }
    windows
}

/// Trace and write the limit-point curves when `[method]` asks for them.
fn limit_curves(plan: &Plan, dir: &Path) -> Result<Option<PathBuf>> {
    let Some(c) = plan.method.limit_curves else {
        return Ok(None);
    };
    // Every parameter but the two of the plane is fixed, so any point serves as the base.
    let first = plan.point(0).map_err(io)?;
    let base = &first.config.params;
    let settings =
        moments::CurveSettings { x_range: c.x_range, y_range: c.y_range, step: c.step, ..Default::default() };
    let what = |e: moments::MomentError| io(format!("limit curves of {} and {}: {e}", c.x, c.y));
    let curves = moments::limit_curves(base, c.x, c.y, &settings).map_err(what)?;
    let path = crate::results::ResultsDir::new(dir).limit_curves();
    moments::output::write_curves(&path, base, &curves).map_err(what)?;
    Ok(Some(path))
}

/// A shard holds exactly its planned points, each once, in order.
fn check_points(plan: &Plan, id: ShardId, batch: &RecordBatch, dir: &Path) -> Result<()> {
    let keys = table::column::<UInt64Array>(batch, "key_u64").map_err(io)?;
    let got: Vec<u64> = keys.values().to_vec();
    let want: Vec<u64> = plan.shard_keys(id).map(|(_, key)| key).collect();
    if got != want {
        let missing = want.iter().filter(|k| !got.contains(k)).count();
        let mut sorted = got.clone();
        sorted.sort_unstable();
        sorted.dedup();
        return Err(MergeError::WrongPoints {
            shard: id,
            rows: got.len(),
            planned: want.len(),
            missing,
            duplicated: got.len() - sorted.len(),
            file: crate::results::shards_of(plan).file(id).display().to_string(),
            command: rerun_command(dir, plan.stage.as_deref(), id),
        });
    }
    Ok(())
}
