//! Mean squares by fourth-order cumulant neglect (eq. 2.18, app. B.2, fig. 2.5–2.6).
//!
//! Gaussian closure fixes φ0 well but not the mean squares (ch. 2.2.3). The seed therefore
//! expands the drift and diffusion about the peak φ0 to order r = 7 (eq. 2.18) and closes the
//! moment equations of order ≤ 4 (69 of them) by setting every cumulant of order > 4 to zero.
//!
//! Here, as for the Gaussian closure, nothing is expanded by hand:
//! - the frozen-angle coefficients of the model's drift and gain (see [`super::equations`])
//!   are expanded in φ = ψ − φ0 by Chebyshev interpolation on |φ| ≤ 0.5 (exact to rounding for
//!   these analytic functions) and truncated so every term has total degree ≤ 7 in ŷ;
//! - the diffusion matrix q b̂ b̂ᵀ is truncated at the same degree 7 (eq. 2.18 states the order
//!   of Σ̂; taking its product to the same order keeps the expansion consistent);
//! - the generator is applied to the 69 monomials of order 1–4; their expectations need moments
//!   up to degree 10, computed exactly from the cumulants of order ≤ 4 by the recursion
//!   E[y_a yᵉ] = Σ_{f ≤ e, |f| ≤ 3} C(e, f) κ(a + f) E[y^{e−f}].
//!
//! The unknowns are the 69 cumulants of order 1–4 (the seed's 69 moments, equivalently); the
//! seed's scaling y = ε ȳ only orders the terms and drops out. φ0 comes from the
//! Gaussian-closure branch, as in the seed.

use std::collections::{BTreeMap, HashMap};
use std::sync::LazyLock;

use nalgebra::DVector;

use super::MomentError;
use super::equations::{frozen_drift, frozen_gain};
use super::poly::{self, VARS};
use crate::model::Sde;
use crate::model::sdof::PSI;

/// Total degree of the expansion (eq. 2.18: r = 7).
pub const ORDER: usize = 7;
/// Highest moment degree the closed equations need: 3 (from ∂g) + 7.
const TOP: usize = ORDER + 3;
/// Cumulants of order 1..=4: the unknowns.
pub const UNKNOWNS: usize = poly::TERMS - 1;

type Exp = [u8; VARS];
type Sparse = BTreeMap<Exp, f64>;

fn degree(e: &Exp) -> usize {
    e.iter().map(|&x| x as usize).sum()
}

/// Monomials of degree ≤ TOP ordered by degree, their index, and for each monomial of degree
/// ≥ 1 the recursion terms (coefficient, cumulant index, lower-moment index).
struct Tables {
    exps: Vec<Exp>,
    index: HashMap<Exp, usize>,
    terms: Vec<Vec<(f64, usize, usize)>>,
}

fn binom(n: u8, k: u8) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

static TABLES: LazyLock<Tables> = LazyLock::new(|| {
    let mut exps = Vec::new();
    for d in 0..=TOP as u8 {
        for p in (0..=d).rev() {
            for q in (0..=d - p).rev() {
                for r in (0..=d - p - q).rev() {
                    exps.push([p, q, r, d - p - q - r]);
                }
            }
        }
    }
    let index: HashMap<Exp, usize> = exps.iter().enumerate().map(|(i, e)| (*e, i)).collect();
    let terms = exps
        .iter()
        .map(|e| {
            let Some(a) = (0..VARS).find(|&v| e[v] > 0) else {
                return Vec::new();
            };
            let mut rest = *e;
            rest[a] -= 1;
            let mut out = Vec::new();
            for f0 in 0..=rest[0] {
                for f1 in 0..=rest[1] {
                    for f2 in 0..=rest[2] {
                        for f3 in 0..=rest[3] {
                            let f = [f0, f1, f2, f3];
                            if degree(&f) > 3 {
                                continue;
                            }
                            let mut cum = f;
                            cum[a] += 1;
                            let lower: Exp = std::array::from_fn(|v| rest[v] - f[v]);
                            let c = (0..VARS).map(|v| binom(rest[v], f[v])).product::<f64>();
                            // Cumulant index among the unknowns (poly::EXPONENTS minus the constant).
                            let ci = poly::index(cum).unwrap() - 1;
                            out.push((c, ci, index[&lower]));
                        }
                    }
                }
            }
            out
        })
        .collect();
    Tables { exps, index, terms }
});

