//! `ipva wpi`: the WPI sign-of-curvature detector at one point or along a continuation line.

use anyhow::{Result, bail};
use serde_json::json;

use crate::cli::{WpiArgs, WpiCommand, WpiCommon};
use crate::detect::wpi::{self, ScanPoint, WpiOptions, WpiPoint, WpiSettings};
use crate::model::{ModelKind, ParamSet, PointConfig};

pub fn run(args: WpiArgs) -> Result<()> {
    if let Some(spec) = &args.spec {
        return grid(spec, args.out.as_deref(), &args.common);
    }
    match args.scan {
        None => point(&args.common),
        Some(WpiCommand::Scan(scan)) => {
            if scan.steps == 0 {
                bail!("--steps 0: expected at least 1");
            }
            let values: Vec<f64> = (0..scan.steps)
                .map(|i| {
                    if scan.steps == 1 {
                        scan.from
                    } else {
                        scan.from + (scan.to - scan.from) * i as f64 / (scan.steps - 1) as f64
                    }
                })
                .collect();
            line(&scan.common, &scan.param, &values)
        }
    }
}

fn resolve(common: &WpiCommon) -> Result<(ParamSet, WpiSettings)> {
    let assignments = common.set.iter().map(|s| super::parse_assignment(s)).collect::<Result<Vec<_>>>()?;
    let point = PointConfig::resolve(ModelKind::QuarterCar, &assignments).map_err(|e| anyhow::anyhow!("--set: {e}"))?;
    let settings = flags(common, WpiSettings::default())?
        .for_table(point.table.map(|t| t.omega_0()))
        .map_err(|e| anyhow::anyhow!("--horizon-s: {e}"))?;
    Ok((point.params, settings))
}

/// The detector flags given on the command line, over `s`; an error names its flag.
fn flags(common: &WpiCommon, s: WpiSettings) -> Result<WpiSettings> {
    common.detector.apply(s).map_err(|e| match &e {
        wpi::WpiError::Setting { key, .. } => anyhow::anyhow!("{}: {e}", WpiOptions::flag(key)),
        _ => anyhow::anyhow!("{e}"),
    })
}

/// `ipva wpi SPEC`: the detector over the sweep's grid, run by the executor as the sweep's
/// `wpi` stage (`DIR/shards/wpi/`: checkpointed, resumable), then joined into
/// DIR/wpi_map.parquet beside the Monte Carlo classes.
fn grid(spec: &std::path::Path, out: Option<&std::path::Path>, common: &WpiCommon) -> Result<()> {
    if !common.set.is_empty() {
        bail!("--set is for one point; with a spec, put fixed values in its [fixed] table");
    }
    let mut plan = crate::sweep_spec::Plan::from_file(spec)?;
    if plan.kind != ModelKind::QuarterCar {
        bail!(
            "{}: the WPI detector is for the quarter car (ch. 3.2); this spec's model is {}",
            spec.display(),
            plan.kind
        );
    }
    if let Some(dir) = out {
        plan.out_dir = dir.to_path_buf();
    }
    // Every setting is checked, and the mesh of every point's horizon bounded, before the
    // results directory, a lock or a checkpoint is made.
    plan.wpi = flags(common, plan.wpi.clone())?;
    for point in &plan.points {
        plan.wpi
            .for_table(point.config.table.map(|t| t.omega_0()))
            .map_err(|e| anyhow::anyhow!("{}: {e}", spec.display()))?;
    }
    crate::results::prepare_out_dir(&plan)?;
    header_settings(&plan.wpi);
    let all: Vec<usize> = (0..plan.points.len()).collect();
    let stage = plan.stage_evaluated_by(crate::evaluate::wpi::STAGE, &all, crate::sweep_spec::Method::WPI);
    let shards = crate::evaluate::wpi::line_shards(&stage, 4 * rayon::current_num_threads());
    let stage = stage.with_shards(shards);
    let started = std::time::Instant::now();
    crate::execute::run_all_shards(&stage).map_err(super::AtEdge::at_edge)?;
    let wall = started.elapsed().as_secs_f64();
    let s = crate::merge::wpi::write_map(&stage, &plan.out_dir)?;
    println!(
        "{} points: {} converged, {} kept by the beta filter; {:.1} s of detector time, {wall:.1} s wall with {} threads ({:.2} s per point)",
        s.points,
        s.converged,
        s.kept,
        s.seconds,
        rayon::current_num_threads(),
        wall / s.points.max(1) as f64
    );
    let points = crate::results::ResultsDir::new(&plan.out_dir).points();
    if s.monte_carlo {
        let rate = if s.compared > 0 {
            format!(" ({:.0} %)", 100.0 * s.agree as f64 / s.compared as f64)
        } else {
            String::new()
        };
        println!(
            "agreement with Monte Carlo ({}): {} of {} points with a kept WPI sign and a determined Monte Carlo class{rate}",
            points.display(),
            s.agree,
            s.compared,
        );
    } else {
        println!(
            "no Monte Carlo results in {} to compare with (run the sweep first: ipva run SPEC)",
            plan.out_dir.display()
        );
    }
    println!("wrote {}", s.path.display());
    Ok(())
}

