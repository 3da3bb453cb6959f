//! The state of a results directory as `ipva status` reports it: each shard's state on disk
//! ([`crate::results::shard_state`]) joined with what SLURM says of the task that runs it, as a
//! typed, counted result with its exit code. The command only prints it.
//!
//! Exit code: 0 when every shard is done, 1 when some are not (running, pending, interrupted
//! or missing) and none failed, 2 when a shard failed (a point failed, the run stopped on an
//! error or a signal, a shard file is damaged or foreign, a SLURM task ended unfinished).

use std::collections::BTreeMap;
use std::path::Path;

use crate::results::NonFinite;
use crate::results::{self, ShardState};
use crate::shard::ShardId;
use crate::slurm::{self, TaskState};
use crate::sweep_spec::Plan;

/// Where a shard stands, for the counts and the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Standing {
    Done,
    /// Running here, or a SLURM task running or pending for it.
    Running,
    /// Partial, and no run holds it.
    Interrupted,
    Failed,
    Missing,
}

/// One shard: where it stands and the line that says why.
#[derive(Debug, Clone)]
pub struct ShardReport {
    pub id: ShardId,
    pub standing: Standing,
    pub text: String,
    pub non_finite: NonFinite,
}

/// Every shard of a (not pruned) sweep, and the SLURM jobs around them.
#[derive(Debug, Clone)]
pub struct SweepReport {
    pub shards: Vec<ShardReport>,
    pub non_finite: NonFinite,
    /// Submitted with `ipva slurm submit` (the directory records jobs).
    pub submitted: bool,
    /// Submitted, but `squeue` is not on PATH here: task states unknown.
    pub states_unknown: bool,
    /// The merge job's line ([`merge_job_line`]), where one was submitted.
    pub merge_job: Option<String>,
}

impl SweepReport {
    /// The state of every shard of `plan`, stored in `dir`.
    pub fn of(dir: &Path, plan: &Plan) -> SweepReport {
        let tasks = slurm::latest_tasks(dir, "");
        let records = slurm::records(dir);
        let jobs: Vec<String> = records.iter().map(|r| r.job.clone()).collect();
        let states = if jobs.is_empty() { None } else { slurm::job_states(&jobs) };
        let mut non_finite = NonFinite::default();
        let shards = plan
            .shard_ids()
            .into_iter()
            .map(|id| {
                let state = results::shard_state(plan, id);
                let dropped = results::non_finite_of_shard(plan, id, &state);
                non_finite.add(&dropped);
                let task = tasks.get(&id.index).map(|(job, t)| Task::new(job, t, states.as_ref()));
                let (standing, text) = judge(dir, plan, id, &state, task.as_ref());
                ShardReport { id, standing, text, non_finite: dropped }
            })
            .collect();
        SweepReport {
            shards,
            non_finite,
            submitted: !records.is_empty(),
            states_unknown: !jobs.is_empty() && states.is_none(),
            merge_job: merge_job_line(dir, &plan.name, "", states.as_ref()),
        }
    }

    pub fn count(&self, standing: Standing) -> usize {
        self.shards.iter().filter(|s| s.standing == standing).count()
    }

    /// The shards a command must finish: neither done nor held by a live run.
    pub fn unfinished(&self) -> Vec<ShardId> {
        let open = |s: &&ShardReport| !matches!(s.standing, Standing::Done | Standing::Running);
        self.shards.iter().filter(open).map(|s| s.id).collect()
    }

    pub fn exit_code(&self) -> u8 {
        exit_code(self.count(Standing::Done), self.shards.len(), self.count(Standing::Failed))
    }
}

/// The exit code of a sweep with these shard counts.
pub fn exit_code(done: usize, total: usize, failed: usize) -> u8 {
    if failed > 0 {
        2
    } else if done < total {
        1
    } else {
        0
    }
}

/// The SLURM task last submitted for a shard, and what SLURM says of it (`None`: not known
/// to SLURM any more; no `states` at all: squeue is not here).
struct Task {
    job: String,
    task: String,
    known: bool,
    state: Option<TaskState>,
}

impl Task {
    fn new(job: &str, task: &str, states: Option<&BTreeMap<String, TaskState>>) -> Task {
        let state = states.and_then(|s| s.get(&format!("{job}_{task}")).cloned());
        Task { job: job.to_string(), task: task.to_string(), known: states.is_some(), state }
    }

