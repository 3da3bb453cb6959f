//! The IPVA on a single-degree-of-freedom structure: ch. 2 (`sdof`) and the ch. 4 prototype
//! with generator (`sdof-harvester`).
//!
//! Both are eq. 4.9–4.10,
//!
//! ```text
//! M(ψ) x'' + C x' + K x + g(x, x') = (W, 0)ᵀ,   x = (θ, ψ)ᵀ,
//! M11 = 1 + α + μ_p + μ_g + μ_r (1 + η² + 2η cos ψ),  M12 = μ_r η (η + cos ψ) − μ_g + μ_p,
//! M22 = μ_r η² + μ_g + μ_p,
//! C = [[2(ξ+ξ_e+ξ_f), −2(ξ_e+ξ_f)], [−2(ξ_e+ξ_f), 2(ξ_e+ξ_f+ξ_p)]],  K = diag(1, 0),
//! g = μ_r η (−(2ψ'θ' + ψ'²) sin ψ, θ'² sin ψ),
//! ```
//!
//! and ch. 2's eq. 2.6–2.7 is the special case α = μ_p = μ_g = ξ_e = ξ_f = 0. The two differ
//! in the noise convention: ch. 2 has E[W W] = 2D δ (eq. 2.8, σ² = 2D), ch. 4 has E[W W] = D δ
//! (eq. 4.15). The 2×2 mass matrix is inverted in closed form; its determinant is
//! μ_r η² (1 + μ_r sin² ψ) in ch. 2 (the denominator of eq. A.1, A.3), always positive.

use super::{Channels, Controls, Deriv, MAX_CONTROLS, ModelKind, ParamSet, Sde};

/// The SDOF IPVA system with all of eq. 4.10's terms; see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct Sdof {
    /// μ_r η, the coefficient of the inertial coupling and of g.
    pub(crate) coupling: f64,
    /// The ψ-independent parts of M11 and M12, and M22.
    pub(crate) m11_const: f64,
    pub(crate) m12_const: f64,
    pub(crate) m22: f64,
    pub(crate) c11: f64,
    pub(crate) c12: f64,
    pub(crate) c22: f64,
    /// ξ_e, for the electrical power ξ_e (θ' − ψ')² (eq. 3.27 applied to eq. 4.9).
    pub xi_e: f64,
    noise_intensity: f64,
}

impl Sdof {
    /// Build from a validated parameter set of `sdof` or `sdof-harvester`.
    pub fn new(params: &ParamSet) -> Sdof {
        let g = |k: &str| params.get(k);
        let (eta, mu_r) = (g("eta"), g("mu_r"));
        let harvester = params.kind() == ModelKind::SdofHarvester;
        let or_zero = |k: &str| if harvester { g(k) } else { 0.0 };
        let (alpha, mu_p, mu_g) = (or_zero("alpha"), or_zero("mu_p"), or_zero("mu_g"));
        let electrical = or_zero("xi_e") + or_zero("xi_f");
        Sdof {
            coupling: mu_r * eta,
            m11_const: 1.0 + alpha + mu_p + mu_g + mu_r * (1.0 + eta * eta),
            m12_const: mu_r * eta * eta - mu_g + mu_p,
            m22: mu_r * eta * eta + mu_g + mu_p,
            c11: 2.0 * (g("xi") + electrical),
            c12: -2.0 * electrical,
            c22: 2.0 * (electrical + g("xi_p")),
            xi_e: or_zero("xi_e"),
            // Ch. 2: sigma^2 = 2D (eq. 2.8); ch. 4: sigma^2 = D (eq. 4.15).
            noise_intensity: if harvester { g("D") } else { 2.0 * g("D") },
        }
    }

    /// M11 with the pendulum locked at ψ = 0: the linear benchmark's inertia.
    pub fn locked_inertia(&self) -> f64 {
        self.m11_const + 2.0 * self.coupling
    }

    /// The θ-row damping 2(ξ + ξ_e + ξ_f).
    pub fn theta_damping(&self) -> f64 {
        self.c11
    }
}

