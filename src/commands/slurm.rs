//! `ipva slurm submit SPEC | --resume DIR`: write the array and merge scripts under
//! `DIR/slurm/`, submit them with `sbatch --parsable` (as several array jobs where the tasks
//! exceed the cluster's `MaxArraySize`), record the job ids, and print how to watch them.
//! Everything that can fail (spec, options, missing sbatch, unwritable directory) fails before
//! anything is submitted, and the options are kept for `--resume` only once SLURM accepted them.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::AtEdge;
use crate::cli::{SlurmArgs, SlurmCommand, SubmitArgs};
use crate::results::{self, ShardState};
use crate::slurm::{self, ArrayPart, ClusterConfig, JobKind, JobRecord, ScriptInputs, SlurmError, SlurmOptions};
use crate::sweep_spec::{Plan, Scope, SweepSpec};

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

/// The plan and the resolved options: from the directory (`--resume`) or the spec, then the flags.
fn plan_and_options(args: &SubmitArgs) -> Result<(Plan, SlurmOptions)> {
    let flags = args.slurm.clone();
    flags.validate().map_err(|e| slurm::option_error(&e.flag(), &e.value, &e.allowed))?;
    match (&args.resume, &args.spec) {
        (Some(dir), _) => {
            // Checked when first submitted; the shards' states need their keys only.
            let plan = results::stored_plan_in(dir, Scope::Shards(&[]))?;
            let base = slurm::stored_options(dir)?.unwrap_or_else(|| plan.slurm.clone());
            Ok((plan, base.overridden_by(&flags)))
        }
        (None, Some(spec)) => {
            // Every point checked before anything is submitted (its tasks check only their
            // own); kept only for a staged sweep, whose stages are chosen from them.
            let (source, parsed) = SweepSpec::read(spec)?;
            let scope = if parsed.prune.is_some() { Scope::Whole } else { Scope::Checked };
            let mut plan = Plan::resolve_in(source, parsed, scope)?;
            if let Some(out) = &args.out {
                plan.out_dir = out.clone();
            }
            let options = plan.slurm.overridden_by(&flags);
            Ok((plan, options))
        }
        (None, None) => bail!("ipva slurm submit: give a sweep spec, or --resume DIR"),
    }
}

/// The shards to submit, and the earlier tasks (shard, `JOB_TASK`) still queued or running.
struct Todo {
    shards: Vec<usize>,
    active: Vec<(usize, String)>,
    states: std::collections::BTreeMap<String, slurm::TaskState>,
    records: Vec<JobRecord>,
}

/// The unfinished shards of `plan` (a whole sweep, or one stage of a pruned one).
fn todo(plan: &Plan, args: &SubmitArgs) -> Result<Todo> {
    let records = slurm::records(&plan.out_dir);
    let jobs: Vec<String> = records.iter().map(|r| r.job.clone()).collect();
    let states =
        if args.dry_run || jobs.is_empty() { Default::default() } else { slurm::job_states(&jobs).unwrap_or_default() };
    let active: Vec<(usize, String)> = slurm::latest_tasks(&plan.out_dir, plan.stage.as_deref().unwrap_or(""))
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
    let shards = plan
        .shard_ids()
        .into_iter()
        .filter(|id| results::shard_state(plan, *id) != ShardState::Done)
        .filter(|id| !active.iter().any(|(s, _)| *s == id.index))
        .map(|id| id.index)
        .collect();
    Ok(Todo { shards, active, states, records })
}

/// The `sbatch` arguments and script arguments of one array job. A fresh submission whose one
/// array is the script's own `#SBATCH --array` line takes it as it is.
fn array_args(inputs: &ScriptInputs, part: &ArrayPart, whole: bool) -> (Vec<String>, Vec<String>) {
    let args = if whole { Vec::new() } else { vec![format!("--array={}", inputs.array_spec(&part.indices))] };
    let script_args = if part.offset > 0 { vec![part.offset.to_string()] } else { Vec::new() };
    (args, script_args)
}

