//! `ipva moments branch` and `ipva moments curve`: the moment-equation detector for one
//! continuation or one parameter plane, printed and optionally written as Parquet.

use anyhow::{Result, anyhow};

use crate::cli::{BranchArgs, CurveArgs, MomentModelArgs, MomentsCommand};
use crate::detect::moments::continuation::{Branch, ContinuationSettings};
use crate::detect::moments::{self, CurveSettings, cumulant, moments_of, output};
use crate::model::ParamSet;

pub fn run(cmd: MomentsCommand) -> Result<()> {
    match cmd {
        MomentsCommand::Branch(args) => branch(args),
        MomentsCommand::Curve(args) => curve(args),
    }
}

fn resolve(args: &MomentModelArgs) -> Result<ParamSet> {
    Ok(super::resolve_point(&args.model, &args.set)?.params)
}

fn print_params(params: &ParamSet) {
    let p: Vec<String> = params.iter().map(|(k, v)| format!("{k}={v}")).collect();
    println!("model {}  parameters: {}", params.kind(), p.join(" "));
}

fn print_branch(name: &str, param: &str, b: &Branch, cn: Option<&[Option<(f64, f64)>]>) {
    println!("\n{name} branch ({} points, stopped: {})", b.points.len(), b.stop);
    let cn_head = if cn.is_some() { format!(" {:>12} {:>12}", "CN theta'^2", "CN phi'^2") } else { String::new() };
    println!("{:>12} {:>12} {:>5} {:>12} {:>12}{cn_head}", param, "phi0", "detJ", "theta'^2", "phi'^2");
    for (k, p) in b.points.iter().enumerate() {
        let m = moments_of(&p.z);
        let cn_cols = match cn.map(|c| c[k]) {
            Some(Some((t, f))) => format!(" {t:>12.5e} {f:>12.5e}"),
            Some(None) => format!(" {:>12} {:>12}", "-", "-"),
            None => String::new(),
        };
        println!(
            "{:>12.6} {:>12.6} {:>5} {:>12.5e} {:>12.5e}{cn_cols}",
            p.lambda,
            p.z[0],
            if p.det >= 0.0 { "+" } else { "-" },
            m.second[2][2],
            m.second[3][3]
        );
    }
}

fn branch(args: BranchArgs) -> Result<()> {
    let params = resolve(&args.model)?;
    let s = ContinuationSettings { step: args.step, max_step: 5.0 * args.step, ..ContinuationSettings::default() };
    let r = moments::branch(&params, &args.param, args.from, args.to, &s)
        .map_err(|e| anyhow!("--param {}: {e}", args.param))?;
    let cn = if args.cumulant {
        Some(cumulant::branch_mean_squares(&params, &r).map_err(|e| anyhow!("--cumulant: {e}"))?)
    } else {
        None
    };
    print_params(&params);
    if r.critical.is_empty() {
        println!("no limit point of {} in [{}, {}]: det J_z keeps its sign", r.param, args.from, args.to);
    }
    for c in &r.critical {
        println!("critical value (limit point, det J_z = 0 on phi0 = 0): {} = {:.8}", c.param, c.value);
    }
    if cn.is_some() {
        println!("theta'^2, phi'^2: Gaussian closure; CN: fourth-order cumulant neglect (eq. 2.18)");
    }
    print_branch("trivial (phi0 = 0)", r.param, &r.trivial, cn.as_ref().map(|c| c.trivial.as_slice()));
    if let Some(b) = &r.bifurcated {
        print_branch("bifurcated (+phi0; -phi0 by symmetry)", r.param, b, cn.as_ref().map(|c| c.bifurcated.as_slice()));
    }
    if let Some(path) = &args.model.out {
        output::write_branch(path, &params, &r, cn.as_ref()).map_err(|e| anyhow!("--out: {e}"))?;
        println!("\nwrote {}", path.display());
    }
    Ok(())
}

fn curve(args: CurveArgs) -> Result<()> {
    let params = resolve(&args.model)?;
    let y0 = params.spec(&args.y).map(|s| params.get(s.name)).map_err(|e| anyhow!("--y: {e}"))?;
    let s = CurveSettings {
        x_range: (args.from, args.to),
        y_range: (args.y_from.unwrap_or(y0 / 20.0), args.y_to.unwrap_or(4.0 * y0)),
        step: args.step,
        ..CurveSettings::default()
    };
    let curves = moments::limit_curves(&params, &args.x, &args.y, &s)
        .map_err(|e| anyhow!("--x {} --y {}: {e}", args.x, args.y))?;
    print_params(&params);
    let crossings = moments::critical_values(&params, &args.x, args.from, args.to, 60)
        .map_err(|e| anyhow!("--x {}: {e}", args.x))?;
    let xs: Vec<String> = crossings.iter().map(|c| format!("{:.6}", c.value)).collect();
    println!("on {} = {}: limit points at {} = [{}]", args.y, y0, args.x, xs.join(", "));
    for (id, c) in curves.iter().enumerate() {
        println!("\ncurve {id}: {} points (ends: {}; {})", c.points.len(), c.ends.0, c.ends.1);
        println!("{:>12} {:>12}", c.x_name, c.y_name);
        for p in &c.points {
            println!("{:>12.6} {:>12.6}", p.x, p.y);
        }
    }
    if curves.is_empty() {
        println!("no limit-point curve in the box {:?} x {:?}", s.x_range, s.y_range);
    }
    if let Some(path) = &args.model.out {
        output::write_curves(path, &params, &curves).map_err(|e| anyhow!("--out: {e}"))?;
        println!("\nwrote {}", path.display());
    }
    Ok(())
}
