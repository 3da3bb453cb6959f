//! The averaged pendulum dynamics: a P-bifurcation detector from stochastic averaging of the
//! slow pendulum angle (derivation and limits in `docs/averaged.md`).
//!
//! ## The reduction
//! The pendulum has no restoring stiffness. Row 2 of eq. 3.2 (eq. 4.10 row 2, eq. 2.7 for the
//! SDOF models) is an exact identity for its momentum Q = M12(φ) θ' + M22 φ' + c12 θ + c22 φ:
//!
//! ```text
//! Q' = −μ_r η sin φ · θ'(θ' + φ').
//! ```
//!
//! 1. [`fast`]: with the angle frozen at Φ the other states are a linear system driven by the
//!    road (or the force W) with a stationary Gaussian law, covariance P(Φ) (Lyapunov,
//!    `crate::linear`). In it Q is conserved, so φ = Φ + ϕ with Φ = Q/c22 slow and ϕ a fast
//!    linear output.
//! 2. [`slow`]: averaging Φ' = −k sin(Φ + ϕ) θ'(θ' + φ') (k = μ_r η/c22) over that Gaussian
//!    process gives the drift and the diffusion of Φ in closed form per lag, the correlation
//!    integrals by quadrature.
//! 3. [`fokker_planck`]: the 1-D Fokker–Planck equation of Φ on the circle, with the
//!    Stratonovich drift ¼B'; its stationary density, and the density averaged over the Monte
//!    Carlo's own observation window [burn_in, t_end] starting from rest (where the slow
//!    relaxation takes longer than the run, Monte Carlo measures that, not the stationary law).
//! 4. [`density`]: p(φ) = slow density ⊛ fast Gaussian, and from it exactly the functionals
//!    Monte Carlo reports (`ensemble::pdf`): the curvature fit at 0, E[cos φ], E[cos 2φ].
//!
//! ## Its verdict and its confidence
//! The class is the sign of the predicted curvature, or rotation-flat where the predicted
//! density is flat by the Monte Carlo's own rule. [`Confidence`] states when the reduction
//! is trusted: the fast angle spread small (the frozen-angle linearization and the absence of
//! fast rotation), the slow drift slower than the fast correlation time (time-scale
//! separation), the leading-order drift away from its sign change, and the curvature away
//! from 0 relative to the density. The thresholds were set on the committed class-F map and
//! ch. 3 eta sweep and measured on a map not used for that (`docs/averaged.md`).

pub mod density;
pub mod fast;
pub mod fokker_planck;
pub mod slow;
#[cfg(test)]
mod tests;

/// The weight of node `k` of composite Simpson's rule on `n` intervals (n even) of width `h`:
/// h/3 at the ends, 4h/3 at odd nodes, 2h/3 at even ones.
pub(crate) fn simpson_weight(k: usize, n: usize, h: f64) -> f64 {
    let factor = if k == 0 || k == n {
        1.0
    } else if k % 2 == 1 {
        4.0
    } else {
        2.0
    };
    factor * h / 3.0
}

use crate::ensemble::EnsembleSettings;
use crate::ensemble::pdf::PdfClass;
use crate::model::{ModelKind, ParamSet};
use fast::Reduction;
use fokker_planck::{CircleFpe, SlowProfile};
use slow::{LagGrid, SlowCoefficients};

/// Why a point cannot be reduced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AveragedError {
    #[error(
        "the averaged reduction needs pendulum damping c22 = 2(xi_e + xi_f + xi_p) > 0 (the slow \
         angle is Q/c22); this {model} point has c22 = {c22}"
    )]
    NoPendulumDamping { model: ModelKind, c22: f64 },
    #[error("mu_r eta = 0 on this {model} point: the pendulum is not coupled, its angle has no dynamics to average")]
    NoCoupling { model: ModelKind },
    #[error(
        "the averaged reduction is built for the seed's IPVA models (sdof, sdof-harvester, quarter-car); {model} has no pendulum on a structure"
    )]
    NotIpva { model: ModelKind },
    #[error("the frozen-angle linear system has no stationary law: {0}")]
    Unstable(String),
    #[error("the averaged {what} is not finite at this point")]
    NonFinite { what: &'static str },
}

