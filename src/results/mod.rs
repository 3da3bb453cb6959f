//! A sweep's results: the directory that holds them and the schema of the points table.
//!
//! - [`ResultsDir`] names every path of a results directory, and nothing else in ipva builds
//!   one: the spec copy, the shards of each stage with their checkpoints, markers and locks, the
//!   merged tables, the plots and the SLURM files;
//! - [`rows`] is the points table's schema: a point's result as one row (parameters, metrics,
//!   PDF, provenance) and the metadata every file carries;
//! - [`merged`] says whether the directory's merged outputs are complete (`merge.json`);
//! - [`verify`] says whether a stored checkpoint or shard holds the values its name and
//!   metadata claim, for the plan at hand;
//! - [`spec_copy`] makes, reads and compares the directory's copy of its spec, and writes the
//!   command that reruns a shard;
//! - [`state`] says how far each shard has got ([`ShardState`], [`DoneMarker`]), and
//!   [`non_finite`] counts the realizations excluded as non-finite.
//!
//! The executor (`crate::execute`) writes these files; `merge`, `status` and the staged
//! driver read them through this module alone.
//!
//! ```text
//! DIR/spec.toml                         the spec as run (resume, SLURM tasks, merge)
//! DIR/shards/[STAGE/]shard-I-of-N.parquet, .done, .failed, .stopped, .lock, .ckpt/
//! DIR/points.parquet, bifurcation_map.parquet, surfaces.parquet, spectra.parquet,
//!     limit_curves.parquet, wpi_map.parquet, boundaries.parquet, merge.json, summary.md, plots/
//! DIR/slurm/ options.json, jobs.tsv, command.txt, *.sbatch, logs/
//! ```

pub mod merged;
pub mod non_finite;
pub mod rows;
pub mod spec_copy;
pub mod state;
pub mod stored;
pub mod verify;

use std::path::{Path, PathBuf};

pub use non_finite::{NON_FINITE_KEY, NonFinite};
pub use spec_copy::{check_same_sweep, prepare_out_dir, rerun_command, stored_plan, stored_plan_in};
pub use state::{DoneMarker, ShardState, non_finite_of_shard, shard_state};

pub use crate::io::Cause;

/// Why a results directory cannot be used for a plan.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ResultsError {
    #[error(
        "{dir} holds results of a different sweep (spec hash {stored}, from {copy}); this spec ({file}) has hash {hash}. Use another --out DIR, or move {dir} away"
    )]
    DifferentSweep { dir: String, stored: String, copy: String, file: String, hash: String },
    #[error("{dir} is not an ipva results directory: {copy} is missing")]
    NotResults { dir: String, copy: String },
    #[error("cannot read the spec copy {copy} of the results directory {dir}: {reason}")]
    UnreadableSpec { dir: String, copy: String, reason: String },
    #[error(transparent)]
    Spec(#[from] crate::sweep_spec::SpecError),
    /// Reading or writing a file failed.
    #[error("{what} {}: {}", path.display(), crate::io::error_chain(cause.as_ref()))]
    Io { what: &'static str, path: PathBuf, cause: Cause },
}

impl ResultsError {
    pub(crate) fn io(what: &'static str, path: &Path, cause: impl Into<Cause>) -> ResultsError {
        ResultsError::Io { what, path: path.to_path_buf(), cause: cause.into() }
    }
}

use crate::shard::ShardId;
use crate::sweep_spec::Plan;

/// The copy of the spec a results directory was made from.
const SPEC_COPY: &str = "spec.toml";
/// Every point of the sweep, one row each.
pub const POINTS_FILE: &str = "points.parquet";
/// The 2-D bifurcation map (class per cell of the last two axes).
const MAP_FILE: &str = "bifurcation_map.parquet";
/// The performance surfaces over the last two axes.
const SURFACES_FILE: &str = "surfaces.parquet";
/// Power spectral densities, one row per point and signal.
const SPECTRA_FILE: &str = "spectra.parquet";
/// The moment method's limit-point curves.
const CURVES_FILE: &str = "limit_curves.parquet";
/// The WPI detector over the grid (`ipva wpi SPEC`).
const WPI_FILE: &str = "wpi_map.parquet";
/// The record of the last merge: which outputs it wrote, whether it finished.
const MERGE_RECORD_FILE: &str = "merge.json";
/// Where the curvature at φ = 0 changes sign along each line of the grid.
const BOUNDARIES_FILE: &str = "boundaries.parquet";
/// `ipva report`'s summary.
const SUMMARY_FILE: &str = "summary.md";
/// `ipva plot`'s figures.
const PLOTS_DIR: &str = "plots";
/// The shards of every stage.
const SHARDS_DIR: &str = "shards";
/// The SLURM scripts, options, job records and logs.
const SLURM_DIR: &str = "slurm";

/// The screen stage of `[prune] method = "screen"`, whose averaged evaluator turns a point
/// the reduction refuses into a row that is not confident.
pub const SCREEN_STAGE: &str = "screen";

/// The detector stage of `[prune] method = "boundary"` with `start = "averaged"`, whose
/// averaged evaluator does the same.
pub const DETECTOR_STAGE: &str = "detector";

/// A results directory: every path in it, by what it holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResultsDir {
    root: PathBuf,
}