/// All moments of degree ≤ 10 from the cumulants of order 1–4 (higher cumulants zero).
fn moments(kappa: &[f64]) -> Vec<f64> {
    let t = &*TABLES;
    let mut m = vec![0.0; t.exps.len()];
    m[0] = 1.0;
    for k in 1..t.exps.len() {
        m[k] = t.terms[k].iter().map(|&(c, ci, mi)| c * kappa[ci] * m[mi]).sum();
    }
    m
}

fn add(p: &mut Sparse, e: Exp, c: f64) {
    if c != 0.0 {
        *p.entry(e).or_insert(0.0) += c;
    }
}

fn mul(a: &Sparse, b: &Sparse, max: usize) -> Sparse {
    let mut out = Sparse::new();
    for (ea, ca) in a {
        for (eb, cb) in b {
            let e: Exp = std::array::from_fn(|v| ea[v] + eb[v]);
            if degree(&e) <= max {
                add(&mut out, e, ca * cb);
            }
        }
    }
    out
}

fn derivative(p: &Sparse, v: usize) -> Sparse {
    let mut out = Sparse::new();
    for (e, c) in p {
        if e[v] > 0 {
            let mut d = *e;
            d[v] -= 1;
            add(&mut out, d, c * e[v] as f64);
        }
    }
    out
}

/// Taylor coefficients f(φ0 + φ) = Σ_k c_k φ^k, k ≤ ORDER, of a vector of smooth functions,
/// by Chebyshev interpolation on |φ| ≤ H (N nodes) and conversion to monomials.
fn taylor<const N: usize>(f: impl Fn(f64) -> [f64; N], phi0: f64) -> [[f64; ORDER + 1]; N] {
    const H: f64 = 0.5;
    const NODES: usize = 16;
    let x: Vec<f64> = (0..NODES).map(|j| (std::f64::consts::PI * (j as f64 + 0.5) / NODES as f64).cos()).collect();
    let values: Vec<[f64; N]> = x.iter().map(|&t| f(phi0 + H * t)).collect();
    // Chebyshev polynomials as monomial coefficient vectors in t.
    let mut cheb = vec![vec![0.0; NODES]; NODES];
    cheb[0][0] = 1.0;
    cheb[1][1] = 1.0;
    for j in 2..NODES {
        for k in 0..NODES {
            let up = if k > 0 { 2.0 * cheb[j - 1][k - 1] } else { 0.0 };
            cheb[j][k] = up - cheb[j - 2][k];
        }
    }
    let mut out = [[0.0; ORDER + 1]; N];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, tj) in cheb.iter().enumerate() {
            let w = if j == 0 { 1.0 } else { 2.0 } / NODES as f64;
            let a: f64 = values
                .iter()
                .enumerate()
                .map(|(n, v)| v[i] * (j as f64 * (std::f64::consts::PI * (n as f64 + 0.5) / NODES as f64)).cos())
                .sum::<f64>()
                * w;
            for (r, c) in row.iter_mut().zip(tj) {
                *r += a * c;
            }
        }
        // Rounding in the samples (~1e-16 of the function's size, amplified up to ~1e4 by
        // the basis change) must not pose as a coefficient: it would multiply the large
        // moments of degree up to 10. The genuine ones of the SDOF drift are ≳ 1e-6 of the
        // size at k = 7 (nearest complex singularity ≳ 1.3i away, against H = 0.5).
        let size = values.iter().map(|v| v[i].abs()).fold(0.0, f64::max);
        for (k, r) in row.iter_mut().enumerate() {
            if r.abs() < 1e-10 * size {
                *r = 0.0;
            }
            *r /= H.powi(k as i32);
        }
    }
    out
}

/// The 69 closed moment equations of eq. 2.18 about φ0 for one model.
pub struct CumulantEquations {
    /// For each monomial g of order 1–4: L g as (moment index, coefficient).
    rows: Vec<Vec<(usize, f64)>>,
}

