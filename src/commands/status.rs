//! `ipva status DIR`: which shards are done, running, failed or missing, with the exact
//! command that finishes the rest. For a sweep submitted with `ipva slurm submit`, the task
//! states come from SLURM (`squeue`, then `sacct` or `scontrol`), and the commands resubmit.
//! The states and the exit code are [`crate::status`]'s; this prints them.
//!
//! Exit codes:
//!
//! | code | meaning |
//! |---|---|
//! | 0 | every shard done; merged with every output written, or not merged yet (the last line says) |
//! | 1 | incomplete: shards not done yet (running, pending, interrupted, missing), or the last merge stopped or refused before its last output |
//! | 2 | failed: a shard failed (a point failed, a run stopped, a damaged or foreign file, a SLURM task ended unfinished) |
//! | 3 | the directory cannot be read: missing, not a results directory, or its spec unreadable |

use anyhow::Result;

use crate::cli::DirArgs;
use crate::results::ResultsDir;
use crate::results::{self, ShardState, rerun_command};
use crate::slurm;
use crate::status::{Standing, SweepReport, exit_code, merge_job_line};

/// The exit code of a directory `ipva status` cannot read (see the table above).
pub const UNREADABLE: u8 = 3;

pub fn run(args: DirArgs) -> Result<()> {
    let code = report(&args).unwrap_or_else(|e| {
        eprintln!("Error: {e:#}");
        UNREADABLE
    });
    if code == 0 { Ok(()) } else { Err(anyhow::Error::new(super::Exit(code))) }
}

/// The line on the merge, and the exit code it allows: 0 only for a complete merge.
fn merge_line(dir: &std::path::Path) -> Option<(String, u8)> {
    let merge = crate::results::merged::check(dir);
    match merge {
        crate::results::merged::Completeness::NotMerged => None,
        crate::results::merged::Completeness::Complete => Some((merge.describe(dir), 0)),
        crate::results::merged::Completeness::Incomplete { .. } => Some((merge.describe(dir), 1)),
    }
}

/// Print the state of every shard; the exit code.
fn report(args: &DirArgs) -> Result<u8> {
    let plan = results::stored_plan_in(&args.dir, crate::sweep_spec::Scope::Shards(&[]))?;
    println!(
        "sweep {}: {} points in {} shards, spec hash {}",
        plan.name,
        plan.point_count(),
        plan.shards.len(),
        plan.hash_hex()
    );
    if let Some(wpi) = crate::status::WpiStage::of(&args.dir) {
        println!("{}", wpi.describe(&args.dir));
    }
    if let Some(prune) = &plan.prune {
        return staged(&args.dir, &plan, prune);
    }
    let status = SweepReport::of(&args.dir, &plan);
    if status.states_unknown {
        println!("(submitted to SLURM, but squeue is not on PATH here: task states unknown)");
    }
    for shard in &status.shards {
        println!("  shard {}: {}{}", shard.id, shard.text, shard.non_finite.note());
    }
    let count = |s: Standing| status.count(s);
    println!(
        "{} of {} shards done, {} running or pending, {} interrupted, {} failed, {} missing",
        count(Standing::Done),
        plan.shards.len(),
        count(Standing::Running),
        count(Standing::Interrupted),
        count(Standing::Failed),
        count(Standing::Missing)
    );
    if status.non_finite.realizations > 0 {
        println!("non-finite: {} so far", status.non_finite.summary());
    }
    if let Some(line) = &status.merge_job {
        println!("{line}");
    }
    let dir = ResultsDir::new(&args.dir);
    let unfinished = status.unfinished();
    if unfinished.is_empty() {
        if let Some((line, code)) = merge_line(&args.dir) {
            println!("{line}");
            return Ok(status.exit_code().max(code));
        } else if count(Standing::Running) > 0 {
            println!("waiting for the running shards; the merge job (or `ipva merge {}`) follows", args.dir.display());
        } else {
            println!("all shards done; merge with: ipva merge {}", args.dir.display());
        }
        return Ok(status.exit_code());
    }
    let ids: Vec<usize> = unfinished.iter().map(|id| id.index).collect();
    if status.submitted {
        println!("to finish on SLURM (finished points are kept), resubmit:");
        println!("  {}", slurm::resume_command(&args.dir));
        println!("or by hand:");
        let script = |name: &str| dir.slurm().join(name).display().to_string();
        println!("  sbatch --parsable --array={} {}", slurm::array_ranges(&ids), script(slurm::ARRAY_SCRIPT));
        println!(
            "  sbatch --dependency=afterok:<that job id> --kill-on-invalid-dep=yes {}",
            script(slurm::MERGE_SCRIPT)
        );
        println!("or here, one shard at a time:");
    } else {
        println!("to finish, run (finished points are kept):");
    }
    for id in unfinished {
        println!("  {}", rerun_command(&args.dir, None, id));
    }
    println!("then: ipva merge {}", args.dir.display());
    Ok(status.exit_code())
}

