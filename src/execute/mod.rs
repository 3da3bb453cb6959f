//! The executor: it runs the shards of a plan (a whole sweep, or one stage of a staged one),
//! whatever evaluates its points ([`crate::evaluate`]). Each point of a shard is evaluated and
//! checkpointed atomically as a one-row Parquet file (left to the page cache: a killed run keeps
//! it, a crash of the machine at worst costs its recomputation); when every point is done the
//! rows are joined into the shard file (flushed to disk, atomic rename) and the checkpoints
//! removed. A killed shard, rerun with the
//! same command, finds its checkpoints and computes only the points that have none. Because a
//! point's random streams depend only on (seed, point key, realization), resumed results are
//! bit-identical. Its guards ([`integrity`]: damaged files, non-finite realizations) and its
//! progress reporting ([`progress`]) are beside it; the files it writes are read through
//! [`crate::results`].

pub mod integrity;
pub mod progress;

use std::path::PathBuf;
use std::time::Instant;

use crate::arrow::record_batch::RecordBatch;
use crate::ensemble::sequential::Tally;
use crate::evaluate::{self, Failure};
use crate::io::{self, table};
use crate::results::rows;
use crate::results::verify::{self, FileVerdict};
use crate::results::{Cause, DoneMarker, NonFinite, ResultsError};
use crate::shard::ShardId;
use crate::sweep_spec::Plan;
use progress::SweepReporter;

/// Why a shard cannot run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExecuteError {
    /// The results directory cannot be used for this plan.
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error("{file} exists but was not written for this spec (hash {hash}); move it away and rerun")]
    ForeignFile { file: String, hash: String },
    /// Another run holds the shard's lock.
    #[error(
        "{label}: not run, another run of this shard is in progress ({holder}; lock {file}). Wait for it to finish (ipva status {dir}) or stop it"
    )]
    Busy { label: String, holder: String, file: String, dir: String },
    /// Points could not be evaluated (the others were checkpointed); the shard's `.failed`
    /// marker lists every failure.
    #[error("{label}: {message}")]
    PointFailed { label: String, shard: ShardId, point: usize, message: String },
    /// Shards of the plan failed (each said why as it failed); the others' results are kept.
    #[error(
        "{stage}{failed} of {total} shards{range} failed ({list}); fix the cause, then rerun the same command (finished points are kept)",
        list = .shards.join(", ")
    )]
    ShardsFailed { stage: String, failed: usize, total: usize, range: &'static str, shards: Vec<String> },
    /// Stopped by a signal between points; see [`Interrupted`].
    #[error(transparent)]
    Interrupted(#[from] Interrupted),
    /// Reading or writing failed, or a file changed under the run.
    #[error("{}", crate::io::error_chain(.0.as_ref()))]
    Io(Cause),
}

type Result<T> = std::result::Result<T, ExecuteError>;

/// A lower layer's error, or a message, as [`ExecuteError::Io`].
fn io_error(e: impl Into<Cause>) -> ExecuteError {
    ExecuteError::Io(e.into())
}

/// What running a shard did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardRun {
    pub id: ShardId,
    /// The shard file was already complete.
    pub already_done: bool,
    pub resumed: usize,
    pub computed: usize,
}

fn paths(plan: &Plan, id: ShardId) -> (PathBuf, PathBuf, PathBuf) {
    let dir = crate::results::shards_of(plan);
    (dir.file(id), dir.checkpoints(id), dir.failed_marker(id))
}

/// A shard run stopped by a signal between points or chunks: every checkpoint is whole, the
/// point in progress was abandoned. `main` exits with 128 + signal.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{label}: stopped by {} with {checkpointed} of {total} points checkpointed; the point in progress was abandoned. Rerun the same command (or resubmit the task) to compute only the missing points",
    crate::cancel::signal_name(*.signal)
)]
pub struct Interrupted {
    pub label: String,
    pub signal: i32,
    pub checkpointed: usize,
    pub total: usize,
}

/// The current time as `YYYY-MM-DD HH:MM:SS UTC` (civil-from-days, H. Hinnant).
pub(crate) fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rest) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC", rest / 3600, rest / 60 % 60, rest % 60)
}