impl ResultsDir {
    pub fn new(root: impl Into<PathBuf>) -> ResultsDir {
        ResultsDir { root: root.into() }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn spec_copy(&self) -> PathBuf {
        self.root.join(SPEC_COPY)
    }

    pub fn points(&self) -> PathBuf {
        self.root.join(POINTS_FILE)
    }

    /// Where a merge that was refused moves an earlier `points.parquet`.
    pub fn stale_points(&self) -> PathBuf {
        self.root.join(format!("{POINTS_FILE}.stale"))
    }

    pub fn map(&self) -> PathBuf {
        self.root.join(MAP_FILE)
    }

    pub fn surfaces(&self) -> PathBuf {
        self.root.join(SURFACES_FILE)
    }

    pub fn spectra(&self) -> PathBuf {
        self.root.join(SPECTRA_FILE)
    }

    pub fn limit_curves(&self) -> PathBuf {
        self.root.join(CURVES_FILE)
    }

    pub fn wpi_map(&self) -> PathBuf {
        self.root.join(WPI_FILE)
    }

    pub fn merge_record(&self) -> PathBuf {
        self.root.join(MERGE_RECORD_FILE)
    }

    pub fn boundaries(&self) -> PathBuf {
        self.root.join(BOUNDARIES_FILE)
    }

    pub fn summary(&self) -> PathBuf {
        self.root.join(SUMMARY_FILE)
    }

    pub fn plots(&self) -> PathBuf {
        self.root.join(PLOTS_DIR)
    }

    /// The shards of one stage of a pruned sweep, or of the whole sweep (`None`).
    pub fn shards(&self, stage: Option<&str>) -> ShardsDir {
        let all = self.root.join(SHARDS_DIR);
        ShardsDir { dir: stage.map_or_else(|| all.clone(), |s| all.join(s)) }
    }

    pub fn slurm(&self) -> PathBuf {
        self.root.join(SLURM_DIR)
    }
}

/// One stage's shard directory: each shard's file, checkpoints, markers and lock.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardsDir {
    dir: PathBuf,
}

/// The directory itself, wherever a path is wanted (listing it, naming it in a message).
impl std::ops::Deref for ShardsDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.dir
    }
}

impl AsRef<Path> for ShardsDir {
    fn as_ref(&self) -> &Path {
        &self.dir
    }
}

impl ShardsDir {
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The finished shard's Parquet file.
    pub fn file(&self, id: ShardId) -> PathBuf {
        self.dir.join(id.file_name())
    }

    /// The shard's per-point checkpoints while it runs.
    pub fn checkpoints(&self, id: ShardId) -> PathBuf {
        self.dir.join(id.checkpoint_dir())
    }

    /// One point's checkpoint.
    pub fn checkpoint(&self, id: ShardId, point_index: usize, key: u64) -> PathBuf {
        self.checkpoints(id).join(crate::shard::checkpoint_file(point_index, key))
    }

    pub fn failed_marker(&self, id: ShardId) -> PathBuf {
        self.dir.join(id.failed_marker())
    }

    pub fn stopped_marker(&self, id: ShardId) -> PathBuf {
        self.dir.join(id.stopped_marker())
    }

    pub fn done_marker(&self, id: ShardId) -> PathBuf {
        self.dir.join(id.done_marker())
    }

    pub fn lock(&self, id: ShardId) -> PathBuf {
        self.dir.join(id.lock_file())
    }
}

/// The shard directory of a plan's stage (the whole sweep's where it has no stage).
pub fn shards_of(plan: &Plan) -> ShardsDir {
    ResultsDir::new(&plan.out_dir).shards(plan.stage.as_deref())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_path_sits_where_the_layout_says() {
        let dir = ResultsDir::new("results/x");
        let id = ShardId { index: 1, count: 3 };
        assert_eq!(dir.points(), Path::new("results/x/points.parquet"));
        assert_eq!(dir.shards(None).path(), Path::new("results/x/shards"));
        let screen = dir.shards(Some("screen"));
        assert_eq!(screen.file(id), Path::new("results/x/shards/screen").join(id.file_name()));
        assert!(screen.checkpoint(id, 7, 0xab).starts_with(screen.checkpoints(id)));
        assert_eq!(dir.slurm(), Path::new("results/x/slurm"));
    }
}