    fn name(&self) -> String {
        format!("{}_{}", self.job, self.task)
    }

    fn active(&self) -> Option<&TaskState> {
        self.state.as_ref().filter(|s| s.active())
    }
}

/// A shard's standing and its line, from its state on disk and its SLURM task.
fn judge(dir: &Path, plan: &Plan, id: ShardId, state: &ShardState, task: Option<&Task>) -> (Standing, String) {
    let points = plan.shard_len(id);
    // A submitted task that SLURM no longer runs: it ended without finishing the shard.
    let ended = |checkpointed: usize| -> Option<String> {
        let task = task.filter(|t| t.known)?;
        let how = match &task.state {
            Some(s) => {
                format!("{}{}", s.state, s.exit_code.as_ref().map(|c| format!(", exit {c}")).unwrap_or_default())
            }
            None => "no longer known to SLURM".to_string(),
        };
        let log = slurm::task_log(dir, &plan.name, &task.job, &task.task);
        let log = if log.exists() {
            format!("log {}", log.display())
        } else {
            "no log: the task never started (cancelled or failed while pending)".to_string()
        };
        Some(format!(
            "failed: SLURM task {} ended ({how}) with {checkpointed} of {points} points checkpointed; {log}",
            task.name()
        ))
    };
    let or_ended = |checkpointed: usize, standing: Standing, text: String| match ended(checkpointed) {
        Some(text) => (Standing::Failed, text),
        None => (standing, text),
    };
    match (state, task.and_then(|t| t.active().map(|s| (t, s)))) {
        (ShardState::Done, _) => (Standing::Done, "done".to_string()),
        (_, Some((t, s))) => {
            let k = match state {
                ShardState::Partial(k)
                | ShardState::Stopped(_, k)
                | ShardState::Running(_, k)
                | ShardState::Died(_, k) => *k,
                _ => 0,
            };
            let text =
                format!("{} (SLURM task {}, {k} of {points} points checkpointed)", s.state.to_lowercase(), t.name());
            (Standing::Running, text)
        }
        (ShardState::Failed(message), _) => {
            let count = message.lines().count();
            let first = message.lines().next().unwrap_or("").trim();
            let text = match count {
                0 | 1 => format!("failed: {first}"),
                _ => format!(
                    "failed: {first} (and {} more, see {})",
                    count - 1,
                    crate::results::shards_of(plan).failed_marker(id).display()
                ),
            };
            (Standing::Failed, text)
        }
        (ShardState::Stopped(message, _), _) => {
            let slurm = task.and_then(|t| t.state.as_ref().map(|s| format!("; SLURM says {}", s.state)));
            (Standing::Failed, format!("failed: {message}{}", slurm.unwrap_or_default()))
        }
        (ShardState::Running(who, k), _) => {
            (Standing::Running, format!("running ({who}): {k} of {points} points checkpointed"))
        }
        (ShardState::Died(who, k), _) => or_ended(
            *k,
            Standing::Interrupted,
            format!(
                "interrupted: partial, {k} of {points} points checkpointed; the run that held it ({who}) is gone (killed, or its machine went down)"
            ),
        ),
        (ShardState::Partial(k), _) => or_ended(
            *k,
            Standing::Interrupted,
            format!("interrupted: partial, {k} of {points} points checkpointed; no run holds it"),
        ),
        (ShardState::Missing, _) => or_ended(0, Standing::Missing, "missing".to_string()),
    }
}

/// The last merge job submitted, as SLURM sees it: `merge job 12: PENDING (Dependency)`, or
/// where it ended and its log.
pub fn merge_job_line(
    dir: &Path,
    name: &str,
    last_stage: &str,
    states: Option<&BTreeMap<String, TaskState>>,
) -> Option<String> {
    let rec = slurm::latest_merge(dir)?;
    let job = rec.job;
    // After a stage that is not the last, the job plans and submits the next stage (or merges,
    // where the strategy finds nothing left): its script is `next-<stage>.sbatch`.
    let script = crate::results::ResultsDir::new(dir).slurm().join(format!("next-{}.sbatch", rec.stage));
    let staged = !rec.stage.is_empty() && rec.stage != last_stage && script.exists();
    let then = if staged { slurm::Then::NextStage } else { slurm::Then::Merge };
    let log = slurm::merge_log(dir, name, &job, then);
    let what = then.job_name();
    let state = match states.map(|s| s.get(&job)) {
        None => "state unknown here (no squeue)".to_string(),
        Some(None) => "no longer known to SLURM".to_string(),
        Some(Some(s)) if s.active() => return Some(format!("{what} {job}: {}", s.describe())),
        Some(Some(s)) => s.describe(),
    };
    let log = if log.exists() { format!("log {}", log.display()) } else { "no log (it never started)".to_string() };
    Some(format!("{what} {job}: {state}; {log}"))
}

