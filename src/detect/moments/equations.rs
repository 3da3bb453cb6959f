//! The perturbed SDE of eq. 2.10–2.11 as polynomials, and its stationary moment equations of
//! order ≤ 2 under Gaussian closure (eq. 2.12–2.13, 4.13, app. B.1).
//!
//! Nothing here is expanded by hand. The drift and the noise gain come from the model's own
//! [`Sde::deriv`] (the single source of the physics):
//!
//! 1. At a frozen angle ψ the SDOF drift a(θ, ψ, θ', ψ') is a polynomial of degree 2 in
//!    (θ, θ', ψ') — M(ψ)⁻¹ times linear damping/stiffness terms and the quadratic
//!    Coriolis/centrifugal g (eq. 2.6–2.9) — so its ten coefficients are read off exactly from
//!    ten evaluations on a unit stencil ([`frozen_drift`]). The gain depends on ψ only.
//! 2. ∂a/∂ψ and ∂Σ/∂ψ of eq. 2.11 are sixth-order central differences of those coefficients
//!    in ψ (truncation ~1e-14, rounding ~1e-14 at h = 0.01).
//! 3. The generator of eq. 2.12 / 4.13 is applied to each monomial g of order 1 and 2, and its
//!    expectation taken exactly under Gaussian closure ([`super::poly::GaussMoments`]).
//!
//! The noise convention is the model's: dy = a dτ + b dW with E[dW²] = q dτ, q = 2D for
//! `sdof` (eq. 2.8) and q = D for `sdof-harvester` (eq. 4.15), so the diffusion matrix of
//! eq. 2.12 is Σ̂Σ̂ᵀ = q b̂ b̂ᵀ.

use super::poly::{GaussMoments, Poly, VARS};
use crate::linear::LinearSystem;
use crate::model::Sde;
use crate::model::sdof::{PSI, PSI_DOT, THETA, THETA_DOT};

/// Number of moments of order 1 and 2 (eq. 2.13): 4 means and 10 second moments.
pub const MOMENTS: usize = 14;

/// The variables the frozen-angle drift is a polynomial in: θ, θ', ψ'.
const FREE: [usize; 3] = [THETA, THETA_DOT, PSI_DOT];

/// An SDE dŷ = â(ŷ) dτ + b̂(ŷ) dW, E[dW²] = q dτ, with polynomial drift and gain.
#[derive(Debug, Clone, PartialEq)]
pub struct PolySde {
    pub drift: [Poly; VARS],
    pub gain: [Poly; VARS],
    pub q: f64,
}

/// The drift of `model` at the frozen angle ψ as polynomials in (θ, θ', ψ') (the ψ slot unused).
pub fn frozen_drift<M: Sde<4>>(model: &M, psi: f64) -> [Poly; VARS] {
    let at = |u: [f64; 3]| {
        let mut y = [0.0; 4];
        y[PSI] = psi;
        for (k, &v) in FREE.iter().enumerate() {
            y[v] = u[k];
        }
        model.deriv(&y).drift
    };
    let unit = |k: usize, s: f64| {
        let mut u = [0.0; 3];
        u[k] = s;
        u
    };
    let mut out = [Poly::default(); VARS];
    let c0 = at([0.0; 3]);
    let plus: [[f64; 4]; 3] = std::array::from_fn(|k| at(unit(k, 1.0)));
    let minus: [[f64; 4]; 3] = std::array::from_fn(|k| at(unit(k, -1.0)));
    for row in 0..VARS {
        let mut p = Poly::constant(c0[row]);
        let mut lin = [0.0; 3];
        let mut quad = [0.0; 3];
        for k in 0..3 {
            lin[k] = 0.5 * (plus[k][row] - minus[k][row]);
            quad[k] = 0.5 * (plus[k][row] + minus[k][row]) - c0[row];
            p = p.add(&Poly::var(FREE[k]).scale(lin[k]));
            p = p.add(&Poly::var(FREE[k]).mul(&Poly::var(FREE[k])).scale(quad[k]));
        }
        for j in 0..3 {
            for k in j + 1..3 {
                let mut u = unit(j, 1.0);
                u[k] = 1.0;
                let cross = at(u)[row] - c0[row] - lin[j] - lin[k] - quad[j] - quad[k];
                p = p.add(&Poly::var(FREE[j]).mul(&Poly::var(FREE[k])).scale(cross));
            }
        }
        out[row] = p;
    }
    out
}

/// The noise gain b(ψ) of `model` (it depends on the angle only).
pub fn frozen_gain<M: Sde<4>>(model: &M, psi: f64) -> [f64; VARS] {
    let mut y = [0.0; 4];
    y[PSI] = psi;
    model.deriv(&y).gain
}

