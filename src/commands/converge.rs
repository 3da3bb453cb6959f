//! `ipva converge`: how the step biases a statistic, per scheme, and which (scheme, dt) to use.
//!
//! Each scheme runs at dt, dt/2, dt/4, ...; its weak order p (1 for Euler–Maruyama, 2 for
//! Heun) gives the bias model X(dt) ≈ X₀ + C dtᵖ, fitted to all levels by weighted least
//! squares (weights 1/SE²), which gives X₀ (the extrapolated value) and C with standard errors.
//! The recommendation is the cheapest tested (scheme, dt) whose modelled bias |C| dtᵖ — or, where
//! C is not resolved from zero, its bound (|C| + 2 se) dtᵖ — is below `target` SEs of its run.

use anyhow::{Context, Result, bail};

use crate::cli::ConvergeArgs;
use crate::ensemble::Silent;
use crate::evaluate::monte_carlo;
use crate::integrate::Scheme;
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
        flags.options.scheme = Some(name.to_string());
        let mut levels = Vec::new();
        for k in 0..args.levels {
            let mut settings = super::ensemble_settings(&flags)?;
            settings.dt = args.from_dt / f64::from(1u32 << k);
            let result = monte_carlo::evaluate(&point, &settings, seed, &Silent).map_err(|e| anyhow::anyhow!("{e}"))?;
            // The PDF's curvature at 0 is not a metric but converges like one.
            let curvature = &result.curvature;
            let m = match args.statistic.as_str() {
                "curvature" => crate::ensemble::point::Metric {
                    name: "curvature",
                    unit: "1/rad^3",
                    value: curvature.second_derivative,
                    se: curvature.second_derivative_se,
                    plain: (curvature.second_derivative, curvature.second_derivative_se),
                    normalized: None,
                },
                name => result
                    .metric(name)
                    .cloned()
                    .with_context(|| format!("--statistic {name}: not a metric of model {kind}, nor curvature"))?,
            };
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
        let fit = fit_bias(levels, p);
        let (c, c_se, x0, x0_se) = (fit.c, fit.c_se, fit.x0, fit.x0_se);
        let resolved = c.abs() > 2.0 * c_se;
        // Where C is not resolved from zero, judge by its upper bound |C| + 2 se(C).
        let bound = if resolved { c.abs() } else { c.abs() + 2.0 * c_se };
        println!(
            "{} ({noise}): weak order {p}, bias ~ C dt^{p} with C = {c:.4e} +- {c_se:.2e}{}; extrapolated dt -> 0: {x0:.6e} +- {x0_se:.2e}",
            scheme.name(),
            if resolved { "" } else { " (not resolved from zero: using |C| + 2 se as the bound)" }
        );
        for l in levels {
            let bias = c * l.dt.powi(p);
            let ok = bound * l.dt.powi(p) < args.target * l.se;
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

struct BiasFit {
    x0: f64,
    x0_se: f64,
    c: f64,
    c_se: f64,
}

/// Weighted least squares of X = X₀ + C dtᵖ with weights 1/SE², and the parameter SEs from
/// the inverse normal matrix.
fn fit_bias(levels: &[Level], p: i32) -> BiasFit {
    let (mut s0, mut s1, mut s2, mut sy, mut sty) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for l in levels {
        let (w, t) = (1.0 / (l.se * l.se), l.dt.powi(p));
        s0 += w;
        s1 += w * t;
        s2 += w * t * t;
        sy += w * l.value;
        sty += w * t * l.value;
    }
    let det = s0 * s2 - s1 * s1;
    BiasFit {
        x0: (s2 * sy - s1 * sty) / det,
        c: (s0 * sty - s1 * sy) / det,
        x0_se: (s2 / det).sqrt(),
        c_se: (s0 / det).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bias_fit_recovers_an_exact_line() {
        let levels: Vec<Level> = [0.04, 0.02, 0.01]
            .iter()
            .map(|&dt| Level { dt, value: 2.0 + 3.0 * dt * dt, se: 0.01, cost: 1.0 })
            .collect();
        let fit = fit_bias(&levels, 2);
        assert!((fit.x0 - 2.0).abs() < 1e-12 && (fit.c - 3.0).abs() < 1e-9);
        assert!(fit.x0_se > 0.0 && fit.c_se > 0.0);
    }
}
