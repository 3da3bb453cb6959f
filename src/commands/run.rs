//! `ipva run SPEC [--stage NAME] [--shard I/N] [--threads K] [--out DIR]`: one shard or a range
//! (a SLURM task's job; of one stage for a staged sweep), or the whole sweep here followed by
//! the merge and the default plots.

use anyhow::{Context, Result, bail};

use super::AtEdge;
use crate::cli::RunArgs;
use crate::shard::ShardId;
use crate::sweep_spec::{Plan, Scope, SweepSpec};
use crate::{execute, results};

pub fn run(args: RunArgs) -> Result<()> {
    // First: choosing a stage reads the stage before it, and that read already runs on the
    // worker threads.
    super::set_threads(args.threads)?;
    let shards = args.shard.as_deref().map(ShardId::parse_range).transpose().map_err(anyhow::Error::msg)?;
    // A task resolves its own shards' points only (`ipva slurm submit` checked them all);
    // a staged sweep chooses a stage's points from the whole grid.
    let (source, spec) = SweepSpec::read(&args.spec)?;
    let scope = match &shards {
        Some(ids) if spec.prune.is_none() => Scope::Shards(ids),
        _ => Scope::Whole,
    };
    let mut plan = Plan::resolve_in(source, spec, scope)?;
    if let Some(out) = args.out {
        refuse_dangling_link(&out)?;
        plan.out_dir = out;
    }
    // A results directory of another sweep is named as such before any stage is looked for.
    results::check_same_sweep(&plan)?;
    let Some(ids) = shards else {
        crate::cancel::install().context("installing the SIGTERM/SIGINT handlers")?;
        results::prepare_out_dir(&plan)?;
        return super::merge::run_here(&plan);
    };
    // The shards of a staged sweep are those of one of its stages; the results directory is
    // the whole sweep's.
    let whole = plan.clone();
    let plan = match (&args.stage, &plan.prune) {
        (Some(name), Some(prune)) => stage_plan(&plan, prune, name, &args.spec)?,
        (None, Some(prune)) => {
            let names = crate::prune::strategy(prune).stage_names();
            let first = names.first().cloned().unwrap_or_else(|| "NAME".into());
            let rest: Vec<String> = names.iter().skip(1).map(|n| format!("--stage {n}")).collect();
            let then = if rest.is_empty() {
                String::new()
            } else {
                format!(" (then {} in turn, each once the one before is done)", rest.join(", "))
            };
            bail!(
                "--shard: {} is a staged sweep ([prune]); name the stage the shards belong to: --stage {first}{then}, or run it whole: ipva run {}",
                args.spec.display(),
                args.spec.display()
            );
        }
        (Some(name), None) => {
            bail!("--stage {name}: {} is not a staged sweep (no [prune] section); drop --stage", args.spec.display())
        }
        (None, None) => plan,
    };
    if let Some(id) = ids.first()
        && id.count != plan.shards.len()
    {
        let what =
            plan.stage.as_ref().map_or(format!("the spec {}", args.spec.display()), |s| format!("its stage {s}"));
        bail!(
            "--shard {id}: {what} has {} shards; allowed: --shard 0/{n} .. {}/{n}",
            plan.shards.len(),
            plan.shards.len().saturating_sub(1),
            n = plan.shards.len()
        );
    }
    // SIGTERM (time limit, preemption, scancel) and SIGINT stop between points and chunks.
    crate::cancel::install().context("installing the SIGTERM/SIGINT handlers")?;
    results::prepare_out_dir(&whole)?;
    if let [id] = ids[..] {
        execute::run_shard(&plan, id).map_err(AtEdge::at_edge)?;
    } else {
        execute::run_shard_range(&plan, &ids).map_err(AtEdge::at_edge)?;
    }
    let text =
        ids.first().zip(ids.last()).map(|(a, b)| if a == b { a.to_string() } else { format!("{}-{b}", a.index) });
    let text = text.unwrap_or_default();
    match &plan.stage {
        Some(stage) => eprintln!(
            "[ipva] {} stage {stage} shard {text}: done; when all its shards are, the next stage or the merge: ipva status {}",
            plan.name,
            plan.out_dir.display()
        ),
        None => eprintln!(
            "[ipva] {} shard {text}: done; merge when all shards are: ipva merge {}",
            plan.name,
            plan.out_dir.display()
        ),
    }
    Ok(())
}

/// The stage `name` of a staged sweep, once the stages before it are done.
fn stage_plan(
    plan: &Plan,
    prune: &crate::sweep_spec::prune::Prune,
    name: &str,
    spec: &std::path::Path,
) -> Result<Plan> {
    let known = crate::prune::walk(plan, prune, &plan.out_dir).map_err(AtEdge::at_edge)?;
    if let Some(stage) = known.stages().into_iter().find(|s| s.stage.as_deref() == Some(name)) {
        if stage.shards.is_empty() {
            bail!("--stage {name}: the stage has no points (every cell was decided before it); nothing to run");
        }
        return Ok(stage.clone());
    }
    let pending = known.pending.as_ref().and_then(|(p, _)| p.stage.clone());
    match pending {
        Some(before) if known.later().iter().any(|n| n == name) || known.strategy.stage_names().is_empty() => bail!(
            "--stage {name}: its points depend on the {before} stage, which is not done yet: run that first (ipva status {})",
            plan.out_dir.display()
        ),
        _ => {
            let mut names: Vec<String> = known.stages().iter().filter_map(|s| s.stage.clone()).collect();
            for later in known.later() {
                if !names.contains(&later) {
                    names.push(later);
                }
            }
            bail!("--stage {name}: {} has the stages {}; allowed: one of them", spec.display(), names.join(", "))
        }
    }
}

/// `--out` naming a symbolic link to nothing: creating the directory there would fail with the
/// operating system's "File exists", which names neither the link nor its target.
fn refuse_dangling_link(out: &std::path::Path) -> Result<()> {
    if let Ok(target) = std::fs::read_link(out)
        && !out.exists()
    {
        bail!(
            "--out {}: a symbolic link to {}, which does not exist; create the target directory or give another --out",
            out.display(),
            target.display()
        );
    }
    Ok(())
}
