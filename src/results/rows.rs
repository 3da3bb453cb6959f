//! The row of one point: identity, parameters, metrics, PDF, rotation, provenance.
//!
//! Columns, in order (units in `ipva.units` and in each field's metadata):
//!
//! - `point_index` (grid position), `<axis>_index` for each axis (the position along it),
//!   `key` (16 hex digits, from the point's resolved parameters only), `key_u64`, `run_key`
//!   (16 hex digits: the key with the model, seed, ensemble settings and method, so that two
//!   sweeps share a run key exactly when their rows hold the same statistics), `sweep` (the
//!   spec's `name`), `spec_hash` (everything in the spec that changes a value: equal for any
//!   shard or thread count and for every stage of a pruned sweep), `model`;
//! - for each derived axis `<key>_fraction` and `<key>_reference` (the per-point value it is
//!   a fraction of);
//! - every model parameter, swept or fixed, under its own name (dimensionless);
//! - `physical_table` (the table used for watts etc.), `table_explicit` (whether the spec
//!   named it, so that it derived parameters), `road_class`, `speed_m_s`,
//!   `load_resistance_ohm`, `xi_e_max`, `derived_from_table` (list of the parameter names);
//! - every metric `<m>`, `<m>_se`, and where a benchmark exists `<m>_norm`, `<m>_norm_se`
//!   (only for the nondimensional metric: its `_watts` / `_si` twin has the same ratio);
//! - `bench_<m>`: the exact linear-benchmark value of metric `<m>` in `<m>`'s unit (so
//!   `<m>_norm = <m> / bench_<m>`), and `bench_xi_e_opt`, `bench_xi_e_max`;
//! - `realizations`, `valid`, `non_finite`, `samples_per_realization`;
//! - for a sequential sweep (`adaptive`): `realizations_used`, `realizations_cap`,
//!   `stop_reason`, `looks`, `z_threshold`, `curvature_z`;
//! - `pdf_class` (dictionary-encoded text), `class_code` (0 monomodal, 1 bimodal,
//!   2 rotation-flat, −1 undetermined), `curvature` (∂²p/∂φ² at 0), `curvature_se`, `density_at_zero`,
//!   `full_turn_fraction`, `turn_rate`, `turn_rate_se`, `phi_histogram` (counts over
//!   [−π, π), edges in `ipva.histogram`);
//! - where the spec asks for spectra (`psd_segment`): `psd_omega_over_omega0` (the bins'
//!   ω/ω0) and for each signal `psd_<signal>`, `psd_<signal>_se` and `psd_<signal>_linear`
//!   (the benchmark's exact PSD), all list columns; the merge also writes them in long
//!   format as `spectra.parquet`;
//! - `engine_version`, `scheme`, `dt`, `t_end`, `burn_in`, `histogram_bins`,
//!   `curvature_window`, then where not the default `curvature_kernel` and (common random
//!   numbers) `common_noise`, `curvature_batch_size`, `curvature_batch_means` (a list per point),
//!   then `seed`, `warnings` (joined with " | "; null where there are none).
//!
//! Nothing here depends on timing or thread count, so rows compare bit for bit.

use crate::detect::moments::{MomentPrediction, moments_of};
use crate::ensemble::pdf::PdfClass;
use crate::ensemble::point::PointResult;
use crate::grid::value_column;
use crate::io::table::{Meta, Table};
use crate::model::{Value, params};
use crate::shard::ShardId;
use crate::sweep_spec::{Evaluation, Plan, PlannedPoint};

