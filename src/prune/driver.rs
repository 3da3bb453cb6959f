//! The one driver of staged sweeps: it asks a [`Strategy`] for stage after stage, runs each
//! stage's shards with the executor ([`run`]), finds how far a results directory has got
//! ([`walk`], for `ipva status`, `ipva run --stage` and `ipva slurm submit`), and merges the
//! stages into one row per grid cell ([`merge`]).

use std::path::Path;

use super::{Filled, MAX_STAGES, PruneError, Stage, StageRows, Strategy, strategy};
use crate::merge::{self, MergeError, Merged};
use crate::sweep_spec::Plan;
use crate::sweep_spec::prune::Prune;

/// How far a staged sweep has got in its results directory.
pub struct Known {
    pub strategy: Box<dyn Strategy>,
    /// The stages whose rows are in, in order.
    pub done: Vec<StageRows>,
    /// The first stage whose rows cannot be read yet (its plan), and why (unfinished,
    /// damaged or foreign shards); `None` when every stage is done.
    pub pending: Option<(Plan, MergeError)>,
}

impl Known {
    /// The plans of every stage known so far: those done, then the pending one.
    pub fn stages(&self) -> Vec<&Plan> {
        self.done.iter().map(|d| &d.plan).chain(self.pending.as_ref().map(|(p, _)| p)).collect()
    }

    /// The stages that follow the known ones, by name, where the strategy fixes them.
    pub fn later(&self) -> Vec<String> {
        self.strategy.stage_names().into_iter().skip(self.stages().len()).collect()
    }

    /// Whether the pending stage is the strategy's last (its follower merges).
    pub fn pending_is_last(&self) -> bool {
        let names = self.strategy.stage_names();
        !names.is_empty() && self.done.len() + 1 >= names.len()
    }
}

/// Refuse a stage the strategy cannot mean: a name used before, a cell outside the grid, one
/// stage too many.
fn check(strategy: &dyn Strategy, grid: &Plan, stage: &Stage, done: &[StageRows]) -> Result<(), PruneError> {
    let method = strategy.method();
    if done.len() >= MAX_STAGES {
        return Err(PruneError::TooManyStages { method });
    }
    if done.iter().any(|d| d.stage.name == stage.name) {
        return Err(PruneError::StageTwice { method, stage: stage.name.clone() });
    }
    if let Some(&cell) = stage.cells.iter().find(|&&k| k >= grid.points.len()) {
        return Err(PruneError::OutsideGrid { method, stage: stage.name.clone(), cell, cells: grid.points.len() });
    }
    Ok(())
}

/// A finished stage's rows, read from its shards.
fn read(stage: Stage, plan: Plan, dir: &Path) -> Result<StageRows, MergeError> {
    if plan.points.is_empty() {
        return Ok(StageRows { stage, plan, rows: None, units: String::new(), spec_file: None });
    }
    let (rows, units, spec_file) = merge::collect(&plan, dir)?;
    Ok(StageRows { stage, plan, rows: Some(rows), units, spec_file })
}

/// How far the staged sweep `grid` has got in `dir`: every stage whose rows are in, and the
/// first that is not.
pub fn walk(grid: &Plan, prune: &Prune, dir: &Path) -> Result<Known, PruneError> {
    let strategy = strategy(prune);
    let mut done = Vec::new();
    let mut next = Some(strategy.first(grid));
    while let Some(stage) = next {
        check(strategy.as_ref(), grid, &stage, &done)?;
        let plan = stage.plan(grid);
        match read(stage, plan.clone(), dir) {
            Ok(rows) => done.push(rows),
            Err(e) => return Ok(Known { strategy, done, pending: Some((plan, e)) }),
        }
        next = strategy.next(grid, &done)?;
    }
    Ok(Known { strategy, done, pending: None })
}

/// Run the staged sweep `grid` to the end here: stage after stage, then the merge. Stages
/// already done are read, not rerun; a stage's finished points are kept.
pub fn run(grid: &Plan, prune: &Prune) -> Result<Merged, PruneError> {
    let strategy = strategy(prune);
    let dir = &grid.out_dir;
    let mut done = Vec::new();
    let mut next = Some(strategy.first(grid));
    while let Some(stage) = next {
        check(strategy.as_ref(), grid, &stage, &done)?;
        let plan = stage.plan(grid);
        eprintln!("[ipva] {}: {}", grid.name, strategy.announce(grid, &stage, &done));
        if !plan.points.is_empty() {
            crate::execute::run_all_shards(&plan)?;
        }
        done.push(read(stage, plan, dir)?);
        next = strategy.next(grid, &done)?;
    }
    write(grid, strategy.as_ref(), &done, dir)
}

/// Merge the staged sweep `grid` whose stages are all in `dir` into one row per grid cell.
///
/// The merge record ([`crate::results::merged`]) is around it: from its start the directory
/// no longer counts as merged, and only once the last output is written it does again. A
/// refused merge moves the earlier `points.parquet` aside, as a refused plain merge does.
pub fn merge(grid: &Plan, prune: &Prune, dir: &Path) -> Result<Merged, PruneError> {
    let merged = walk(grid, prune, dir).and_then(|known| match known.pending {
        Some((plan, e)) => Err(unfinished(dir, &plan, e).into()),
        None => write(grid, known.strategy.as_ref(), &known.done, dir),
    });
    if merged.is_err() {
        merge::retire_stale_points(dir);
    }
    merged
}

/// The strategy's fill of the grid, written with the maps, surfaces and spectra, inside the
/// merge record.
fn write(grid: &Plan, strategy: &dyn Strategy, done: &[StageRows], dir: &Path) -> Result<Merged, PruneError> {
    let record = |e: crate::io::FileError| PruneError::Merge(merge::io(e));
    crate::results::merged::begin(grid, dir).map_err(record)?;
    let merged = fill_and_write(grid, strategy, done, dir)?;
    crate::results::merged::finish(dir).map_err(record)?;
    Ok(merged)
}

fn fill_and_write(grid: &Plan, strategy: &dyn Strategy, done: &[StageRows], dir: &Path) -> Result<Merged, PruneError> {
    // The spec file the first stage was run from (not the copy in `dir`), for provenance.
    let mut grid = grid.clone();
    if let Some(file) = done.first().and_then(|d| d.spec_file.clone()) {
        grid.source.file = file;
    }
    let Filled { rows, units, note } = strategy.fill(&grid, done)?;
    if let Some(note) = note {
        eprintln!("[ipva] {}: {note}", grid.name);
    }
    Ok(merge::write_outputs(&grid, &rows, units, dir)?)
}

/// A merge refused because a stage has unfinished shards: say how to finish it.
fn unfinished(dir: &Path, stage: &Plan, e: MergeError) -> MergeError {
    match e {
        MergeError::MissingShards { .. } => MergeError::Unfinished {
            dir: dir.display().to_string(),
            stage: stage.stage.clone().unwrap_or_default(),
            reason: Box::new(e),
            spec: crate::results::ResultsDir::new(dir).spec_copy().display().to_string(),
        },
        other => other,
    }
}
