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
    use crate::ensemble::EnsembleError;
    use crate::ensemble::options::EnsembleOptions;
    args.options.settings().map_err(|e| match e {
        EnsembleError::Setting { key: "adaptive", .. } => anyhow::anyhow!(
            "--adaptive-*: no stopping rule; allowed: --adaptive-z Z, or --adaptive-metric M with --adaptive-rel-se X, or both"
        ),
        EnsembleError::Setting { key, value, allowed } => {
            anyhow::anyhow!("{} {value}: {allowed}", EnsembleOptions::flag(key))
        }
        other => anyhow::anyhow!("{other}"),
    })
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

/// Realization-steps per second of the sweep path: the first point, run briefly with the
/// sweep's model, scheme, noise, step, lanes, instruction set, observation interval,
/// histogram, spectra and burn-in fraction (results discarded). `ipva plan` estimates from it
/// and `ipva bench SPEC` prints it as the `sweep` row.
///
/// A realization costs a fixed part (its streams, its block's buffers, its reduction) and a
/// part per step; a short run alone would charge the fixed part to every step and overestimate
/// long runs (by 27 % on `ch2-sdof-mu-r`). So the same realizations are timed at a short length
/// and at twice it, the difference gives the cost per step, and the rate is that of a
/// realization of the sweep's full length. Each run is doubled in realizations until it lasts a
/// third of a second, so that start-up costs do not dominate.
pub fn sweep_rate(plan: &crate::spec::Plan) -> Result<f64> {
    let s = &plan.settings;
    let all = (s.t_end / s.dt).round() as u64;
    // At least one whole spectral segment after the burn-in, or the PSD has nothing to average.
    let segment = s.spectrum.as_ref().map_or(0, |sp| (sp.segment as f64 * sp.interval / s.dt).ceil() as u64 + 1);
    let burn_fraction = s.burn_in / s.t_end;
    let observed_needed = (segment as f64 / (1.0 - burn_fraction)).ceil() as u64;
    let short = all.min(4000).max(observed_needed.min(all));
    let (realizations, short_secs) = timed_run(plan, short, None)?;
    let long = (2 * short).min(all);
    if long == short {
        return Ok(realizations as f64 * short as f64 / short_secs);
    }
    let (_, long_secs) = timed_run(plan, long, Some(realizations))?;
    // Seconds per realization-step, and per realization; noise can make the fixed part come
    // out negative, which is then taken as none.
    let per_step = ((long_secs - short_secs) / (realizations as f64 * (long - short) as f64)).max(1e-15);
    let fixed = (short_secs / realizations as f64 - per_step * short as f64).max(0.0);
    Ok(all as f64 / (fixed + per_step * all as f64))
}

/// A calibration run of point 0 over `steps` steps (the sweep's burn-in fraction) with
/// `realizations`, or with as many as make it last a third of a second: the realizations and
/// the seconds.
fn timed_run(plan: &crate::spec::Plan, steps: u64, realizations: Option<u64>) -> Result<(u64, f64)> {
    let s = &plan.settings;
    let t_end = steps as f64 * s.dt;
    let burn_in = ((t_end * s.burn_in / s.t_end / s.dt).floor() * s.dt).min(t_end - s.dt);
    let mut n = realizations.unwrap_or((4 * rayon::current_num_threads() * s.chunk).max(32) as u64);
    loop {
        let settings = crate::ensemble::EnsembleSettings { realizations: n, burn_in, t_end, ..s.clone() };
        let started = std::time::Instant::now();
        crate::metrics::evaluate(&plan.points[0].config, &settings, plan.seed, &crate::ensemble::Silent)
            .map_err(|e| anyhow::anyhow!("calibration run: {e}"))?;
        let secs = started.elapsed().as_secs_f64().max(1e-6);
        if realizations.is_some() || secs >= 0.33 || n >= s.realizations {
            return Ok((n, secs));
        }
        n = (n * 2).min(s.realizations);
    }
}
