//! The commands behind the CLI. Each takes typed options, never clap matches.

pub mod bench;
pub mod converge;
pub mod merge;
pub mod moments;
pub mod plan;
pub mod plot;
pub mod point;
pub mod report;
pub mod run;
pub mod slurm;
pub mod status;
pub mod wpi;

use anyhow::{Context, Result, bail};

use crate::cli::{Cli, Command, EnsembleArgs};
use crate::ensemble::EnsembleSettings;
use crate::model::{ModelKind, PointConfig, Value};

/// A command that has said everything it has to say but ends with a non-zero exit code
/// (`ipva status`: 1 incomplete, 2 failed); `main` exits with it and prints nothing more.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("exit code {0}")]
pub struct Exit(pub u8);

/// A library error at the CLI's edge: a run stopped by a signal stays the
/// [`Interrupted`](crate::execute::Interrupted) that `main` recognizes (to exit with 128 +
/// signal); everything else is wrapped as it is.
pub trait AtEdge {
    fn at_edge(self) -> anyhow::Error;
}

impl AtEdge for crate::execute::ExecuteError {
    fn at_edge(self) -> anyhow::Error {
        match self {
            crate::execute::ExecuteError::Interrupted(i) => anyhow::Error::new(i),
            other => anyhow::Error::new(other),
        }
    }
}

impl AtEdge for crate::prune::PruneError {
    fn at_edge(self) -> anyhow::Error {
        match self {
            crate::prune::PruneError::Execute(e) => e.at_edge(),
            other => anyhow::Error::new(other),
        }
    }
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Point(args) => point::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Converge(args) => converge::run(args),
        Command::Plan(args) => plan::run(args),
        Command::Run(args) => run::run(args),
        Command::Merge(args) => merge::run(args),
        Command::Status(args) => status::run(args),
        Command::Moments(cmd) => moments::run(cmd),
        Command::Wpi(args) => wpi::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Report(args) => report::run(args),
        Command::Slurm(args) => slurm::run(args),
    }
}

/// Parse `KEY=VALUE`: a number where it parses as one, a name otherwise.
pub fn parse_assignment(text: &str) -> Result<(String, Value)> {
    let Some((key, value)) = text.split_once('=') else {
        bail!("--set {text}: expected KEY=VALUE, e.g. --set eta=0.9");
    };
    let (key, value) = (key.trim(), value.trim());
    if key.is_empty() || value.is_empty() {
        bail!("--set {text}: expected KEY=VALUE with both sides non-empty");
    }
    let value = match value.parse::<f64>() {
        Ok(x) => Value::Number(x),
        Err(_) => Value::Text(value.to_string()),
    };
    Ok((key.to_string(), value))
}

/// The point of `--model NAME` and its `--set KEY=VALUE` assignments.
pub fn resolve_point(model: &str, set: &[String]) -> Result<PointConfig> {
    let kind = ModelKind::from_name(model)
        .with_context(|| format!("--model {model}: unknown model; allowed: {}", ModelKind::names()))?;
    let assignments = set.iter().map(|s| parse_assignment(s)).collect::<Result<Vec<_>>>()?;
    PointConfig::resolve(kind, &assignments).map_err(|e| anyhow::anyhow!("--set: {e}"))
}

/// Ensemble settings from the defaults and the flags given; an error names the flag.
pub fn ensemble_settings(args: &EnsembleArgs) -> Result<EnsembleSettings> {
    args.options.settings().map_err(ensemble_error)
}

/// An ensemble setting refused, in the words of the command line: the flag
/// (`--adaptive-first`), not the spec's key (`adaptive.first`).
pub fn ensemble_error(e: crate::ensemble::EnsembleError) -> anyhow::Error {
    use crate::ensemble::EnsembleError;
    use crate::ensemble::options::EnsembleOptions;
    match e {
        EnsembleError::Setting { key: "adaptive", .. } => anyhow::anyhow!(
            "--adaptive-*: no stopping rule; allowed: --adaptive-z Z, or --adaptive-metric M with --adaptive-rel-se X, or both"
        ),
        EnsembleError::Setting { key, value, allowed } => {
            anyhow::anyhow!("{} {value}: {allowed}", EnsembleOptions::flag(key))
        }
        other => anyhow::anyhow!("{other}"),
    }
}

/// Use `threads` worker threads for rayon (default: all cores).
pub fn set_threads(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            bail!("--threads 0: expected at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("setting up the worker threads")?;
    }
    Ok(())
}