/// State indices.
pub const THETA: usize = 0;
pub const PSI: usize = 1;
pub const THETA_DOT: usize = 2;
pub const PSI_DOT: usize = 3;

impl Sde<4> for Sdof {
    fn noise_intensity(&self) -> f64 {
        self.noise_intensity
    }

    /// The base excitation enters the velocity rows only (eq. 2.9).
    const NOISE_ROWS: [bool; 4] = [false, false, true, true];

    #[inline(always)]
    fn deriv(&self, y: &[f64; 4]) -> Deriv<4> {
        let [theta, psi, theta_dot, psi_dot] = *y;
        let (sin, cos) = crate::model::trig::sin_cos(psi);
        let m11 = (2.0 * self.coupling).mul_add(cos, self.m11_const);
        let m12 = self.coupling.mul_add(cos, self.m12_const);
        let det = m11.mul_add(self.m22, -m12 * m12);
        let f1 = (self.coupling * sin).mul_add(
            (2.0 * theta_dot + psi_dot) * psi_dot,
            (-self.c11).mul_add(theta_dot, (-self.c12).mul_add(psi_dot, -theta)),
        );
        let f2 =
            (-self.coupling * theta_dot * sin).mul_add(theta_dot, (-self.c12).mul_add(theta_dot, -self.c22 * psi_dot));
        let inv = 1.0 / det;
        Deriv {
            drift: [theta_dot, psi_dot, self.m22.mul_add(f1, -m12 * f2) * inv, m11.mul_add(f2, -m12 * f1) * inv],
            // M^-1 (1, 0)^T: the force W acts on the theta row only (eq. 2.9, A.3).
            gain: [0.0, 0.0, self.m22 * inv, -m12 * inv],
            angle_sin: sin,
            angle_cos: cos,
        }
    }

    fn angle(&self) -> Option<usize> {
        Some(PSI)
    }

