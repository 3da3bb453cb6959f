//! Command-line definitions (clap only; the commands never see clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "ipva",
    version,
    about = "Batch-sweep engine for the stochastic dynamics of the inerter pendulum vibration absorber"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the Monte Carlo ensemble of one parameter point and print its statistics.
    Point(PointArgs),
    /// Show a sweep's grid, shards, and estimated realization-steps and wall time.
    Plan(PlanArgs),
    /// Run a sweep: every shard then merge, or exactly one shard with --shard I/N.
    Run(RunArgs),
    /// Merge the shards of a results directory into points.parquet (and maps for 2-D sweeps).
    Merge(DirArgs),
    /// List the done, partial, failed and missing shards of a results directory.
    Status(DirArgs),
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The sweep spec (TOML).
    pub spec: PathBuf,
    /// Worker threads assumed for the wall-time estimate (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The sweep spec (TOML).
    pub spec: PathBuf,
    /// Run only shard I of N (I counted from 0, as SLURM's array task id), without merging.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Results directory (default: the spec's `output`, else results/<name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct DirArgs {
    /// A results directory (holding spec.toml and shards/).
    pub dir: PathBuf,
}

/// Ensemble settings shared by every command that runs Monte Carlo.
#[derive(Debug, Clone, Args)]
pub struct EnsembleArgs {
    /// Realizations in the ensemble.
    #[arg(long)]
    pub realizations: Option<u64>,
    /// End time of each realization, dimensionless (burn-in included).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Dimensionless time discarded before averaging.
    #[arg(long)]
    pub burn_in: Option<f64>,
    /// Dimensionless time step.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Integration scheme: heun (weak order 2) or em (Euler-Maruyama, the seed's).
    #[arg(long)]
    pub scheme: Option<String>,
    /// Bins of the pendulum-angle histogram over [-pi, pi).
    #[arg(long)]
    pub bins: Option<usize>,
    /// Half-width (rad) of the window in which the PDF curvature at 0 is fitted.
    #[arg(long)]
    pub curvature_window: Option<f64>,
    /// Seed of the random streams.
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(Debug, Args)]
pub struct PointArgs {
    /// Model: sdof, sdof-harvester or quarter-car.
    #[arg(long, default_value = "quarter-car")]
    pub model: String,
    /// A parameter, KEY=VALUE (repeatable): a model parameter (eta, mu_r, xi_e, d, ...) or a
    /// physical key (table, road_class, V, R_l).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub ensemble: EnsembleArgs,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}