fn merge_args(deps: &[String]) -> Vec<String> {
    if deps.is_empty() {
        Vec::new()
    } else {
        vec![format!("--dependency=afterok:{}", deps.join(":")), "--kill-on-invalid-dep=yes".to_string()]
    }
}

fn command_line(args: &[String]) -> String {
    args.iter().map(|a| format!("{a} ")).collect()
}

fn submit(args: SubmitArgs) -> Result<()> {
    let (mut plan, options) = plan_and_options(&args)?;
    if !args.dry_run {
        for program in ["sbatch", "squeue"] {
            if !slurm::on_path(program) {
                return Err(SlurmError::Missing(program).into());
            }
        }
    }
    plan.out_dir = absolute(&plan.out_dir)?;
    results::prepare_out_dir(&plan)?;
    let Some((stage, then)) = next_step(&plan)? else {
        println!(
            "sweep {}: every shard is done and merged ({}); nothing to submit",
            plan.name,
            crate::results::ResultsDir::new(&plan.out_dir).points().display()
        );
        return Ok(());
    };
    let cluster = ClusterConfig::read();
    let inputs = ScriptInputs {
        name: plan.name.clone(),
        hash: plan.hash,
        shards: stage.shards.len(),
        points: stage.points.len(),
        out_dir: plan.out_dir.clone(),
        ipva: std::env::current_exe().context("finding the path of this ipva executable")?,
        options,
        max_array_size: cluster.max_array_size,
        stage: stage.stage.clone(),
        then,
    };
    let scripts = inputs.render();
    inputs.write(&scripts)?;
    let todo = todo(&stage, &args)?;
    let layout = inputs.layout();
    let parts = layout.arrays(&todo.shards);
    let whole = parts.len() == 1 && todo.shards.len() == stage.shards.len() && args.resume.is_none();
    let tasks: usize = parts.iter().map(|p| p.indices.len()).sum();
    if let Some(max) = cluster.max_job_count.filter(|&m| tasks > m) {
        eprintln!(
            "[ipva] warning: {tasks} array tasks, more than the cluster's MaxJobCount ({max}); tasks beyond it wait until others end. Fewer tasks: --shards-per-task {}",
            layout.shards.div_ceil(max / 2).max(2)
        );
    }
    let step = Step { plan: &plan, inputs: &inputs, todo: &todo, parts: &parts, whole, cluster: &cluster };
    if args.dry_run {
        step.print_dry_run(&scripts);
        return Ok(());
    }
    step.submit()
}

/// What to submit next: the first stage with unfinished shards (the whole sweep for a plain
/// one) and what follows its array; `None` when everything is done and merged. A staged
/// sweep whose stages are all done gets a merge job alone (an empty array). The job after a
/// stage's array submits the next stage, unless the strategy says the stage is its last.
fn next_step(plan: &Plan) -> Result<Option<(Plan, slurm::Then)>> {
    let merged = crate::results::ResultsDir::new(&plan.out_dir).points().exists();
    let Some(prune) = &plan.prune else {
        let unfinished = plan.shard_ids().into_iter().any(|id| results::shard_state(plan, id) != ShardState::Done);
        return Ok((unfinished || !merged).then(|| (plan.clone(), slurm::Then::Merge)));
    };
    let known = crate::prune::walk(plan, prune, &plan.out_dir).map_err(AtEdge::at_edge)?;
    let is_last = known.pending_is_last();
    if let Some((stage, why)) = known.pending {
        let unfinished = stage.shard_ids().into_iter().any(|id| results::shard_state(&stage, id) != ShardState::Done);
        if !unfinished {
            bail!(
                "{}: the {} stage's shards are done but its rows cannot be read to go on ({why}); see ipva status {}",
                plan.out_dir.display(),
                stage.stage.as_deref().unwrap_or("?"),
                plan.out_dir.display()
            );
        }
        let then = if is_last { slurm::Then::Merge } else { slurm::Then::NextStage };
        return Ok(Some((stage, then)));
    }
    let last = known.done.last().map_or_else(|| plan.clone(), |d| d.plan.clone());
    Ok((!merged).then_some((Plan { shards: Vec::new(), ..last }, slurm::Then::Merge)))
}