impl CumulantEquations {
    pub fn new<M: Sde<4>>(model: &M, phi0: f64) -> CumulantEquations {
        let tp = poly::TERMS;
        let drift_coeffs = taylor(
            |psi| -> [f64; 4 * poly::TERMS] {
                let d = frozen_drift(model, psi);
                std::array::from_fn(|k| d[k / tp].0[k % tp])
            },
            phi0,
        );
        let gain_coeffs = taylor(|psi| frozen_gain(model, psi), phi0);
        let phi_power = |k: usize| -> Exp {
            let mut e = [0; VARS];
            e[PSI] = k as u8;
            e
        };
        let drift: Vec<Sparse> = (0..VARS)
            .map(|row| {
                let mut p = Sparse::new();
                for (m, e) in poly::EXPONENTS.iter().enumerate() {
                    for (k, c) in drift_coeffs[row * tp + m].iter().enumerate() {
                        let f: Exp = std::array::from_fn(|v| e[v] + phi_power(k)[v]);
                        if degree(&f) <= ORDER {
                            add(&mut p, f, *c);
                        }
                    }
                }
                p
            })
            .collect();
        let gain: Vec<Sparse> = (0..VARS)
            .map(|i| {
                let mut p = Sparse::new();
                for (k, c) in gain_coeffs[i].iter().enumerate() {
                    add(&mut p, phi_power(k), *c);
                }
                p
            })
            .collect();
        let q = model.noise_intensity();
        let t = &*TABLES;
        let rows = poly::EXPONENTS[1..]
            .iter()
            .map(|e| {
                let mut g = Sparse::new();
                g.insert(*e, 1.0);
                let mut lg = Sparse::new();
                for i in 0..VARS {
                    let gi = derivative(&g, i);
                    for (e, c) in mul(&drift[i], &gi, TOP) {
                        add(&mut lg, e, c);
                    }
                    for (j, gain_j) in gain.iter().enumerate() {
                        let gij = derivative(&gi, j);
                        if gij.is_empty() {
                            continue;
                        }
                        let bb = mul(&gain[i], gain_j, ORDER);
                        for (e, c) in mul(&bb, &gij, TOP) {
                            add(&mut lg, e, 0.5 * q * c);
                        }
                    }
                }
                lg.into_iter().map(|(e, c)| (t.index[&e], c)).collect()
            })
            .collect();
        CumulantEquations { rows }
    }

    /// The residuals at the cumulants κ (order 1–4, in [`poly::EXPONENTS`] order from 1).
    pub fn residual(&self, kappa: &[f64]) -> DVector<f64> {
        let m = moments(kappa);
        DVector::from_iterator(self.rows.len(), self.rows.iter().map(|r| r.iter().map(|&(i, c)| c * m[i]).sum()))
    }

    /// Damped Newton from `start` (the Gaussian-closure cumulants, or a neighbour's solution):
    /// a step is halved until the residual's max-norm decreases.
    pub fn solve(&self, start: &[f64]) -> Result<Cumulants, MomentError> {
        let mut k = DVector::from_column_slice(start);
        let mut r = self.residual(k.as_slice());
        for _ in 0..30 {
            let j = super::continuation::central_jacobian(&k, UNKNOWNS, 1e-7, |k| {
                Ok::<_, std::convert::Infallible>(self.residual(k.as_slice()))
            })
            .unwrap_or_else(|never| match never {});
            let dk = j.lu().solve(&(-&r)).ok_or(MomentError::Singular { lambda: f64::NAN })?;
            let mut t = 1.0;
            let (next, rn) = loop {
                let next = &k + &dk * t;
                let rn = self.residual(next.as_slice());
                if rn.amax() < r.amax() || t < 1e-3 {
                    break (next, rn);
                }
                t *= 0.5;
            };
            let step = (&next - &k).amax();
            (k, r) = (next, rn);
            if !k.iter().all(|x| x.is_finite()) {
                break;
            }
            if step < 1e-12 * (1.0 + k.amax()) || r.amax() < 1e-15 {
                let sol = Cumulants(k.as_slice().to_vec());
                return if sol.is_physical() { Ok(sol) } else { Err(MomentError::Unphysical { lambda: f64::NAN }) };
            }
        }
        Err(MomentError::NoConvergence { lambda: f64::NAN })
    }
}

/// The cumulants of order 1–4 of a cumulant-neglect solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Cumulants(pub Vec<f64>);

