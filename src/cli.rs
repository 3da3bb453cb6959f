//! Command-line definitions (clap only; the commands never see clap).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// `ipva status`'s exit codes, for its `--help`.
pub const STATUS_EXIT_CODES: &str = "Exit codes:
  0  every shard done; merged with every output written, or not merged yet (the last line says)
  1  incomplete: shards not done yet (running, pending, interrupted, missing), or the last merge
     stopped or refused before its last output
  2  failed: a shard failed (a point failed, a run stopped, a damaged or foreign file, a SLURM task
     ended unfinished)
  3  the directory cannot be read: missing, not a results directory, or its spec unreadable";

/// The exit codes of every subcommand, for `ipva --help` (and README.md's table).
pub const EXIT_CODES: &str = "Exit codes:
  0        done (status: every shard done, and merged with every output, or not merged yet)
  1        refused or failed: bad input, a failed point or shard, an I/O error (the message says which);
           status: incomplete, shards not done yet or the last merge stopped before its last output
  2        status only: a shard failed (a failed point, a stopped run, a damaged or foreign file)
  3        status only: the directory cannot be read (missing, not a results directory, spec unreadable)
  128 + n  stopped by signal n (143 for SIGTERM, 130 for SIGINT); resume with the same command";

#[derive(Debug, Parser)]
#[command(
    name = "ipva",
    version,
    about = "Batch-sweep engine for the stochastic dynamics of the inerter pendulum vibration absorber",
    after_help = EXIT_CODES
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the Monte Carlo ensemble of one parameter point and print its statistics.
    Point(PointArgs),
    /// Measure the ensemble kernel: realization-steps per second, per lane width and SIMD.
    Bench(BenchArgs),
    /// Run one point at dt, dt/2, dt/4, ... per scheme; extrapolate; recommend (scheme, dt).
    Converge(ConvergeArgs),
    /// Show a sweep's grid, shards, and estimated realization-steps and wall time.
    Plan(PlanArgs),
    /// Run a sweep: every shard then merge, or exactly one shard with --shard I/N.
    Run(RunArgs),
    /// Merge the shards of a results directory into points.parquet (and maps for 2-D sweeps).
    Merge(DirArgs),
    /// List the done, running, failed and missing shards of a results directory.
    #[command(after_help = STATUS_EXIT_CODES)]
    Status(DirArgs),
    /// Moment-equation P-bifurcation analysis of the SDOF models (ch. 2.2.1, 4.3.1).
    #[command(subcommand)]
    Moments(MomentsCommand),
    /// WPI sign-of-curvature detector (ch. 3.2): every point of a sweep (`wpi SPEC`), one
    /// point, or `wpi scan` for a line.
    Wpi(WpiArgs),
    /// Draw a merged sweep: bifurcation map, performance surfaces, φ PDFs, spectra (DIR/plots/).
    Plot(PlotArgs),
    /// Write DIR/summary.md: headline numbers ± SE, the P-bifurcation, the points (for a
    /// directory of results directories, one summary each).
    Report(DirArgs),
    /// SLURM: submit a sweep as an array job (one task per shard) plus a dependent merge job.
    Slurm(SlurmArgs),
}

#[derive(Debug, Args)]
pub struct SlurmArgs {
    #[command(subcommand)]
    pub command: SlurmCommand,
}

#[derive(Debug, Subcommand)]
pub enum SlurmCommand {
    /// Write the batch scripts under DIR/slurm/ and submit the array job and the merge job.
    Submit(SubmitArgs),
}

#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The sweep spec (TOML).
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    pub spec: Option<PathBuf>,
    /// Resubmit the unfinished shards of an earlier submission (and a new merge job).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Write the scripts and print them and the sbatch commands; submit nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Resources and environment, over the spec's `[slurm]` section.
    #[command(flatten)]
    pub slurm: crate::sweep_spec::SlurmOptions,
    /// Results directory (default: the spec's `output`, else results/<name>).
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    pub out: Option<PathBuf>,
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
    /// Run only shard I of N (I counted from 0), or shards A to B in turn (A-B/N), without merging.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// A pruned sweep: the stage the shards belong to (`screen` or `monte-carlo` for
    /// `[prune] method = "screen"`; `coarse` or `refine` for `mc-refine`). A later stage runs
    /// once the stages before it are done, as `ipva slurm submit` arranges.
    #[arg(long, value_name = "NAME", requires = "shard")]
    pub stage: Option<String>,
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

#[derive(Debug, Subcommand)]
pub enum MomentsCommand {
    /// Continue the peak location phi0 in one parameter; print both branches and the
    /// critical value (eq. 2.14-2.16).
    Branch(BranchArgs),
    /// Trace the limit-point curves in a two-parameter plane (eq. 2.17).
    Curve(CurveArgs),
}

/// The model and its fixed parameters, shared by the moments commands.
#[derive(Debug, Clone, Args)]
pub struct MomentModelArgs {
    /// Model: sdof or sdof-harvester.
    #[arg(long, default_value = "sdof")]
    pub model: String,
    /// A fixed parameter, KEY=VALUE (repeatable), as for `ipva point`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also write the result as Parquet to this file.
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
}

#[derive(Debug, Args)]
pub struct BranchArgs {
    #[command(flatten)]
    pub model: MomentModelArgs,
    /// The continuation parameter (eta, mu_r, xi_p, D, xi_e, ...).
    #[arg(long)]
    pub param: String,
    /// Start of the parameter range.
    #[arg(long)]
    pub from: f64,
    /// End of the parameter range.
    #[arg(long)]
    pub to: f64,
    /// Initial arc-length step.
    #[arg(long, default_value_t = 0.01)]
    pub step: f64,
    /// Also compute the mean squares by fourth-order cumulant neglect about phi0 (eq. 2.18).
    #[arg(long)]
    pub cumulant: bool,
}

