//! # ipva
//!
//! An HPC batch-sweep engine for the stochastic dynamics of the inerter pendulum vibration
//! absorber (IPVA) and the IPVA energy-harvesting shock absorber, after the dissertation in
//! `shared/seed` (cited as "ch. N, eq. X").
//!
//! ## The pipeline
//!
//! ```text
//! spec (TOML) ─▶ Plan: grid of points with stable keys ─▶ shards ─▶ for each point:
//!     model (equations) + integrate (one step) + ensemble (realizations, streams, reductions)
//!     ─▶ evaluate (seed's statistics, normalized by the linear benchmark) ─▶ one Parquet row
//!     ─▶ checkpoint ─▶ shard file ─▶ merge: points.parquet, bifurcation map, surfaces ─▶ plots
//! staged sweep ([prune]): strategy ─▶ stage 1 ─▶ its rows ─▶ stage 2 ─▶ … ─▶ one row per grid cell
//! ```
//!
//! - [`sweep_spec`] reads the TOML (`SweepSpec`, located errors) and resolves it into a `Plan`;
//! - [`grid`] knows axes (lists, ranges, derived fractions) and their Cartesian product;
//! - [`shard`] splits points into contiguous, cost-balanced shards and names their files;
//! - [`results`] names every path of a results directory ([`results::ResultsDir`]), holds
//!   the points table's schema (the rows written, the metadata read back) and reads what the
//!   executor left: the spec copy, each shard's state, the non-finite count;
//! - [`execute`] is the executor: it runs a shard point by point with atomic checkpoints, and
//!   resumes one, whatever the evaluator, with its guards (damaged checkpoints recomputed and
//!   named, too many non-finite realizations fail a point) and its progress reporting;
//! - [`evaluate`] turns one point into its row: fixed or sequential Monte Carlo (the seed's
//!   metrics, normalized by the linear benchmark), moments, the averaged dynamics, or WPI (a
//!   line of points at a time);
//! - [`prune`] holds the staged strategies (`mc-refine`, `screen`) and their one driver: each
//!   stage chosen from the rows before it, run by the executor, the stages merged into one row
//!   per grid cell (merge never calls back into it);
//! - [`lock`] keeps two runs from computing one shard at once, and tells `ipva status` a
//!   running shard from one whose run died;
//! - [`cancel`] turns SIGTERM/SIGINT into a flag checked between points and chunks;
//! - [`slurm`] writes the array and merge batch scripts and submits them with `sbatch`;
//! - [`io`] writes and reads Parquet (tables, metadata, checksums, atomic renames), knowing
//!   nothing of what the rows mean; [`hash`] holds the fixed hashes behind keys and streams;
//! - [`merge`] checks and joins shards and derives the 2-D maps, surfaces and the WPI map;
//! - [`status`] says where each shard of a results directory stands, with SLURM's view;
//! - [`model`] knows the seed's equations, parameters and physical tables;
//! - [`integrate`] knows how to advance one state by one step (Euler–Maruyama, stochastic Heun);
//! - [`ensemble`] knows realizations, random streams, lanes and fixed-order reductions, the
//!   sequential stopping rule, and what one Monte Carlo point yields;
//! - [`linear`] solves the linear benchmarks exactly (Lyapunov) and holds the seed's closed forms;
//! - [`detect`] predicts P-bifurcations without Monte Carlo (moment equations, ch. 2.2.1, 4.3.1;
//!   WPI, ch. 3.2);
//! - [`boundary`] locates where the curvature at φ = 0 changes sign along a line of points, with
//!   a 95 % confidence interval (the seed's boundaries, fig. 2.7a, 3.7a);
//! - [`plot`] draws the merged outputs: bifurcation maps, performance surfaces, φ PDFs, PSDs;
//! - [`report`] writes a sweep's `summary.md`: headline numbers ± SE and the P-bifurcation.
//!
//! The modules form layers, bottom to top, and an import only goes down (checked by
//! `tests/layers.rs`): arrow, hash, io, lock, cancel; model; integrate; ensemble; linear;
//! detect; boundary; grid, shard; sweep_spec; results; evaluate; execute; slurm, merge; prune;
//! status, plot, report; cli; commands.

pub mod arrow;
pub mod boundary;
pub mod cancel;
pub mod cli;
pub mod commands;
pub mod detect;
pub mod ensemble;
pub mod evaluate;
pub mod execute;
pub mod grid;
pub mod hash;
pub mod integrate;
pub mod io;
pub mod linear;
pub mod lock;
pub mod merge;
pub mod model;
pub mod plot;
pub mod prune;
pub mod report;
pub mod results;
pub mod shard;
pub mod slurm;
pub mod status;
pub mod sweep_spec;