/// A staged sweep: the state of each stage's shards; it finishes with one command.
fn staged(
    dir: &std::path::Path,
    plan: &crate::sweep_spec::Plan,
    prune: &crate::sweep_spec::prune::Prune,
) -> Result<u8> {
    let known = crate::prune::walk(plan, prune, dir).map_err(super::AtEdge::at_edge)?;
    let stages = known.stages();
    let names = known.strategy.stage_names();
    let (mut done_all, mut total, mut failed) = (0, 0, 0);
    // Submitted with `ipva slurm submit`: each stage's tasks and the job after them.
    let records = slurm::records(dir);
    let jobs: Vec<String> = records.iter().map(|r| r.job.clone()).collect();
    let states = if jobs.is_empty() { None } else { slurm::job_states(&jobs) };
    for stage in &stages {
        let tasks = slurm::latest_tasks(dir, stage.stage.as_deref().unwrap_or(""));
        let task_state = |index: usize| -> String {
            let Some((job, task)) = tasks.get(&index) else { return String::new() };
            let name = format!("{job}_{task}");
            match states.as_ref().map(|s| s.get(&name)) {
                Some(Some(s)) => format!(" (SLURM task {name}: {})", s.state.to_lowercase()),
                Some(None) => format!(" (SLURM task {name}: no longer known to SLURM)"),
                None => format!(" (SLURM task {name})"),
            }
        };
        let states: Vec<ShardState> = stage.shard_ids().into_iter().map(|id| results::shard_state(stage, id)).collect();
        let done = states.iter().filter(|s| matches!(s, ShardState::Done)).count();
        done_all += done;
        total += states.len();
        failed += states.iter().filter(|s| matches!(s, ShardState::Failed(_) | ShardState::Stopped(..))).count();
        println!(
            "stage {}: {} points, {done} of {} shards done",
            stage.stage.as_deref().unwrap_or("?"),
            stage.points.len(),
            states.len()
        );
        for (id, state) in stage.shard_ids().into_iter().zip(&states) {
            let points = stage.shard_len(id);
            let text = match state {
                ShardState::Done => continue,
                ShardState::Failed(why) => format!("failed: {why}"),
                ShardState::Stopped(why, done) => format!("stopped with {done} of {points} points checkpointed: {why}"),
                ShardState::Partial(done) => format!("partial: {done} of {points} points checkpointed"),
                ShardState::Running(who, done) => format!("running ({who}): {done} of {points} points checkpointed"),
                ShardState::Died(who, done) => {
                    format!("interrupted: partial, {done} of {points} points checkpointed; its run ({who}) is gone")
                }
                ShardState::Missing => "not started".to_string(),
            };
            println!("  shard {id}: {text}{}", task_state(id.index));
        }
    }
    let mut before = stages.last().and_then(|s| s.stage.clone()).unwrap_or_default();
    for later in known.later() {
        println!("stage {later}: waits for the {before} stage");
        total += 1;
        before = later;
    }
    if known.pending.is_some() && names.is_empty() {
        println!("later stages: chosen from the rows of the stages before them");
        total += 1;
    }
    let last = names.last().map_or("", String::as_str);
    if let Some(line) = merge_job_line(dir, &plan.name, last, states.as_ref()) {
        println!("{line}");
    }
    let results = ResultsDir::new(dir);
    let merge = merge_line(dir);
    if let Some((line, _)) = &merge {
        println!("{line}");
    } else if !records.is_empty() {
        println!("{}", resume_advice(dir, states.as_ref()));
    } else {
        println!("to finish: ipva run {} --out {}", results.spec_copy().display(), dir.display());
    }
    Ok(exit_code(done_all, total, failed).max(merge.map_or(0, |(_, code)| code)))
}

/// What to do about a staged sweep submitted to SLURM and not merged yet: resubmit only when
/// SLURM runs or queues none of its jobs (their tasks and the jobs after them); `states` is
/// `None` where `squeue` is not here, and then the advice says what it cannot know.
fn resume_advice(
    dir: &std::path::Path,
    states: Option<&std::collections::BTreeMap<String, slurm::TaskState>>,
) -> String {
    let resume = slurm::resume_command(dir);
    match states.map(|s| s.values().filter(|t| t.active()).count()) {
        None => format!(
            "squeue is not on PATH here, so whether this sweep's SLURM jobs are still queued or running is unknown; once none is, finish it (finished points are kept): {resume}"
        ),
        Some(0) => format!("to finish on SLURM (finished points are kept), resubmit: {resume}"),
        Some(n) => format!(
            "waiting: {n} SLURM task(s) or job(s) of this sweep are queued or running, and each stage's job submits the next; nothing to resubmit (if one ends unfinished: {resume})"
        ),
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::resume_advice;
    use crate::slurm::TaskState;

    fn state(s: &str) -> TaskState {
        TaskState { state: s.into(), exit_code: None, reason: None }
    }

    /// `--resume` is advised only when SLURM holds nothing of the sweep, and without squeue
    /// the advice says it cannot tell.
    #[test]
    fn resume_is_advised_only_when_nothing_is_queued_or_running() {
        let dir = std::path::Path::new("/r");
        let mut states: BTreeMap<String, TaskState> =
            [("7_0", "COMPLETED"), ("7_1", "PENDING"), ("8", "PENDING")].map(|(k, s)| (k.into(), state(s))).into();
        let waiting = resume_advice(dir, Some(&states));
        assert!(waiting.starts_with("waiting: 2 SLURM") && waiting.contains("nothing to resubmit"), "{waiting}");
        states.insert("7_1".into(), state("RUNNING"));
        states.insert("8".into(), state("CANCELLED"));
        assert!(resume_advice(dir, Some(&states)).starts_with("waiting: 1 SLURM"));
        states.insert("7_1".into(), state("FAILED"));
        let resume = resume_advice(dir, Some(&states));
        assert!(
            resume.starts_with("to finish on SLURM") && resume.contains("ipva slurm submit --resume /r"),
            "{resume}"
        );
        let unknown = resume_advice(dir, None);
        assert!(unknown.contains("squeue is not on PATH") && unknown.contains("unknown"), "{unknown}");
    }
}
