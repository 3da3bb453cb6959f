//! The controlled dynamics whose most probable path the WPI detector computes.
//!
//! **From eq. 3.9–3.12 to a first-order optimal-control problem.** The seed writes the most
//! probable path as the stationary point of ∫ L* dτ with L* = (Ψ_r' + v_c Ψ_r)²/(2d) + λᵀΦ and
//! Φ = M z'' + C z' + K z − F (eq. 3.10), which gives 7 second-order Euler–Lagrange equations
//! in x = (z, Ψ_r) and λ (eq. 3.12), i.e. 14 first-order states q = [y, Ψ_r', λ, λ'] (eq. 3.15).
//! The same stationary point is that of the first-order problem
//!
//! ```text
//! minimize ∫ n²/(2d) dτ   subject to   x' = f(x) + b n,
//! ```
//!
//! with x = (θ, φ, s, θ', φ', ψ_us') (s = ψ_us − Ψ_r, the tire deflection, as in the Monte Carlo
//! model; with v_c = 0, Ψ_r itself enters nothing), the control n = Ψ_r' (eq. 3.5) and
//! b = −e_s. Its Pontryagin (Euler–Lagrange) system is x' = f − d b bᵀ p, p' = −(∂f/∂x)ᵀ p:
//! 12 first-order states instead of 14 because the two pure gauge states (Ψ_r, ψ_us at fixed s)
//! drop out. The maps to the seed's pseudo-states are Ψ_r' = n = −d bᵀ p and
//! p_{z'} = M(φ) λ (the velocity costates are the seed's multipliers times the mass matrix);
//! the position costates are affine in λ' and λ.
//!
//! Exact derivatives: f is written once, generic over num-dual's dual numbers, so ∂f/∂x and
//! ∇²(μᵀ f) (needed by Newton on the KKT system) are exact; the tests check them against
//! finite differences and check f against the Monte Carlo model [`crate::model::quarter_car`].

use nalgebra::SVector;
use num_dual::{Dual2SVec64, DualNum, DualSVec64, hessian, jacobian};

use crate::model::ParamSet;

/// A system x' = f(x) + b n driven by white noise n with E[n n] = d δ.
pub trait ControlledSystem<const D: usize> {
    /// The noise intensity d.
    fn intensity(&self) -> f64;
    /// The noise gain b.
    fn gain(&self) -> [f64; D];
    /// f(x) and ∂f/∂x (row i = ∂f_i/∂x).
    fn drift_jacobian(&self, x: &[f64; D]) -> ([f64; D], [[f64; D]; D]);
    /// ∇²(μᵀ f)(x), symmetric.
    fn costate_hessian(&self, x: &[f64; D], mu: &[f64; D]) -> [[f64; D]; D];
    /// The costate μ at x of held pseudo-states in the system's own coordinates (the seed's
    /// (λ, λ') for the quarter car), with ∂μ/∂x; `None` where the system has no such map.
    fn costate_of_pseudo(&self, _x: &[f64; D], _pseudo: &[f64; D]) -> Option<([f64; D], [[f64; D]; D])> {
        None
    }
}

/// State indices of the path.
pub const THETA: usize = 0;
pub const PHI: usize = 1;
pub const TIRE: usize = 2;
pub const THETA_DOT: usize = 3;
pub const PHI_DOT: usize = 4;
pub const PSI_US_DOT: usize = 5;
pub const NAMES: [&str; 6] = ["theta", "phi", "s", "theta_dot", "phi_dot", "psi_us_dot"];

/// The quarter car of eq. 3.2–3.4 (with the ch. 5 inertia terms and ξ_f, ξ_p as in
/// [`crate::model::quarter_car`]) in the path variables; v_c must be 0 (the seed's choice for
/// WPI, ch. 3.2.3).
#[derive(Debug, Clone, PartialEq)]
pub struct QuarterCarPath {
    coef: crate::model::quarter_car::Coefficients,
}

impl QuarterCarPath {
    /// The coefficients of [`crate::model::quarter_car::Coefficients`], shared with the Monte
    /// Carlo model (a test also checks the two drifts agree).
    pub fn new(params: &ParamSet) -> QuarterCarPath {
        QuarterCarPath { coef: crate::model::quarter_car::Coefficients::new(params) }
    }