/// d/dψ of a coefficient vector by the sixth-order central difference.
fn d_dpsi<const N: usize>(f: impl Fn(f64) -> [f64; N], psi: f64) -> [f64; N] {
    const H: f64 = 1e-2;
    const W: [(f64, f64); 3] = [(1.0, 45.0), (2.0, -9.0), (3.0, 1.0)];
    let mut out = [0.0; N];
    for (k, w) in W {
        let (p, m) = (f(psi + k * H), f(psi - k * H));
        for i in 0..N {
            out[i] += w * (p[i] - m[i]);
        }
    }
    out.map(|x| x / (60.0 * H))
}

impl PolySde {
    /// Eq. 2.10–2.11 (and 4.16): the drift and gain of `model` expanded to first order in
    /// φ = ψ − φ0, in the states ŷ = (θ, φ, θ', φ'). The angle row stays φ' (dφ = dψ).
    pub fn perturbed<M: Sde<4>>(model: &M, phi0: f64) -> PolySde {
        let coeffs = |psi: f64| -> [f64; 4 * super::poly::TERMS] {
            let d = frozen_drift(model, psi);
            std::array::from_fn(|k| d[k / super::poly::TERMS].0[k % super::poly::TERMS])
        };
        let base = frozen_drift(model, phi0);
        let slope = d_dpsi(coeffs, phi0);
        let phi = Poly::var(PSI);
        let drift = std::array::from_fn(|row| {
            let mut s = Poly::default();
            s.0.copy_from_slice(&slope[row * super::poly::TERMS..(row + 1) * super::poly::TERMS]);
            base[row].add(&phi.mul(&s))
        });
        let b = frozen_gain(model, phi0);
        let db = d_dpsi(|psi| frozen_gain(model, psi), phi0);
        let gain = std::array::from_fn(|i| Poly::constant(b[i]).add(&phi.scale(db[i])));
        PolySde { drift, gain, q: model.noise_intensity() }
    }

    /// A linear SDE dx = A x dτ + b dW of dimension 4 (e.g. a locked benchmark).
    pub fn from_linear(sys: &LinearSystem) -> Option<PolySde> {
        (sys.dim() == VARS).then(|| PolySde {
            drift: std::array::from_fn(|i| {
                (0..VARS).fold(Poly::default(), |p, j| p.add(&Poly::var(j).scale(sys.a[(i, j)])))
            }),
            gain: std::array::from_fn(|i| Poly::constant(sys.b[i])),
            q: sys.q,
        })
    }

    /// The Itô generator of eq. 2.12 / 4.13 applied to the polynomial g:
    /// L g = Σ_i â_i ∂_i g + ½ q Σ_ij b̂_i b̂_j ∂_i ∂_j g.
    pub fn generator(&self, g: &Poly) -> Poly {
        let mut out = Poly::default();
        for i in 0..VARS {
            let gi = g.derivative(i);
            out = out.add(&self.drift[i].mul(&gi));
            for j in 0..VARS {
                let gij = gi.derivative(j);
                if gij.0.iter().any(|&c| c != 0.0) {
                    let bb = self.gain[i].mul(&self.gain[j]);
                    out = out.add(&bb.mul(&gij).scale(0.5 * self.q));
                }
            }
        }
        out
    }

    /// The stationary moment equations of order ≤ 2 (eq. 2.13): L applied to every monomial
    /// of order 1 and 2, in the order of [`super::poly::EXPONENTS`] (indices 1..15).
    pub fn moment_equations(&self) -> MomentEquations {
        let exps = &super::poly::EXPONENTS;
        MomentEquations(std::array::from_fn(|k| self.generator(&Poly::monomial(exps[k + 1], 1.0))))
    }
}

/// The 14 polynomials whose Gaussian expectations are the left sides of eq. 2.13.
#[derive(Debug, Clone, PartialEq)]
pub struct MomentEquations(pub [Poly; MOMENTS]);

impl MomentEquations {
    /// ĥ of eq. 2.13 at the given moments (Gaussian closure, app. B.1).
    pub fn residual(&self, m: &RawMoments) -> [f64; MOMENTS] {
        let g = GaussMoments::new(&m.mean, &m.second);
        self.0.map(|p| p.expect(&g))
    }
}

/// First and raw second moments, m_pqrs of order 1 and 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawMoments {
    pub mean: [f64; VARS],
    pub second: [[f64; VARS]; VARS],
}

impl RawMoments {
    /// From the 14 moments in monomial order (4 means, then 2000, 1100, ..., 0002).
    pub fn from_vector(v: &[f64; MOMENTS]) -> RawMoments {
        let exps = &super::poly::EXPONENTS;
        let mut second = [[0.0; VARS]; VARS];
        for k in 4..MOMENTS {
            let e = exps[k + 1];
            let vars: Vec<usize> = (0..VARS).flat_map(|i| std::iter::repeat_n(i, e[i] as usize)).collect();
            second[vars[0]][vars[1]] = v[k];
            second[vars[1]][vars[0]] = v[k];
        }
        RawMoments { mean: [v[0], v[1], v[2], v[3]], second }
    }

