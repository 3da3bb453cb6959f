//! `mc-refine`: running and merging a pruned sweep (`[prune] method = "mc-refine"`, see
//! [`crate::sweep_spec::prune`]): the coarse stage's shards, then — from the coarse classes — the
//! refine stage's, each in its own shard directory (`shards/coarse/`, `shards/refine/`) with
//! the usual checkpoints, resumption and bit-identity; then one `points.parquet` with a row
//! for every grid cell, `class_source` saying whether its class came from Monte Carlo or was
//! filled from the nearest coarse cell (whose metrics it leaves null).

use std::path::Path;

use crate::arrow::record_batch::RecordBatch;

use super::cells;
use crate::merge::{self, MergeError, Merged};
use crate::sweep::SweepError;
use crate::sweep_spec::Plan;
use crate::sweep_spec::prune::{FILLED, Lattice};

pub use crate::sweep_spec::prune::MC_REFINE_STAGES as STAGES;

/// The coarse stage's plan.
fn coarse_stage(plan: &Plan, prune: &Lattice) -> Plan {
    let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
    plan.stage(STAGES[0], &prune.coarse(&plan.lengths(), &coords))
}

/// The refine stage's plan, from the coarse stage's rows.
fn refine_stage(plan: &Plan, prune: &Lattice, coarse: &RecordBatch) -> Result<Plan, MergeError> {
    let classes = crate::results::rows::classes_by_key(coarse)?;
    let class: Vec<Option<&str>> = plan.points.iter().map(|p| classes.get(&p.key).map(String::as_str)).collect();
    let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
    Ok(plan.stage(STAGES[1], &prune.refine(&plan.lengths(), &coords, &class)))
}

/// The stages whose points are known now: the coarse one, and the refine one once the
/// coarse stage can be merged.
pub fn stages(plan: &Plan, prune: &Lattice) -> Vec<Plan> {
    let coarse = coarse_stage(plan, prune);
    let refine =
        merge::collect(&coarse, &plan.out_dir).ok().and_then(|(rows, _, _)| refine_stage(plan, prune, &rows).ok());
    std::iter::once(coarse).chain(refine).collect()
}

/// Run a pruned sweep to the end: coarse stage, refine stage, merge.
pub fn run(plan: &Plan, prune: &Lattice) -> anyhow::Result<Merged> {
    let dir = &plan.out_dir;
    let coarse = coarse_stage(plan, prune);
    eprintln!("[ipva] {}: coarse stage, {} of {} points", plan.name, coarse.points.len(), plan.points.len());
    crate::sweep::run_all_shards(&coarse).map_err(SweepError::into_anyhow)?;
    let (coarse_rows, _, _) = merge::collect(&coarse, dir)?;
    let refine = refine_stage(plan, prune, &coarse_rows)?;
    eprintln!(
        "[ipva] {}: refine stage, {} points near class changes ({} left to fill)",
        plan.name,
        refine.points.len(),
        plan.points.len() - coarse.points.len() - refine.points.len()
    );
    crate::sweep::run_all_shards(&refine).map_err(SweepError::into_anyhow)?;
    Ok(super::merge_with(plan, dir)?)
}

/// Merge both stages of a pruned sweep into outputs with one row per grid cell.
pub fn merge(plan: &Plan, prune: &Lattice, dir: &Path) -> Result<Merged, MergeError> {
    let rerun = |e| super::unfinished(dir, e);
    let coarse = coarse_stage(plan, prune);
    let (coarse_rows, units, spec_file) = merge::collect(&coarse, dir).map_err(rerun)?;
    let refine = refine_stage(plan, prune, &coarse_rows)?;
    let computed = if refine.points.is_empty() {
        coarse_rows
    } else {
        let (refine_rows, _, _) = merge::collect(&refine, dir).map_err(rerun)?;
        crate::arrow::compute::concat_batches(&coarse_rows.schema(), &[coarse_rows, refine_rows])
            .map_err(|e| anyhow::anyhow!("the two stages' rows differ in layout: {e}"))?
    };
    let mut plan = plan.clone();
    if let Some(file) = spec_file {
        plan.source.file = file;
    }
    let rows = cells::computed_rows(&plan, &computed)?;
    let class = cells::computed_classes(&computed, &rows)?;
    let class: Vec<Option<&str>> = class.iter().map(|c| c.as_deref()).collect();
    let coords: Vec<Vec<usize>> = plan.points.iter().map(|p| p.coords.clone()).collect();
    let source = Lattice::fill(&coords, &class);
    let filled: Vec<&str> =
        (0..rows.len()).map(|k| source[k].and_then(|j| class[j]).unwrap_or("undetermined")).collect();
    let all = cells::every_cell(&plan, &computed, &rows, &filled, FILLED, None)?;
    merge::write_outputs(&plan, &all, units, dir)
}