/// Numerical settings of the reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AveragedSettings {
    /// Frozen angles Φ_j = jπ/(nodes − 1) at which the fast process is averaged.
    pub nodes: usize,
    /// Cells of the Fokker–Planck grid on the circle.
    pub cells: usize,
    /// Implicit Euler step of the time-dependent equation.
    pub dt: f64,
    pub lags: LagGrid,
    pub confidence: Confidence,
}

impl Default for AveragedSettings {
    fn default() -> Self {
        AveragedSettings { nodes: 17, cells: 256, dt: 0.5, lags: LagGrid::default(), confidence: Confidence::default() }
    }
}

/// When the verdict is trusted (every condition must hold).
///
/// The reduction is leading order in the fast angle spread σ² and in the separation
/// ε = k E[θ'²] τ_c (slow drift scale times the fast correlation time). Measured on the
/// committed class-F maps, its boundary sits at a drift margin E[cos ϕ g]/E[θ'²] of about −0.1
/// where Monte Carlo's sits at about −0.25 (an O(ε) term it leaves out, `docs/averaged.md`), so
/// a bimodal verdict is trusted only well beyond that band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Confidence {
    /// Var ϕ at Φ = 0 at most this (rad²): the fast angle stays in the linear range.
    pub max_angle_variance: f64,
    /// ε = k E[θ'²](0) τ_c at most this.
    pub max_separation: f64,
    /// A bimodal verdict needs the drift margin at most this (Φ = 0 clearly unstable).
    pub bimodal_margin: f64,
    /// A monomodal verdict needs the drift margin at least this (Φ = 0 clearly stable).
    pub monomodal_margin: f64,
    /// |∂²p/∂φ²(0)| w² / p(0) at least this.
    pub min_relative_curvature: f64,
    /// A rotation-flat verdict needs |E[cos φ]| and |E[cos 2φ]| below this.
    pub max_flat_harmonic: f64,
}

impl Default for Confidence {
    fn default() -> Self {
        Confidence {
            max_angle_variance: 0.6,
            max_separation: f64::INFINITY,
            bimodal_margin: -0.45,
            monomodal_margin: 0.05,
            min_relative_curvature: 0.1,
            max_flat_harmonic: 0.05,
        }
    }
}

/// The Monte Carlo's observation: the time window of the means and the curvature window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Horizon {
    pub burn_in: f64,
    pub t_end: f64,
    pub window: f64,
}

impl Horizon {
    pub fn of(settings: &EnsembleSettings) -> Horizon {
        Horizon { burn_in: settings.burn_in, t_end: settings.t_end, window: settings.curvature_window }
    }
}

/// The quantities the confidence is decided on, written to every row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics {
    /// Var ϕ at Φ = 0 (rad²).
    pub angle_variance: f64,
    /// ε = k E[θ'²](0) τ_c.
    pub separation: f64,
    /// E[cos ϕ g](0) / E[θ'²](0): negative where Φ = 0 is unstable at leading order.
    pub drift_margin: f64,
    /// ∂²p/∂φ²(0) w² / p(0).
    pub relative_curvature: f64,
}

/// One point's verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct AveragedPrediction {
    pub class: PdfClass,
    /// ∂²p/∂φ² at 0 by the Monte Carlo's window fit, of the density Monte Carlo observes over
    /// [burn_in, t_end] from rest.
    pub curvature: f64,
    /// The same of the stationary density.
    pub curvature_stationary: f64,
    pub density_at_zero: f64,
    /// Angles of the maxima of the observed density (rad).
    pub peaks: Vec<f64>,
    pub cos_phi: f64,
    pub cos_2phi: f64,
    pub confident: bool,
    pub diagnostics: Diagnostics,
}

impl AveragedPrediction {
    /// No verdict: the point cannot be reduced (the screen stage of a pruned sweep sends it to
    /// Monte Carlo). Not confident, every number NaN.
    pub fn refused() -> AveragedPrediction {
        let nan = f64::NAN;
        AveragedPrediction {
            class: PdfClass::Undetermined,
            curvature: nan,
            curvature_stationary: nan,
            density_at_zero: nan,
            peaks: Vec::new(),
            cos_phi: nan,
            cos_2phi: nan,
            confident: false,
            diagnostics: Diagnostics {
                angle_variance: nan,
                separation: nan,
                drift_margin: nan,
                relative_curvature: nan,
            },
        }
    }

