//! Running shards: each point of a shard is evaluated and checkpointed atomically as a
//! one-row Parquet file; when every point is done the checkpoints are joined into the shard
//! file (atomic rename) and removed. A killed shard, rerun with the same command, finds its
//! checkpoints and computes only the points that have none. Because a point's random streams
//! depend only on (seed, point key, realization), resumed results are bit-identical.
//!
//! The results directory holds a copy of the spec (`spec.toml`), so that `merge` and
//! `status` need nothing but the directory, and so that a second spec cannot silently write
//! into another's results.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;

use crate::ensemble::sequential::Tally;
use crate::evaluate::{self, Failure};
use crate::integrity::{NON_FINITE_KEY, NonFinite};
use crate::io::{self, table};
use crate::progress::SweepReporter;
use crate::results::rows;
use crate::results::verify::{self, FileVerdict};
use crate::shard::{self, ShardId};
use crate::sweep_spec::Plan;

/// Why a shard cannot run, or a results directory cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    #[error(
        "{dir} holds results of a different sweep (spec hash {stored}, from {copy}); this spec ({file}) has hash {hash}. Use another --out DIR, or move {dir} away"
    )]
    DifferentSweep { dir: String, stored: String, copy: String, file: String, hash: String },
    #[error("{dir} is not an ipva results directory: {copy} is missing")]
    NotResults { dir: String, copy: String },
    #[error("cannot read the spec copy {copy} of the results directory {dir}: {reason}")]
    UnreadableSpec { dir: String, copy: String, reason: String },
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
    #[error(transparent)]
    Spec(#[from] crate::sweep_spec::SpecError),
    /// Stopped by a signal between points; see [`Interrupted`].
    #[error(transparent)]
    Interrupted(#[from] Interrupted),
    /// Reading or writing failed.
    #[error(transparent)]
    Io(#[from] anyhow::Error),
}

type Result<T> = std::result::Result<T, SweepError>;

/// The command that (re)runs one shard of the sweep whose results are in `out_dir`.
pub fn rerun_command(out_dir: &Path, id: ShardId) -> String {
    format!(
        "ipva run {} --out {} --shard {id}",
        crate::results::ResultsDir::new(out_dir).spec_copy().display(),
        out_dir.display()
    )
}

/// Create the results directory and store the spec in it, or check that the one stored
/// there is the same sweep (same hash).
pub fn prepare_out_dir(plan: &Plan) -> Result<()> {
    let dir = &plan.out_dir;
    std::fs::create_dir_all(crate::results::shards_of(plan).path())
        .with_context(|| format!("creating the results directory {}", dir.display()))?;
    let copy = crate::results::ResultsDir::new(dir).spec_copy();
    if copy.exists() {
        let stored = stored_plan(dir)?;
        if stored.hash != plan.hash {
            return Err(SweepError::DifferentSweep {
                dir: dir.display().to_string(),
                stored: stored.hash_hex(),
                copy: copy.display().to_string(),
                file: plan.source.file.clone(),
                hash: plan.hash_hex(),
            });
        }
        return Ok(());
    }
    Ok(io::atomic::write(&copy, plan.source.text.as_bytes())?)
}

/// The plan stored in a results directory, with its output directory set to it.
pub fn stored_plan(dir: &Path) -> Result<Plan> {
    let copy = crate::results::ResultsDir::new(dir).spec_copy();
    let text = std::fs::read_to_string(&copy).map_err(|e| {
        let (dir, copy) = (dir.display().to_string(), copy.display().to_string());
        match e.kind() {
            std::io::ErrorKind::NotFound => SweepError::NotResults { dir, copy },
            _ => SweepError::UnreadableSpec { dir, copy, reason: e.to_string() },
        }
    })?;
    let mut plan = Plan::from_text(&copy.display().to_string(), &text)?;
    plan.out_dir = dir.to_path_buf();
    Ok(plan)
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
fn interrupted(plan: &Plan, id: ShardId, label: &str, checkpointed: usize) -> SweepError {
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
    SweepError::Interrupted(Interrupted { label: label.to_string(), signal, checkpointed, total })
}

impl SweepError {
    /// For the CLI edge: an interruption stays an [`Interrupted`] that `main` can recognize
    /// (to exit with 128 + signal); everything else is wrapped as it is.
    pub fn into_anyhow(self) -> anyhow::Error {
        match self {
            SweepError::Interrupted(i) => anyhow::Error::new(i),
            other => anyhow::Error::new(other),
        }
    }
}

/// Run one shard, resuming from its checkpoints, under the shard's lock: a second run of the
/// same shard refuses at once, a lock left by a dead run is removed. A run that fails on
/// reading or writing (a full disk, a file size limit) leaves the `.failed` marker.
pub fn run_shard(plan: &Plan, id: ShardId) -> Result<ShardRun> {
    let label = format!("{} shard {id}", plan.name);
    let dir = crate::results::shards_of(plan);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let lock_file = dir.lock(id);
    let _lock = crate::lock::acquire(&lock_file, &utc_now()).map_err(|e| match e {
        crate::lock::LockError::Held { file, holder, .. } => SweepError::Busy {
            label: label.clone(),
            holder: holder.to_string(),
            file: file.display().to_string(),
            dir: plan.out_dir.display().to_string(),
        },
        crate::lock::LockError::Io(e) => SweepError::Io(e),
    })?;
    crate::integrity::remove_stale_temps(plan, id, &label);
    let marker = dir.stopped_marker(id);
    crate::cancel::on_second_signal(Some(crate::cancel::LastWords { marker, remove: vec![lock_file.clone()] }));
    let result = run_locked(plan, id, &label);
    crate::cancel::on_second_signal(None);
    if let Err(SweepError::Io(e)) = &result {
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
                return Err(SweepError::ForeignFile { file: file.display().to_string(), hash: plan.hash_hex() });
            }
            FileVerdict::Damaged(why) => crate::integrity::set_aside(&file, &label, &why)?,
        }
    }
    std::fs::create_dir_all(&ckpt).with_context(|| format!("creating {}", ckpt.display()))?;
    // Running again: an earlier stop no longer describes the shard.
    let _ = std::fs::remove_file(crate::results::shards_of(plan).stopped_marker(id));
    let points = plan.shard_points(id);
    let checkpoint = |p: &crate::sweep_spec::PlannedPoint| ckpt.join(shard::checkpoint_file(p.index, p.key));
    let todo: Vec<_> =
        points.iter().filter(|p| !crate::integrity::checkpoint_usable(plan, &checkpoint(p), p, &label)).collect();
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
            Err(Failure::Io(e)) => return Err(SweepError::Io(e)),
        };

        let t = evaluated.row;
        let meta = rows::meta(plan, "checkpoint", Some(id), t.units_json());
        let batch = t.finish()?;
        if let Some(e) = crate::integrity::too_many_non_finite(plan, &batch) {
            let message = format!("point {} (key {:016x}){}: {e}", p.index, p.key, plan.describe(p));
            reporter.note(&format!("failed: {message}"));
            failures.push((p.index, message));
            continue;
        }
        table::write_uncompressed(&checkpoint(p), &batch, &meta)?;
        if let Some((used, outcome)) = evaluated.sequential {
            reporter.realizations_skipped(outcome.cap - used);
            tally.add(used, &outcome);
        }
        reporter.point_done(&format!(
            "index {} key {:016x} {how}: {}{}",
            p.index,
            p.key,
            evaluated.summary,
            crate::integrity::non_finite_note(&batch),
        ));
    }
    if let Some(line) = tally.line() {
        reporter.note(&line);
    }
    if let Some((point, first)) = failures.first().cloned() {
        reporter.finish();
        let all: Vec<&str> = failures.iter().map(|(_, m)| m.as_str()).collect();
        io::atomic::write(&failed, all.join("\n").as_bytes())?;
        return Err(SweepError::PointFailed {
            label,
            shard: id,
            point,
            message: format!("{} of {} points failed; first: {first}", failures.len(), points.len()),
        });
    }
    reporter.finish();
    join_checkpoints(plan, id)?;
    let _ = std::fs::remove_file(&failed);
    Ok(ShardRun { id, already_done: false, resumed, computed: todo.len() })
}

