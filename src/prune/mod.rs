//! Staged sweeps: strategies that spend Monte Carlo only where the map needs it, run stage by
//! stage by one driver ([`driver`]) over the one executor ([`crate::execute`]).
//!
//! A strategy ([`Strategy`]) says three things, as argmin's solvers do for its executor:
//! what its first stage computes; given the rows of every stage so far, what the next stage
//! computes, or that it is done; and how the stages' rows fill the target grid (the spec's
//! axes), one row per cell ([`cells`]). A stage ([`Stage`]) is any set of grid cells with a
//! name (its shard directory, `shards/<name>/`), optionally another evaluation or other
//! ensemble settings than the sweep's own. The driver runs stages in order locally, lists them
//! for `ipva status`, `ipva run --stage` and `ipva slurm submit` (each stage a dependent array
//! whose follower submits the next), and merges them; it knows no strategy by name.
//!
//! The strategies: `[prune] method = "mc-refine"` ([`lattice`]: a coarse lattice refined near
//! class changes), `method = "screen"` ([`screen`]: the averaged detector everywhere, Monte
//! Carlo where it is not sure), `method = "boundary"` ([`boundary`]: Monte Carlo spent on
//! locating the class boundary, the target grid filled from it), and a test strategy of three
//! stages ([`three`]).
//!
//! **Points and streams.** A stage's cells keep their grid keys, so a cell's random streams
//! are those of the unstaged sweep: (seed, point key, realization index). A stage may revisit
//! a cell computed before with other ensemble settings (more realizations): its row is then
//! the row an unstaged sweep with those settings gives that cell (the earlier realizations
//! are recomputed, not extended, so a sequential ensemble's looks are its own), its run key
//! says which settings made it, and the strategy's fill decides which of a cell's rows counts.

pub mod boundary;
pub mod cells;
pub mod driver;
pub mod lattice;
pub mod screen;
pub mod three;

use crate::arrow::record_batch::RecordBatch;
use crate::ensemble::EnsembleSettings;
use crate::sweep_spec::prune::Prune;
use crate::sweep_spec::{Method, Plan};

pub use driver::{Known, merge, run, walk};

pub use crate::io::Cause;

/// Why a staged sweep could not go on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PruneError {
    /// A stage's rows could not be read (unfinished, damaged, foreign shards).
    #[error(transparent)]
    Merge(#[from] crate::merge::MergeError),
    /// A stage's shards could not be run.
    #[error(transparent)]
    Execute(#[from] crate::execute::ExecuteError),
    /// A strategy named a stage twice (each names its shard directory).
    #[error("the strategy {method} named two stages {stage:?}; every stage needs a shard directory of its own")]
    StageTwice { method: &'static str, stage: String },
    /// A strategy kept going past the driver's limit.
    #[error("the strategy {method} asked for more than {MAX_STAGES} stages")]
    TooManyStages { method: &'static str },
    /// A strategy's stage chose a cell outside the grid.
    #[error("stage {stage} of {method} chose cell {cell} of a grid of {cells}")]
    OutsideGrid { method: &'static str, stage: String, cell: usize, cells: usize },
    /// The stages' rows do not fit together or lack a column.
    #[error(transparent)]
    Rows(Cause),
}

/// Stages a strategy may run at most: far beyond any refinement, and a bound on a strategy
/// that never says it is done.
pub const MAX_STAGES: usize = 1000;

/// One stage: the grid cells it computes and how.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    /// Names the stage for `--stage` and its shard directory.
    pub name: String,
    /// Grid cells (indices into the plan's points), ascending.
    pub cells: Vec<usize>,
    /// Another evaluation than the sweep's own (the screen's averaged detector).
    pub method: Option<Method>,
    /// Other ensemble settings than the sweep's own (more realizations at revisited cells).
    pub settings: Option<EnsembleSettings>,
}

impl Stage {
    /// A stage of the sweep's own evaluation on `cells`.
    pub fn of(name: impl Into<String>, cells: Vec<usize>) -> Stage {
        Stage { name: name.into(), cells, method: None, settings: None }
    }

    /// The stage's plan: its cells of `grid` in their own shards.
    pub fn plan(&self, grid: &Plan) -> Plan {
        let plan = match self.method {
            Some(method) => grid.stage_evaluated_by(&self.name, &self.cells, method),
            None => grid.stage(&self.name, &self.cells),
        };
        match &self.settings {
            Some(settings) => plan.with_settings(settings.clone()),
            None => plan,
        }
    }
}

/// The rows one finished stage wrote, as merged from its shards.
#[derive(Debug, Clone)]
pub struct StageRows {
    pub stage: Stage,
    /// The stage's plan (its points in plan order).
    pub plan: Plan,
    /// Its rows in plan order; `None` for a stage without cells.
    pub rows: Option<RecordBatch>,
    /// The units of its columns.
    pub units: String,
    /// The spec file its shards were run from.
    pub spec_file: Option<String>,
}

/// The target grid filled from every stage's rows: one row per grid cell, plan order.
pub struct Filled {
    pub rows: RecordBatch,
    pub units: String,
    /// A line for the log (e.g. the screen's audit).
    pub note: Option<String>,
}

/// A staged strategy (argmin's solver to the driver's executor).
pub trait Strategy {
    /// The `[prune] method` it answers to.
    fn method(&self) -> &'static str;

    /// The first stage, from the grid alone.
    fn first(&self, grid: &Plan) -> Stage;

    /// The stage after those in `done` (every earlier stage's rows, in order), or `None`
    /// when the strategy is done.
    fn next(&self, grid: &Plan, done: &[StageRows]) -> Result<Option<Stage>, PruneError>;

    /// One row per grid cell from every stage's rows.
    fn fill(&self, grid: &Plan, done: &[StageRows]) -> Result<Filled, PruneError>;

    /// The log line when `stage` starts (after the stages `done`).
    fn announce(&self, grid: &Plan, stage: &Stage, done: &[StageRows]) -> String {
        let _ = done;
        format!("{} stage, {} of {} points", stage.name, stage.cells.len(), grid.points.len())
    }

    /// The names of all its stages in order, where they are fixed (for messages, and to
    /// know which stage is the last before its rows are in); empty where the rows decide.
    fn stage_names(&self) -> Vec<String> {
        Vec::new()
    }
}

/// The strategy a resolved `[prune]` names.
pub fn strategy(prune: &Prune) -> Box<dyn Strategy> {
    match *prune {
        Prune::McRefine(lattice) => Box::new(lattice),
        Prune::Screen(screen) => Box::new(screen),
        Prune::Boundary(boundary) => Box::new(boundary),
        Prune::ThreeStages => Box::new(three::ThreeStages),
    }
}