/// One submission: the arrays of a stage's unfinished shards and the job after them.
struct Step<'a> {
    plan: &'a Plan,
    inputs: &'a ScriptInputs,
    todo: &'a Todo,
    parts: &'a [ArrayPart],
    whole: bool,
    cluster: &'a ClusterConfig,
}

impl Step<'_> {
    fn scripts(&self) -> (PathBuf, PathBuf) {
        let (array, after) = self.inputs.script_names();
        (self.inputs.slurm_dir().join(array), self.inputs.slurm_dir().join(after))
    }

    fn stage(&self) -> String {
        self.inputs.stage.clone().unwrap_or_default()
    }

    fn print_dry_run(&self, scripts: &slurm::Scripts) {
        let (array_script, merge_script) = self.scripts();
        println!("# {} (written, not submitted)\n{}", array_script.display(), scripts.array);
        println!("# {} (written, not submitted)\n{}", merge_script.display(), scripts.merge);
        if !self.cluster.known {
            println!(
                "# MaxArraySize: no controller answers here; SLURM's default {} assumed",
                self.cluster.max_array_size
            );
        }
        println!("# would run:");
        for part in self.parts {
            let (a, s) = array_args(self.inputs, part, self.whole);
            let tail: String = s.iter().map(|x| format!(" {x}")).collect();
            println!("sbatch --parsable {}{}{tail}", command_line(&a), array_script.display());
        }
        let n = self.parts.len();
        let mut deps: Vec<String> =
            (1..=n).map(|i| if n == 1 { "<array job id>".into() } else { format!("<array job {i} id>") }).collect();
        deps.extend(self.todo.active.iter().map(|(_, t)| t.clone()));
        println!("sbatch --parsable {}{}", command_line(&merge_args(&deps)), merge_script.display());
    }

    fn submit(&self) -> Result<()> {
        let (array_script, merge_script) = self.scripts();
        let out_dir = &self.plan.out_dir;
        // An earlier merge job still waiting would merge too early or never: replace it (but
        // not the job this runs in, which submits the next stage).
        let own = std::env::var("SLURM_JOB_ID").ok();
        for rec in self.todo.records.iter().filter(|r| r.kind == JobKind::Merge && Some(&r.job) != own.as_ref()) {
            if self.todo.states.get(&rec.job).is_some_and(|s| s.active()) {
                slurm::scancel(&rec.job)?;
                eprintln!("[ipva] cancelled the earlier merge job {}; a new one follows", rec.job);
            }
        }
        let mut array_jobs: Vec<(String, &ArrayPart)> = Vec::new();
        for part in self.parts {
            let (a, s) = array_args(self.inputs, part, self.whole);
            let job = slurm::sbatch(&a, &array_script, &s).with_context(|| {
                let done: Vec<&str> = array_jobs.iter().map(|(j, _)| j.as_str()).collect();
                format!(
                    "array job {} of {} was refused{}; cancel those with scancel and submit again, or resubmit the rest with: {}",
                    array_jobs.len() + 1,
                    self.parts.len(),
                    if done.is_empty() { String::new() } else { format!(" (submitted before it: {})", done.join(", ")) },
                    slurm::resume_command(out_dir)
                )
            })?;
            let per_task = self.inputs.layout().per_task;
            let (shards, offset, stage) = (part.shards.clone(), part.offset, self.stage());
            let rec = JobRecord { kind: JobKind::Array, job: job.clone(), shards, offset, per_task, stage };
            slurm::record(out_dir, &rec)?;
            array_jobs.push((job, part));
        }
        self.inputs.write_options()?;
        let mut deps: Vec<String> = array_jobs.iter().map(|(j, _)| j.clone()).collect();
        deps.extend(self.todo.active.iter().map(|(_, t)| t.clone()));
        let merge_job = slurm::sbatch(&merge_args(&deps), &merge_script, &[]).with_context(|| {
            format!(
                "the array jobs were submitted, but the job after them was not; submit it with: sbatch {}{}",
                command_line(&merge_args(&deps)),
                merge_script.display()
            )
        })?;
        let rec = JobRecord {
            kind: JobKind::Merge,
            job: merge_job.clone(),
            shards: Vec::new(),
            offset: 0,
            per_task: 1,
            stage: self.stage(),
        };
        slurm::record(out_dir, &rec)?;
        // The command a user typed (not the one a stage's job runs to submit the next).
        if own.is_none() || self.todo.records.is_empty() {
            let argv: Vec<String> = std::env::args().skip(1).map(|a| slurm::shell_quote(&a)).collect();
            slurm::record_command(out_dir, &format!("ipva {}", argv.join(" ")))?;
        }
        let submitted =
            Submitted { array_jobs: &array_jobs, merge_job: &merge_job, deps: &deps, cluster: self.cluster };
        print_submitted(self.plan, self.inputs, self.todo, &submitted);
        Ok(())
    }
}

