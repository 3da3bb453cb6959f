//! Moment-equation P-bifurcation analysis of the SDOF models (ch. 2.2.1, 4.3.1).
//!
//! ## The method
//! 1. Perturb about an unknown pendulum angle: ψ = φ0 + φ with φ small, and keep the drift
//!    and diffusion to first order in φ (eq. 2.10–2.11, 4.16) — [`equations::PolySde`].
//! 2. Apply the Itô generator to every monomial of order ≤ 2 (eq. 2.12, 4.13) and close with
//!    Gaussian moments (app. B.1): 14 equations ĥ(m, φ0) = 0 in the 14 moments and φ0
//!    (eq. 2.13) — [`equations::MomentEquations`].
//! 3. A peak of the angle's PDF sits where the perturbation has zero mean: set m_0100 = 0 and
//!    solve for z = (φ0, the other 13 moments) — [`MomentSystem`]. The trivial branch φ0 = 0
//!    exists for every parameter by the model's symmetry (all states → −states); a pair ±φ0
//!    branches off it at a pitchfork, where det ∂h/∂z = 0 (eq. 2.15–2.16).
//! 4. Track φ0(λ) by pseudo-arc-length continuation in any model parameter λ (eq. 2.14) —
//!    [`continuation`], [`branch`]; locate the critical value ([`critical_values`]); and trace
//!    the limit-point curve in a two-parameter plane (eq. 2.17) — [`curve`].
//!
//! 5. Mean squares by fourth-order cumulant neglect about φ0 (eq. 2.18, app. B.2) —
//!    [`cumulant`].
//!
//! The seed's reading: a bimodal angle PDF where a nonzero branch ±φ0 exists.
//!
//! ## Entry points for the sweep pipeline
//! All take a resolved [`ParamSet`] (`PointConfig::resolve(..).params`) and return typed
//! errors: [`critical_values`] / [`critical_value`] (pitchforks of one parameter on a range),
//! [`predict`] (one point's verdict), [`branch`] (both branches of φ0(λ)), [`limit_curves`]
//! (eq. 2.17 in a plane) and [`cumulant::branch_mean_squares`]; [`output`] writes Parquet.
//!
//! ## Layout of z
//! `z[0]` = φ0, `z[1..4]` = (m_1000, m_0010, m_0001), `z[4..14]` = the ten second moments
//! m_2000, m_1100, m_1010, m_1001, m_0200, m_0110, m_0101, m_0020, m_0011, m_0002 of
//! ŷ = (θ, φ, θ', φ'). Equations are in the same monomial order (first order, then second).

pub mod continuation;
pub mod cumulant;
pub mod curve;
pub mod equations;
pub mod output;
pub mod poly;

pub use curve::{Curve, CurvePoint, CurveSettings, limit_curves};

use std::cell::RefCell;

use nalgebra::DVector;

use crate::model::sdof::Sdof;
use crate::model::{ModelKind, ParamError, ParamSet};
use continuation::{Branch, BranchPoint, ContinuationProblem, ContinuationSettings};
use equations::{MOMENTS, MomentEquations, PolySde, RawMoments};

/// Why a moment computation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MomentError {
    #[error(
        "the moment equations are built for the four-state SDOF models (sdof, sdof-harvester), \
         not `{0}`"
    )]
    UnsupportedModel(ModelKind),
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("Newton's method did not converge on the moment equations (at lambda = {lambda})")]
    NoConvergence { lambda: f64 },
    #[error(
        "the moment equations converged to moments with no probability law (a covariance \
         that is not positive definite) at lambda = {lambda}"
    )]
    Unphysical { lambda: f64 },
    #[error("singular Jacobian of the moment equations at lambda = {lambda}")]
    Singular { lambda: f64 },
    #[error(
        "`{param}`: det J_z keeps its sign on the trivial branch over [{from}, {to}], so there \
         is no limit point (pitchfork) there"
    )]
    NoLimitPoint { param: String, from: f64, to: f64 },
    #[error("`{param}`: {message}")]
    Range { param: String, message: String },
    #[error("writing {path}: {message}")]
    Output { path: String, message: String },
}

/// Check that a parameter set belongs to an SDOF model.
fn check_model(params: &ParamSet) -> Result<(), MomentError> {
    match params.kind() {
        ModelKind::Sdof | ModelKind::SdofHarvester => Ok(()),
        k => Err(MomentError::UnsupportedModel(k)),
    }
}

