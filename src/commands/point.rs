//! `ipva point`: one parameter point, printed as a table or JSON.

use anyhow::Result;

use crate::cli::PointArgs;
use crate::ensemble::point::{self as ensemble_point, PointResult};
use crate::evaluate::monte_carlo;
use crate::execute::progress::Reporter;
use crate::model::PointConfig;

pub fn run(args: PointArgs) -> Result<()> {
    let point = super::resolve_point(&args.model, &args.set)?;
    let kind = point.kind();
    let settings = super::ensemble_settings(&args.ensemble)?;
    ensemble_point::validate_adaptive(kind, &settings).map_err(|e| anyhow::anyhow!("--adaptive-metric: {e}"))?;
    let seed = args.ensemble.seed.unwrap_or(1);
    super::set_threads(args.threads)?;
    let progress = Reporter::new(kind.name(), settings.realizations);
    let started = std::time::Instant::now();
    let result = monte_carlo::evaluate(&point, &settings, seed, &progress).map_err(|e| match e {
        monte_carlo::EvaluateError::Ensemble(e) => super::ensemble_error(e),
        other => anyhow::anyhow!("{other}"),
    })?;
    progress.finish();
    let allowed = args.ensemble.options.max_non_finite().map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(why) = crate::execute::integrity::non_finite_refusal(
        result.stats.non_finite,
        result.stats.realizations,
        allowed,
        settings.scheme,
    ) {
        anyhow::bail!("{why} (--max-non-finite)");
    }
    let elapsed = started.elapsed().as_secs_f64();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&to_json(&point, &settings, seed, &result, elapsed))?);
    } else {
        print_table(&point, &settings, seed, &result, elapsed);
    }
    for w in &result.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}

fn print_table(point: &PointConfig, s: &crate::ensemble::EnsembleSettings, seed: u64, r: &PointResult, elapsed: f64) {
    println!("model {}  key {:016x}  seed {seed}", point.kind(), r.key);
    let params: Vec<String> =
        point.params.iter().map(|(k, v)| format!("{k}={}", crate::io::number::significant(v, 10))).collect();
    println!("parameters: {}", params.join(" "));
    if let Some(t) = point.table {
        println!("physical table: {}{}", t.name, if point.table_explicit { "" } else { " (units only)" });
    }
    println!(
        "ensemble: {} realizations ({} valid, {} non-finite), t_end {} burn_in {} dt {} scheme {}, {:.1} s",
        r.stats.realizations, r.stats.valid, r.stats.non_finite, s.t_end, s.burn_in, s.dt, s.scheme, elapsed
    );
    if let Some(o) = &r.sequential {
        println!(
            "sequential: stopped at {} of {} realizations after {} looks ({}; per-look significance {:.3} SE, curvature at {:.2} SE)",
            r.stats.realizations,
            o.cap,
            o.looks,
            o.reason.name(),
            o.z_threshold,
            r.curvature.second_derivative / r.curvature.second_derivative_se
        );
    }
    println!();
    println!("{:<28} {:>14} {:>11} {:>12} {:>10}  unit", "metric", "value", "se", "/benchmark", "se");
    for m in &r.metrics {
        let (n, ns) =
            m.normalized.map_or((String::new(), String::new()), |(v, e)| (format!("{v:.5}"), format!("{e:.5}")));
        println!("{:<28} {:>14.6e} {:>11.3e} {:>12} {:>10}  {}", m.name, m.value, m.se, n, ns, m.unit);
    }
    let c = &r.curvature;
    println!();
    println!(
        "pdf of the pendulum angle: {}  (d2p/dphi2 at 0 = {:.4e} +- {:.2e}, p(0) = {:.4})",
        c.class.name(),
        c.second_derivative,
        c.second_derivative_se,
        c.density_at_zero
    );
    println!(
        "rotation: {:.3} of realizations made a full turn; {:.4e} +- {:.2e} turns per unit time",
        r.stats.full_turn_fraction, r.stats.turn_rate.0, r.stats.turn_rate.1
    );
    let bench: Vec<String> = r.benchmark.iter().map(|(k, v)| format!("{k}={v:.6}")).collect();
    println!("linear benchmark (exact): {}", bench.join(" "));
}

fn to_json(
    point: &PointConfig,
    s: &crate::ensemble::EnsembleSettings,
    seed: u64,
    r: &PointResult,
    elapsed: f64,
) -> serde_json::Value {
    use serde_json::json;
    let metrics: serde_json::Map<String, serde_json::Value> = r
        .metrics
        .iter()
        .map(|m| {
            (
                m.name.to_string(),
                json!({"value": m.value, "se": m.se, "plain": m.plain.0, "plain_se": m.plain.1, "unit": m.unit,
                       "normalized": m.normalized.map(|n| n.0), "normalized_se": m.normalized.map(|n| n.1)}),
            )
        })
        .collect();
    json!({
        "model": point.kind().name(),
        "key": format!("{:016x}", r.key),
        "seed": seed,
        "parameters": point.params.iter().collect::<std::collections::BTreeMap<_, _>>(),
        "table": point.table.map(|t| t.name),
        "sequential": r.sequential.map(|o| json!({"stop_reason": o.reason.name(), "looks": o.looks, "cap": o.cap,
                     "z_threshold": o.z_threshold})),
        "ensemble": {"realizations": r.stats.realizations, "valid": r.stats.valid, "non_finite": r.stats.non_finite,
                     "t_end": s.t_end, "burn_in": s.burn_in, "dt": s.dt, "scheme": s.scheme.name()},
        "metrics": metrics,
        "pdf": {"class": r.curvature.class.name(), "second_derivative": r.curvature.second_derivative,
                "second_derivative_se": r.curvature.second_derivative_se, "density_at_zero": r.curvature.density_at_zero,
                "histogram": r.stats.histogram},
        "rotation": {"full_turn_fraction": r.stats.full_turn_fraction, "turn_rate": r.stats.turn_rate.0,
                     "turn_rate_se": r.stats.turn_rate.1},
        "benchmark": r.benchmark.iter().map(|(k, v)| (k.to_string(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "warnings": r.warnings,
        "elapsed_seconds": elapsed,
        "peak_rss_kib": peak_rss_kib(),
        "spectra": r.spectra.iter().map(|sp| json!({
            "signal": sp.spectrum.signal, "omega_over_omega0": sp.spectrum.omega, "psd": sp.spectrum.psd,
            "psd_se": sp.spectrum.se, "psd_linear": sp.linear,
        })).collect::<Vec<_>>(),
    })
}

/// Peak resident memory of this process (Linux `VmHWM`), for the streaming-memory check.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
