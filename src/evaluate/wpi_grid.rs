//! The WPI detector over a sweep's grid (`ipva wpi SPEC`, fig. 3.3a along eta, fig. 3.7a in
//! the (d, xi_e) plane): the grid is cut into lines along its last axis, each line is one
//! continuation (fig. 3.2: every point starts from its neighbour's path), and the lines run in
//! parallel. The result is `wpi_map.parquet` in the sweep's results directory — one row per
//! grid point with the sign, the plotted value, β, whether the seed's β filter keeps it, the
//! horizon and Newton iterations used and the time — and, where the Monte Carlo results are
//! there (`points.parquet`), the Monte Carlo class beside it and whether they agree.

use crate::results::WPI_FILE;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rayon::prelude::*;

use crate::detect::wpi::{WpiError, WpiPoint, WpiSettings, scan_sets};
use crate::io::table::{self, Table};
use crate::results::POINTS_FILE;
use crate::spec::{Plan, PlannedPoint};

/// One grid point's detector result.
#[derive(Debug, Clone)]
pub struct WpiCell {
    pub index: usize,
    pub result: Result<WpiPoint, WpiError>,
}

/// The WPI class a sign stands for, in the Monte Carlo class names.
pub fn class_of(sign: i8) -> &'static str {
    match sign {
        1 => "bimodal",
        -1 => "monomodal",
        _ => "rotation-flat",
    }
}

/// The detector at every point of the plan, in point order. A line whose first solution
/// fails gives that error at each of its points.
pub fn run(plan: &Plan, settings: &WpiSettings) -> Vec<WpiCell> {
    let last = plan.axes.len().saturating_sub(1);
    let mut lines: Vec<Vec<&PlannedPoint>> = Vec::new();
    let mut slot: HashMap<Vec<usize>, usize> = HashMap::new();
    for p in &plan.points {
        let head = p.coords.get(..last).map(<[usize]>::to_vec).unwrap_or_default();
        let i = *slot.entry(head).or_insert_with(|| {
            lines.push(Vec::new());
            lines.len() - 1
        });
        lines[i].push(p);
    }
    for line in &mut lines {
        line.sort_by_key(|p| p.coords.get(last).copied().unwrap_or(0));
    }
    let mut out: Vec<WpiCell> = lines
        .par_iter()
        .flat_map_iter(|line| {
            let sets: Vec<_> = line.iter().map(|p| p.config.params.clone()).collect();
            let results = match scan_sets(&sets, settings) {
                Ok(r) => r,
                Err(e) => vec![Err(e); line.len()],
            };
            line.iter().zip(results).map(|(p, result)| WpiCell { index: p.index, result }).collect::<Vec<_>>()
        })
        .collect();
    out.sort_by_key(|g| g.index);
    out
}

/// The Monte Carlo class of each point key, from `dir/points.parquet` if it is there.
fn monte_carlo_classes(dir: &Path) -> Result<Option<HashMap<u64, String>>> {
    let path = dir.join(POINTS_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let (batch, _) = table::read(&path)?;
    Ok(Some(crate::results::rows::classes_by_key(&batch)?))
}

/// What [`write`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub path: PathBuf,
    pub converged: usize,
    pub kept: usize,
    /// Points with both a kept WPI sign and a Monte Carlo class other than undetermined, and
    /// how many of them agree.
    pub compared: usize,
    pub agree: usize,
    /// Whether the Monte Carlo results were there to compare with.
    pub monte_carlo: bool,
    pub seconds: f64,
}

fn ok(g: &WpiCell) -> Option<&WpiPoint> {
    g.result.as_ref().ok()
}

/// Write `wpi_map.parquet` into the plan's results directory.
pub fn write(plan: &Plan, settings: &WpiSettings, results: &[WpiCell]) -> Result<Summary> {
    let dir = &plan.out_dir;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mc = monte_carlo_classes(dir)?;
    let points: Vec<&PlannedPoint> = results.iter().map(|g| &plan.points[g.index]).collect();
    let mut t = Table::default();
    t.u64("point_index", "", points.iter().map(|p| p.index as u64));
    t.text("key", points.iter().map(|p| format!("{:016x}", p.key)));
    t.u64("key_u64", "", points.iter().map(|p| p.key));
    for (a, axis) in plan.axes.iter().enumerate() {
        let value = |p: &&PlannedPoint| match &p.swept[a].1 {
            crate::model::Value::Number(x) => *x,
            crate::model::Value::Text(_) => f64::NAN,
        };
        t.f64(&axis.column(), "1", points.iter().map(value));
    }
    t.bool("converged", results.iter().map(|g| g.result.is_ok()));
    t.opt_text("error", results.iter().map(|g| g.result.as_ref().err().map(|e| e.to_string())));
    t.i8("wpi_sign", results.iter().map(|g| ok(g).map_or(0, |r| r.sign)));
    t.opt_text("wpi_class", results.iter().map(|g| ok(g).filter(|r| r.kept).map(|r| class_of(r.sign))));
    let float = |f: fn(&WpiPoint) -> f64| results.iter().map(move |g| ok(g).map_or(f64::NAN, f)).collect::<Vec<_>>();
    t.f64("wpi_value", "1", float(|r| r.value));
    t.f64("beta", "1", float(|r| r.beta));
    t.f64("curvature_over_p", "1/rad^2", float(|r| r.curvature));
    t.f64("action", "1", float(|r| r.action));
    t.bool("kept", results.iter().map(|g| ok(g).is_some_and(|r| r.kept)));
    t.f64("horizon", "tau", float(|r| r.horizon));
    t.u64("newton_iterations", "", results.iter().map(|g| ok(g).map_or(0, |r| r.newton_iterations as u64)));
    t.f64("seconds", "s", float(|r| r.seconds));
    t.text("bc", results.iter().map(|_| settings.boundary.name()));
    let mut compared = 0;
    let mut agree = 0;
    if let Some(mc) = &mc {
        let class: Vec<Option<&str>> = points.iter().map(|p| mc.get(&p.key).map(String::as_str)).collect();
        t.opt_text("mc_class", class.iter().copied());
        let agrees: Vec<Option<bool>> = results
            .iter()
            .zip(&class)
            .map(|(g, c)| {
                let wpi = ok(g).filter(|r| r.kept).map(|r| class_of(r.sign))?;
                let c = (*c).filter(|c| *c != "undetermined")?;
                Some(wpi == c)
            })
            .collect();
        compared = agrees.iter().flatten().count();
        agree = agrees.iter().flatten().filter(|a| **a).count();
        let a = crate::arrow::array::BooleanArray::from(agrees);
        t.push("agrees", "", std::sync::Arc::new(a), true);
    }
    let path = dir.join(WPI_FILE);
    let mut meta = crate::results::rows::meta(plan, "wpi_map", None, t.units_json());
    meta.insert(
        "ipva.wpi".into(),
        serde_json::json!({
            "bc": settings.boundary.name(), "tau_f": settings.horizon, "step": settings.step,
            "shrink": settings.shrink, "sigma": settings.sigma, "beta_ub": settings.beta_ub,
            "perturbed": settings.perturbed, "perturbation": settings.perturbation,
        })
        .to_string(),
    );
    table::write(&path, &t.finish()?, &meta)?;
    Ok(Summary {
        path,
        converged: results.iter().filter(|g| g.result.is_ok()).count(),
        kept: results.iter().filter(|g| ok(g).is_some_and(|r| r.kept)).count(),
        compared,
        agree,
        monte_carlo: mc.is_some(),
        seconds: results.iter().filter_map(|g| ok(g).map(|r| r.seconds)).fold(0.0, |a, b| a + b),
    })
}