/// The 14 moments (m_0100 = 0) of a z vector.
pub fn moments_of(z: &DVector<f64>) -> RawMoments {
    let mut v = [0.0; MOMENTS];
    v[0] = z[1];
    v[2] = z[2];
    v[3] = z[3];
    v[4..].copy_from_slice(&z.as_slice()[4..MOMENTS]);
    RawMoments::from_vector(&v)
}

/// h(z) = ĥ(m_0100 = 0) of eq. 2.14 for one model, with one free parameter λ.
pub struct MomentSystem {
    base: ParamSet,
    lambda: &'static str,
    /// The equations of the last (λ, φ0): a Jacobian column in a moment reuses them.
    cache: RefCell<Option<(f64, f64, MomentEquations)>>,
}

impl MomentSystem {
    /// `lambda` must be a parameter of the model.
    pub fn new(base: &ParamSet, lambda: &str) -> Result<MomentSystem, MomentError> {
        check_model(base)?;
        let lambda = base.spec(lambda)?.name;
        Ok(MomentSystem { base: base.clone(), lambda, cache: RefCell::new(None) })
    }

    pub fn param(&self) -> &'static str {
        self.lambda
    }

    /// The parameter set at λ (validated: out-of-range values are errors).
    pub fn params_at(&self, lambda: f64) -> Result<ParamSet, MomentError> {
        let mut p = self.base.clone();
        p.set(self.lambda, lambda)?;
        Ok(p)
    }

    fn equations(&self, lambda: f64, phi0: f64) -> Result<MomentEquations, MomentError> {
        if let Some((l, f, eq)) = &*self.cache.borrow()
            && *l == lambda
            && *f == phi0
        {
            return Ok(eq.clone());
        }
        let model = Sdof::new(&self.params_at(lambda)?);
        let eq = PolySde::perturbed(&model, phi0).moment_equations();
        *self.cache.borrow_mut() = Some((lambda, phi0, eq.clone()));
        Ok(eq)
    }

    /// A starting guess for the trivial branch: zero means, the locked linear oscillator's
    /// variances for θ and θ' (and for φ'), and φ spread over about a radian.
    pub fn guess(&self, lambda: f64) -> Result<DVector<f64>, MomentError> {
        let model = Sdof::new(&self.params_at(lambda)?);
        let q = crate::model::Sde::noise_intensity(&model);
        let var = q / (2.0 * model.theta_damping());
        let mut z = DVector::zeros(MOMENTS);
        z[4] = var; // m_2000
        z[8] = 1.0; // m_0200
        z[11] = var / model.locked_inertia(); // m_0020
        z[13] = 2.0 * var / model.locked_inertia(); // m_0002
        Ok(z)
    }
}

impl ContinuationProblem for MomentSystem {
    fn dim(&self) -> usize {
        MOMENTS
    }

    fn residual(&self, z: &DVector<f64>, lambda: f64) -> Result<DVector<f64>, MomentError> {
        let eq = self.equations(lambda, z[0])?;
        Ok(DVector::from_row_slice(&eq.residual(&moments_of(z))))
    }
}

/// The trivial branch only (φ0 = 0 and zero means, by symmetry): the ten second-moment
/// equations in the ten second moments. Its Jacobian stays regular at the pitchfork, where
/// the full system's does not.
pub struct TrivialSystem<'a>(pub &'a MomentSystem);

impl TrivialSystem<'_> {
    pub fn full(z: &DVector<f64>) -> DVector<f64> {
        DVector::from_fn(MOMENTS, |i, _| if i < 4 { 0.0 } else { z[i - 4] })
    }
}

impl ContinuationProblem for TrivialSystem<'_> {
    fn dim(&self) -> usize {
        MOMENTS - 4
    }

    fn residual(&self, z: &DVector<f64>, lambda: f64) -> Result<DVector<f64>, MomentError> {
        let r = self.0.residual(&TrivialSystem::full(z), lambda)?;
        Ok(r.rows(4, MOMENTS - 4).into_owned())
    }
}

/// Whether the moments of z are those of a probability law: a positive-definite covariance.
/// The closed equations are polynomial and also have spurious roots (e.g. E[φ²] < 0).
pub fn is_physical(z: &DVector<f64>) -> bool {
    let m = moments_of(z);
    let cov = nalgebra::Matrix4::from_fn(|i, j| m.second[i][j] - m.mean[i] * m.mean[j]);
    z.iter().all(|x| x.is_finite()) && cov.cholesky().is_some()
}