impl Cumulants {
    /// From the Gaussian-closure moments: its means and covariance, higher cumulants zero.
    pub fn gaussian(m: &super::equations::RawMoments) -> Cumulants {
        let mut k = vec![0.0; UNKNOWNS];
        for (idx, e) in poly::EXPONENTS.iter().enumerate().skip(1) {
            let vars: Vec<usize> = (0..VARS).flat_map(|i| std::iter::repeat_n(i, e[i] as usize)).collect();
            k[idx - 1] = match vars.as_slice() {
                [a] => m.mean[*a],
                [a, b] => m.second[*a][*b] - m.mean[*a] * m.mean[*b],
                _ => 0.0,
            };
        }
        Cumulants(k)
    }

    /// The raw moment E[ŷ^e] (degree ≤ 10).
    pub fn moment(&self, e: Exp) -> f64 {
        moments(&self.0)[TABLES.index[&e]]
    }

    /// Whether the second-order cumulants form a positive-definite covariance.
    pub fn is_physical(&self) -> bool {
        let cov = nalgebra::Matrix4::from_fn(|i, j| {
            let mut e = [0u8; VARS];
            e[i] += 1;
            e[j] += 1;
            self.0[poly::index(e).unwrap() - 1]
        });
        self.0.iter().all(|x| x.is_finite()) && cov.cholesky().is_some()
    }

    /// <θ'²> and <φ'²> (fig. 2.5).
    pub fn velocity_mean_squares(&self) -> (f64, f64) {
        (self.moment([0, 0, 2, 0]), self.moment([0, 0, 0, 2]))
    }
}

/// Eq. 2.18 at a Gaussian-closure solution z = (φ0, moments) of `params`: the cumulant-neglect
/// solution about the same φ0, started from `warm` (a neighbouring solution) or from z's
/// Gaussian cumulants.
pub fn solve_at(
    params: &crate::model::ParamSet,
    z: &DVector<f64>,
    warm: Option<&Cumulants>,
) -> Result<Cumulants, MomentError> {
    super::check_model(params)?;
    let model = crate::model::sdof::Sdof::new(params);
    let eq = CumulantEquations::new(&model, z[0]);
    let gaussian = Cumulants::gaussian(&super::moments_of(z));
    match warm {
        Some(w) => eq.solve(&w.0).or_else(|_| eq.solve(&gaussian.0)),
        None => eq.solve(&gaussian.0),
    }
}

/// Eq. 2.18 along a branch of φ0(λ): each point warm-started from the previous solution (far
/// from φ0 = 0 the Gaussian start is outside Newton's basin). `None` where it failed.
pub fn along_branch(
    sys: &super::MomentSystem,
    points: &[super::continuation::BranchPoint],
    first: Option<Cumulants>,
) -> Vec<Option<Cumulants>> {
    let mut warm = first;
    points
        .iter()
        .map(|p| {
            let sol = sys.params_at(p.lambda).and_then(|params| solve_at(&params, &p.z, warm.as_ref())).ok();
            if sol.is_some() {
                warm = sol.clone();
            }
            sol
        })
        .collect()
}

/// Cumulant-neglect <θ'²>, <φ'²> at every point of both branches of a report (`None` where
/// Newton failed), for fig. 2.5–2.6.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchMeanSquares {
    pub trivial: Vec<Option<(f64, f64)>>,
    pub bifurcated: Vec<Option<(f64, f64)>>,
}

