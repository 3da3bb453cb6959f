//! What one Monte Carlo point yields, and the checks that need nothing but its model: the
//! settings against the model (the step's stability included) and the names of the metrics a
//! model's points carry. The metrics themselves are computed by the Monte Carlo evaluator
//! (`crate::evaluate::monte_carlo`); the sweep specification checks a spec with these before
//! any work starts.

use super::pdf::Curvature;
use super::sequential::Outcome;
use super::spectrum::Spectrum;
use super::{EnsembleError, EnsembleSettings, EnsembleStats};
use crate::model::langevin::LangevinCircle;
use crate::model::quarter_car::QuarterCar;
use crate::model::sdof::Sdof;
use crate::model::{ModelKind, PointConfig};

/// One named statistic of a point.
#[derive(Debug, Clone, PartialEq)]
pub struct Metric {
    pub name: &'static str,
    pub unit: &'static str,
    /// The controlled estimate (martingale control variates, `ensemble::controls`) and its SE.
    pub value: f64,
    pub se: f64,
    /// The plain ensemble mean and its SE, beside it for comparison.
    pub plain: (f64, f64),
    /// Value and SE divided by the benchmark's exact value, where a benchmark exists.
    pub normalized: Option<(f64, f64)>,
}

/// One signal's Monte Carlo PSD beside the linear benchmark's exact one.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumResult {
    pub spectrum: Spectrum,
    /// The benchmark's exact one-sided PSD at the same ω/ω0 (NaN where it has no such output).
    pub linear: Vec<f64>,
}

/// Everything computed for one point.
#[derive(Debug, Clone, PartialEq)]
pub struct PointResult {
    pub key: u64,
    pub metrics: Vec<Metric>,
    pub curvature: Curvature,
    pub stats: EnsembleStats,
    /// Exact benchmark values used for normalization (name, value).
    pub benchmark: Vec<(&'static str, f64)>,
    pub warnings: Vec<String>,
    /// PSDs, where the settings ask for them.
    pub spectra: Vec<SpectrumResult>,
    /// How a sequential ensemble stopped (`None` for a fixed one).
    pub sequential: Option<Outcome>,
    /// The curvature's batch means, with common noise only (`None` otherwise).
    pub curvature_batches: Option<super::batches::CurvatureBatches>,
}

impl PointResult {
    pub fn metric(&self, name: &str) -> Option<&Metric> {
        self.metrics.iter().find(|m| m.name == name)
    }
}

/// The metrics of the structure without a generator (ch. 2), in the order of its rows.
const SDOF: &[&str] = &["theta_dot_ms", "psi_dot_ms", "theta_ms"];

/// The metrics both models with a generator carry (ch. 3–5), in the order of their rows.
const HARVESTER: &[&str] = &[
    "theta_dot_ms",
    "phi_dot_ms",
    "generator_velocity_ms",
    "power_electrical",
    "power_harvested",
    "power_electrical_watts",
    "power_harvested_watts",
    "efficiency",
];

/// The quarter car's own metrics after [`HARVESTER`]'s: ride, road holding and energy flows.
const QUARTER_CAR: &[&str] = &[
    "psi_us_dot_ms",
    "sprung_acceleration_rms",
    "sprung_acceleration_rms_si",
    "tire_deflection_rms",
    "road_handling_index",
    "power_ipva",
    "power_pendulum",
    "power_rotor",
];

/// The exact test model's metrics, each with its exact stationary value beside it.
const LANGEVIN_CIRCLE: &[&str] = &["omega_ms", "cos_phi", "cos_2phi"];

/// The names of the metrics a model's points carry, in the order of their rows (what
/// `adaptive.metric` may name).
pub fn metric_names(kind: ModelKind) -> Vec<&'static str> {
    match kind {
        ModelKind::Sdof => SDOF.to_vec(),
        ModelKind::SdofHarvester => [HARVESTER, &["theta_ms"]].concat(),
        ModelKind::QuarterCar => [HARVESTER, QUARTER_CAR].concat(),
        ModelKind::LangevinCircle => LANGEVIN_CIRCLE.to_vec(),
    }
}

/// Check the ensemble settings against a point's model (step stability included) without
/// running anything, so a sweep can refuse bad settings before any work starts.
pub fn validate(point: &PointConfig, settings: &EnsembleSettings) -> Result<(), EnsembleError> {
    match point.kind() {
        ModelKind::Sdof | ModelKind::SdofHarvester => settings.validate(&Sdof::new(&point.params)),
        ModelKind::QuarterCar => settings.validate(&QuarterCar::new(&point.params)),
        ModelKind::LangevinCircle => settings.validate(&LangevinCircle::new(&point.params)),
    }
}

/// Check `adaptive.metric` against the model's metrics.
pub fn validate_adaptive(kind: ModelKind, settings: &EnsembleSettings) -> Result<(), EnsembleError> {
    let Some(target) = settings.adaptive.as_ref().and_then(|a| a.metric.as_ref()) else {
        return Ok(());
    };
    let names = metric_names(kind);
    if names.contains(&target.name.as_str()) {
        return Ok(());
    }
    Err(EnsembleError::Setting {
        key: "adaptive.metric",
        value: format!("{:?}", target.name),
        allowed: format!("allowed: a metric of the {kind} model: {}", names.join(", ")),
    })
}