/// Stop a shard run: leave the `.stopped` marker and return the error.
fn interrupted(plan: &Plan, id: ShardId, label: &str, checkpointed: usize) -> ExecuteError {
    let signal = crate::cancel::signal().unwrap_or(signal_hook::consts::SIGTERM);
    let total = plan.shard_points(id).len();
    let var = |name: &str| std::env::var(name).ok();
    let job = match (var("SLURM_ARRAY_JOB_ID"), var("SLURM_ARRAY_TASK_ID"), var("SLURM_JOB_ID")) {
        (Some(a), Some(t), _) => format!(" in SLURM task {a}_{t}"),
        (_, _, Some(j)) => format!(" in SLURM job {j}"),
        _ => String::new(),
    };
    let text = format!(
        "stopped by {}{job} at {} with {checkpointed} of {total} points checkpointed\n",
        crate::cancel::signal_name(signal),
        utc_now()
    );
    let marker = crate::results::shards_of(plan).stopped_marker(id);
    if let Err(e) = io::atomic::write(&marker, text.as_bytes()) {
        eprintln!("[ipva] {label}: could not write {}: {e:#}", marker.display());
    }
    ExecuteError::Interrupted(Interrupted { label: label.to_string(), signal, checkpointed, total })
}

/// Run one shard, resuming from its checkpoints, under the shard's lock: a second run of the
/// same shard refuses at once, a lock left by a dead run is removed. A run that fails on
/// reading or writing (a full disk, a file size limit) leaves the `.failed` marker.
pub fn run_shard(plan: &Plan, id: ShardId) -> Result<ShardRun> {
    let label = format!("{} shard {id}", plan.name);
    let dir = crate::results::shards_of(plan);
    std::fs::create_dir_all(&dir).map_err(|e| io_error(format!("creating {}: {e}", dir.display())))?;
    let lock_file = dir.lock(id);
    let _lock = crate::lock::acquire(&lock_file, &utc_now()).map_err(|e| match e {
        crate::lock::LockError::Held { file, holder, .. } => ExecuteError::Busy {
            label: label.clone(),
            holder: holder.to_string(),
            file: file.display().to_string(),
            dir: plan.out_dir.display().to_string(),
        },
        e @ crate::lock::LockError::Io { .. } => io_error(e),
    })?;
    integrity::remove_stale_temps(plan, id, &label);
    let marker = dir.stopped_marker(id);
    crate::cancel::on_second_signal(Some(crate::cancel::LastWords { marker, remove: vec![lock_file.clone()] }));
    let result = run_locked(plan, id, &label);
    crate::cancel::on_second_signal(None);
    if let Err(ExecuteError::Io(e)) = &result {
        let failed = dir.failed_marker(id);
        let text = format!("{label}: stopped by an error at {}: {e:#}\n", utc_now());
        if let Err(w) = io::atomic::write(&failed, text.as_bytes()) {
            eprintln!("[ipva] {label}: could not write {}: {w:#}", failed.display());
        }
    }
    result
}

