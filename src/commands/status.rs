//! `ipva status DIR`: which shards are done, running, failed or missing, with the exact
//! command that finishes the rest. For a sweep submitted with `ipva slurm submit`, the task
//! states come from SLURM (`squeue`, then `sacct` or `scontrol`), and the commands resubmit.
//! A shard's lock file tells a running shard (its process is alive) from one whose run died.
//!
//! Exit code: 0 when every shard is done, 1 when some are not (running, pending, interrupted
//! or missing) and none failed, 2 when a shard failed (a point failed, the run stopped on an
//! error or a signal, a shard file is damaged or foreign, a SLURM task ended unfinished).

use anyhow::Result;

use crate::cli::DirArgs;
use crate::results::POINTS_FILE;
use crate::slurm::{self, TaskState};
use crate::sweep::{self, ShardState, rerun_command};

pub fn run(args: DirArgs) -> Result<()> {
    let code = report(&args)?;
    if code == 0 { Ok(()) } else { Err(anyhow::Error::new(super::Exit(code))) }
}

/// The exit code of a sweep with these shard counts.
fn exit_code(done: usize, total: usize, failed: usize) -> u8 {
    if failed > 0 {
        2
    } else if done < total {
        1
    } else {
        0
    }
}

/// Print the state of every shard; the exit code.
fn report(args: &DirArgs) -> Result<u8> {
    let plan = sweep::stored_plan(&args.dir)?;
    println!(
        "sweep {}: {} points in {} shards, spec hash {}",
        plan.name,
        plan.points.len(),
        plan.shards.len(),
        plan.hash_hex()
    );
    if plan.prune.is_some() {
        return pruned(&args.dir, &plan);
    }
    let mut dropped = crate::integrity::NonFinite::default();
    // The SLURM task last submitted for each shard, and what SLURM says about it.
    let tasks = slurm::latest_tasks(&args.dir, "");
    let records = slurm::records(&args.dir);
    let jobs: Vec<String> = records.iter().map(|r| r.job.clone()).collect();
    let states = if jobs.is_empty() { None } else { slurm::job_states(&jobs) };
    if !jobs.is_empty() && states.is_none() {
        println!("(submitted to SLURM, but squeue is not on PATH here: task states unknown)");
    }
    let task_of = |index: usize| -> Option<(String, Option<TaskState>)> {
        let (job, task) = tasks.get(&index)?;
        let name = format!("{job}_{task}");
        let state = states.as_ref().and_then(|s| s.get(&name).cloned());
        Some((name, state))
    };

    let mut unfinished = Vec::new();
    let (mut done, mut running, mut failed, mut missing, mut interrupted) = (0, 0, 0, 0, 0);
    for id in plan.shard_ids() {
        let points = plan.shard_points(id).len();
        let state = sweep::shard_state(&plan, id);
        let shard_dropped = sweep::non_finite_of_shard(&plan, id, &state);
        dropped.add(&shard_dropped);
        let task = task_of(id.index);
        let active = task.as_ref().and_then(|(name, s)| s.as_ref().filter(|s| s.active()).map(|s| (name, s)));
        // A submitted task that SLURM no longer runs: it ended without finishing the shard.
        let ended = |checkpointed: usize| -> Option<String> {
            states.as_ref()?;
            let (name, s) = task.as_ref()?;
            let (job, t) = tasks.get(&id.index)?;
            let how = match s {
                Some(s) => {
                    format!("{}{}", s.state, s.exit_code.as_ref().map(|c| format!(", exit {c}")).unwrap_or_default())
                }
                None => "no longer known to SLURM".to_string(),
            };
            let log = slurm::task_log(&args.dir, &plan.name, job, t);
            let log = if log.exists() {
                format!("log {}", log.display())
            } else {
                "no log: the task never started (cancelled or failed while pending)".to_string()
            };
            Some(format!(
                "failed: SLURM task {name} ended ({how}) with {checkpointed} of {points} points checkpointed; {log}"
            ))
        };
        let text = match (&state, active) {
            (ShardState::Done, _) => {
                done += 1;
                "done".to_string()
            }
            (_, Some((name, s))) => {
                running += 1;
                let k = match &state {
                    ShardState::Partial(k)
                    | ShardState::Stopped(_, k)
                    | ShardState::Running(_, k)
                    | ShardState::Died(_, k) => *k,
                    _ => 0,
                };
                format!("{} (SLURM task {name}, {k} of {points} points checkpointed)", s.state.to_lowercase())
            }
            (ShardState::Failed(message), _) => {
                failed += 1;
                let count = message.lines().count();
                let first = message.lines().next().unwrap_or("").trim();
                match count {
                    0 | 1 => format!("failed: {first}"),
                    _ => format!(
                        "failed: {first} (and {} more, see {})",
                        count - 1,
                        crate::results::shards_of(&plan).failed_marker(id).display()
                    ),
                }
            }
            (ShardState::Stopped(message, _), _) => {
                failed += 1;
                let slurm = task.as_ref().and_then(|(_, s)| s.as_ref().map(|s| format!("; SLURM says {}", s.state)));
                format!("failed: {message}{}", slurm.unwrap_or_default())
            }
            (ShardState::Running(who, k), _) => {
                running += 1;
                format!("running ({who}): {k} of {points} points checkpointed")
            }
            (ShardState::Died(who, k), _) => match ended(*k) {
                Some(text) => {
                    failed += 1;
                    text
                }
                None => {
                    interrupted += 1;
                    format!(
                        "interrupted: partial, {k} of {points} points checkpointed; the run that held it ({who}) is gone (killed, or its machine went down)"
                    )
                }
            },
            (ShardState::Partial(k), _) => match ended(*k) {
                Some(text) => {
                    failed += 1;
                    text
                }
                None => {
                    interrupted += 1;
                    format!("interrupted: partial, {k} of {points} points checkpointed; no run holds it")
                }
            },
            (ShardState::Missing, _) => match ended(0) {
                Some(text) => {
                    failed += 1;
                    text
                }
                None => {
                    missing += 1;
                    "missing".to_string()
                }
            },
        };
        println!("  shard {id}: {text}{}", shard_dropped.note());
        let live = active.is_some() || matches!(state, ShardState::Running(..));
        if state != ShardState::Done && !live {
            unfinished.push(id);
        }
    }
    println!(
        "{done} of {} shards done, {running} running or pending, {interrupted} interrupted, {failed} failed, {missing} missing",
        plan.shards.len()
    );
    if dropped.realizations > 0 {
        println!("non-finite: {} so far", dropped.summary());
    }
    if let Some(line) = merge_job_line(&args.dir, &plan.name, "", states.as_ref()) {
        println!("{line}");
    }
    let code = exit_code(done, plan.shards.len(), failed);
    if unfinished.is_empty() {
        let merged = args.dir.join(POINTS_FILE);
        if merged.exists() {
            println!("merged: {}", merged.display());
        } else if running > 0 {
            println!("waiting for the running shards; the merge job (or `ipva merge {}`) follows", args.dir.display());
        } else {
            println!("all shards done; merge with: ipva merge {}", args.dir.display());
        }
        return Ok(code);
    }
    let ids: Vec<usize> = unfinished.iter().map(|id| id.index).collect();
    if !records.is_empty() {
        let dir = args.dir.join(crate::results::SLURM_DIR);
        println!("to finish on SLURM (finished points are kept), resubmit:");
        println!("  {}", slurm::resume_command(&args.dir));
        println!("or by hand:");
        println!(
            "  sbatch --parsable --array={} {}",
            slurm::array_ranges(&ids),
            dir.join(slurm::ARRAY_SCRIPT).display()
        );
        println!(
            "  sbatch --dependency=afterok:<that job id> --kill-on-invalid-dep=yes {}",
            dir.join(slurm::MERGE_SCRIPT).display()
        );
        println!("or here, one shard at a time:");
    } else {
        println!("to finish, run (finished points are kept):");
    }
    for id in unfinished {
        println!("  {}", rerun_command(&args.dir, id));
    }
    println!("then: ipva merge {}", args.dir.display());
    Ok(code)
}