/// The WPI detector's stage of a results directory (`ipva wpi SPEC` writes it under
/// `DIR/shards/wpi/`, then joins it into `wpi_map.parquet`): how far it got.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WpiStage {
    /// Its shards (their count, from the shard files' names: `ipva wpi` cuts the grid's lines
    /// into a number that follows the threads of the run).
    pub shards: usize,
    pub done: usize,
    /// `wpi_map.parquet` is there.
    pub joined: bool,
}

impl WpiStage {
    /// The WPI stage of `dir`, where `ipva wpi` has started one.
    pub fn of(dir: &Path) -> Option<WpiStage> {
        let results = results::ResultsDir::new(dir);
        let shards = results.shards(Some(crate::evaluate::wpi::STAGE));
        let ids: Vec<ShardId> = std::fs::read_dir(shards.path())
            .ok()?
            .filter_map(|e| e.ok())
            .filter_map(|e| ShardId::from_file_name(&e.file_name().to_string_lossy()))
            .collect();
        // The cut of the run that wrote most of its files (a rerun with other threads may
        // have left another's).
        let count = (1..=ids.iter().map(|id| id.count).max()?)
            .max_by_key(|&n| (ids.iter().filter(|id| id.count == n).count(), n))?;
        let done = (0..count).filter(|&index| shards.done_marker(ShardId { index, count }).exists()).count();
        Some(WpiStage { shards: count, done, joined: results.wpi_map().exists() })
    }

    /// `wpi stage: 3 of 8 shards done; ...` with what finishes it.
    pub fn describe(&self, dir: &Path) -> String {
        let map = results::ResultsDir::new(dir).wpi_map();
        let state = format!("wpi stage (ipva wpi): {} of {} shards done", self.done, self.shards);
        if self.joined && self.done == self.shards {
            format!("{state}, joined into {}", map.display())
        } else if self.joined {
            format!(
                "{state}; {} is of an earlier, finished run; rerun the same ipva wpi command to finish this one (finished shards are kept)",
                map.display()
            )
        } else {
            format!(
                "{state}, not joined into {} yet; rerun the same ipva wpi command to finish (finished shards are kept)",
                map.display()
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The WPI stage's shards counted from its directory, and whether they were joined.
    #[test]
    fn the_wpi_stage_is_counted_from_its_shards() {
        let dir = std::env::temp_dir().join(format!("ipva-status-wpi-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(WpiStage::of(&dir), None);
        let shards = results::ResultsDir::new(&dir).shards(Some(crate::evaluate::wpi::STAGE));
        std::fs::create_dir_all(shards.path()).unwrap();
        for index in 0..3 {
            let id = ShardId { index, count: 4 };
            std::fs::write(shards.file(id), b"").unwrap();
            if index < 2 {
                std::fs::write(shards.done_marker(id), b"").unwrap();
            }
        }
        let stage = WpiStage::of(&dir).unwrap();
        assert_eq!(stage, WpiStage { shards: 4, done: 2, joined: false });
        assert!(stage.describe(&dir).starts_with("wpi stage (ipva wpi): 2 of 4 shards done, not joined"));
        std::fs::write(results::ResultsDir::new(&dir).wpi_map(), b"").unwrap();
        assert!(WpiStage::of(&dir).unwrap().describe(&dir).contains("of an earlier, finished run"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn exit_codes_follow_the_worst_shard() {
        assert_eq!(exit_code(3, 3, 0), 0);
        assert_eq!(exit_code(2, 3, 0), 1);
        assert_eq!(exit_code(2, 3, 1), 2);
        assert_eq!(exit_code(3, 3, 1), 2);
    }
}