    /// f(x), generic so that num-dual can differentiate it exactly.
    pub fn drift<T: DualNum<Primitive = f64>>(&self, x: &[T; 6]) -> [T; 6] {
        let c = |i: usize| x[i].clone();
        let (theta, theta_dot, phi_dot) = (c(THETA), c(THETA_DOT), c(PHI_DOT));
        let sin = x[PHI].sin();
        let k = self.coef.coupling;
        let [[m11, m12, _], ..] = self.mass(&x[PHI]);
        let f1 = (theta_dot.clone() * phi_dot.clone() * 2.0 + phi_dot.clone() * phi_dot.clone()) * sin.clone() * k
            - theta_dot.clone() * self.coef.c11
            - phi_dot.clone() * self.coef.c12
            - theta;
        let f2 = -(theta_dot.clone() * theta_dot.clone() * sin * k)
            - theta_dot.clone() * self.coef.c12
            - phi_dot.clone() * self.coef.c22;
        let f3 = c(TIRE) * (-self.coef.tire);
        // Eliminate psi_us'' with the third row of M, then solve the 2x2 system (eq. 3.4).
        let a11 = m11 - self.coef.inv_1pu;
        let r1 = f1 - f3.clone() * self.coef.inv_1pu;
        let inv = (a11.clone() * self.coef.m22 - m12.clone() * m12.clone()).recip();
        let theta_acc = (r1.clone() * self.coef.m22 - m12.clone() * f2.clone()) * inv.clone();
        let phi_acc = (a11 * f2 - m12 * r1) * inv;
        [theta_dot, phi_dot, c(PSI_US_DOT), theta_acc.clone(), phi_acc, (f3 - theta_acc) * self.coef.inv_1pu]
    }
}

impl QuarterCarPath {
    /// M(φ) of eq. 3.2 in z = (θ, φ, ψ_us), the rows [`QuarterCarPath::drift`] solves: row 1
    /// has ψ_us'' with coefficient 1, row 3 is θ'' + (1 + u) ψ_us'' = f3 (symmetric).
    fn mass<T: DualNum<Primitive = f64>>(&self, phi: &T) -> [[T; 3]; 3] {
        let k = self.coef.coupling;
        let cos = phi.cos();
        let c = |v: f64| T::from(v);
        let m12 = cos.clone() * k + self.coef.m12_const;
        [
            [cos * (2.0 * k) + self.coef.m11_const, m12.clone(), c(1.0)],
            [m12, c(self.coef.m22), c(0.0)],
            [c(1.0), c(0.0), c(1.0 / self.coef.inv_1pu)],
        ]
    }

    /// The seed's pseudo-states → ipva's costate. With L* = n²/(2d) + λᵀ(M z'' − F(z, z'))
    /// (eq. 3.10–3.12), the momenta of the second-order Lagrangian are P₂ = ∂L*/∂z'' = Mλ and
    /// P₁ = ∂L*/∂z' − (∂L*/∂z'')' = −(∂F/∂z')ᵀλ − Mλ' − (∂M/∂φ) φ' λ; the Pontryagin costate is
    /// p = −P (conjugate to x = (z, z')), and the transcription's μ ≈ −p = P. The costate of
    /// s is that of ψ_us (s = ψ_us − Ψ_r). `pseudo` = (λ_θ, λ_φ, λ_ψus, λ'_θ, λ'_φ, λ'_ψus).
    pub fn costate_from_pseudo<T: DualNum<Primitive = f64>>(&self, x: &[T; 6], pseudo: &[f64; 6]) -> [T; 6] {
        let k = self.coef.coupling;
        let (theta_dot, phi_dot) = (x[THETA_DOT].clone(), x[PHI_DOT].clone());
        let sin = x[PHI].sin();
        let m = self.mass(&x[PHI]);
        // ∂M/∂φ (only the cos φ entries depend on φ).
        let dm = [[sin.clone() * (-2.0 * k), sin.clone() * (-k)], [sin.clone() * (-k), T::from(0.0)]];
        // ∂F/∂z' (rows f1, f2, f3; columns θ', φ', ψ_us'), from the drift's f1, f2, f3.
        let df = [
            [
                phi_dot.clone() * sin.clone() * (2.0 * k) - self.coef.c11,
                (theta_dot.clone() + phi_dot.clone()) * sin.clone() * (2.0 * k) - self.coef.c12,
            ],
            [theta_dot.clone() * sin * (-2.0 * k) - self.coef.c12, T::from(-self.coef.c22)],
        ];
        let (lambda, lambda_dot) = (&pseudo[..3], &pseudo[3..]);
        let mut mu: [T; 6] = std::array::from_fn(|_| T::from(0.0));
        for i in 0..3 {
            let mut momentum = T::from(0.0);
            let mut position = T::from(0.0);
            for j in 0..3 {
                momentum += m[i][j].clone() * lambda[j];
                position -= m[i][j].clone() * lambda_dot[j];
            }
            if i < 2 {
                for j in 0..2 {
                    // −(∂F/∂z')ᵀλ: column i of ∂F/∂z' (F has no ψ_us' dependence).
                    position -= df[j][i].clone() * lambda[j];
                    position -= dm[i][j].clone() * phi_dot.clone() * lambda[j];
                }
            }
            mu[3 + i] = momentum;
            mu[i] = position;
        }
        mu
    }

