//! `test-three-stages`: the driver's test strategy, three stages of the sweep's own Monte
//! Carlo, each chosen from the rows before it. It is reachable from a spec (`[prune] method =
//! "test-three-stages"`, not listed among the offered methods) because the tests that need it
//! run the real binary, locally and as SLURM jobs that read the spec copy; its merged table
//! is the unstaged sweep's, so nothing it writes could pass for a pruned map.
//!
//! 1. **one**: the even cells (grid index 0, 2, 4, …);
//! 2. **two**: each odd cell whose lower neighbour's curvature (from stage one) is at least the
//!    median of stage one's curvatures — chosen from rows, as a refinement would;
//! 3. **three**: a revisit of the stage-two cell (else the stage-one cell) of largest
//!    curvature with twice the sweep's realizations.
//!
//! The revisited cell's row is its stage-three row; a cell no stage computed takes the class
//! of the nearest computed cell (`class_source = "filled"`, no Monte Carlo numbers), as
//! `mc-refine` fills.

use super::cells::{self, FILLED};
use super::{Filled, PruneError, Stage, StageRows, Strategy};
use crate::arrow::array::Float64Array;
use crate::arrow::array::UInt64Array;
use crate::io::table;
use crate::sweep_spec::Plan;

/// The stages, in order.
pub const STAGES: [&str; 3] = ["one", "two", "three"];

pub struct ThreeStages;

/// The curvature of each grid cell a stage computed (`None` elsewhere).
fn curvatures(grid: &Plan, done: &StageRows) -> Result<Vec<Option<f64>>, PruneError> {
    let Some(rows) = &done.rows else { return Ok(vec![None; grid.points.len()]) };
    let keys = table::column::<UInt64Array>(rows, "key_u64").map_err(cells::rows_error)?;
    let curvature = table::column::<Float64Array>(rows, "curvature").map_err(cells::rows_error)?;
    let of: std::collections::HashMap<u64, f64> =
        (0..rows.num_rows()).map(|r| (keys.value(r), curvature.value(r))).collect();
    Ok(grid.points.iter().map(|p| of.get(&p.key).copied()).collect())
}

/// The cell of largest curvature (NaN last, ties to the lower index).
fn largest(curvature: &[Option<f64>]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (k, c) in curvature.iter().enumerate() {
        let Some(c) = c.filter(|c| !c.is_nan()) else { continue };
        if best.is_none_or(|(_, b)| c > b) {
            best = Some((k, c));
        }
    }
    best.map(|(k, _)| k).or_else(|| curvature.iter().position(Option::is_some))
}

impl Strategy for ThreeStages {
    fn method(&self) -> &'static str {
        "test-three-stages"
    }

    fn first(&self, grid: &Plan) -> Stage {
        Stage::of(STAGES[0], (0..grid.points.len()).step_by(2).collect())
    }

    fn next(&self, grid: &Plan, done: &[StageRows]) -> Result<Option<Stage>, PruneError> {
        match done {
            [one] => {
                let c = curvatures(grid, one)?;
                let mut known: Vec<f64> = c.iter().flatten().copied().filter(|c| !c.is_nan()).collect();
                known.sort_by(f64::total_cmp);
                let median = known.get(known.len() / 2).copied().unwrap_or(f64::NEG_INFINITY);
                let cells = (1..grid.points.len())
                    .step_by(2)
                    .filter(|&k| c[k - 1].is_some_and(|x| x >= median || x.is_nan() && known.is_empty()))
                    .collect();
                Ok(Some(Stage::of(STAGES[1], cells)))
            }
            [one, two] => {
                let revisit = match largest(&curvatures(grid, two)?) {
                    Some(k) => Some(k),
                    None => largest(&curvatures(grid, one)?),
                };
                let cells: Vec<usize> = revisit.into_iter().collect();
                let mut settings = grid.settings.clone();
                settings.realizations *= 2;
                Ok(Some(Stage { settings: Some(settings), ..Stage::of(STAGES[2], cells) }))
            }
            _ => Ok(None),
        }
    }

    /// Every cell's row from the last stage that computed it.
    fn fill(&self, grid: &Plan, done: &[StageRows]) -> Result<Filled, PruneError> {
        let all: Vec<&StageRows> = done.iter().collect();
        let (computed, units) =
            cells::joined(&all)?.ok_or_else(|| cells::rows_error("test-three-stages: no stage has rows"))?;
        let rows = cells::computed_rows(grid, &computed)?;
        let class = cells::computed_classes(&computed, &rows)?;
        let class: Vec<Option<&str>> = class.iter().map(|c| c.as_deref()).collect();
        let coords: Vec<Vec<usize>> = grid.points.iter().map(|p| p.coords.clone()).collect();
        let source = crate::sweep_spec::prune::Lattice::fill(&coords, &class);
        let filled: Vec<&str> =
            (0..rows.len()).map(|k| source[k].and_then(|j| class[j]).unwrap_or("undetermined")).collect();
        let rows = cells::every_cell(grid, &computed, &rows, &filled, FILLED, None)?;
        Ok(Filled { rows, units, note: None })
    }

    fn stage_names(&self) -> Vec<String> {
        STAGES.map(String::from).to_vec()
    }
}