#[derive(Debug, Args)]
pub struct CurveArgs {
    #[command(flatten)]
    pub model: MomentModelArgs,
    /// The horizontal parameter (lambda of eq. 2.17), e.g. xi_p or xi_e.
    #[arg(long)]
    pub x: String,
    /// The vertical parameter (gamma of eq. 2.17), e.g. D.
    #[arg(long)]
    pub y: String,
    /// Lower end of the x range.
    #[arg(long)]
    pub from: f64,
    /// Upper end of the x range.
    #[arg(long)]
    pub to: f64,
    /// Lower end of the y range (default: a twentieth of y's value in the parameter set).
    #[arg(long)]
    pub y_from: Option<f64>,
    /// Upper end of the y range (default: four times y's value).
    #[arg(long)]
    pub y_to: Option<f64>,
    /// Arc-length step as a fraction of the box.
    #[arg(long, default_value_t = 0.01)]
    pub step: f64,
}

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A results directory holding points.parquet (after `ipva run` or `ipva merge`).
    pub dir: PathBuf,
    /// What to draw (comma separated): map, surfaces, pdf, psd, or all of those that apply.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "all")]
    pub what: Vec<PlotWhat>,
    /// Picture format (comma separated for several): png or svg.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "png")]
    pub format: Vec<PlotFormat>,
    /// Points for the PDF and PSD plots: values of the `key` column (16 hex digits, or a
    /// unique prefix), comma separated. Default: a few points spanning the PDF classes.
    #[arg(long, value_name = "KEY,...", value_delimiter = ',')]
    pub points: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlotWhat {
    /// The φ-PDF class per cell (2-D), or the curvature at φ = 0 along the axis (1-D).
    Map,
    /// Metrics normalized by the optimal linear benchmark: heat maps (2-D) or curves (1-D).
    Surfaces,
    /// Marginal PDFs of φ for chosen points.
    Pdf,
    /// Power spectral densities, where the sweep computed them (spectra.parquet).
    Psd,
    /// Every kind that applies to the sweep.
    All,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlotFormat {
    Png,
    Svg,
}

/// Ensemble settings shared by every command that runs Monte Carlo.
#[derive(Debug, Clone, Args)]
pub struct EnsembleArgs {
    #[command(flatten)]
    pub options: crate::ensemble::options::EnsembleOptions,
    /// Seed of the random streams (a spec's top-level `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(Debug, Args)]
pub struct PointArgs {
    /// Model: sdof, sdof-harvester, quarter-car or langevin-circle (the exact test model).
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

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// A sweep spec: add its path as the `sweep` row (its point 0 with its model and `[ensemble]`,
    /// as `ipva plan` calibrates).
    pub spec: Option<PathBuf>,
    /// Model: sdof, sdof-harvester, quarter-car or langevin-circle (the exact test model).
    #[arg(long, default_value = "quarter-car")]
    pub model: String,
    #[command(flatten)]
    pub ensemble: EnsembleArgs,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seconds of measurement per configuration.
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
}

#[derive(Debug, Args)]
pub struct ConvergeArgs {
    /// Model: sdof, sdof-harvester, quarter-car or langevin-circle (the exact test model).
    #[arg(long, default_value = "quarter-car")]
    pub model: String,
    /// A parameter, KEY=VALUE (repeatable), as for `ipva point`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The statistic to converge (a metric name of `ipva point`, or curvature: d2p/dphi2 at 0).
    #[arg(long, default_value = "power_electrical")]
    pub statistic: String,
    /// Coarsest step; each level halves it.
    #[arg(long = "from-dt", default_value_t = 0.04)]
    pub from_dt: f64,
    /// Number of step sizes per scheme.
    #[arg(long, default_value_t = 4)]
    pub levels: u32,
    /// Schemes to compare, comma separated.
    #[arg(long, default_value = "heun,em")]
    pub schemes: String,
    /// Acceptable |bias| as a fraction of the standard error of a run with these settings.
    #[arg(long, default_value_t = 0.5)]
    pub target: f64,
    #[command(flatten)]
    pub ensemble: EnsembleArgs,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct WpiArgs {
    #[command(subcommand)]
    pub scan: Option<WpiCommand>,
    /// A quarter-car sweep spec: the detector at every grid point (continuation along the last
    /// axis, lines in parallel), written as DIR/wpi_map.parquet beside the Monte Carlo results
    /// (`[wpi]` in the spec sets the detector; flags override it).
    pub spec: Option<PathBuf>,
    /// Results directory for the spec (default: the spec's).
    #[arg(long, requires = "spec")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub common: WpiCommon,
}

#[derive(Debug, Subcommand)]
pub enum WpiCommand {
    /// A continuation line in one parameter (fig. 3.2, 3.3a).
    Scan(WpiScanArgs),
}

#[derive(Debug, Args)]
pub struct WpiScanArgs {
    /// The parameter varied along the line (e.g. eta, xi_e, d).
    #[arg(long)]
    pub param: String,
    #[arg(long)]
    pub from: f64,
    #[arg(long)]
    pub to: f64,
    /// Number of points, ends included.
    #[arg(long, default_value_t = 30)]
    pub steps: usize,
    #[command(flatten)]
    pub common: WpiCommon,
}

/// Settings of the WPI detector; unset ones take the seed's values or ipva's defaults.
#[derive(Debug, Clone, Args)]
pub struct WpiCommon {
    /// A quarter-car parameter, KEY=VALUE (repeatable), as for `ipva point`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub detector: crate::detect::wpi::WpiOptions,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}