struct Submitted<'a> {
    array_jobs: &'a [(String, &'a ArrayPart)],
    merge_job: &'a str,
    deps: &'a [String],
    cluster: &'a ClusterConfig,
}

fn print_submitted(plan: &Plan, inputs: &ScriptInputs, todo: &Todo, s: &Submitted) {
    let layout = inputs.layout();
    let per_task = if layout.per_task > 1 { format!(", {} per task", layout.per_task) } else { String::new() };
    println!(
        "sweep {}: {} points in {} shards{per_task} -> {}",
        plan.name,
        plan.point_count(),
        plan.shards.len(),
        plan.out_dir.display()
    );
    if let Some(stage) = &inputs.stage {
        println!("stage {stage}: {} points in {} shards", inputs.points, inputs.shards);
    }
    for (job, part) in s.array_jobs {
        let offset = if part.offset > 0 { format!(", task ids + {}", part.offset) } else { String::new() };
        println!(
            "array job: {job} (shards {}{offset}{})",
            slurm::array_ranges(&part.shards),
            inputs.options.max_concurrent.map(|k| format!(", at most {k} at once")).unwrap_or_default()
        );
    }
    if s.array_jobs.len() > 1 {
        println!("({} array jobs: the cluster's MaxArraySize is {})", s.array_jobs.len(), s.cluster.max_array_size);
    }
    if !todo.active.is_empty() {
        let list: Vec<&str> = todo.active.iter().map(|(_, t)| t.as_str()).collect();
        println!("still running from earlier: {}", list.join(", "));
    }
    let does = match inputs.then {
        slurm::Then::Merge => "starts",
        slurm::Then::NextStage => "plans and submits the next stage, or merges after the last,",
    };
    let after = inputs.then.job_name();
    println!(
        "{after}: {} ({does} when every task succeeded: {})",
        s.merge_job,
        if s.deps.is_empty() { "no dependency".to_string() } else { format!("afterok:{}", s.deps.join(":")) }
    );
    let ids: Vec<String> =
        s.array_jobs.iter().map(|(j, _)| j.clone()).chain(std::iter::once(s.merge_job.to_string())).collect();
    println!("watch:    squeue -j {}", ids.join(","));
    if s.cluster.accounting {
        println!("finished: sacct -j {} --format=JobID,JobName,State,ExitCode,Elapsed", ids.join(","));
    } else {
        println!(
            "finished: scontrol show job {} (accounting is off on this cluster, so sacct cannot tell; ended jobs stay listed for MinJobAge)",
            ids.join(",")
        );
    }
    println!("status:   ipva status {}", slurm::shell_quote(&plan.out_dir.display().to_string()));
    println!("logs:     {}", inputs.slurm_dir().join(slurm::LOGS_DIR).display());
    println!("if a task fails or is cancelled: {}", slurm::resume_command(&plan.out_dir));
}