fn point(common: &WpiCommon) -> Result<()> {
    let (params, settings) = resolve(common)?;
    let r = wpi::evaluate(&params, &settings).map_err(|e| anyhow::anyhow!("wpi: {e}"))?;
    if common.json {
        println!("{}", serde_json::to_string_pretty(&to_json(None, &r))?);
    } else {
        header(&params, &settings);
        row_header();
        print_row(None, &Ok(r));
    }
    Ok(())
}

fn line(common: &WpiCommon, key: &str, values: &[f64]) -> Result<()> {
    let (params, settings) = resolve(common)?;
    let points = wpi::scan(&params, key, values, &settings).map_err(|e| anyhow::anyhow!("wpi: {e}"))?;
    if common.json {
        let rows: Vec<_> = points.iter().map(scan_json).collect();
        println!("{}", serde_json::to_string_pretty(&json!({"param": key, "points": rows}))?);
    } else {
        header(&params, &settings);
        row_header();
        for p in &points {
            print_row(Some(p.value), &p.result);
        }
        let signs: Vec<(f64, i8)> = points
            .iter()
            .filter_map(|p| p.result.as_ref().ok().filter(|r| r.kept).map(|r| (p.value, r.sign)))
            .collect();
        for w in signs.windows(2) {
            if w[0].1 != w[1].1 {
                println!("sign change ({} -> {}) between {key} = {} and {}", w[0].1, w[1].1, w[0].0, w[1].0);
            }
        }
    }
    Ok(())
}

fn header(params: &ParamSet, s: &WpiSettings) {
    let p: Vec<String> = params.iter().map(|(k, v)| format!("{k}={v}")).collect();
    println!("parameters: {}", p.join(" "));
    header_settings(s);
}

fn header_settings(s: &WpiSettings) {
    let horizon = match s.horizon_seconds {
        Some(seconds) => format!("{seconds} s"),
        None => format!("{}", s.horizon),
    };
    println!(
        "wpi: bc {} (held at 0: {}) sensitivity {} terminal {} horizon rule {} tau_f {horizon} step {} N {} sigma {} beta_ub {} perturbed {} = {}",
        s.boundary.name(),
        s.pseudo_states.name(),
        s.sensitivity.name(),
        s.terminal.name(),
        s.horizon_rule.name(),
        s.step,
        s.shrink,
        s.sigma,
        s.beta_ub,
        s.perturbed,
        s.perturbation
    );
}

fn row_header() {
    println!(
        "{:>8} {:>5} {:>10} {:>11} {:>11} {:>11} {:>11} {:>5} {:>8} {:>5} {:>9} {:>8}",
        "value", "sign", "plotted", "beta", "p''/p", "S", "S'", "kept", "tau_f", "iter", "max|y|", "seconds"
    );
}

fn print_row(value: Option<f64>, r: &Result<WpiPoint, wpi::WpiError>) {
    let v = value.map_or(String::from("-"), |v| format!("{v:.4}"));
    match r {
        Ok(r) => println!(
            "{v:>8} {:>5} {:>10.4} {:>11.3e} {:>11.3e} {:>11.3e} {:>11.3e} {:>5} {:>8.3} {:>5} {:>9.3e} {:>8.3}",
            r.sign,
            r.value,
            r.beta,
            r.curvature,
            r.action,
            r.ds,
            r.kept,
            r.horizon,
            r.newton_iterations,
            r.max_state,
            r.seconds
        ),
        Err(e) => println!("{v:>8} failed: {e}"),
    }
}

fn to_json(value: Option<f64>, r: &WpiPoint) -> serde_json::Value {
    json!({
        "value": value, "bc": r.boundary.name(), "sign": r.sign, "plotted": r.value, "beta": r.beta,
        "curvature_over_p": r.curvature, "action": r.action, "ds": r.ds, "d2s": r.d2s, "kept": r.kept,
        "horizon": r.horizon, "intervals": r.intervals, "newton_iterations": r.newton_iterations,
        "max_state": r.max_state, "seconds": r.seconds, "converged": true,
    })
}

fn scan_json(p: &ScanPoint) -> serde_json::Value {
    match &p.result {
        Ok(r) => to_json(Some(p.value), r),
        Err(e) => json!({"value": p.value, "converged": false, "error": e.to_string()}),
    }
}
