//! `ipva converge`: how the step biases a statistic, per scheme, and which (scheme, dt) to use.
//!
//! Each scheme runs at dt, dt/2, dt/4, ...; its weak order p (1 for Euler–Maruyama, 2 for
//! Heun) gives the bias model X(dt) ≈ X₀ + C dtᵖ. The two finest levels give C and the
//! Richardson value X₀ with their standard errors; the recommendation is the cheapest tested
//! (scheme, dt) whose modelled bias |C| dtᵖ is below `target` standard errors of its own run.

use anyhow::{Context, Result, bail};

use crate::cli::ConvergeArgs;
use crate::ensemble::Silent;
use crate::integrate::Scheme;
use crate::metrics;
use crate::model::{ModelKind, PointConfig};

struct Level {
    dt: f64,
    value: f64,
    se: f64,
    cost: f64,
}

pub fn run(args: ConvergeArgs) -> Result<()> {
    let kind = ModelKind::from_name(&args.model)
        .with_context(|| format!("--model {}: unknown model; allowed: {}", args.model, ModelKind::names()))?;
    let assignments = args.set.iter().map(|s| super::parse_assignment(s)).collect::<Result<Vec<_>>>()?;
    let point = PointConfig::resolve(kind, &assignments).map_err(|e| anyhow::anyhow!("--set: {e}"))?;
    if args.levels < 2 {
        bail!("--levels {}: expected at least 2 (an extrapolation needs two steps)", args.levels);
    }
    super::set_threads(args.threads)?;
    let seed = args.ensemble.seed.unwrap_or(1);
    let mut rows = Vec::new();
    for name in args.schemes.split(',').map(str::trim) {
        let scheme = Scheme::from_name(name).with_context(|| format!("--schemes {name}: allowed heun, em"))?;
        let mut flags = args.ensemble.clone();
        flags.scheme = Some(name.to_string());
        let mut levels = Vec::new();
        for k in 0..args.levels {
            let mut settings = super::ensemble_settings(&flags)?;
            settings.dt = args.from_dt / f64::from(1u32 << k);
            let result = metrics::evaluate(&point, &settings, seed, &Silent).map_err(|e| anyhow::anyhow!("{e}"))?;
            let m = result
                .metric(&args.statistic)
                .with_context(|| format!("--statistic {}: not a metric of model {kind}", args.statistic))?;
            let cost = (settings.realizations * settings.steps().0 * u64::from(scheme.stages())) as f64;
            println!(
                "{:>5} {:>10} dt {:<9} {} = {:.6e} +- {:.2e}",
                scheme.name(),
                settings.noise.name(),
                settings.dt,
                args.statistic,
                m.value,
                m.se
            );
            levels.push(Level { dt: settings.dt, value: m.value, se: m.se, cost });
        }
        rows.push((scheme, super::ensemble_settings(&flags)?.noise, levels));
    }
    println!();
    let mut best: Option<(f64, String)> = None;
    for (scheme, noise, levels) in &rows {
        let p = match scheme {
            Scheme::EulerMaruyama => 1,
            Scheme::Heun => 2,
        };
        let (fine, coarse) = (&levels[levels.len() - 1], &levels[levels.len() - 2]);
        let span = coarse.dt.powi(p) - fine.dt.powi(p);
        let c = (coarse.value - fine.value) / span;
        let c_se = (coarse.se.powi(2) + fine.se.powi(2)).sqrt() / span;
        let x0 = fine.value - c * fine.dt.powi(p);
        let x0_se = (fine.se.powi(2) + (c_se * fine.dt.powi(p)).powi(2)).sqrt();
        let resolved = c.abs() > 2.0 * c_se;
        println!(
            "{} ({noise}): weak order {p}, bias ~ C dt^{p} with C = {c:.4e} +- {c_se:.2e}{}; extrapolated dt -> 0: {x0:.6e} +- {x0_se:.2e}",
            scheme.name(),
            if resolved { "" } else { " (not resolved from zero at this sample size)" }
        );
        for l in levels {
            let bias = c * l.dt.powi(p);
            let ok = bias.abs() < args.target * l.se;
            println!(
                "    dt {:<9} bias {:+.3e} ({:+.2} SE, {:+.3} %){}",
                l.dt,
                bias,
                bias / l.se,
                100.0 * bias / x0,
                if ok { "  ok" } else { "" }
            );
            if ok && best.as_ref().is_none_or(|(cost, _)| l.cost < *cost) {
                best = Some((l.cost, format!("--scheme {} --noise {noise} --dt {}", scheme.name(), l.dt)));
            }
        }
    }
    match best {
        Some((_, flags)) => println!("\nrecommended: {flags} (cheapest with |bias| < {} SE)", args.target),
        None => println!("\nno tested (scheme, dt) has |bias| < {} SE: try a smaller --from-dt", args.target),
    }
    Ok(())
}