/// Run every shard of `plan` in order (a whole sweep, or one stage of a pruned one). A failed
/// shard does not cost the others their results: all are tried, then the failures are
/// reported together; a signal stops at once.
pub fn run_all_shards(plan: &Plan) -> Result<()> {
    let mut failed = Vec::new();
    for id in plan.shard_ids() {
        match run_shard(plan, id) {
            Ok(_) => {}
            Err(e @ SweepError::Interrupted(_)) => return Err(e),
            Err(e) => {
                eprintln!("Error: {e:#}");
                failed.push(id.to_string());
            }
        }
    }
    if failed.is_empty() {
        return Ok(());
    }
    let stage = plan.stage.map(|s| format!("{s} stage: ")).unwrap_or_default();
    Err(SweepError::Io(anyhow::anyhow!(
        "{stage}{} of {} shards failed ({}); fix the cause, then rerun the same command (finished points are kept)",
        failed.len(),
        plan.shards.len(),
        failed.join(", ")
    )))
}

/// Run the shards `ids` in turn, as one SLURM task of `--shards-per-task` does: a shard that
/// another run holds (an earlier task still running it) is left to that run; a failed shard does
/// not stop the others, and the failures are reported together; a signal stops at once.
pub fn run_shard_range(plan: &Plan, ids: &[ShardId]) -> Result<()> {
    let mut failed = Vec::new();
    for &id in ids {
        match run_shard(plan, id) {
            Ok(_) => {}
            Err(e @ SweepError::Interrupted(_)) => return Err(e),
            Err(SweepError::Busy { label, holder, .. }) => {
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
    Err(SweepError::Io(anyhow::anyhow!(
        "{} of {} shards of this range failed ({}); fix the cause, then rerun the same command (finished points are kept)",
        failed.len(),
        ids.len(),
        failed.join(", ")
    )))
}

/// Join a shard's checkpoints into its shard file, then remove them.
fn join_checkpoints(plan: &Plan, id: ShardId) -> Result<()> {
    let (file, ckpt, _) = paths(plan, id);
    let mut batches = Vec::new();
    let mut units = String::new();
    for p in plan.shard_points(id) {
        let path = ckpt.join(shard::checkpoint_file(p.index, p.key));
        let (batch, meta) = match verify::checkpoint(plan, &path, p) {
            FileVerdict::Good(batch, meta) => (batch, meta),
            FileVerdict::Foreign { hash, .. } => {
                return Err(SweepError::Io(anyhow::anyhow!(
                    "{} was written for spec hash {hash}, not this one; rerun the same command to recompute it",
                    path.display()
                )));
            }
            FileVerdict::Damaged(why) => {
                return Err(SweepError::Io(anyhow::anyhow!(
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
        return Err(SweepError::Io(anyhow::anyhow!(
            "checkpoint of point {} has a different column layout; remove {} and rerun",
            plan.shard_points(id)[bad].index,
            ckpt.display()
        )));
    }
    let joined = crate::arrow::compute::concat_batches(&schema, &batches).map_err(anyhow::Error::from)?;
    let mut meta = rows::meta(plan, "shard", Some(id), units);
    // For `ipva status`, which reads only the footer of a finished shard.
    let non_finite = NonFinite::of_batch(&joined);
    meta.insert(crate::integrity::NON_FINITE_KEY.into(), non_finite.to_meta());
    table::write_uncompressed(&file, &joined, &meta)?;
    let size = std::fs::metadata(&file).with_context(|| format!("reading {}", file.display()))?.len();
    let marker = DoneMarker { hash: plan.hash_hex(), rows: joined.num_rows() as u64, size, non_finite };
    io::atomic::write(&crate::results::shards_of(plan).done_marker(id), marker.to_text().as_bytes())?;
    std::fs::remove_dir_all(&ckpt).with_context(|| format!("removing {}", ckpt.display()))?;
    Ok(())
}

/// What `shard-IIII-of-NNNN.done` says of the shard file written with it: the spec hash, the
/// rows, the file's size in bytes and the non-finite count. While the file has that size, a
/// status scan takes it as done without opening it; run and merge still check every value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DoneMarker {
    pub hash: String,
    pub rows: u64,
    pub size: u64,
    pub non_finite: NonFinite,
}

impl DoneMarker {
    pub fn to_text(&self) -> String {
        format!("{} {} {} {}\n", self.hash, self.rows, self.size, self.non_finite.to_meta())
    }

    pub fn parse(text: &str) -> Option<DoneMarker> {
        let mut f = text.split_whitespace();
        let hash = f.next()?.to_string();
        let rows = f.next()?.parse().ok()?;
        let size = f.next()?.parse().ok()?;
        let rest: Vec<&str> = f.collect();
        let non_finite = NonFinite::from_meta(&rest.join(" "))?;
        Some(DoneMarker { hash, rows, size, non_finite })
    }

    /// The marker of shard `id` when it vouches for the shard file as it is now.
    pub fn current(plan: &Plan, id: ShardId) -> Option<DoneMarker> {
        let dir = crate::results::shards_of(plan);
        let marker = DoneMarker::parse(&std::fs::read_to_string(dir.done_marker(id)).ok()?)?;
        let size = std::fs::metadata(dir.file(id)).ok()?.len();
        let whole = marker.hash == plan.hash_hex() && marker.rows == plan.shard_points(id).len() as u64;
        (whole && marker.size == size).then_some(marker)
    }
}

/// How far one shard has got, from the files in the results directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ShardState {
    Done,
    /// A point failed, or the run stopped on an error, or the shard file is damaged; the
    /// message says which and why.
    Failed(String),
    /// Stopped by a signal (time limit, preemption, scancel): why, and the points checkpointed.
    Stopped(String, usize),
    /// A live run holds the shard's lock (who, and the points checkpointed so far).
    Running(String, usize),
    /// The run that held the lock is gone (killed, or the machine went down): who it was,
    /// and the points checkpointed.
    Died(String, usize),
    /// Checkpointed points, no run holding the shard (interrupted).
    Partial(usize),
    Missing,
}

/// The non-finite count of the rows a shard holds so far (for `ipva status`): its file when done (the count in its footer, or for a
/// shard written before that, its two count columns), else its checkpoints.
pub fn non_finite_of_shard(plan: &Plan, id: ShardId, state: &ShardState) -> NonFinite {
    let dir = crate::results::shards_of(plan);
    let mut sum = NonFinite::default();
    if *state == ShardState::Done {
        if let Some(marker) = DoneMarker::current(plan, id) {
            return marker.non_finite;
        }
        let path = dir.file(id);
        let stored = crate::io::stream::footer(&path).ok().and_then(|(_, m)| m.get(NON_FINITE_KEY).cloned());
        if let Some(nf) = stored.as_deref().and_then(NonFinite::from_meta) {
            return nf;
        }
        if let Ok(batches) = crate::io::stream::batches(&path, &["non_finite", "realizations"]) {
            for batch in batches.flatten() {
                sum.add(&NonFinite::of_batch(&batch));
            }
        }
        return sum;
    }
    let ckpt = dir.checkpoints(id);
    for p in plan.shard_points(id) {
        let path = ckpt.join(crate::shard::checkpoint_file(p.index, p.key));
        if let Ok((batch, _)) = table::read(&path) {
            sum.add(&NonFinite::of_batch(&batch));
        }
    }
    sum
}

pub fn shard_state(plan: &Plan, id: ShardId) -> ShardState {
    let (file, ckpt, failed) = paths(plan, id);
    let done =
        || plan.shard_points(id).iter().filter(|p| ckpt.join(shard::checkpoint_file(p.index, p.key)).exists()).count();
    let lock = crate::results::shards_of(plan).lock(id);
    match crate::lock::state(&lock) {
        Some((holder, crate::lock::Liveness::Alive)) => return ShardState::Running(holder.to_string(), done()),
        Some((holder, crate::lock::Liveness::OtherHost)) => {
            return ShardState::Running(format!("{holder}, another host: not checked from here"), done());
        }
        Some((holder, crate::lock::Liveness::Dead)) if !file.exists() => {
            return ShardState::Died(holder.to_string(), done());
        }
        _ => {}
    }
    if DoneMarker::current(plan, id).is_some() {
        return ShardState::Done;
    }
    if file.exists() {
        // The footer suffices here; run and merge check every value before using it.
        return match verify::shard_footer(plan, id, &file) {
            Ok(_) | Err(FileVerdict::Good(..)) => ShardState::Done,
            Err(FileVerdict::Foreign { hash, from }) => ShardState::Failed(format!(
                "{} was not written for this spec (it has hash {hash}, from {from}; this spec has {}); move it away",
                file.display(),
                plan.hash_hex()
            )),
            Err(FileVerdict::Damaged(why)) => ShardState::Failed(format!(
                "{} is damaged: {why}; rerunning the shard sets it aside and recomputes it",
                file.display()
            )),
        };
    }
    if let Ok(message) = std::fs::read_to_string(&failed) {
        return ShardState::Failed(message);
    }
    let done = done();
    if let Ok(message) = std::fs::read_to_string(crate::results::shards_of(plan).stopped_marker(id)) {
        return ShardState::Stopped(message.trim().to_string(), done);
    }
    if ckpt.exists() { ShardState::Partial(done) } else { ShardState::Missing }
}
