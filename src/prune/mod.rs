//! Pruned sweeps: strategies that spend Monte Carlo only where the map needs it, run as stages
//! by the one executor ([`crate::sweep`]) and merged into one row per grid cell. Today one
//! strategy, `[prune] method = "mc-refine"` ([`mc_refine`]); the geometry of its stages is in
//! [`crate::spec::prune`].
//!
//! This module sits above [`crate::merge`]: a merge of a results directory comes here first
//! ([`merge`]), and the merge layer never calls back into pruning.

pub mod mc_refine;

use std::path::Path;

use crate::merge::{self, MergeError, Merged};
use crate::sweep;

pub use mc_refine::{run, stages};

/// Merge the results directory `dir`: a pruned sweep's stages into one row per grid cell, or
/// a plain sweep's shards.
pub fn merge(dir: &Path) -> Result<Merged, MergeError> {
    let plan = sweep::stored_plan(dir)?;
    match plan.prune {
        Some(_) => mc_refine::merge(&plan, dir),
        None => merge::merge_plan(plan, dir),
    }
}