/// The last merge job submitted, as SLURM sees it: `merge job 12: PENDING (Dependency)`, or
/// where it ended and its log.
fn merge_job_line(
    dir: &std::path::Path,
    name: &str,
    last_stage: &str,
    states: Option<&std::collections::BTreeMap<String, TaskState>>,
) -> Option<String> {
    let rec = slurm::latest_merge(dir)?;
    let job = rec.job;
    let log = slurm::merge_log(dir, name, &job);
    // After a stage that is not the last, the job submits the next stage.
    let what = if rec.stage.is_empty() || rec.stage == last_stage { "merge job" } else { "next-stage job" };
    let state = match states.map(|s| s.get(&job)) {
        None => "state unknown here (no squeue)".to_string(),
        Some(None) => "no longer known to SLURM".to_string(),
        Some(Some(s)) if s.active() => return Some(format!("{what} {job}: {}", s.describe())),
        Some(Some(s)) => s.describe(),
    };
    let log = if log.exists() { format!("log {}", log.display()) } else { "no log (it never started)".to_string() };
    Some(format!("{what} {job}: {state}; {log}"))
}

/// A pruned sweep: the state of each stage's shards; it finishes with one command.
fn pruned(dir: &std::path::Path, plan: &crate::spec::Plan) -> Result<u8> {
    let (stages, names) = crate::prune::stages(plan);
    let (mut done_all, mut total, mut failed) = (0, 0, 0);
    // Submitted with `ipva slurm submit`: each stage's tasks and the job after them.
    let records = slurm::records(dir);
    let jobs: Vec<String> = records.iter().map(|r| r.job.clone()).collect();
    let states = if jobs.is_empty() { None } else { slurm::job_states(&jobs) };
    for stage in &stages {
        let tasks = slurm::latest_tasks(dir, stage.stage.unwrap_or(""));
        let task_state = |index: usize| -> String {
            let Some((job, task)) = tasks.get(&index) else { return String::new() };
            let name = format!("{job}_{task}");
            match states.as_ref().map(|s| s.get(&name)) {
                Some(Some(s)) => format!(" (SLURM task {name}: {})", s.state.to_lowercase()),
                Some(None) => format!(" (SLURM task {name}: no longer known to SLURM)"),
                None => format!(" (SLURM task {name})"),
            }
        };
        let states: Vec<ShardState> = stage.shard_ids().into_iter().map(|id| sweep::shard_state(stage, id)).collect();
        let done = states.iter().filter(|s| matches!(s, ShardState::Done)).count();
        done_all += done;
        total += states.len();
        failed += states.iter().filter(|s| matches!(s, ShardState::Failed(_) | ShardState::Stopped(..))).count();
        println!(
            "stage {}: {} points, {done} of {} shards done",
            stage.stage.unwrap_or("?"),
            stage.points.len(),
            states.len()
        );
        for (id, state) in stage.shard_ids().into_iter().zip(&states) {
            let points = stage.shard_points(id).len();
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
    if stages.len() < 2 {
        println!("stage {}: waits for the {} stage", names[1], names[0]);
        total += 1;
    }
    if let Some(line) = merge_job_line(dir, &plan.name, names[1], states.as_ref()) {
        println!("{line}");
    }
    if dir.join(POINTS_FILE).exists() {
        println!("merged: {}", dir.join(POINTS_FILE).display());
    } else if !records.is_empty() {
        println!("to finish on SLURM (finished points are kept), resubmit: {}", slurm::resume_command(dir));
    } else {
        println!("to finish: ipva run {} --out {}", dir.join(crate::results::SPEC_COPY).display(), dir.display());
    }
    Ok(exit_code(done_all, total, failed))
}