    fn channels(&self) -> Vec<&'static str> {
        vec!["theta_dot_sq", "psi_dot_sq", "generator_velocity_sq", "theta_sq"]
    }

    const OBSERVED: usize = 4;

    fn signals(&self) -> Vec<&'static str> {
        vec!["theta_dot", "generator_velocity"]
    }

    #[inline(always)]
    fn signal(&self, y: &[f64; 4], _d: &Deriv<4>, out: &mut [f64; crate::model::MAX_SIGNALS]) {
        out[0] = y[THETA_DOT];
        out[1] = y[THETA_DOT] - y[PSI_DOT];
    }

    /// The excitation enters both velocity rows with the angle-dependent gain b(ψ) = M(ψ)⁻¹ e₁,
    /// so a control is Σ (∂u/∂θ' b_θ' + ∂u/∂ψ' b_ψ') ΔW_k: the velocities times each row's
    /// gain, and θ' cos ψ times the ψ' row's. Of the states, the angle's sine and cosine and
    /// their products times either gain, these five took the most of the variance that all 16
    /// took on four points of the committed studies (a greedy selection; the others added at
    /// most 10 % together).
    const CONTROLS: usize = 5;
    const CONTROL_GAINS: [Option<usize>; MAX_CONTROLS] = {
        let mut rows = [None; MAX_CONTROLS];
        rows[0] = Some(THETA_DOT);
        rows[1] = Some(PSI_DOT);
        rows[2] = Some(THETA_DOT);
        rows[3] = Some(PSI_DOT);
        rows[4] = Some(PSI_DOT);
        rows
    };

    #[inline(always)]
    fn control(&self, y: &[f64; 4], d: &Deriv<4>, out: &mut Controls) {
        let (td, pd) = (y[THETA_DOT], y[PSI_DOT]);
        out[0] = td;
        out[1] = td;
        out[2] = pd;
        out[3] = pd;
        out[4] = td * d.angle_cos;
    }

    #[inline(always)]
    fn observe(&self, y: &[f64; 4], _d: &Deriv<4>, out: &mut Channels) {
        let generator_velocity = y[THETA_DOT] - y[PSI_DOT];
        out[0] = y[THETA_DOT] * y[THETA_DOT];
        out[1] = y[PSI_DOT] * y[PSI_DOT];
        out[2] = generator_velocity * generator_velocity;
        out[3] = y[THETA] * y[THETA];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_enters_the_marked_rows_only() {
        let states = [[0.3, 1.1, -0.4, 0.9], [-1.2, -2.5, 1.3, -0.2], [0.05, 3.0, 0.7, 2.1]];
        for kind in [ModelKind::Sdof, ModelKind::SdofHarvester] {
            crate::model::assert_noise_rows_hold(&Sdof::new(&ParamSet::defaults(kind)), &states);
        }
    }

    /// The ch. 2 drift and diffusion must equal the seed's explicit appendix A (eq. A.1, A.3),
    /// up to one term that A.1 drops.
    #[test]
    fn matches_appendix_a() {
        let mut params = ParamSet::defaults(ModelKind::Sdof);
        params.set("eta", 0.7).unwrap();
        let model = Sdof::new(&params);
        let (eta, mu_r, xi, xi_p, d) = (0.7, 0.3, 0.02, 0.07, 0.02);
        for &(theta, psi, td, pd) in &[(0.3, 1.1, -0.4, 0.9), (-1.2, -2.5, 1.3, -0.2), (0.05, 3.0, 0.7, 2.1)] {
            let der = model.deriv(&[theta, psi, td, pd]);
            let (s, c) = f64::sin_cos(psi);
            let a = -eta * (mu_r * c * c - mu_r - 1.0);
            let a3 = (eta + c) * (2.0 * pd * xi_p + eta * td * td * mu_r * s) / a
                - eta * (theta + 2.0 * td * (xi - eta * pd * mu_r * s) - eta * pd * pd * mu_r * s) / a;
            let a4 = (-mu_r * eta * a).recip()
                * (2.0 * pd * xi_p
                    + 2.0 * eta * eta * pd * xi_p * mu_r
                    + 4.0 * eta * pd * xi_p * mu_r * c
                    + 2.0 * pd * xi_p * mu_r
                    - 2.0 * eta * eta * td * xi * mu_r
                    + eta.powi(3) * td * td * mu_r * mu_r * s
                    + 2.0 * eta.powi(3) * td * pd * mu_r * mu_r * s
                    + eta * eta * td * td * mu_r * mu_r * (2.0 * psi).sin()
                    + eta * eta * td * pd * mu_r * mu_r * (2.0 * psi).sin()
                    + eta.powi(3) * pd * pd * mu_r * mu_r * s
                    - 2.0 * eta * td * xi * mu_r * c
                    + eta * eta * pd * pd * mu_r * mu_r * s * c
                    + eta * td * td * mu_r * mu_r * s
                    - eta * theta * mu_r * (eta + c));
            assert!((der.drift[2] - a3).abs() < 1e-12, "a3 {} vs {}", der.drift[2], a3);
            // A.1 as printed drops the term 1 * (-mu_r eta theta'^2 sin psi) of M11 f2 (the "1"
            // of M11 in eq. 2.7); eq. 2.6-2.7 are the definition, so we keep it.
            let missing = td * td * s / (eta * (1.0 + mu_r * s * s));
            assert!((der.drift[3] - (a4 - missing)).abs() < 1e-12, "a4 {} vs {}", der.drift[3], a4 - missing);
            // A.3 with sigma = sqrt(2D): our gain times sqrt(q) is Sigma.
            let sigma = (2.0f64 * d).sqrt();
            let q = model.noise_intensity().sqrt();
            assert!((der.gain[2] * q - sigma / (mu_r * s * s + 1.0)).abs() < 1e-12);
            assert!((der.gain[3] * q + sigma * (eta + c) / (eta + eta * mu_r * s * s)).abs() < 1e-12);
        }
    }
}
