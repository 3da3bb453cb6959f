//! How far each shard of a results directory has got, read from its files alone: the shard
//! file and its `.done` marker, the checkpoints, the `.failed` and `.stopped` markers and the
//! lock ([`shard_state`]), and the non-finite count of the rows so far. `ipva status`,
//! `ipva slurm submit` and the staged driver read these; only the executor writes them.

use super::non_finite::{NON_FINITE_KEY, NonFinite};
use super::verify::{self, FileVerdict};
use crate::shard::ShardId;
use crate::sweep_spec::Plan;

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
        let dir = super::shards_of(plan);
        let marker = DoneMarker::parse(&std::fs::read_to_string(dir.done_marker(id)).ok()?)?;
        let size = std::fs::metadata(dir.file(id)).ok()?.len();
        let whole = marker.hash == plan.hash_hex() && marker.rows == plan.shard_len(id) as u64;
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

/// The non-finite count of the rows a shard holds so far (for `ipva status`): its file's when
/// done (the count in its footer, or for a shard written before that, its two count columns),
/// else its checkpoints'.
pub fn non_finite_of_shard(plan: &Plan, id: ShardId, state: &ShardState) -> NonFinite {
    let dir = super::shards_of(plan);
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
    // A shard not started has no checkpoints to look for (10^4 shards of 100 points: 10^6
    // files not opened).
    if !dir.checkpoints(id).is_dir() {
        return sum;
    }
    for (index, key) in plan.shard_keys(id) {
        if let Ok((batch, _)) = crate::io::table::read(&dir.checkpoint(id, index, key)) {
            sum.add(&NonFinite::of_batch(&batch));
        }
    }
    sum
}

/// Where shard `id` of `plan` stands, from its files and its lock.
pub fn shard_state(plan: &Plan, id: ShardId) -> ShardState {
    let dir = super::shards_of(plan);
    let (file, ckpt, failed) = (dir.file(id), dir.checkpoints(id), dir.failed_marker(id));
    let done = || plan.shard_keys(id).filter(|&(index, key)| dir.checkpoint(id, index, key).exists()).count();
    let lock = dir.lock(id);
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
    // A shard never started has no checkpoint directory: its points' files are not looked for
    // (a status of 10^4 missing shards of 100 points would stat 10^6 paths).
    let done = if ckpt.is_dir() { done() } else { 0 };
    if let Ok(message) = std::fs::read_to_string(dir.stopped_marker(id)) {
        return ShardState::Stopped(message.trim().to_string(), done);
    }
    if ckpt.exists() { ShardState::Partial(done) } else { ShardState::Missing }
}
