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
use crate::ensemble::sequential::{Adaptive, MetricTarget};
use crate::ensemble::{EnsembleSettings, Simd};
use crate::integrate::Scheme;
use crate::integrate::noise::Noise;
use crate::model::{ModelKind, PointConfig, Value};

/// A command that has said everything it has to say but ends with a non-zero exit code
/// (`ipva status`: 1 incomplete, 2 failed); `main` exits with it and prints nothing more.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("exit code {0}")]
pub struct Exit(pub u8);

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

/// Ensemble settings from the defaults and the flags given.
pub fn ensemble_settings(args: &EnsembleArgs) -> Result<EnsembleSettings> {
    let mut s = EnsembleSettings::default();
    if let Some(v) = args.realizations {
        s.realizations = v;
    }
    if let Some(v) = args.t_end {
        s.t_end = v;
    }
    if let Some(v) = args.burn_in {
        s.burn_in = v;
    }
    if let Some(v) = args.dt {
        s.dt = v;
    }
    if let Some(name) = &args.scheme {
        s.scheme =
            Scheme::from_name(name).with_context(|| format!("--scheme {name}: unknown scheme; allowed: heun, em"))?;
    }
    if let Some(v) = args.bins {
        s.histogram_bins = v;
    }
    if let Some(v) = args.curvature_window {
        s.curvature_window = v;
    }
    s.noise = s.scheme.default_noise();
    if let Some(name) = &args.noise {
        s.noise = Noise::from_name(name)
            .with_context(|| format!("--noise {name}: unknown noise; allowed: three-point, gaussian"))?;
    }
    if let Some(v) = args.lanes {
        s.lanes = v;
    }
    if args.psd_segment.is_some() || args.psd_interval.is_some() {
        let mut sp = crate::ensemble::spectrum::SpectrumSettings::default();
        if let Some(m) = args.psd_segment {
            sp.segment = m;
        }
        if let Some(i) = args.psd_interval {
            sp.interval = i;
        }
        s.spectrum = Some(sp);
    }
    s.adaptive = adaptive(args)?;
    if let Some(name) = &args.simd {
        s.simd = Simd::from_name(name).with_context(|| {
            format!("--simd {name}: unknown instruction set; allowed: auto, portable, avx2, avx512")
        })?;
    }
    Ok(s)
}

/// `--adaptive-*`: a sequential ensemble, or `None` where no such flag is given.
fn adaptive(args: &EnsembleArgs) -> Result<Option<Adaptive>> {
    let metric = match (&args.adaptive_metric, args.adaptive_rel_se) {
        (Some(name), Some(rel_se)) => Some(MetricTarget { name: name.clone(), rel_se }),
        (None, None) => None,
        (Some(_), None) => bail!("--adaptive-metric needs --adaptive-rel-se (the relative SE to reach)"),
        (None, Some(_)) => bail!("--adaptive-rel-se needs --adaptive-metric (which metric's SE)"),
    };
    if args.adaptive_first.is_none()
        && args.adaptive_z.is_none()
        && metric.is_none()
        && args.adaptive_futility.is_none()
    {
        return Ok(None);
    }
    if args.adaptive_z.is_none() && metric.is_none() {
        bail!("--adaptive-first needs a rule: --adaptive-z Z, or --adaptive-metric M --adaptive-rel-se X, or both");
    }
    Ok(Some(Adaptive {
        first: args.adaptive_first.unwrap_or(crate::spec::DEFAULT_FIRST_BATCH),
        z: args.adaptive_z,
        metric,
        futility: args.adaptive_futility,
    }))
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
