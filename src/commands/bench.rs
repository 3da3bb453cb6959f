//! `ipva bench`: realization-steps per second of the ensemble kernel on this machine.

use std::time::Instant;

use anyhow::{Context, Result};

use crate::cli::BenchArgs;
use crate::ensemble::{self, EnsembleSettings, Silent, Simd};
use crate::evaluate::monte_carlo;
use crate::model::{ModelKind, PointConfig};

pub fn run(args: BenchArgs) -> Result<()> {
    let kind = ModelKind::from_name(&args.model)
        .with_context(|| format!("--model {}: unknown model; allowed: {}", args.model, ModelKind::names()))?;
    let point = PointConfig::resolve(kind, &[]).map_err(|e| anyhow::anyhow!("{e}"))?;
    let base = super::ensemble_settings(&args.ensemble)?;
    super::set_threads(args.threads)?;
    let threads = rayon::current_num_threads();
    // The 1-lane portable baseline, portable at its default width, AVX2 and AVX-512 at 8 and 16
    // lanes each (an ISA this CPU lacks shows what it falls back to), then what a sweep runs:
    // `auto` at its default width.
    let lanes = base.lane_width();
    let configs: Vec<(usize, Simd)> = match (args.ensemble.options.lanes, &args.ensemble.options.simd) {
        (Some(_), Some(_)) => vec![(lanes, base.simd)],
        (Some(_), None) => vec![(1, Simd::Portable), (lanes, Simd::Auto)],
        (None, _) => vec![
            (1, Simd::Portable),
            (ensemble::default_lanes(Simd::Portable), Simd::Portable),
            (8, Simd::Avx2),
            (16, Simd::Avx2),
            (8, Simd::Avx512),
            (16, Simd::Avx512),
            (ensemble::default_lanes(Simd::Auto), Simd::Auto),
        ],
    };
    println!(
        "model {kind}, scheme {}, noise {}, dt {}, {threads} threads; {:.0} s per configuration",
        base.scheme, base.noise, base.dt, args.seconds
    );
    println!(
        "{:>6} {:>12} {:>16} {:>16} {:>14} {:>8}",
        "lanes", "simd", "steps/s", "steps/s/core", "ns/step/core", "ratio"
    );
    let mut baseline = None;
    for (lanes, simd) in configs {
        let resolved = simd.resolve();
        let mut settings = EnsembleSettings { lanes: Some(lanes), simd, burn_in: 0.0, t_end: 200.0, ..base.clone() };
        let (steps, _) = settings.steps();
        // Calibrate the ensemble size to the time budget with a short run.
        settings.realizations = (threads as u64 * 16).max(64);
        let t = Instant::now();
        monte_carlo::evaluate(&point, &settings, 1, &Silent).map_err(|e| anyhow::anyhow!("{e}"))?;
        let rate = (settings.realizations * steps) as f64 / t.elapsed().as_secs_f64();
        settings.realizations = ((rate * args.seconds) / steps as f64).max(64.0) as u64;
        let t = Instant::now();
        monte_carlo::evaluate(&point, &settings, 1, &Silent).map_err(|e| anyhow::anyhow!("{e}"))?;
        let rate = (settings.realizations * steps) as f64 / t.elapsed().as_secs_f64();
        // What was asked for, and what this CPU runs instead where that differs.
        let name =
            if resolved == simd { simd.name().to_string() } else { format!("{}:{}", simd.name(), resolved.name()) };
        print_row(&lanes.to_string(), &name, rate, threads, *baseline.get_or_insert(rate));
    }
    if let Some(spec) = &args.spec {
        let plan = crate::sweep_spec::Plan::from_file(spec)?;
        let s = &plan.settings;
        let rate = super::plan::sweep_rate(&plan)?;
        print_row("sweep", s.simd.resolve().name(), rate, threads, baseline.unwrap_or(rate));
        println!(
            "sweep: {} point 0, model {}, scheme {}, noise {}, dt {}, {} lanes, observed every {} steps, {} bins{}",
            spec.display(),
            plan.kind,
            s.scheme,
            s.noise,
            s.dt,
            s.lane_width(),
            s.observe_every(),
            s.histogram_bins,
            if s.spectrum.is_some() { ", spectra" } else { "" }
        );
    }
    Ok(())
}

fn print_row(lanes: &str, simd: &str, rate: f64, threads: usize, baseline: f64) {
    let per_core = rate / threads as f64;
    println!("{lanes:>6} {simd:>12} {rate:>16.4e} {per_core:>16.4e} {:>14.2} {:>8.2}", 1e9 / per_core, rate / baseline);
}