/// Eq. 2.18 along the branches of [`super::branch`]: the trivial branch from its first point,
/// the bifurcated one from the solution at the pitchfork.
pub fn branch_mean_squares(
    params: &crate::model::ParamSet,
    r: &super::BranchReport,
) -> Result<BranchMeanSquares, MomentError> {
    let sys = super::MomentSystem::new(params, r.param)?;
    let ms = |v: Vec<Option<Cumulants>>| -> Vec<Option<(f64, f64)>> {
        v.iter().map(|c| c.as_ref().map(|c| c.velocity_mean_squares())).collect()
    };
    let trivial = ms(along_branch(&sys, &r.trivial.points, None));
    let bifurcated = match (&r.bifurcated, r.critical.first()) {
        (Some(b), Some(c)) => {
            let first = solve_at(&sys.params_at(c.value)?, &c.z, None).ok();
            ms(along_branch(&sys, &b.points, first))
        }
        _ => Vec::new(),
    };
    Ok(BranchMeanSquares { trivial, bifurcated })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::moments::continuation::ContinuationSettings;
    use crate::detect::moments::{MomentSystem, branch, moments_of, trivial_solution};
    use crate::linear::benchmark;
    use crate::model::{ModelKind, ParamSet};

    #[test]
    fn taylor_coefficients_are_exact() {
        let c = taylor(|x| [x.sin(), (2.0 * x).cos()], 0.3);
        let mut fact = 1.0;
        for k in 0..=ORDER {
            if k > 0 {
                fact *= k as f64;
            }
            let d_sin = [0.3f64.sin(), 0.3f64.cos(), -0.3f64.sin(), -0.3f64.cos()][k % 4];
            let d_cos = 2f64.powi(k as i32) * [0.6f64.cos(), -0.6f64.sin(), -0.6f64.cos(), 0.6f64.sin()][k % 4];
            assert!((c[0][k] - d_sin / fact).abs() < 1e-9, "sin {k}: {}", c[0][k] - d_sin / fact);
            assert!((c[1][k] - d_cos / fact).abs() < 1e-8, "cos {k}: {}", c[1][k] - d_cos / fact);
        }
    }

    /// Moments from cumulants: Gaussian (κ3 = κ4 = 0) equals the Isserlis table, and a
    /// univariate fourth moment has its textbook form.
    #[test]
    fn moments_from_cumulants() {
        let mut k = vec![0.0; UNKNOWNS];
        let set = |k: &mut Vec<f64>, e: Exp, v: f64| k[poly::index(e).unwrap() - 1] = v;
        set(&mut k, [1, 0, 0, 0], 0.3);
        set(&mut k, [0, 0, 1, 0], -0.2);
        set(&mut k, [2, 0, 0, 0], 0.5);
        set(&mut k, [1, 0, 1, 0], 0.1);
        set(&mut k, [0, 0, 2, 0], 0.7);
        let c = Cumulants(k.clone());
        let mean = [0.3, 0.0, -0.2, 0.0];
        let cov = [[0.5, 0.0, 0.1, 0.0], [0.0; 4], [0.1, 0.0, 0.7, 0.0], [0.0; 4]];
        let second: [[f64; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| cov[i][j] + mean[i] * mean[j]));
        let g = poly::GaussMoments::new(&mean, &second);
        for (i, e) in poly::EXPONENTS.iter().enumerate() {
            assert!((c.moment(*e) - g.0[i]).abs() < 1e-14, "{e:?}");
        }
        let (k1, k2, k3, k4) = (0.3, 0.5, 0.07, -0.04);
        set(&mut k, [3, 0, 0, 0], k3);
        set(&mut k, [4, 0, 0, 0], k4);
        let m4 = k4 + 4.0 * k3 * k1 + 3.0 * k2 * k2 + 6.0 * k2 * k1 * k1 + k1.powi(4);
        assert!((Cumulants(k).moment([4, 0, 0, 0]) - m4).abs() < 1e-14);
    }

    /// On a linear system (the locked quarter car) the exact law is Gaussian: its Lyapunov
    /// covariance with κ3 = κ4 = 0 solves the 69 closed equations, and Newton finds it.
    #[test]
    fn linear_case_is_exact() {
        let sys = benchmark::quarter_car_locked(&ParamSet::defaults(ModelKind::QuarterCar));
        let p = sys.stationary_covariance().unwrap();
        let sde = sys.as_sde::<4>().unwrap();
        let eq = CumulantEquations::new(&sde, 0.0);
        let exact = super::super::equations::RawMoments {
            mean: [0.0; 4],
            second: std::array::from_fn(|i| std::array::from_fn(|j| p[(i, j)])),
        };
        let k = Cumulants::gaussian(&exact);
        let r0 = eq.residual(&k.0).amax();
        assert!(r0 < 1e-10, "{r0:e} {:e}", p.amax());
        let start: Vec<f64> = k.0.iter().enumerate().map(|(i, x)| x * 1.05 + 1e-3 * (i % 3) as f64).collect();
        let sol = eq.solve(&start).unwrap();
        assert!(sol.0.iter().zip(&k.0).all(|(a, b)| (a - b).abs() < 1e-9));
    }

    /// Fig. 2.5: below eta* the cumulant-neglect <θ'²> is within 4 % of a small Monte Carlo
    /// (crate::evaluate::monte_carlo), and closer to it than the Gaussian closure's.
    #[test]
    fn mean_squares_against_monte_carlo() {
        use crate::ensemble::{EnsembleSettings, Silent};
        let eta = 0.55;
        let mut params = ParamSet::defaults(ModelKind::Sdof);
        params.set("eta", eta).unwrap();
        let sys = MomentSystem::new(&params, "eta").unwrap();
        let z = trivial_solution(&sys, eta, None, &ContinuationSettings::default()).unwrap();
        let (cn, _) = solve_at(&params, &z, None).unwrap().velocity_mean_squares();
        let gc = moments_of(&z).second[2][2];
        let point = crate::model::PointConfig::resolve(
            ModelKind::Sdof,
            &[("eta".to_string(), crate::model::Value::Number(eta))],
        )
        .unwrap();
        let settings = EnsembleSettings { realizations: 400, t_end: 500.0, ..EnsembleSettings::default() };
        let r = crate::evaluate::monte_carlo::evaluate(&point, &settings, 1, &Silent).unwrap();
        let mc = r.metric("theta_dot_ms").unwrap().value;
        assert!((cn / mc - 1.0).abs() < 0.04, "CN {cn} MC {mc}");
        assert!((cn - mc).abs() < (gc - mc).abs(), "CN {cn} GC {gc} MC {mc}");
    }

    /// Above eta* the expansion is about the bifurcated φ0; continued along the branch from
    /// the pitchfork it converges at most points (the closed equations have several roots, some
    /// with no probability law, and Newton may miss or switch between them; the caller gets
    /// `None` there). This is the weak part of eq. 2.18: one Gaussian-like peak cannot carry
    /// a bimodal law's jumps between ±φ0.
    #[test]
    fn converges_along_the_bifurcated_branch() {
        let params = ParamSet::defaults(ModelKind::Sdof);
        let r = branch(&params, "eta", 0.6, 0.76, &ContinuationSettings::default()).unwrap();
        let sys = MomentSystem::new(&params, "eta").unwrap();
        let c = &r.critical[0];
        let at_c = sys.params_at(c.value).unwrap();
        let first = solve_at(&at_c, &c.z, None).unwrap();
        let b = r.bifurcated.unwrap();
        let sols = along_branch(&sys, &b.points, Some(first));
        let ok: Vec<_> = sols.iter().flatten().collect();
        assert!(ok.len() * 3 >= sols.len() * 2, "{} of {}", ok.len(), sols.len());
        for s in &ok {
            let (t, f) = s.velocity_mean_squares();
            assert!(t > 0.0 && f > 0.0 && t < 0.2 && f < 0.3, "{t} {f}");
        }
        // The physical bounds above say little; the values are pinned at the branch's first
        // and last points, as this test computes them (22 branch points, 15 converged; the
        // count depends on the drift's rounding, the first and last values only to 1e-8):
        // (<θ'²>, <φ'²>) at eta = 0.672135493221211 and 0.764177908714782. To 1e-8
        // relative: Newton stops at steps below 1e-12 of |κ|, and the residual's Taylor
        // samples carry rounding amplified to ~1e-12 of its size (`taylor`), far inside that.
        assert_eq!((sols.len(), ok.len()), (22, 15));
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-8 * b.abs();
        for (p, s, want) in [
            (
                b.points.first().unwrap(),
                sols.first().unwrap(),
                (0.672135493221211, 0.04392755270341015, 0.1246281943134389),
            ),
            (
                b.points.last().unwrap(),
                sols.last().unwrap(),
                (0.764177908714782, 0.053033462999229126, 0.11000816815117977),
            ),
        ] {
            let (t, f) = s.as_ref().unwrap().velocity_mean_squares();
            assert!(
                close(p.lambda, want.0) && close(t, want.1) && close(f, want.2),
                "eta {}: {t} {f}, pinned {want:?}",
                p.lambda
            );
        }
    }
}
