//! `ipva slurm submit SPEC | --resume DIR`: write the array and merge scripts under
//! `DIR/slurm/`, submit them with `sbatch --parsable`, record the job ids, and print how to
//! watch them. Everything that can fail (spec, options, missing sbatch, unwritable directory)
//! fails before anything is submitted.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::cli::{SlurmArgs, SlurmCommand, SubmitArgs};
use crate::merge::POINTS_FILE;
use crate::slurm::{self, JobKind, JobRecord, ScriptInputs, SlurmError, SlurmOptions};
use crate::spec::Plan;
use crate::sweep::{self, ShardState};

pub fn run(args: SlurmArgs) -> Result<()> {
    match args.command {
        SlurmCommand::Submit(args) => submit(args),
    }
}

fn absolute(path: &Path) -> Result<PathBuf> {
    if path.is_absolute() {
        return Ok(path.to_path_buf());
    }
    Ok(std::env::current_dir().context("reading the current directory")?.join(path))
}

fn submit(args: SubmitArgs) -> Result<()> {
    let flags = SlurmOptions {
        partition: args.partition,
        time: args.time,
        cpus_per_task: args.cpus_per_task,
        mem: args.mem,
        max_concurrent: args.max_concurrent,
        account: args.account,
        extra: args.extra,
        modules: Vec::new(),
        setup: Vec::new(),
    };
    flags.validate()?;
    let (mut plan, options) = match (&args.resume, &args.spec) {
        (Some(dir), _) => {
            let plan = sweep::stored_plan(dir)?;
            let base = slurm::stored_options(dir)?.unwrap_or_else(|| plan.slurm.clone());
            (plan, base.overridden_by(&flags))
        }
        (None, Some(spec)) => {
            let mut plan = Plan::from_file(spec)?;
            if let Some(out) = &args.out {
                plan.out_dir = out.clone();
            }
            let options = plan.slurm.overridden_by(&flags);
            (plan, options)
        }
        (None, None) => bail!("ipva slurm submit: give a sweep spec, or --resume DIR"),
    };
    if plan.prune.is_some() {
        bail!(
            "{}: a pruned sweep ([prune]) is not submitted as an array job (its refine stage depends on the coarse stage); run it as one job, e.g. sbatch --wrap \"ipva run SPEC\"",
            plan.name
        );
    }
    if !args.dry_run {
        for program in ["sbatch", "squeue"] {
            if !slurm::on_path(program) {
                return Err(SlurmError::Missing(program).into());
            }
        }
    }
    plan.out_dir = absolute(&plan.out_dir)?;
    sweep::prepare_out_dir(&plan)?;
    let ipva = std::env::current_exe().context("finding the path of this ipva executable")?;
    let inputs = ScriptInputs {
        name: plan.name.clone(),
        shards: plan.shards.len(),
        points: plan.points.len(),
        out_dir: plan.out_dir.clone(),
        ipva,
        options,
    };
    let scripts = inputs.render();
    inputs.write(&scripts)?;
    let dir = inputs.slurm_dir();
    let (array_script, merge_script) = (dir.join(slurm::ARRAY_SCRIPT), dir.join(slurm::MERGE_SCRIPT));

    // Which shards to submit, and which earlier tasks are still queued or running.
    let records = slurm::records(&plan.out_dir);
    let jobs: Vec<String> = records.iter().map(|r| r.job.clone()).collect();
    let states =
        if args.dry_run || jobs.is_empty() { Default::default() } else { slurm::job_states(&jobs).unwrap_or_default() };
    let latest = slurm::latest_tasks(&plan.out_dir);
    let active: Vec<(usize, String)> = latest
        .iter()
        .filter(|(_, (job, task))| states.get(&format!("{job}_{task}")).is_some_and(|s| s.active()))
        .map(|(&shard, (job, task))| (shard, format!("{job}_{task}")))
        .collect();
    if args.resume.is_none() && !active.is_empty() {
        let list: Vec<&str> = active.iter().map(|(_, t)| t.as_str()).collect();
        bail!(
            "{} already has SLURM tasks queued or running ({}); wait for them, or cancel them with scancel, or resubmit only what is missing with: {}",
            plan.out_dir.display(),
            list.join(", "),
            slurm::resume_command(&plan.out_dir)
        );
    }
    let todo: Vec<usize> = plan
        .shard_ids()
        .into_iter()
        .filter(|id| sweep::shard_state(&plan, *id) != ShardState::Done)
        .filter(|id| args.resume.is_none() || !active.iter().any(|(s, _)| *s == id.index))
        .map(|id| id.index)
        .collect();

    // The sbatch arguments: a fresh submission takes the script's own --array.
    let all = todo.len() == plan.shards.len() && args.resume.is_none();
    let mut array_args: Vec<String> = Vec::new();
    if !all {
        array_args.push(format!("--array={}", inputs.array_spec(&todo)));
    }
    let merge_waits_on = |array_job: Option<&str>| -> Vec<String> {
        let mut deps: Vec<String> = array_job.map(|j| vec![j.to_string()]).unwrap_or_default();
        deps.extend(active.iter().map(|(_, t)| t.clone()));
        deps
    };
    let merge_args = |deps: &[String]| -> Vec<String> {
        if deps.is_empty() {
            Vec::new()
        } else {
            vec![format!("--dependency=afterok:{}", deps.join(":")), "--kill-on-invalid-dep=yes".to_string()]
        }
    };

    if args.dry_run {
        println!("# {} (written, not submitted)\n{}", array_script.display(), scripts.array);
        println!("# {} (written, not submitted)\n{}", merge_script.display(), scripts.merge);
        println!("# would run:");
        if !todo.is_empty() {
            println!(
                "sbatch --parsable {}{}",
                array_args.iter().map(|a| format!("{a} ")).collect::<String>(),
                array_script.display()
            );
        }
        let deps = merge_waits_on((!todo.is_empty()).then_some("<array job id>"));
        println!(
            "sbatch --parsable {}{}",
            merge_args(&deps).iter().map(|a| format!("{a} ")).collect::<String>(),
            merge_script.display()
        );
        return Ok(());
    }

    if todo.is_empty() && active.is_empty() && plan.out_dir.join(POINTS_FILE).exists() {
        println!(
            "sweep {}: every shard is done and merged ({}); nothing to submit",
            plan.name,
            plan.out_dir.join(POINTS_FILE).display()
        );
        return Ok(());
    }
    // An earlier merge job still waiting would merge too early or never: replace it.
    for rec in records.iter().filter(|r| r.kind == JobKind::Merge) {
        if states.get(&rec.job).is_some_and(|s| s.active()) {
            slurm::scancel(&rec.job)?;
            eprintln!("[ipva] cancelled the earlier merge job {}; a new one follows", rec.job);
        }
    }
    let array_job = if todo.is_empty() {
        None
    } else {
        let job = slurm::sbatch(&array_args, &array_script)?;
        slurm::record(&plan.out_dir, &JobRecord { kind: JobKind::Array, job: job.clone(), shards: todo.clone() })?;
        Some(job)
    };
    let deps = merge_waits_on(array_job.as_deref());
    let merge_job = slurm::sbatch(&merge_args(&deps), &merge_script).with_context(|| {
        format!(
            "the array job {} was submitted, but the merge job was not; submit it with: sbatch {} {}",
            array_job.as_deref().unwrap_or("-"),
            merge_args(&deps).join(" "),
            merge_script.display()
        )
    })?;
    slurm::record(&plan.out_dir, &JobRecord { kind: JobKind::Merge, job: merge_job.clone(), shards: Vec::new() })?;

    println!(
        "sweep {}: {} points in {} shards -> {}",
        plan.name,
        plan.points.len(),
        plan.shards.len(),
        plan.out_dir.display()
    );
    if let Some(job) = &array_job {
        println!(
            "array job: {job} (shards {}{})",
            slurm::array_ranges(&todo),
            inputs.options.max_concurrent.map(|k| format!(", at most {k} at once")).unwrap_or_default()
        );
    }
    if !active.is_empty() {
        let list: Vec<&str> = active.iter().map(|(_, t)| t.as_str()).collect();
        println!("still running from earlier: {}", list.join(", "));
    }
    println!(
        "merge job: {merge_job} (starts when every task succeeded: {})",
        if deps.is_empty() { "no dependency".to_string() } else { format!("afterok:{}", deps.join(":")) }
    );
    let ids: Vec<String> = array_job.iter().cloned().chain(std::iter::once(merge_job.clone())).collect();
    println!("watch:    squeue -j {}", ids.join(","));
    println!("finished: sacct -j {} --format=JobID,JobName,State,ExitCode,Elapsed", ids.join(","));
    println!("status:   ipva status {}", slurm::shell_quote(&plan.out_dir.display().to_string()));
    println!("logs:     {}", dir.join(slurm::LOGS_DIR).display());
    println!("if a task fails or is cancelled: {}", slurm::resume_command(&plan.out_dir));
    Ok(())
}
