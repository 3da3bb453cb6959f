//! The commands behind the CLI. Each takes typed options, never clap matches.

pub mod point;
pub mod wpi;

use anyhow::{Context, Result, bail};

use crate::cli::{Cli, Command, EnsembleArgs};
use crate::ensemble::EnsembleSettings;
use crate::integrate::Scheme;
use crate::model::Value;

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Point(args) => point::run(args),
        Command::Wpi(args) => wpi::run(args),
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
        s.scheme = Scheme::from_name(name)
            .with_context(|| format!("--scheme {name}: unknown scheme; allowed: heun, em"))?;
    }
    if let Some(v) = args.bins {
        s.histogram_bins = v;
    }
    if let Some(v) = args.curvature_window {
        s.curvature_window = v;
    }
    Ok(s)
}

/// Use `threads` worker threads for rayon (default: all cores).
pub fn set_threads(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            bail!("--threads 0: expected at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the worker threads")?;
    }
    Ok(())
}