fn run_locked(plan: &Plan, id: ShardId, label: &str) -> Result<ShardRun> {
    let label = label.to_string();
    let (file, ckpt, failed) = paths(plan, id);
    if file.exists() {
        match verify::shard(plan, id, &file) {
            FileVerdict::Good(..) => {
                eprintln!("[ipva] {label}: already complete ({})", file.display());
                return Ok(ShardRun { id, already_done: true, resumed: 0, computed: 0 });
            }
            FileVerdict::Foreign { .. } => {
                return Err(ExecuteError::ForeignFile { file: file.display().to_string(), hash: plan.hash_hex() });
            }
            FileVerdict::Damaged(why) => integrity::set_aside(&file, &label, &why).map_err(io_error)?,
        }
    }
    std::fs::create_dir_all(&ckpt).map_err(|e| io_error(format!("creating {}: {e}", ckpt.display())))?;
    // Running again: an earlier stop no longer describes the shard.
    let _ = std::fs::remove_file(crate::results::shards_of(plan).stopped_marker(id));
    let points = plan.shard_points(id);
    let shards = crate::results::shards_of(plan);
    let checkpoint = |p: &crate::sweep_spec::PlannedPoint| shards.checkpoint(id, p.index, p.key);
    let todo: Vec<_> =
        points.iter().filter(|p| !integrity::checkpoint_usable(plan, &checkpoint(p), p, &label)).collect();
    let resumed = points.len() - todo.len();
    let evaluator = evaluate::for_plan(plan);
    let reporter = SweepReporter::new(&label, todo.len() as u64, evaluator.realizations_per_point(plan));
    let mut tally = Tally::default();
    if resumed > 0 {
        reporter.note(&format!(
            "resuming: {resumed} of {} points already checkpointed, computing {}",
            points.len(),
            todo.len()
        ));
    }
    let mut failures = Vec::new();
    // This run's rows, kept for the join: reading back the checkpoints just written cost as
    // much as writing them (a Parquet footer, its schema and a column reader per column).
    let mut fresh = Fresh::new();
    // Points that depend on each other (a WPI line) are evaluated together first.
    let mut together = evaluator.evaluate_lines(plan, points, &todo, &reporter);
    for (done, p) in todo.iter().enumerate() {
        if crate::cancel::requested() {
            reporter.finish();
            return Err(interrupted(plan, id, &label, resumed + done));
        }
        let started = Instant::now();
        let (result, how) = match together.as_mut().and_then(|t| t.remove(&p.index)) {
            Some(result) => (result, "computed with its line".to_string()),
            None => {
                let result = evaluator.evaluate(plan, p, &reporter);
                (result, format!("computed in {:.2} s", started.elapsed().as_secs_f64()))
            }
        };
        let evaluated = match result {
            Ok(evaluated) => evaluated,
            Err(Failure::Cancelled) => {
                reporter.finish();
                return Err(interrupted(plan, id, &label, resumed + done));
            }
            Err(Failure::Point(e)) => {
                // Keep going: the other points' results are worth keeping.
                let message = format!("point {} (key {:016x}){}: {e}", p.index, p.key, plan.describe(p));
                reporter.note(&format!("failed: {message}"));
                failures.push((p.index, message));
                continue;
            }
            Err(Failure::Io(e)) => return Err(io_error(e)),
        };

        let t = evaluated.row;
        let units = t.units_json();
        let meta = rows::meta(plan, "checkpoint", Some(id), units.clone());
        let batch = t.finish().map_err(io_error)?;
        if let Some(e) = integrity::too_many_non_finite(plan, &batch) {
            let message = format!("point {} (key {:016x}){}: {e}", p.index, p.key, plan.describe(p));
            reporter.note(&format!("failed: {message}"));
            failures.push((p.index, message));
            continue;
        }
        table::write_checkpoint(&checkpoint(p), &batch, &meta).map_err(io_error)?;
        if let Some((used, outcome)) = evaluated.sequential {
            reporter.realizations_skipped(outcome.cap - used);
            tally.add(used, &outcome);
        }
        reporter.point_done(&format!(
            "index {} key {:016x} {how}: {}{}",
            p.index,
            p.key,
            evaluated.summary,
            integrity::non_finite_note(&batch),
        ));
        fresh.insert(p.index, (batch, units));
    }
    if let Some(line) = tally.line() {
        reporter.note(&line);
    }
    if let Some((point, first)) = failures.first().cloned() {
        reporter.finish();
        let all: Vec<&str> = failures.iter().map(|(_, m)| m.as_str()).collect();
        io::atomic::write(&failed, all.join("\n").as_bytes()).map_err(io_error)?;
        return Err(ExecuteError::PointFailed {
            label,
            shard: id,
            point,
            message: format!("{} of {} points failed; first: {first}", failures.len(), points.len()),
        });
    }
    reporter.finish();
    join_checkpoints(plan, id, fresh)?;
    let _ = std::fs::remove_file(&failed);
    Ok(ShardRun { id, already_done: false, resumed, computed: todo.len() })
}

/// Run every shard of `plan` in order (a whole sweep, or one stage of a staged one). A failed
/// shard does not cost the others their results: all are tried, then the failures are
/// reported together; a signal stops at once. A shard that another live run holds is left to
/// it, and once this run has done the rest it waits for that run to let go: then the shard is
/// done (or, if that run died or failed, it is resumed here), so that two runs into one
/// directory both end with every shard done and either may merge.
pub fn run_all_shards(plan: &Plan) -> Result<()> {
    let mut failed = Vec::new();
    let mut held = Vec::new();
    for id in plan.shard_ids() {
        match run_shard(plan, id) {
            Ok(_) => {}
            Err(e @ ExecuteError::Interrupted(_)) => return Err(e),
            Err(ExecuteError::Busy { label, holder, .. }) => {
                eprintln!(
                    "[ipva] {label}: left to the run that holds it ({holder}); waiting for it once the rest is done"
                );
                held.push(id);
            }
            Err(e) => {
                eprintln!("Error: {e:#}");
                failed.push(id.to_string());
            }
        }
    }
    for id in held {
        loop {
            wait_for_lock(plan, id)?;
            match run_shard(plan, id) {
                Ok(_) => break,
                Err(e @ ExecuteError::Interrupted(_)) => return Err(e),
                // Taken again by a third run between the two looks: wait again.
                Err(ExecuteError::Busy { .. }) => continue,
                Err(e) => {
                    eprintln!("Error: {e:#}");
                    failed.push(id.to_string());
                    break;
                }
            }
        }
    }
    if failed.is_empty() {
        return Ok(());
    }
    let stage = plan.stage.as_ref().map(|s| format!("{s} stage: ")).unwrap_or_default();
    Err(ExecuteError::ShardsFailed { stage, failed: failed.len(), total: plan.shards.len(), range: "", shards: failed })
}

/// How often a run waiting for another run's shard looks at its lock.
const LOCK_POLL: std::time::Duration = std::time::Duration::from_millis(250);