    /// The inverse of [`QuarterCarPath::costate_from_pseudo`] at x (the map is linear in the
    /// pseudo-states and invertible because M is).
    pub fn pseudo_from_costate(&self, x: &[f64; 6], mu: &[f64; 6]) -> Option<[f64; 6]> {
        let columns: Vec<[f64; 6]> = (0..6)
            .map(|j| {
                let mut e = [0.0; 6];
                e[j] = 1.0;
                self.costate_from_pseudo(x, &e)
            })
            .collect();
        let t = nalgebra::SMatrix::<f64, 6, 6>::from_fn(|r, c| columns[c][r]);
        let solved = t.lu().solve(&nalgebra::SVector::<f64, 6>::from(*mu))?;
        Some(std::array::from_fn(|i| solved[i]))
    }
}

impl ControlledSystem<6> for QuarterCarPath {
    fn costate_of_pseudo(&self, x: &[f64; 6], pseudo: &[f64; 6]) -> Option<([f64; 6], [[f64; 6]; 6])> {
        let (mu, j) = jacobian(
            |v: SVector<DualSVec64<6>, 6>| {
                let arr: [DualSVec64<6>; 6] = std::array::from_fn(|i| v[i]);
                SVector::from(self.costate_from_pseudo(&arr, pseudo))
            },
            &SVector::from(*x),
        );
        Some((std::array::from_fn(|i| mu[i]), std::array::from_fn(|i| std::array::from_fn(|k| j[(i, k)]))))
    }

    fn intensity(&self) -> f64 {
        self.coef.d
    }

