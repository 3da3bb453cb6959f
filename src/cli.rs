//! Command-line definitions (clap only; the commands never see clap).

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
    /// WPI sign-of-curvature detector (ch. 3.2): one point, or `wpi scan` for a line.
    Wpi(WpiArgs),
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

#[derive(Debug, Args)]
pub struct WpiArgs {
    #[command(subcommand)]
    pub scan: Option<WpiCommand>,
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
    /// Horizon tau_f (dimensionless).
    #[arg(long)]
    pub tau_f: Option<f64>,
    /// Boundary conditions: seed, rest or stationary.
    #[arg(long)]
    pub bc: Option<String>,
    /// Mesh step of the transcription.
    #[arg(long)]
    pub step: Option<f64>,
    /// N < 1: horizon factor on failure or when a state exceeds sigma.
    #[arg(long)]
    pub shrink: Option<f64>,
    /// sigma: largest |state| before the next horizon is shortened.
    #[arg(long)]
    pub sigma: Option<f64>,
    /// beta_ub: keep a value only where |beta| < beta_ub.
    #[arg(long)]
    pub beta_ub: Option<f64>,
    /// Pseudo-state perturbed at tau_f in the first backward integration: 0 = Psi_r',
    /// 1..=6 = costate of theta, phi, s, theta', phi', psi_us'.
    #[arg(long)]
    pub perturbed: Option<usize>,
    /// Its value.
    #[arg(long)]
    pub perturbation: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}