    /// For the sweep's log.
    pub fn label(&self) -> String {
        let sure = if self.confident { "confident" } else { "not confident" };
        format!("{} (averaged, {sure})", self.class.name())
    }
}

/// The slow coefficients at the nodes Φ_j = jπ/(m − 1).
pub fn node_coefficients(
    reduction: &Reduction,
    settings: &AveragedSettings,
) -> Result<Vec<SlowCoefficients>, AveragedError> {
    let m = settings.nodes;
    (0..m)
        .map(|j| {
            slow::slow_coefficients(&reduction.frozen(j as f64 * std::f64::consts::PI / (m - 1) as f64), &settings.lags)
        })
        .collect()
}

/// Whether the averaged reduction applies to models of `kind`: the IPVA models, not the exact
/// test model, which has no fast subsystem to average over ([`fast::Reduction::new`] refuses it).
pub fn reduces(kind: ModelKind) -> bool {
    !matches!(kind, ModelKind::LangevinCircle)
}

/// What a spec that asks for the averaged detector on another model is told it needs.
pub const NEEDS: &str = "needs an IPVA model (sdof, sdof-harvester, quarter-car)";

/// The averaged verdict at one point.
pub fn predict(
    params: &ParamSet,
    horizon: &Horizon,
    settings: &AveragedSettings,
) -> Result<AveragedPrediction, AveragedError> {
    let reduction = Reduction::new(params)?;
    let nodes = node_coefficients(&reduction, settings)?;
    let profile = SlowProfile::new(reduction.gain(), &nodes);
    let fpe = CircleFpe::new(&profile, settings.cells);
    let centres = fpe.centres();
    let variances: Vec<f64> = centres.iter().map(|&c| profile.angle_variance.value(c).max(1e-12)).collect();
    let observed = fpe.time_averaged(horizon.burn_in, horizon.t_end, settings.dt);
    let stationary = fpe.stationary();
    let w = horizon.window;
    let scale = 45.0 / (8.0 * w.powi(5));
    let fit = |p: &[f64]| {
        let d = density::AngleDensity::new(centres.clone(), p, fpe.width, variances.clone());
        let (k0, k2) = d.curvature_kernels(w);
        let c = k2 * scale;
        (d, 2.0 * c, k0 / (2.0 * w) - c * w * w / 3.0)
    };
    let (density, curvature, density_at_zero) = fit(&observed);
    let (_, curvature_stationary, _) = fit(&stationary);
    if !(curvature.is_finite() && curvature_stationary.is_finite() && density_at_zero.is_finite()) {
        return Err(AveragedError::NonFinite { what: "curvature" });
    }
    let (cos_phi, cos_2phi) = (density.harmonic(1.0), density.harmonic(2.0));
    let at_zero = &nodes[0];
    let diagnostics = Diagnostics {
        angle_variance: at_zero.angle_variance,
        separation: reduction.gain() * at_zero.theta_dot_ms * at_zero.correlation_time,
        drift_margin: at_zero.mean_g / at_zero.theta_dot_ms,
        relative_curvature: curvature * w * w / density_at_zero,
    };
    let rule = crate::ensemble::pdf::ClassRule::default();
    let flat = cos_phi.abs() < rule.flat_harmonic && cos_2phi.abs() < rule.flat_harmonic;
    let class = if flat {
        PdfClass::RotationFlat
    } else if curvature > 0.0 {
        PdfClass::Bimodal
    } else {
        PdfClass::Monomodal
    };
    let c = &settings.confidence;
    let confident = diagnostics.angle_variance <= c.max_angle_variance
        && diagnostics.separation <= c.max_separation
        && match class {
            PdfClass::RotationFlat => cos_phi.abs().max(cos_2phi.abs()) < c.max_flat_harmonic,
            PdfClass::Bimodal => diagnostics.drift_margin <= c.bimodal_margin,
            _ => diagnostics.drift_margin >= c.monomodal_margin,
        }
        && (flat || diagnostics.relative_curvature.abs() >= c.min_relative_curvature);
    Ok(AveragedPrediction {
        class,
        curvature,
        curvature_stationary,
        density_at_zero,
        peaks: density.peaks(180),
        cos_phi,
        cos_2phi,
        confident,
        diagnostics,
    })
}
