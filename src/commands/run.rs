//! `ipva run SPEC [--shard I/N] [--threads K] [--out DIR]`: one shard (the SLURM task's
//! job), or every shard locally followed by the merge and the default plots.

use anyhow::{Context, Result, bail};

use crate::cli::RunArgs;
use crate::shard::ShardId;
use crate::sweep_spec::Plan;
use crate::{merge, sweep};

pub fn run(args: RunArgs) -> Result<()> {
    // First: choosing a stage reads the stage before it, and that read already runs on the
    // worker threads.
    super::set_threads(args.threads)?;
    let mut plan = Plan::from_file(&args.spec)?;
    if let Some(out) = args.out {
        plan.out_dir = out;
    }
    let shards = args.shard.as_deref().map(ShardId::parse_range).transpose().map_err(anyhow::Error::msg)?;
    // The shards of a pruned sweep are those of one of its stages; the results directory is
    // the whole sweep's.
    let whole = plan.clone();
    let plan = match (&args.stage, plan.prune.is_some() && shards.is_some()) {
        (Some(name), true) => stage_plan(&plan, name, &args.spec)?,
        (None, true) => {
            let (_, names) = crate::prune::stages(&plan);
            bail!(
                "--shard: {} is a pruned sweep ([prune]); name the stage the shards belong to: --stage {} (then --stage {} once it is done), or run it whole: ipva run {}",
                args.spec.display(),
                names[0],
                names[1],
                args.spec.display()
            );
        }
        (Some(name), false) => {
            bail!("--stage {name}: {} is not a pruned sweep (no [prune] section); drop --stage", args.spec.display())
        }
        (None, false) => plan,
    };
    if let Some(id) = shards.as_ref().and_then(|ids| ids.first())
        && id.count != plan.shards.len()
    {
        let what = plan.stage.map_or(format!("the spec {}", args.spec.display()), |s| format!("its stage {s}"));
        bail!(
            "--shard {id}: {what} has {} shards; allowed: --shard 0/{n} .. {}/{n}",
            plan.shards.len(),
            plan.shards.len().saturating_sub(1),
            n = plan.shards.len()
        );
    }
    // SIGTERM (time limit, preemption, scancel) and SIGINT stop between points and chunks.
    crate::cancel::install().context("installing the SIGTERM/SIGINT handlers")?;
    sweep::prepare_out_dir(&whole)?;
    if let Some(ids) = shards {
        if let [id] = ids[..] {
            sweep::run_shard(&plan, id).map_err(sweep::SweepError::into_anyhow)?;
        } else {
            sweep::run_shard_range(&plan, &ids).map_err(sweep::SweepError::into_anyhow)?;
        }
        let text =
            ids.first().zip(ids.last()).map(|(a, b)| if a == b { a.to_string() } else { format!("{}-{b}", a.index) });
        let text = text.unwrap_or_default();
        match plan.stage {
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
        return Ok(());
    }
    if let Some(prune) = plan.prune {
        let merged = crate::prune::run(&plan, &prune)?;
        return finish(&plan, &merged);
    }
    sweep::run_all_shards(&plan).map_err(sweep::SweepError::into_anyhow)?;
    let merged = crate::prune::merge(&plan.out_dir)?;
    finish(&plan, &merged)
}

/// The stage `name` of a pruned sweep, once the stages before it are done.
fn stage_plan(plan: &Plan, name: &str, spec: &std::path::Path) -> Result<Plan> {
    let (known, names) = crate::prune::stages(plan);
    if !names.contains(&name) {
        bail!("--stage {name}: {} has the stages {}; allowed: one of them", spec.display(), names.join(", "));
    }
    match known.into_iter().find(|s| s.stage == Some(name)) {
        Some(stage) if stage.shards.is_empty() => {
            bail!("--stage {name}: the stage has no points (every cell was decided before it); nothing to run")
        }
        Some(stage) => Ok(stage),
        None => bail!(
            "--stage {name}: its points depend on the {} stage, which is not done yet: run that first (ipva status {})",
            names[0],
            plan.out_dir.display()
        ),
    }
}

fn finish(plan: &Plan, merged: &merge::Merged) -> Result<()> {
    println!("{} rows -> {}", merged.rows, merged.points.display());
    for path in &merged.outputs {
        println!("{}", path.display());
    }
    super::plot::after_merge(&plan.out_dir);
    Ok(())
}