    /// s' = ψ_us' − Ψ_r' = ψ_us' − n (v_c = 0).
    fn gain(&self) -> [f64; 6] {
        [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    }

    fn drift_jacobian(&self, x: &[f64; 6]) -> ([f64; 6], [[f64; 6]; 6]) {
        let (f, j) = jacobian(
            |v: SVector<DualSVec64<6>, 6>| {
                let arr: [DualSVec64<6>; 6] = std::array::from_fn(|i| v[i]);
                SVector::from(self.drift(&arr))
            },
            &SVector::from(*x),
        );
        (std::array::from_fn(|i| f[i]), std::array::from_fn(|i| std::array::from_fn(|k| j[(i, k)])))
    }

    fn costate_hessian(&self, x: &[f64; 6], mu: &[f64; 6]) -> [[f64; 6]; 6] {
        let (_, _, h) = hessian(
            |v: SVector<Dual2SVec64<6>, 6>| {
                let arr: [Dual2SVec64<6>; 6] = std::array::from_fn(|i| v[i]);
                let f = self.drift(&arr);
                (0..6).fold(Dual2SVec64::<6>::from(0.0), |acc, i| acc + f[i] * mu[i])
            },
            &SVector::from(*x),
        );
        std::array::from_fn(|i| std::array::from_fn(|k| h[(i, k)]))
    }
}

/// The Pontryagin system q = (x, p): x' = f − d b bᵀp, p' = −Jᵀp (n = −d bᵀp), the flow the
/// first backward solution and the terminal-value tests integrate.
pub(crate) fn pontryagin_rhs(system: &QuarterCarPath, q: &[f64; 12]) -> [f64; 12] {
    let (d, b) = (system.intensity(), system.gain());
    let x: [f64; 6] = std::array::from_fn(|i| q[i]);
    let (f, j) = system.drift_jacobian(&x);
    let bp: f64 = (0..6).map(|i| b[i] * q[6 + i]).sum();
    std::array::from_fn(
        |i| {
            if i < 6 { f[i] - d * b[i] * bp } else { -(0..6).map(|l| j[l][i - 6] * q[6 + l]).sum::<f64>() }
        },
    )
}

/// One classical RK4 step of size h (negative: backward) of q' = rhs(q).
pub(crate) fn rk4_step(q: &[f64; 12], h: f64, rhs: impl Fn(&[f64; 12]) -> [f64; 12]) -> [f64; 12] {
    let add = |a: &[f64; 12], s: f64, k: &[f64; 12]| -> [f64; 12] { std::array::from_fn(|i| a[i] + s * k[i]) };
    let k1 = rhs(q);
    let k2 = rhs(&add(q, 0.5 * h, &k1));
    let k3 = rhs(&add(q, 0.5 * h, &k2));
    let k4 = rhs(&add(q, h, &k3));
    std::array::from_fn(|i| q[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// The unit oscillator x'' + 2ζ x' + x = n, E[n n] = d δ: a linear system whose stationary
/// density (covariance d/(4ζ) I) and long-horizon optimal action ½ yᵀP⁻¹y are known exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oscillator {
    pub zeta: f64,
    pub d: f64,
}

impl ControlledSystem<2> for Oscillator {
    fn intensity(&self) -> f64 {
        self.d
    }
    fn gain(&self) -> [f64; 2] {
        [0.0, 1.0]
    }
    fn drift_jacobian(&self, x: &[f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let a = [[0.0, 1.0], [-1.0, -2.0 * self.zeta]];
        ([x[1], -x[0] - 2.0 * self.zeta * x[1]], a)
    }
    fn costate_hessian(&self, _x: &[f64; 2], _mu: &[f64; 2]) -> [[f64; 2]; 2] {
        [[0.0; 2]; 2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::quarter_car::QuarterCar;
    use crate::model::{ModelKind, Sde};

    fn params() -> ParamSet {
        let mut p = ParamSet::defaults(ModelKind::QuarterCar);
        p.set("eta", 0.9).unwrap();
        p.set("xi_p", 0.01).unwrap();
        p.set("mu_gear", 0.01).unwrap();
        p
    }

    const X: [f64; 6] = [0.3, 2.2, -0.05, 0.8, -1.7, 0.4];

    /// f must be the Monte Carlo model's drift (eq. 3.2–3.4) in the path variables.
    #[test]
    fn drift_matches_the_monte_carlo_model() {
        let p = params();
        let path = QuarterCarPath::new(&p);
        let mc = QuarterCar::new(&p);
        let y = [X[0], X[1], X[2], X[3], X[4], X[5], 0.7];
        let d = mc.deriv(&y);
        let f = path.drift(&X);
        for (i, j) in [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4), (5, 5)] {
            assert!((f[i] - d.drift[j]).abs() < 1e-13, "component {i}");
        }
        assert_eq!(path.gain()[TIRE], d.gain[2]);
    }

    /// The exact (dual-number) Jacobian and costate Hessian against central differences.
    #[test]
    fn exact_derivatives_match_finite_differences() {
        let path = QuarterCarPath::new(&params());
        let (_, j) = path.drift_jacobian(&X);
        let mu = [0.4, -1.1, 0.3, 0.9, -0.2, 0.6];
        let h = path.costate_hessian(&X, &mu);
        let eps = 1e-6;
        for k in 0..6 {
            let (mut xp, mut xm) = (X, X);
            xp[k] += eps;
            xm[k] -= eps;
            let (fp, jp) = path.drift_jacobian(&xp);
            let (fm, jm) = path.drift_jacobian(&xm);
            for i in 0..6 {
                let fd = (fp[i] - fm[i]) / (2.0 * eps);
                assert!((fd - j[i][k]).abs() < 1e-7, "J[{i}][{k}] {fd} vs {}", j[i][k]);
                // d/dx_k of (J^T mu)_i = H[i][k].
                let gp: f64 = (0..6).map(|r| jp[r][i] * mu[r]).sum();
                let gm: f64 = (0..6).map(|r| jm[r][i] * mu[r]).sum();
                let fd = (gp - gm) / (2.0 * eps);
                assert!((fd - h[i][k]).abs() < 1e-6, "H[{i}][{k}] {fd} vs {}", h[i][k]);
            }
        }
    }
}
