//! `ipva run SPEC [--shard I/N] [--threads K] [--out DIR]`: one shard (the SLURM task's
//! job), or every shard locally followed by the merge and the default plots.

use anyhow::{Context, Result, bail};

use crate::cli::RunArgs;
use crate::shard::ShardId;
use crate::spec::Plan;
use crate::{merge, sweep};

pub fn run(args: RunArgs) -> Result<()> {
    let mut plan = Plan::from_file(&args.spec)?;
    if let Some(out) = args.out {
        plan.out_dir = out;
    }
    let shards = args.shard.as_deref().map(ShardId::parse_range).transpose().map_err(anyhow::Error::msg)?;
    if let Some(id) = shards.as_ref().and_then(|ids| ids.first())
        && id.count != plan.shards.len()
    {
        bail!(
            "--shard {id}: the spec {} has {} shards; allowed: --shard 0/{n} .. {}/{n}",
            args.spec.display(),
            plan.shards.len(),
            plan.shards.len() - 1,
            n = plan.shards.len()
        );
    }
    if plan.prune.is_some() && shards.is_some() {
        bail!(
            "--shard: {} is a pruned sweep ([prune]); its refine stage depends on the coarse stage's results, so it runs as one job: ipva run {}",
            args.spec.display(),
            args.spec.display()
        );
    }
    super::set_threads(args.threads)?;
    // SIGTERM (time limit, preemption, scancel) and SIGINT stop between points and chunks.
    crate::cancel::install().context("installing the SIGTERM/SIGINT handlers")?;
    sweep::prepare_out_dir(&plan)?;
    if let Some(ids) = shards {
        if let [id] = ids[..] {
            sweep::run_shard(&plan, id).map_err(sweep::SweepError::into_anyhow)?;
        } else {
            sweep::run_shard_range(&plan, &ids).map_err(sweep::SweepError::into_anyhow)?;
        }
        let text =
            ids.first().zip(ids.last()).map(|(a, b)| if a == b { a.to_string() } else { format!("{}-{b}", a.index) });
        eprintln!(
            "[ipva] {} shard {}: done; merge when all shards are: ipva merge {}",
            plan.name,
            text.unwrap_or_default(),
            plan.out_dir.display()
        );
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

fn finish(plan: &Plan, merged: &merge::Merged) -> Result<()> {
    println!("{} rows -> {}", merged.rows, merged.points.display());
    for path in &merged.outputs {
        println!("{}", path.display());
    }
    super::plot::after_merge(&plan.out_dir);
    Ok(())
}
