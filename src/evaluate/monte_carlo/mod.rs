//! The Monte Carlo evaluator, one point end to end: build the model, run its ensemble (fixed,
//! or sequential where the spec has `adaptive`: grown look by look until the rule of
//! [`crate::ensemble::sequential`] stops it), turn channel means into the seed's metrics, and
//! normalize them by the optimal linear benchmark.
//!
//! Metrics (all stationary means, each with the standard error of the ensemble):
//! - mean squares of the velocities and of the generator velocity θ' − φ';
//! - P̂ = E[ξ_e (θ' − φ')²] (eq. 3.27), the harvested P̂_H (eq. 3.29; zero, with a warning,
//!   where ξ_e > ξ_e,max), both also in watts (eq. 3.41);
//! - RMS sprung-mass acceleration and the road-handling index (eq. 3.35), quarter car only;
//! - the energy flows of eq. 3.36–3.40 in the seed's power unit 2 M_s R² ω0³;
//! - normalized forms: divided by the linear benchmark with the pendulum locked at the ξ_e that
//!   maximizes its harvested power (eq. 3.33); for `sdof`, by the structure without the IPVA
//!   at ξ̂ = ξ + ξ_p (app. C), as fig. 2.5 does.

use super::{Evaluated, Evaluator, Failure};
use crate::ensemble::batches::{self, CurvatureBatches};
use crate::ensemble::pdf::{self, ClassRule};
use crate::ensemble::point::{Metric, PointResult, SpectrumResult};
use crate::ensemble::stream::CommonNoise;
use crate::ensemble::{EnsembleError, EnsembleRun, EnsembleSettings, EnsembleStats, Progress, spectrum};
use crate::linear::circle::CircleLaw;
use crate::linear::{LyapunovError, benchmark};
use crate::model::langevin::LangevinCircle;
use crate::model::quarter_car::QuarterCar;
use crate::model::sdof::Sdof;
use crate::model::{ModelKind, ParamSet, PointConfig, Sde};
use crate::results::rows;
use crate::sweep_spec::{Plan, PlannedPoint};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvaluateError {
    #[error(transparent)]
    Ensemble(#[from] EnsembleError),
    #[error("linear benchmark: {0}")]
    Benchmark(#[from] LyapunovError),
}

/// The evaluator of `[method] kind = "monte-carlo"`.
pub struct MonteCarlo;

impl Evaluator for MonteCarlo {
    fn evaluate(&self, plan: &Plan, point: &PlannedPoint, progress: &dyn Progress) -> Result<Evaluated, Failure> {
        let r = match evaluate(&point.config, &plan.settings, plan.seed, progress) {
            Ok(r) => r,
            Err(EvaluateError::Ensemble(EnsembleError::Cancelled)) => return Err(Failure::Cancelled),
            Err(e) => return Err(Failure::Point(e.to_string())),
        };
        let row = rows::point_rows(plan, &[(point, &r)]).map_err(|e| Failure::Io(e.into()))?;
        let summary = match &r.sequential {
            Some(o) => format!(
                "{} after {} of {} realizations ({})",
                r.curvature.class.name(),
                r.stats.realizations,
                o.cap,
                o.reason.name()
            ),
            None => r.curvature.class.name().to_string(),
        };
        Ok(Evaluated { row, summary, sequential: r.sequential.map(|o| (r.stats.realizations, o)) })
    }

    fn realizations_per_point(&self, plan: &Plan) -> u64 {
        plan.settings.realizations
    }
}

/// Run one point: `seed` is the sweep's seed; the point's key is derived from its values.
/// With `settings.adaptive` the ensemble is sequential: it stops at the first look where the
/// point's rule holds (see [`sequential`]), and the result records why and where.
pub fn evaluate(
    point: &PointConfig,
    settings: &EnsembleSettings,
    seed: u64,
    progress: &dyn Progress,
) -> Result<PointResult, EvaluateError> {
    let params = &point.params;
    match point.kind() {
        ModelKind::Sdof | ModelKind::SdofHarvester => {
            evaluate_model(&Sdof::new(params), point, settings, seed, progress)
        }
        ModelKind::QuarterCar => evaluate_model(&QuarterCar::new(params), point, settings, seed, progress),
        ModelKind::LangevinCircle => evaluate_model(&LangevinCircle::new(params), point, settings, seed, progress),
    }
}

fn evaluate_model<const N: usize, M: Sde<N>>(
    model: &M,
    point: &PointConfig,
    settings: &EnsembleSettings,
    seed: u64,
    progress: &dyn Progress,
) -> Result<PointResult, EvaluateError> {
    let mut run = EnsembleRun::new(model, settings, seed, point.key())?;
    let Some(adaptive) = &settings.adaptive else {
        run.extend_to(settings.realizations, progress)?;
        let result = finish(point, settings, run.stats(), &ClassRule::default())?;
        return Ok(with_batches(result, &run, settings));
    };
    let schedule = adaptive.schedule(settings.realizations, settings.spectrum.map(|_| spectrum::GROUP));
    for (k, &n) in schedule.looks.iter().enumerate() {
        run.extend_to(n, progress)?;
        let mut result = finish(point, settings, run.stats(), &schedule.rule)?;
        if let Some(outcome) = schedule.outcome(k, &result, model.angle().is_some()) {
            result.sequential = Some(outcome);
            return Ok(with_batches(result, &run, settings));
        }
    }
    unreachable!("the last look always returns")
}

/// With common noise, the curvature's means over fixed batches of realizations
/// (`ensemble::batches`), from which the merge estimates the covariance between points; nothing
/// otherwise. Batches are cut from the first look of a sequential ensemble (the cap of a fixed
/// one), so that every point of the sweep has the same batches.
fn with_batches<const N: usize, M: Sde<N>>(
    mut result: PointResult,
    run: &EnsembleRun<N, M>,
    settings: &EnsembleSettings,
) -> PointResult {
    if settings.common_noise == CommonNoise::Off {
        return result;
    }
    let first = settings.adaptive.as_ref().map_or(settings.realizations, |a| a.first);
    let size = batches::batch_size(first);
    let kernel = settings.kernel();
    // The curvature is linear in the k2 mean: the same map takes every batch mean to its curvature.
    let means: Vec<f64> =
        run.batch_means("curvature_k2", size).into_iter().map(|k2| 2.0 * kernel.fit(0.0, k2).0).collect();
    if !means.is_empty() {
        result.curvature_batches = Some(CurvatureBatches { size, means });
    }
    result
}

/// The metrics of a finished ensemble: classify the PDF, normalize by the benchmark.
fn finish(
    point: &PointConfig,
    settings: &EnsembleSettings,
    stats: EnsembleStats,
    rule: &ClassRule,
) -> Result<PointResult, EvaluateError> {
    let key = point.key();
    let params = &point.params;
    let curvature = pdf::classify(
        &settings.kernel(),
        stats.channel("curvature_k0"),
        stats.channel("curvature_k2"),
        (stats.channel("cos_phi").0, stats.channel("cos_2phi").0),
        stats.full_turn_fraction,
        rule,
    );
    let mut out =
        Builder { stats: &stats, metrics: Vec::new(), benchmark: Vec::new(), warnings: Vec::new(), system: None };
    match point.kind() {
        ModelKind::Sdof => sdof_metrics(&mut out, params)?,
        ModelKind::SdofHarvester | ModelKind::QuarterCar => harvester_metrics(&mut out, point)?,
        ModelKind::LangevinCircle => circle_metrics(&mut out, params),
    }
    if stats.non_finite > 0 {
        out.warnings.push(format!(
            "{} of {} realizations went non-finite and were excluded",
            stats.non_finite, stats.realizations
        ));
    }
    let spectra = stats
        .spectra
        .iter()
        .map(|sp| {
            // The locked benchmark's generator velocity is its theta' (phi' = 0).
            let output = match sp.signal {
                "generator_velocity" if point.kind() != ModelKind::Sdof => "theta_dot",
                other => other,
            };
            let linear =
                sp.omega.iter().map(|&w| out.system.as_ref().map_or(f64::NAN, |sys| sys.psd(output, w))).collect();
            SpectrumResult { spectrum: sp.clone(), linear }
        })
        .collect();
    let Builder { metrics, benchmark, warnings, .. } = out;
    Ok(PointResult {
        key,
        metrics,
        curvature,
        stats,
        benchmark,
        warnings,
        spectra,
        sequential: None,
        curvature_batches: None,
    })
}

struct Builder<'a> {
    stats: &'a EnsembleStats,
    metrics: Vec<Metric>,
    benchmark: Vec<(&'static str, f64)>,
    warnings: Vec<String>,
    /// The benchmark system, for exact PSDs.
    system: Option<crate::linear::LinearSystem>,
}

impl Builder<'_> {
    /// A metric that is `scale` times a channel mean.
    fn scaled(&mut self, name: &'static str, unit: &'static str, channel: &str, scale: f64, bench: Option<f64>) {
        let scaled = |(m, s): (f64, f64)| (m * scale, s * scale.abs());
        let (controlled, plain) = (self.stats.channel_controlled(channel), self.stats.channel(channel));
        self.push_both(name, unit, scaled(controlled), scaled(plain), bench);
    }

    /// The RMS of a channel holding a square: sqrt(mean), SE by the delta method.
    fn rms(&mut self, name: &'static str, unit: &'static str, channel: &str, scale: f64, bench: Option<f64>) {
        let rms = |(m, s): (f64, f64)| (m.sqrt() * scale, s / (2.0 * m.sqrt()) * scale);
        let (controlled, plain) = (self.stats.channel_controlled(channel), self.stats.channel(channel));
        self.push_both(name, unit, rms(controlled), rms(plain), bench);
    }

    /// A metric known exactly (no ensemble estimate behind it).
    fn push(&mut self, name: &'static str, unit: &'static str, value: f64, se: f64, bench: Option<f64>) {
        self.push_both(name, unit, (value, se), (value, se), bench);
    }

    /// A metric from its controlled and its plain estimate, each (value, SE).
    fn push_both(
        &mut self,
        name: &'static str,
        unit: &'static str,
        (value, se): (f64, f64),
        plain: (f64, f64),
        bench: Option<f64>,
    ) {
        let normalized = bench.map(|b| (value / b, se / b));
        self.metrics.push(Metric { name, unit, value, se, plain, normalized });
    }
}

fn sdof_metrics(out: &mut Builder, params: &ParamSet) -> Result<(), EvaluateError> {
    // Fig. 2.5 compares with the structure without the IPVA at xi_hat = xi + xi_p (eq. C.4).
    let system = benchmark::sdof_without_ipva(params);
    let linear = system.mean_square("theta_dot").unwrap_or_else(|e| {
        out.warnings.push(format!("no linear benchmark ({e}): normalized values are NaN"));
        f64::NAN
    });
    out.system = Some(system);
    out.benchmark.push(("theta_dot_ms", linear));
    out.scaled("theta_dot_ms", "1", "theta_dot_sq", 1.0, Some(linear));
    out.scaled("psi_dot_ms", "1", "psi_dot_sq", 1.0, None);
    out.scaled("theta_ms", "1", "theta_sq", 1.0, None);
    Ok(())
}

/// The test model has no linear benchmark (nothing to lock) and no `_norm` columns. Its exact
/// stationary law stands in for one: `bench_omega_ms` = D, and `bench_cos_phi`,
/// `bench_cos_2phi` are its circular moments by quadrature (`linear::circle`).
fn circle_metrics(out: &mut Builder, params: &ParamSet) {
    let law = CircleLaw::new(params.get("kappa_1"), params.get("kappa_2"));
    out.benchmark.extend([
        ("omega_ms", params.get("D")),
        ("cos_phi", law.mean(f64::cos)),
        ("cos_2phi", law.mean(|phi| (2.0 * phi).cos())),
    ]);
    out.scaled("omega_ms", "1", "omega_sq", 1.0, None);
    out.scaled("cos_phi", "1", "cos_phi", 1.0, None);
    out.scaled("cos_2phi", "1", "cos_2phi", 1.0, None);
}

/// Metrics shared by the two models with a generator (ch. 3–5 and ch. 4).
fn harvester_metrics(out: &mut Builder, point: &PointConfig) -> Result<(), EvaluateError> {
    let params = &point.params;
    let quarter_car = point.kind() == ModelKind::QuarterCar;
    let xi_e = params.get("xi_e");
    let xi_m = params.get("xi") + params.get("xi_f");
    let xi_e_max = point.xi_e_max().unwrap_or(f64::INFINITY);
    // The optimal linear benchmark: pendulum locked, xi_e maximizing its harvested power.
    let xi_opt = benchmark::optimal_xi_e(xi_m, xi_e_max);
    let mut optimal = params.clone();
    // xi_opt is >= 0 and finite whenever xi_e_max is; otherwise keep the point's own xi_e.
    let _ = optimal.set("xi_e", xi_opt);
    let system =
        if quarter_car { benchmark::quarter_car_locked(&optimal) } else { benchmark::sdof_harvester_locked(&optimal) };
    // An undamped benchmark (xi = xi_f = 0) has no stationary law: normalize by NaN and say so,
    // rather than throw away the ensemble that has already run.
    let lin = match system.mean_squares() {
        Ok(lin) => lin,
        Err(e) => {
            out.warnings.push(format!("no optimal linear benchmark ({e}): normalized values are NaN"));
            Vec::new()
        }
    };
    out.system = Some(system.clone());
    let lin = |name: &str| lin.iter().find(|(n, _)| *n == name).map_or(f64::NAN, |(_, v)| *v);
    let lin_theta = lin("theta_dot");
    let lin_power = xi_opt * lin_theta;
    let lin_harvested = benchmark::efficiency(xi_opt, xi_e_max) * lin_power;
    out.benchmark.extend([
        ("xi_e_opt", xi_opt),
        ("xi_e_max", xi_e_max),
        ("theta_dot_ms", lin_theta),
        ("power_electrical", lin_power),
        ("power_harvested", lin_harvested),
    ]);

    out.scaled("theta_dot_ms", "1", "theta_dot_sq", 1.0, Some(lin_theta));
    let phi_channel = if quarter_car { "phi_dot_sq" } else { "psi_dot_sq" };
    out.scaled("phi_dot_ms", "1", phi_channel, 1.0, None);
    out.scaled("generator_velocity_ms", "1", "generator_velocity_sq", 1.0, Some(lin_theta));
    out.scaled("power_electrical", "2 M_s R^2 omega_0^3", "generator_velocity_sq", xi_e, Some(lin_power));
    let efficiency = benchmark::efficiency(xi_e, xi_e_max);
    if xi_e > xi_e_max {
        out.warnings.push(format!(
            "xi_e = {xi_e} exceeds xi_e,max = {xi_e_max:.4} of the generator: no load resistance reaches it, harvested power set to 0 (eq. 3.29)"
        ));
    }
    out.scaled(
        "power_harvested",
        "2 M_s R^2 omega_0^3",
        "generator_velocity_sq",
        xi_e * efficiency,
        Some(lin_harvested),
    );
    // In watts without a `_norm`: its ratio to the benchmark is `power_*_norm`'s.
    let watts = point.table.map_or(f64::NAN, |t| t.watts(1.0));
    out.scaled("power_electrical_watts", "W", "generator_velocity_sq", xi_e * watts, None);
    out.scaled("power_harvested_watts", "W", "generator_velocity_sq", xi_e * efficiency * watts, None);
    out.push("efficiency", "1", efficiency, 0.0, None);
    if !quarter_car {
        out.scaled("theta_ms", "1", "theta_sq", 1.0, None);
        return Ok(());
    }

    let (lin_acc, lin_tire, lin_us) = (lin("sprung_acceleration"), lin("tire_deflection"), lin("psi_us_dot"));
    // Each in its metric's own measure: the RMS metrics' benchmarks are RMS values.
    out.benchmark.extend([
        ("sprung_acceleration_rms", lin_acc.sqrt()),
        ("tire_deflection_rms", lin_tire.sqrt()),
        ("psi_us_dot_ms", lin_us),
    ]);
    out.scaled("psi_us_dot_ms", "1", "psi_us_dot_sq", 1.0, Some(lin_us));
    out.rms("sprung_acceleration_rms", "R omega_0^2", "sprung_acceleration_sq", 1.0, Some(lin_acc.sqrt()));
    let accel = point.table.map_or(f64::NAN, |t| t.acceleration(1.0));
    out.rms("sprung_acceleration_rms_si", "m/s^2", "sprung_acceleration_sq", accel, None);
    out.rms("tire_deflection_rms", "R", "tire_deflection_sq", 1.0, Some(lin_tire.sqrt()));
    let rhi = point.table.and_then(|t| t.road_handling_index(1.0)).unwrap_or(f64::NAN);
    out.rms("road_handling_index", "1", "tire_deflection_sq", rhi, Some(lin_tire.sqrt() * rhi));
    // Energy flows (eq. 3.36-3.40); the electrical one is power_electrical above.
    out.scaled("power_ipva", "2 M_s R^2 omega_0^3", "power_ipva", 1.0, None);
    out.scaled("power_pendulum", "2 M_s R^2 omega_0^3", "power_pendulum", 1.0, None);
    out.scaled("power_rotor", "2 M_s R^2 omega_0^3", "power_rotor", 1.0, None);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ensemble::point::metric_names;

    /// The names a spec's `adaptive.metric` is checked against are those the points carry.
    #[test]
    fn every_model_carries_the_metrics_its_names_list() {
        for kind in ModelKind::ALL {
            let point = PointConfig::resolve(kind, &[]).unwrap();
            let stats = EnsembleStats {
                channels: Vec::new(),
                mean: Vec::new(),
                se: Vec::new(),
                controlled: crate::ensemble::controls::Controlled { mean: Vec::new(), se: Vec::new(), used: 0 },
                realizations: 0,
                valid: 0,
                non_finite: 0,
                samples_per_realization: 0,
                histogram: Vec::new(),
                full_turn_fraction: f64::NAN,
                turn_rate: (f64::NAN, f64::NAN),
                spectra: Vec::new(),
            };
            let r = finish(&point, &EnsembleSettings::default(), stats, &ClassRule::default()).unwrap();
            let names: Vec<&str> = r.metrics.iter().map(|m| m.name).collect();
            assert_eq!(names, metric_names(kind), "{kind}");
        }
    }
}