/// Wait until no live run holds shard `id`'s lock (a lock whose run is gone counts as free:
/// the next run removes it); a signal stops the wait.
fn wait_for_lock(plan: &Plan, id: ShardId) -> Result<()> {
    let lock = crate::results::shards_of(plan).lock(id);
    while let Some((_, liveness)) = crate::lock::state(&lock) {
        if liveness == crate::lock::Liveness::Dead {
            break;
        }
        if crate::cancel::requested() {
            // The shard is the other run's: no marker of this run's stop goes beside it.
            let signal = crate::cancel::signal().unwrap_or(signal_hook::consts::SIGTERM);
            let (label, total) = (format!("{} shard {id}", plan.name), plan.shard_points(id).len());
            return Err(ExecuteError::Interrupted(Interrupted { label, signal, checkpointed: 0, total }));
        }
        std::thread::sleep(LOCK_POLL);
    }
    Ok(())
}

/// Run the shards `ids` in turn, as one SLURM task of `--shards-per-task` does: a shard that
/// another run holds (an earlier task still running it) is left to that run; a failed shard does
/// not stop the others, and the failures are reported together; a signal stops at once.
pub fn run_shard_range(plan: &Plan, ids: &[ShardId]) -> Result<()> {
    let mut failed = Vec::new();
    for &id in ids {
        match run_shard(plan, id) {
            Ok(_) => {}
            Err(e @ ExecuteError::Interrupted(_)) => return Err(e),
            Err(ExecuteError::Busy { label, holder, .. }) => {
                eprintln!("[ipva] {label}: left to the run that holds it ({holder})");
            }
            Err(e) => {
                eprintln!("Error: {e:#}");
                failed.push(id.to_string());
            }
        }
    }
    if failed.is_empty() {
        return Ok(());
    }
    Err(ExecuteError::ShardsFailed {
        stage: String::new(),
        failed: failed.len(),
        total: ids.len(),
        range: " of this range",
        shards: failed,
    })
}

/// The rows a run computed and checkpointed, by point index, with their units (`ipva.units`).
type Fresh = std::collections::HashMap<usize, (RecordBatch, String)>;

/// Join a shard's points into its shard file, then remove their checkpoints: the rows this run
/// computed (`fresh`, each the batch its checkpoint was written from) and the checkpoints of
/// the others, read back and checked.
fn join_checkpoints(plan: &Plan, id: ShardId, mut fresh: Fresh) -> Result<()> {
    let (file, ckpt, _) = paths(plan, id);
    let mut batches = Vec::new();
    let mut units = String::new();
    for p in plan.shard_points(id) {
        if let Some((batch, its_units)) = fresh.remove(&p.index) {
            units = its_units;
            batches.push(batch);
            continue;
        }
        let path = crate::results::shards_of(plan).checkpoint(id, p.index, p.key);
        let (batch, meta) = match verify::checkpoint(plan, &path, p) {
            FileVerdict::Good(batch, meta) => (batch, meta),
            FileVerdict::Foreign { hash, .. } => {
                return Err(io_error(format!(
                    "{} was written for spec hash {hash}, not this one; rerun the same command to recompute it",
                    path.display()
                )));
            }
            FileVerdict::Damaged(why) => {
                return Err(io_error(format!(
                    "{} was damaged after it was written: {why}; rerun the same command to recompute it",
                    path.display()
                )));
            }
        };
        units = meta.get("ipva.units").cloned().unwrap_or_default();
        batches.push(batch);
    }
    let schema = batches[0].schema();
    if let Some(bad) = batches.iter().position(|b| b.schema() != schema) {
        return Err(io_error(format!(
            "checkpoint of point {} has a different column layout; remove {} and rerun",
            plan.shard_points(id)[bad].index,
            ckpt.display()
        )));
    }
    let joined = crate::arrow::compute::concat_batches(&schema, &batches).map_err(io_error)?;
    let mut meta = rows::meta(plan, "shard", Some(id), units);
    // For `ipva status`, which reads only the footer of a finished shard.
    let non_finite = NonFinite::of_batch(&joined);
    meta.insert(crate::results::NON_FINITE_KEY.into(), non_finite.to_meta());
    table::write_uncompressed(&file, &joined, &meta).map_err(io_error)?;
    let size = std::fs::metadata(&file).map_err(|e| io_error(format!("reading {}: {e}", file.display())))?.len();
    let marker = DoneMarker { hash: plan.hash_hex(), rows: joined.num_rows() as u64, size, non_finite };
    io::atomic::write(&crate::results::shards_of(plan).done_marker(id), marker.to_text().as_bytes())
        .map_err(io_error)?;
    std::fs::remove_dir_all(&ckpt).map_err(|e| io_error(format!("removing {}: {e}", ckpt.display())))?;
    Ok(())
}
