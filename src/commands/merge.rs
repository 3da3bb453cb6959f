//! `ipva merge DIR`: all shards of a results directory into points.parquet and, for 2-D
//! sweeps, the bifurcation map and the surfaces; then the default plots (a plotting failure
//! only warns). A staged sweep's stages are merged into one row per grid cell.

use std::path::Path;

use anyhow::Result;

use super::AtEdge;
use crate::cli::DirArgs;
use crate::merge::Merged;
use crate::sweep_spec::Plan;

pub fn run(args: DirArgs) -> Result<()> {
    let plan = crate::results::stored_plan(&args.dir)?;
    let merged = match &plan.prune {
        Some(prune) => crate::prune::merge(&plan, prune, &args.dir).map_err(AtEdge::at_edge)?,
        None => crate::merge::merge_plan(plan, &args.dir)?,
    };
    finish(&merged, &args.dir);
    Ok(())
}

/// Say what a merge of `dir` wrote, then draw the default plots.
pub fn finish(merged: &Merged, dir: &Path) {
    println!("{} rows -> {}", merged.rows, merged.points.display());
    for path in &merged.outputs {
        println!("{}", path.display());
    }
    super::plot::after_merge(dir);
}

/// The whole of `plan` run here: a staged sweep stage by stage, a plain one shard by shard;
/// then the merge and the plots.
pub fn run_here(plan: &Plan) -> Result<()> {
    let merged = match &plan.prune {
        Some(prune) => crate::prune::run(plan, prune).map_err(AtEdge::at_edge)?,
        None => {
            crate::execute::run_all_shards(plan).map_err(AtEdge::at_edge)?;
            crate::merge::merge_plan(crate::results::stored_plan(&plan.out_dir)?, &plan.out_dir)?
        }
    };
    finish(&merged, &plan.out_dir);
    Ok(())
}