/// The trivial-branch solution at λ, from `warm` (a previous solution) if given, else from
/// the guess with a few spreads of φ; spurious (non-physical) roots are refused.
pub fn trivial_solution(
    sys: &MomentSystem,
    lambda: f64,
    warm: Option<&DVector<f64>>,
    s: &ContinuationSettings,
) -> Result<DVector<f64>, MomentError> {
    let reduced = TrivialSystem(sys);
    let starts: Vec<DVector<f64>> = match warm {
        Some(z) => vec![z.clone()],
        None => {
            let g = sys.guess(lambda)?;
            [1.0, 3.0, 0.3, 10.0]
                .iter()
                .map(|&f| {
                    let mut z = g.clone();
                    z[8] *= f;
                    z
                })
                .collect()
        }
    };
    let mut last = MomentError::NoConvergence { lambda };
    for start in starts {
        match continuation::newton(&reduced, &start.rows(4, MOMENTS - 4).into_owned(), lambda, s) {
            Ok(z) => {
                let z = TrivialSystem::full(&z);
                if is_physical(&z) {
                    return Ok(z);
                }
                last = MomentError::Unphysical { lambda };
            }
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// A critical value of λ: a limit point (pitchfork) on the trivial branch.
#[derive(Debug, Clone, PartialEq)]
pub struct Critical {
    pub param: &'static str,
    pub value: f64,
    /// z at the limit point (φ0 = 0).
    pub z: DVector<f64>,
}

fn check_range(param: &str, from: f64, to: f64) -> Result<(), MomentError> {
    if !(from.is_finite() && to.is_finite() && from != to) {
        return Err(MomentError::Range {
            param: param.to_string(),
            message: format!("expected two different finite bounds, got {from} and {to}"),
        });
    }
    Ok(())
}

/// Every critical value of `param` in [from, to]: the zeros of det J_z (eq. 2.16) along the
/// trivial branch, found on `samples` steps and refined by bisection to ~1e-10.
/// This is the function the sweep pipeline calls for `[method] kind = "moments"`.
pub fn critical_values(
    params: &ParamSet,
    param: &str,
    from: f64,
    to: f64,
    samples: usize,
) -> Result<Vec<Critical>, MomentError> {
    check_range(param, from, to)?;
    let sys = MomentSystem::new(params, param)?;
    sys.params_at(from)?;
    sys.params_at(to)?;
    let s = ContinuationSettings::default();
    let det = |l: f64, warm: &DVector<f64>| -> Result<(f64, DVector<f64>), MomentError> {
        let z = trivial_solution(&sys, l, Some(warm), &s)?;
        Ok((continuation::det_jz(&sys, &z, l)?, z))
    };
    let mut z = trivial_solution(&sys, from, None, &s)?;
    let mut d = continuation::det_jz(&sys, &z, from)?;
    let mut l = from;
    let mut out = Vec::new();
    let n = samples.max(2);
    for k in 1..=n {
        let ln = from + (to - from) * k as f64 / n as f64;
        let (dn, zn) = det(ln, &z)?;
        if dn.signum() != d.signum() {
            let (mut a, mut b, mut za) = (l, ln, z.clone());
            while (b - a).abs() > 1e-10 * (1.0 + a.abs()) {
                let m = 0.5 * (a + b);
                let (dm, zm) = det(m, &za)?;
                if dm.signum() == d.signum() {
                    (a, za) = (m, zm);
                } else {
                    b = m;
                }
            }
            let value = 0.5 * (a + b);
            let zc = trivial_solution(&sys, value, Some(&za), &s)?;
            out.push(Critical { param: sys.param(), value, z: zc });
        }
        (l, d, z) = (ln, dn, zn);
    }
    Ok(out)
}

/// The first critical value in [from, to], or [`MomentError::NoLimitPoint`].
pub fn critical_value(params: &ParamSet, param: &str, from: f64, to: f64) -> Result<Critical, MomentError> {
    critical_values(params, param, from, to, 40)?.into_iter().next().ok_or_else(|| MomentError::NoLimitPoint {
        param: param.to_string(),
        from,
        to,
    })
}

/// The moment method's verdict on one parameter point (for a sweep's `[method] kind =
/// "moments"`).
#[derive(Debug, Clone, PartialEq)]
pub struct MomentPrediction {
    /// The limit points met on the trivial branch going from the reference to the point.
    pub crossings: Vec<f64>,
    /// Bimodal (a pair ±φ0 exists) when an odd number of pitchforks separate the point from a
    /// reference value of the same parameter where the PDF is monomodal.
    pub bimodal: bool,
    /// The trivial-branch moments at the point (z with φ0 = 0).
    pub trivial: DVector<f64>,
}

/// Classify the point `params` by continuing its trivial branch in `param` from `reference`
/// (a value known to be monomodal, e.g. a short pendulum eta = 0.3 or a weak coupling) to the
/// point's own value, counting pitchforks (eq. 2.16) on the way.
pub fn predict(params: &ParamSet, param: &str, reference: f64) -> Result<MomentPrediction, MomentError> {
    let sys = MomentSystem::new(params, param)?;
    let value = params.get(sys.param());
    // At the reference itself there is nothing to cross.
    let crossings: Vec<f64> = if value == reference {
        Vec::new()
    } else {
        critical_values(params, param, reference, value, 20)?.iter().map(|c| c.value).collect()
    };
    let trivial = trivial_solution(&sys, value, None, &ContinuationSettings::default())?;
    Ok(MomentPrediction { bimodal: crossings.len() % 2 == 1, crossings, trivial })
}

/// Both branches of φ0(λ) over [from, to].
#[derive(Debug, Clone, PartialEq)]
pub struct BranchReport {
    pub param: &'static str,
    /// The trivial branch φ0 = 0, traced by arc-length continuation of the full system.
    pub trivial: Branch,
    /// The limit points of the trivial branch in the order met, refined to ~1e-10 in λ.
    pub critical: Vec<Critical>,
    /// The branch φ0 > 0 leaving the first pitchfork (its mirror −φ0 is implied by symmetry).
    pub bifurcated: Option<Branch>,
}

/// Eq. 2.14: continue the trivial solution from `from` to `to`, locate its limit points, and
/// switch at the first one onto the bifurcated branch φ0 > 0, traced while λ stays in the
/// range and 0 < φ0 < π. Reaching φ0 = 0 again means the branch closed on another pitchfork
/// (the ch. 4 harvester's branch in ξ_e is such a loop between the two edges of fig. 4.6).
pub fn branch(
    params: &ParamSet,
    param: &str,
    from: f64,
    to: f64,
    s: &ContinuationSettings,
) -> Result<BranchReport, MomentError> {
    check_range(param, from, to)?;
    let sys = MomentSystem::new(params, param)?;
    sys.params_at(from)?;
    let (lo, hi) = (from.min(to), from.max(to));
    let inside = move |p: &BranchPoint| {
        is_physical(&p.z) && p.lambda >= lo && p.lambda <= hi && p.z[0].abs() < std::f64::consts::PI
    };
    let z0 = trivial_solution(&sys, from, None, s)?;
    let mut dir = DVector::zeros(MOMENTS + 1);
    dir[MOMENTS] = (to - from).signum();
    let trivial = continuation::trace(&sys, &z0, from, &dir, s, &inside)?;
    // Near the pitchfork the arc-length corrector is ill-conditioned (the bifurcating null
    // vector is orthogonal to the trivial tangent), so the located point is refined on the
    // symmetric trivial system, whose Jacobian stays regular there.
    let critical: Vec<Critical> = trivial
        .singular
        .iter()
        .map(|bp| {
            let w = 1e-3 * (1.0 + bp.lambda.abs());
            critical_values(params, param, bp.lambda - w, bp.lambda + w, 2)
                .ok()
                .and_then(|c| c.into_iter().next())
                .unwrap_or(Critical { param: sys.param(), value: bp.lambda, z: bp.z.clone() })
        })
        .collect();
    let bifurcated = match critical.first() {
        Some(c) => {
            let bp = BranchPoint { z: c.z.clone(), lambda: c.value, det: 0.0 };
            let (z, l, dir) = continuation::switch_branch(&sys, &bp, 0, s.step, s)?;
            let positive = |p: &BranchPoint| inside(p) && p.z[0] > 0.0;
            Some(continuation::trace(&sys, &z, l, &dir, s, &positive)?)
        }
        None => None,
    };
    Ok(BranchReport { param: sys.param(), trivial, critical, bifurcated })
}

#[cfg(test)]
mod tests;