    pub fn to_vector(&self) -> [f64; MOMENTS] {
        let g = GaussMoments::new(&self.mean, &self.second);
        std::array::from_fn(|k| g.0[k + 1])
    }
}

/// Names of the 14 moments, m_pqrs with (p, q, r, s) the powers of (θ, φ, θ', φ').
pub fn moment_names() -> [String; MOMENTS] {
    let exps = &super::poly::EXPONENTS;
    std::array::from_fn(|k| {
        let e = exps[k + 1];
        format!("m_{}{}{}{}", e[0], e[1], e[2], e[3])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::benchmark;
    use crate::model::sdof::Sdof;
    use crate::model::{ModelKind, ParamSet};

    fn sdof(kind: ModelKind, eta: f64) -> Sdof {
        let mut p = ParamSet::defaults(kind);
        p.set("eta", eta).unwrap();
        Sdof::new(&p)
    }

    /// The frozen-angle polynomial reproduces the model's drift exactly at arbitrary states,
    /// for both SDOF models: the degree-2 structure the extraction relies on holds.
    #[test]
    fn frozen_drift_is_exact() {
        for kind in [ModelKind::Sdof, ModelKind::SdofHarvester] {
            let m = sdof(kind, 0.7);
            for &(th, psi, td, pd) in &[(0.3, 1.1, -0.4, 0.9), (-1.2, -2.5, 1.3, -0.2)] {
                let d = m.deriv(&[th, psi, td, pd]);
                let poly = frozen_drift(&m, psi);
                let gain = frozen_gain(&m, psi);
                for i in 0..4 {
                    let v = poly[i].eval(&[th, 0.0, td, pd]);
                    assert!((v - d.drift[i]).abs() < 1e-12, "{kind:?} row {i}");
                    assert_eq!(gain[i], d.gain[i]);
                }
            }
        }
    }

    /// Eq. 2.11 against the model: â(ŷ) − a(θ, φ0 + φ, θ', φ') is O(φ²) (finite differences).
    #[test]
    fn perturbed_drift_is_the_first_order_expansion() {
        let m = sdof(ModelKind::Sdof, 0.75);
        let phi0 = 0.4;
        let sde = PolySde::perturbed(&m, phi0);
        let (th, td, pd) = (0.2, -0.3, 0.5);
        let err = |phi: f64| {
            let exact = m.deriv(&[th, phi0 + phi, td, pd]);
            let y = [th, phi, td, pd];
            (0..4)
                .map(|i| (sde.drift[i].eval(&y) - exact.drift[i]).abs())
                .chain((0..4).map(|i| (sde.gain[i].eval(&y) - exact.gain[i]).abs()))
                .fold(0.0, f64::max)
        };
        let (e1, e2) = (err(1e-2), err(5e-3));
        // Second order: halving φ quarters the error.
        assert!(e1 < 1e-3 && (e1 / e2 - 4.0).abs() < 0.1, "{e1} {e2}");
    }

    /// On a linear system the Gaussian-closed moment equations are exact: the Lyapunov
    /// covariance of the locked quarter car (crate::linear) with zero means solves them.
    #[test]
    fn linear_case_reproduces_lyapunov() {
        let params = ParamSet::defaults(ModelKind::QuarterCar);
        let sys = benchmark::quarter_car_locked(&params);
        let p = sys.stationary_covariance().unwrap();
        let sde = PolySde::from_linear(&sys).unwrap();
        let eqs = sde.moment_equations();
        let exact = RawMoments { mean: [0.0; 4], second: std::array::from_fn(|i| std::array::from_fn(|j| p[(i, j)])) };
        let r = eqs.residual(&exact);
        let scale = p.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        assert!(r.iter().all(|x| x.abs() < 1e-10 * scale.max(1.0)), "{r:?}");
        // And a perturbed covariance does not.
        let mut off = exact;
        off.second[2][2] *= 1.01;
        assert!(eqs.residual(&off).iter().any(|x| x.abs() > 1e-6 * scale));
    }

    #[test]
    fn moment_vector_round_trips() {
        let v: [f64; MOMENTS] = std::array::from_fn(|k| 0.1 * k as f64 + 0.05);
        let m = RawMoments::from_vector(&v);
        let back = m.to_vector();
        assert!(v.iter().zip(&back).all(|(a, b)| (a - b).abs() < 1e-15));
        assert_eq!(moment_names()[5], "m_1100");
    }
}
