//! Pruned sweeps: strategies that spend Monte Carlo only where the map needs it, run as stages
//! by the one executor ([`crate::sweep`]) and merged into one row per grid cell ([`cells`]):
//! `[prune] method = "mc-refine"` ([`mc_refine`]: a coarse lattice refined near class changes)
//! and `method = "screen"` ([`screen`]: the averaged detector everywhere, Monte Carlo where it
//! is not sure). The geometry of their stages is in [`crate::sweep_spec::prune`].
//!
//! This module sits above [`crate::merge`]: a merge of a results directory comes here first
//! ([`merge`]), and the merge layer never calls back into pruning.

pub mod cells;
pub mod mc_refine;
pub mod screen;

use std::path::Path;

use crate::merge::{self, MergeError, Merged};
use crate::sweep;
use crate::sweep_spec::Plan;
use crate::sweep_spec::prune::Prune;

/// Merge the results directory `dir`: a pruned sweep's stages into one row per grid cell, or
/// a plain sweep's shards.
pub fn merge(dir: &Path) -> Result<Merged, MergeError> {
    let plan = sweep::stored_plan(dir)?;
    merge_with(&plan, dir)
}

/// Merge `plan`'s results in `dir` with the merge record around it
/// ([`crate::results::merged`]): from its start the directory no longer counts as merged, and
/// only once the last output is written it does again. A refused merge of a pruned sweep moves
/// the earlier `points.parquet` aside, as a refused plain merge does.
pub fn merge_with(plan: &Plan, dir: &Path) -> Result<Merged, MergeError> {
    crate::results::merged::begin(plan, dir)?;
    let merged = match &plan.prune {
        Some(Prune::McRefine(lattice)) => mc_refine::merge(plan, lattice, dir),
        Some(Prune::Screen(screen)) => screen::merge(plan, screen, dir),
        None => merge::merge_plan(plan.clone(), dir),
    };
    if merged.is_err() && plan.prune.is_some() {
        merge::retire_stale_points(dir);
    }
    let merged = merged?;
    crate::results::merged::finish(dir)?;
    Ok(merged)
}

/// Run a pruned sweep to the end: its stages in order, then the merge.
pub fn run(plan: &Plan, prune: &Prune) -> anyhow::Result<Merged> {
    match prune {
        Prune::McRefine(lattice) => mc_refine::run(plan, lattice),
        Prune::Screen(screen) => screen::run(plan, screen),
    }
}

/// The stages whose points are known now (the first always; the second once the first can be
/// merged), and the names of all stages in order.
pub fn stages(plan: &Plan) -> (Vec<Plan>, [&'static str; 2]) {
    match &plan.prune {
        Some(Prune::McRefine(lattice)) => (mc_refine::stages(plan, lattice), mc_refine::STAGES),
        Some(Prune::Screen(screen)) => (screen::stages(plan, screen), screen::STAGES),
        None => (Vec::new(), ["", ""]),
    }
}

/// A merge refused because a stage has unfinished shards: say how to finish it.
fn unfinished(dir: &Path, e: MergeError) -> MergeError {
    match e {
        MergeError::MissingShards { .. } => MergeError::Io(anyhow::anyhow!(
            "{}: a stage of this pruned sweep is unfinished ({e}); finish it here with ipva run {} --out {}, or on SLURM with ipva slurm submit --resume {}",
            dir.display(),
            crate::results::ResultsDir::new(dir).spec_copy().display(),
            dir.display(),
            dir.display()
        )),
        other => other,
    }
}