/// Rows that cannot be built: a caller's mistake, not the user's.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RowsError {
    #[error("no rows to write")]
    NoRows,
    #[error("{0} lists differ between points of one sweep")]
    Differ(&'static str),
    #[error("{0} rows for a sweep that is not evaluated by that method")]
    WrongMethod(&'static str),
    #[error(transparent)]
    Table(#[from] crate::io::FileError),
}

type Result<T> = std::result::Result<T, RowsError>;

/// Rows for finished points of a plan, in the order given.
pub fn point_rows(plan: &Plan, rows: &[(&PlannedPoint, &PointResult)]) -> Result<Table> {
    let Some((_, first)) = rows.first() else {
        return Err(RowsError::NoRows);
    };
    for (_, r) in rows {
        let names = |r: &PointResult| r.metrics.iter().map(|m| m.name).collect::<Vec<_>>();
        if names(r) != names(first) {
            return Err(RowsError::Differ("metric"));
        }
    }
    let mut t = Table::default();
    let points: Vec<&PlannedPoint> = rows.iter().map(|(p, _)| *p).collect();
    identity_columns(&mut t, plan, &points);
    let results = || rows.iter().map(|(_, r)| *r);
    for (i, m) in first.metrics.iter().enumerate() {
        let metric = |r: &PointResult| r.metrics[i].clone();
        t.f64(m.name, m.unit, results().map(|r| metric(r).value));
        t.f64(&format!("{}_se", m.name), m.unit, results().map(|r| metric(r).se));
        t.f64(&format!("{}_plain", m.name), m.unit, results().map(|r| metric(r).plain.0));
        t.f64(&format!("{}_plain_se", m.name), m.unit, results().map(|r| metric(r).plain.1));
        if m.normalized.is_some() {
            let norm = |r: &PointResult| metric(r).normalized.unwrap_or((f64::NAN, f64::NAN));
            t.f64(&format!("{}_norm", m.name), "1", results().map(|r| norm(r).0));
            t.f64(&format!("{}_norm_se", m.name), "1", results().map(|r| norm(r).1));
        }
    }
    for (i, (name, _)) in first.benchmark.iter().enumerate() {
        let unit = first.metrics.iter().find(|m| m.name == *name).map_or("1", |m| m.unit);
        t.f64(&format!("bench_{name}"), unit, results().map(|r| r.benchmark.get(i).map_or(f64::NAN, |b| b.1)));
    }
    t.u64("realizations", "", results().map(|r| r.stats.realizations));
    t.u64("valid", "", results().map(|r| r.stats.valid));
    t.u64("non_finite", "", results().map(|r| r.stats.non_finite));
    t.u64("samples_per_realization", "", results().map(|r| r.stats.samples_per_realization));
    t.u64("controls", "", results().map(|r| r.stats.controlled.used as u64));
    if plan.settings.adaptive.is_some() {
        sequential_columns(&mut t, rows);
    }
    class_columns(&mut t, results().map(|r| r.curvature.class));
    t.f64("curvature", "1/rad^3", results().map(|r| r.curvature.second_derivative));
    t.f64("curvature_se", "1/rad^3", results().map(|r| r.curvature.second_derivative_se));
    t.f64("density_at_zero", "1/rad", results().map(|r| r.curvature.density_at_zero));
    t.f64("full_turn_fraction", "1", results().map(|r| r.stats.full_turn_fraction));
    t.f64("turn_rate", "turns per unit tau", results().map(|r| r.stats.turn_rate.0));
    t.f64("turn_rate_se", "turns per unit tau", results().map(|r| r.stats.turn_rate.1));
    let histograms: Vec<&[u64]> = results().map(|r| r.stats.histogram.as_slice()).collect();
    t.u64_lists("phi_histogram", "samples per bin", &histograms);
    spectra_columns(&mut t, rows)?;
    let s = &plan.settings;
    let n = rows.len();
    t.text("engine_version", std::iter::repeat_n(crate::io::ENGINE_VERSION, n));
    t.text("scheme", std::iter::repeat_n(s.scheme.name(), n));
    t.f64("dt", "tau", std::iter::repeat_n(s.dt, n));
    t.f64("t_end", "tau", std::iter::repeat_n(s.t_end, n));
    t.f64("burn_in", "tau", std::iter::repeat_n(s.burn_in, n));
    t.u64("histogram_bins", "", std::iter::repeat_n(s.histogram_bins as u64, n));
    t.f64("curvature_window", "rad", std::iter::repeat_n(s.curvature_window, n));
    noise_and_kernel_columns(&mut t, s, rows);
    t.u64("seed", "", std::iter::repeat_n(plan.seed, n));
    let warnings = |r: &PointResult| (!r.warnings.is_empty()).then(|| r.warnings.join(" | "));
    t.opt_text("warnings", results().map(warnings));
    Ok(t)
}

/// Where not the default: `curvature_kernel` (the fit's weight) and, with common random numbers,
/// `common_noise`, `curvature_batch_size` and `curvature_batch_means` (the curvature over fixed
/// batches of realizations, a list per point: the merge estimates the covariance between points
/// from them, `ensemble::batches`). Left out otherwise, so earlier results keep their schema.
fn noise_and_kernel_columns(
    t: &mut Table,
    s: &crate::ensemble::EnsembleSettings,
    rows: &[(&PlannedPoint, &PointResult)],
) {
    let n = rows.len();
    if s.curvature_kernel != crate::ensemble::pdf::KernelShape::Indicator {
        t.text("curvature_kernel", std::iter::repeat_n(s.curvature_kernel.name(), n));
    }
    if s.common_noise == crate::ensemble::stream::CommonNoise::Off {
        return;
    }
    t.text("common_noise", std::iter::repeat_n(s.common_noise.name(), n));
    let batches: Vec<Option<&crate::ensemble::batches::CurvatureBatches>> =
        rows.iter().map(|(_, r)| r.curvature_batches.as_ref()).collect();
    t.u64("curvature_batch_size", "realizations", batches.iter().map(|b| b.map_or(0, |b| b.size)));
    let means: Vec<&[f64]> = batches.iter().map(|b| b.map_or(&[][..], |b| b.means.as_slice())).collect();
    t.f64_lists("curvature_batch_means", "1/rad^3", &means);
}

/// `pdf_class` (dictionary-encoded) and `class_code`.
fn class_columns(t: &mut Table, classes: impl Iterator<Item = PdfClass> + Clone) {
    t.dictionary("pdf_class", classes.clone().map(PdfClass::name));
    t.i8("class_code", classes.map(PdfClass::code));
}

/// The identity, axis, parameter and physical-key columns of `points` (what a row has
/// before anything is computed).
pub fn identity_table(plan: &Plan, points: &[&PlannedPoint]) -> Table {
    let mut t = Table::default();
    identity_columns(&mut t, plan, points);
    t
}

/// The columns every row has, whatever the method: identity, derived axes, parameters,
/// physical keys.
fn identity_columns(t: &mut Table, plan: &Plan, points: &[&PlannedPoint]) {
    t.u64("point_index", "", points.iter().copied().map(|p| p.index as u64));
    for (a, axis) in plan.axes.iter().enumerate() {
        t.u64(&format!("{}_index", axis.column()), "", points.iter().copied().map(|p| p.coords[a] as u64));
    }
    t.text("key", points.iter().copied().map(|p| format!("{:016x}", p.key)));
    t.u64("key_u64", "", points.iter().copied().map(|p| p.key));
    t.text("run_key", points.iter().copied().map(|p| format!("{:016x}", plan.run_key(p))));
    t.text("sweep", points.iter().copied().map(|_| plan.name.as_str()));
    let spec_hash = plan.spec_hash_hex();
    t.text("spec_hash", points.iter().map(|_| spec_hash.as_str()));
    t.text("model", points.iter().copied().map(|_| plan.kind.name()));
    for (a, axis) in plan.axes.iter().enumerate() {
        let Some(reference) = &axis.fraction_of else {
            continue;
        };
        let fraction = |p: &PlannedPoint| match p.swept[a].1 {
            Value::Number(x) => x,
            Value::Text(_) => f64::NAN,
        };
        t.f64(&axis.column(), "1", points.iter().copied().map(fraction));
        t.f64(
            &format!("{}_reference", axis.key),
            "1",
            points.iter().copied().map(|p| reference.value(&p.config).unwrap_or(f64::NAN)),
        );
    }
    for spec in params::specs(plan.kind) {
        t.f64(spec.name, "1", points.iter().copied().map(|p| p.config.params.get(spec.name)));
    }
    t.opt_text(value_column("table"), points.iter().copied().map(|p| p.config.table.map(|t| t.name)));
    t.bool("table_explicit", points.iter().copied().map(|p| p.config.table_explicit));
    t.opt_text("road_class", points.iter().copied().map(|p| p.config.road_class.map(String::from)));
    t.opt_f64(value_column("V"), "m/s", points.iter().copied().map(|p| p.config.speed));
    t.opt_f64(value_column("R_l"), "ohm", points.iter().copied().map(|p| p.config.load_resistance));
    t.opt_f64("xi_e_max", "1", points.iter().copied().map(|p| p.config.xi_e_max()));
    let derived: Vec<&[_]> = points.iter().map(|p| p.config.derived.as_slice()).collect();
    t.text_lists("derived_from_table", &derived);
}

/// A sequential sweep's columns: `realizations_used` (= `realizations`, the count in the
/// statistics), `realizations_cap`, `stop_reason` (`class-decided`, `se-reached`, `cap`),
/// `looks`, `z_threshold` (the per-look significance) and `curvature_z` (curvature / SE).
fn sequential_columns(t: &mut Table, rows: &[(&PlannedPoint, &PointResult)]) {
    let outcome = |r: &PointResult| r.sequential;
    let results = || rows.iter().map(|(_, r)| *r);
    t.u64("realizations_used", "", results().map(|r| r.stats.realizations));
    t.u64("realizations_cap", "", results().map(|r| outcome(r).map_or(r.stats.realizations, |o| o.cap)));
    t.text("stop_reason", results().map(|r| outcome(r).map_or("fixed", |o| o.reason.name())));
    t.u64("looks", "", results().map(|r| outcome(r).map_or(1, |o| u64::from(o.looks))));
    t.f64("z_threshold", "SE", results().map(|r| outcome(r).map_or(f64::NAN, |o| o.z_threshold)));
    let z = |r: &PointResult| r.curvature.second_derivative / r.curvature.second_derivative_se;
    t.f64("curvature_z", "SE", results().map(z));
}

/// Rows for points evaluated by the moment method (`[method] kind = "moments"`): the
/// identity columns, `pdf_class` (the prediction: monomodal or bimodal), `limit_points` (the
/// pitchforks of eq. 2.16 met on the way from the reference), the trivial branch's Gaussian-
/// closure mean squares `theta_ms`, `phi_ms`, `theta_dot_ms`, `phi_dot_ms` (eq. 2.13) and the
/// provenance.
pub fn moment_rows(plan: &Plan, rows: &[(&PlannedPoint, &MomentPrediction)]) -> Result<Table> {
    let Evaluation::Moments { param, reference } = plan.method.evaluation else {
        return Err(RowsError::WrongMethod("moment"));
    };
    let mut t = Table::default();
    let points: Vec<&PlannedPoint> = rows.iter().map(|(p, _)| *p).collect();
    identity_columns(&mut t, plan, &points);
    let predictions = || rows.iter().map(|(_, r)| *r);
    let class = |r: &MomentPrediction| if r.bimodal { PdfClass::Bimodal } else { PdfClass::Monomodal };
    class_columns(&mut t, predictions().map(class));
    let crossings: Vec<&[f64]> = predictions().map(|r| r.crossings.as_slice()).collect();
    t.f64_lists("limit_points", param, &crossings);
    let second = |r: &MomentPrediction| moments_of(&r.trivial).second;
    let unit = "1 (nondimensional, eq. 2.13)";
    t.f64("theta_ms", unit, predictions().map(|r| second(r)[0][0]));
    t.f64("phi_ms", unit, predictions().map(|r| second(r)[1][1]));
    t.f64("theta_dot_ms", unit, predictions().map(|r| second(r)[2][2]));
    t.f64("phi_dot_ms", unit, predictions().map(|r| second(r)[3][3]));
    let n = rows.len();
    t.text("engine_version", std::iter::repeat_n(crate::io::ENGINE_VERSION, n));
    t.text("method", std::iter::repeat_n(plan.method.name(), n));
    t.text("reference_param", std::iter::repeat_n(param, n));
    t.f64("reference_value", "1", std::iter::repeat_n(reference, n));
    Ok(t)
}

/// Rows for points evaluated by the averaged pendulum dynamics (`[method] kind = "averaged"`,
/// `detect::averaged`): the identity columns; `pdf_class` (monomodal, bimodal or
/// rotation-flat), `curvature` (∂²p/∂φ² at 0 by the Monte Carlo's window fit, of the density
/// over [burn_in, t_end] from rest, comparable to a Monte Carlo row's `curvature`),
/// `curvature_stationary`, `density_at_zero`, `peak_angles` (rad), `cos_phi`, `cos_2phi`,
/// `confident` and the quantities it is decided on (`fast_angle_variance`, `separation`,
/// `drift_margin`, `relative_curvature`); the provenance.
pub fn averaged_rows(
    plan: &Plan,
    rows: &[(&PlannedPoint, &crate::detect::averaged::AveragedPrediction)],
) -> Result<Table> {
    if plan.method.evaluation != Evaluation::Averaged {
        return Err(RowsError::WrongMethod("averaged-dynamics"));
    }
    let mut t = Table::default();
    let points: Vec<&PlannedPoint> = rows.iter().map(|(p, _)| *p).collect();
    identity_columns(&mut t, plan, &points);
    let r = || rows.iter().map(|(_, r)| *r);
    class_columns(&mut t, r().map(|r| r.class));
    t.f64("curvature", "1/rad^3", r().map(|r| r.curvature));
    t.f64("curvature_stationary", "1/rad^3", r().map(|r| r.curvature_stationary));
    t.f64("density_at_zero", "1/rad", r().map(|r| r.density_at_zero));
    let peaks: Vec<&[f64]> = r().map(|r| r.peaks.as_slice()).collect();
    t.f64_lists("peak_angles", "rad", &peaks);
    t.f64("cos_phi", "1", r().map(|r| r.cos_phi));
    t.f64("cos_2phi", "1", r().map(|r| r.cos_2phi));
    t.bool("confident", r().map(|r| r.confident));
    t.f64("fast_angle_variance", "rad^2", r().map(|r| r.diagnostics.angle_variance));
    t.f64("separation", "1", r().map(|r| r.diagnostics.separation));
    t.f64("drift_margin", "1", r().map(|r| r.diagnostics.drift_margin));
    t.f64("relative_curvature", "1", r().map(|r| r.diagnostics.relative_curvature));
    let (s, n) = (&plan.settings, rows.len());
    t.text("engine_version", std::iter::repeat_n(crate::io::ENGINE_VERSION, n));
    t.text("method", std::iter::repeat_n(plan.method.name(), n));
    t.f64("t_end", "tau", std::iter::repeat_n(s.t_end, n));
    t.f64("burn_in", "tau", std::iter::repeat_n(s.burn_in, n));
    t.f64("curvature_window", "rad", std::iter::repeat_n(s.curvature_window, n));
    Ok(t)
}

/// One point's row of the WPI detector (`[wpi]`, eq. 3.17–3.25): the sign of ∂²p/∂φ_f², the
/// plotted value, β and whether the seed's β filter keeps it, the horizon and Newton iterations
/// used, or why the continuation gave no answer. `merge` adds the Monte Carlo class beside it.
pub fn wpi_row(
    plan: &Plan,
    point: &PlannedPoint,
    result: &std::result::Result<crate::detect::wpi::WpiPoint, crate::detect::wpi::WpiError>,
) -> Result<Table> {
    if plan.method.evaluation != Evaluation::Wpi {
        return Err(RowsError::WrongMethod("WPI"));
    }
    let mut t = Table::default();
    identity_columns(&mut t, plan, &[point]);
    let ok = result.as_ref().ok();
    let number = |f: fn(&crate::detect::wpi::WpiPoint) -> f64| [ok.map_or(f64::NAN, f)];
    t.bool("converged", [ok.is_some()]);
    t.opt_text("error", [result.as_ref().err().map(|e| e.to_string())]);
    t.i8("wpi_sign", [ok.map_or(0, |r| r.sign)]);
    let class = ok.filter(|r| r.kept).map(|r| crate::detect::wpi::class_of(r.sign));
    t.opt_text("wpi_class", [class]);
    t.f64("wpi_value", "1", number(|r| r.value));
    t.f64("beta", "1", number(|r| r.beta));
    t.f64("curvature_over_p", "1/rad^2", number(|r| r.curvature));
    t.f64("action", "1", number(|r| r.action));
    t.f64("ds", "1/rad", number(|r| r.ds));
    t.f64("d2s", "1/rad^2", number(|r| r.d2s));
    t.bool("kept", [ok.is_some_and(|r| r.kept)]);
    t.f64("horizon", "tau", number(|r| r.horizon));
    t.u64("newton_iterations", "", [ok.map_or(0, |r| r.newton_iterations as u64)]);
    t.f64("seconds", "s", number(|r| r.seconds));
    t.text("bc", [plan.wpi.boundary.name()]);
    t.text("pseudo_states", [plan.wpi.pseudo_states.name()]);
    t.text("sensitivity", [plan.wpi.sensitivity.name()]);
    t.text("terminal", [plan.wpi.terminal.name()]);
    t.text("horizon_rule", [plan.wpi.horizon_rule.name()]);
    t.f64("horizon_s", "s", [plan.wpi.horizon_seconds.unwrap_or(f64::NAN)]);
    t.text("engine_version", [crate::io::ENGINE_VERSION]);
    t.text("method", [plan.method.name()]);
    Ok(t)
}

/// The per-point spectra as list columns (none when the sweep computes no spectra).
fn spectra_columns(t: &mut Table, rows: &[(&PlannedPoint, &PointResult)]) -> Result<()> {
    let signals = |r: &PointResult| r.spectra.iter().map(|s| s.spectrum.signal).collect::<Vec<_>>();
    let first = signals(rows[0].1);
    if rows.iter().any(|(_, r)| signals(r) != first) {
        return Err(RowsError::Differ("spectrum"));
    }
    let Some(bins) = rows[0].1.spectra.first().map(|s| s.spectrum.omega.as_slice()) else {
        return Ok(());
    };
    let omega: Vec<&[f64]> = rows.iter().map(|_| bins).collect();
    t.f64_lists("psd_omega_over_omega0", "1", &omega);
    for (i, signal) in first.iter().enumerate() {
        let unit = "mean square per unit omega/omega0";
        let column = |f: &dyn Fn(&crate::ensemble::point::SpectrumResult) -> &[f64]| -> Vec<Vec<f64>> {
            rows.iter().map(|(_, r)| f(&r.spectra[i]).to_vec()).collect()
        };
        for (suffix, values) in [
            ("", column(&|s| &s.spectrum.psd)),
            ("_se", column(&|s| &s.spectrum.se)),
            ("_linear", column(&|s| &s.linear)),
        ] {
            let lists: Vec<&[f64]> = values.iter().map(Vec::as_slice).collect();
            t.f64_lists(&format!("psd_{signal}{suffix}"), unit, &lists);
        }
    }
    Ok(())
}

/// The PDF class of every row of a points table, by point key (`key_u64` → `pdf_class`).
pub fn classes_by_key(
    batch: &crate::arrow::record_batch::RecordBatch,
) -> Result<std::collections::HashMap<u64, String>> {
    let keys = crate::io::table::column::<crate::arrow::array::UInt64Array>(batch, "key_u64")?;
    let classes = crate::io::table::strings(batch, "pdf_class")?;
    Ok(keys.values().iter().copied().zip(classes).collect())
}

/// The metadata every file of a sweep carries.
pub fn meta(plan: &Plan, content: &str, shard: Option<ShardId>, units_json: String) -> Meta {
    let bins = plan.settings.histogram_bins;
    let width = 2.0 * std::f64::consts::PI / bins as f64;
    let edges: Vec<f64> = (0..=bins).map(|i| -std::f64::consts::PI + i as f64 * width).collect();
    let histogram = serde_json::json!({
        "variable": "pendulum angle phi wrapped to [-pi, pi), rad",
        "bins": bins,
        "edges": edges,
        "counts": "samples over all valid realizations and observed steps",
    });
    let axes: Vec<String> = plan.axes.iter().map(|a| a.column()).collect();
    let mut m = Meta::new();
    m.insert("ipva.content".into(), content.into());
    m.insert("ipva.sweep".into(), plan.name.clone());
    m.insert("ipva.model".into(), plan.kind.name().into());
    m.insert("ipva.spec".into(), plan.source.text.clone());
    m.insert("ipva.spec_file".into(), plan.source.file.clone());
    m.insert("ipva.spec_hash".into(), plan.hash_hex());
    m.insert("ipva.git_commit".into(), crate::io::git_commit().into());
    m.insert("ipva.engine_version".into(), crate::io::ENGINE_VERSION.into());
    m.insert("ipva.units".into(), units_json);
    m.insert("ipva.histogram".into(), histogram.to_string());
    m.insert("ipva.axes".into(), serde_json::json!(axes).to_string());
    m.insert("ipva.points".into(), plan.point_count().to_string());
    if let Some(id) = shard {
        m.insert("ipva.shard".into(), id.to_string());
    }
    m
}
