//! The IPVA energy-harvesting shock absorber in a quarter car: ch. 3, eq. 3.2–3.6, with the
//! ch. 5 inertia terms α, μ_gear, μ_p (eq. 5.16–5.17) and, as in ch. 4's damping matrix
//! (eq. 4.10), optional generator friction ξ_f and pendulum pivot damping ξ_p:
//!
//! ```text
//! M z'' + C z' + K z = F(z, z', Ψ_r),   z = (θ, φ, ψ_us)ᵀ,
//! M = [[M11, M12, 1], [M12, M22, 0], [1, 0, u+1]],   K = diag(1, 0, u v²),
//! M11 = 1 + α + μ_gear + μ_p + μ_g + μ_r (η² + 2η cos φ + 1),
//! M12 = μ_gear + μ_p + η μ_r (η + cos φ) − μ_g,   M22 = μ_gear + μ_p + η² μ_r + μ_g,
//! C = [[2(ξ+ξ_e+ξ_f), −2(ξ_e+ξ_f), 0], [−2(ξ_e+ξ_f), 2(ξ_e+ξ_f+ξ_p), 0], [0, 0, 0]],
//! F = (μ_r η (2φ'θ' + φ'²) sin φ, −μ_r η θ'² sin φ, u v² Ψ_r)ᵀ,
//! Ψ_r' + v_c Ψ_r = n(τ),   E[n n] = d δ.
//! ```
//!
//! **Where the road noise enters.** With the seed's v_c = 0 the road displacement Ψ_r is a
//! random walk, so Ψ_r and ψ_us drift without bound and a long run loses precision. Only the
//! tire deflection s = ψ_us − Ψ_r enters the forces, so s is the state:
//! s' = ψ_us' + v_c Ψ_r − n. The noise is additive, gain −1 on s (and +1 on Ψ_r, which is kept
//! as a state so that v_c > 0 works too; with v_c = 0 nothing depends on it).
//!
//! The 3×3 mass matrix is solved in closed form: the third row gives
//! ψ_us'' = (f₃ − θ'')/(1 + u), which leaves a 2×2 system in (θ'', φ'').

use super::{Channels, Controls, Deriv, ParamSet, Sde};

/// State indices.
pub const THETA: usize = 0;
pub const PHI: usize = 1;
pub const TIRE_DEFLECTION: usize = 2;
pub const THETA_DOT: usize = 3;
pub const PHI_DOT: usize = 4;
pub const PSI_US_DOT: usize = 5;
pub const ROAD: usize = 6;

/// The quarter-car IPVA system; see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct QuarterCar {
    coef: Coefficients,
    pub xi: f64,
    pub xi_e: f64,
    pub xi_f: f64,
    pub xi_p: f64,
    pub mu_r: f64,
    pub mu_g: f64,
    pub eta: f64,
}

/// The constant coefficients of eq. 3.2–3.4 (and 5.17, 4.10's ξ_f, ξ_p) for one parameter
/// set, computed in one place for every formulation of the quarter car (the Monte Carlo model
/// here, the WPI path model in `detect::wpi`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// μ_r η.
    pub coupling: f64,
    /// The φ-independent parts of M11 and M12, and M22.
    pub m11_const: f64,
    pub m12_const: f64,
    pub m22: f64,
    /// 1/(1 + u).
    pub inv_1pu: f64,
    /// The damping matrix C of the (θ, φ) rows.
    pub c11: f64,
    pub c12: f64,
    pub c22: f64,
    /// u v².
    pub tire: f64,
    pub v_c: f64,
    pub d: f64,
}

impl Coefficients {
    pub fn new(params: &ParamSet) -> Coefficients {
        let g = |k: &str| params.get(k);
        let (eta, mu_r, mu_g) = (g("eta"), g("mu_r"), g("mu_g"));
        let extra = g("alpha") + g("mu_gear") + g("mu_p");
        let electrical = g("xi_e") + g("xi_f");
        let u = g("u");
        Coefficients {
            coupling: mu_r * eta,
            m11_const: 1.0 + extra + mu_g + mu_r * (eta * eta + 1.0),
            m12_const: g("mu_gear") + g("mu_p") + eta * eta * mu_r - mu_g,
            m22: g("mu_gear") + g("mu_p") + eta * eta * mu_r + mu_g,
            inv_1pu: 1.0 / (1.0 + u),
            c11: 2.0 * (g("xi") + electrical),
            c12: -2.0 * electrical,
            c22: 2.0 * (electrical + g("xi_p")),
            tire: u * g("v").powi(2),
            v_c: g("v_c"),
            d: g("d"),
        }
    }
}

impl QuarterCar {
    pub fn new(params: &ParamSet) -> QuarterCar {
        let g = |k: &str| params.get(k);
        QuarterCar {
            coef: Coefficients::new(params),
            xi: g("xi"),
            xi_e: g("xi_e"),
            xi_f: g("xi_f"),
            xi_p: g("xi_p"),
            mu_r: g("mu_r"),
            mu_g: g("mu_g"),
            eta: g("eta"),
        }
    }

    /// M11 with the pendulum locked at φ = 0 (the linear benchmark, ch. 3.3.2).
    pub fn locked_inertia(&self) -> f64 {
        self.coef.m11_const + 2.0 * self.coef.coupling
    }

    /// u v², the tire stiffness in units of k_s.
    pub fn tire_stiffness(&self) -> f64 {
        self.coef.tire
    }

    /// 1 + u.
    pub fn total_mass(&self) -> f64 {
        1.0 / self.coef.inv_1pu
    }

    pub fn cutoff(&self) -> f64 {
        self.coef.v_c
    }

    /// (θ'', φ'', ψ_us'') at a state whose angle has sine `sin` and cosine `cos`.
    #[inline(always)]
    fn accelerations(&self, y: &[f64; 7], sin: f64, cos: f64) -> [f64; 3] {
        let (theta, theta_dot, phi_dot) = (y[THETA], y[THETA_DOT], y[PHI_DOT]);
        let c = &self.coef;
        let m11 = (2.0 * c.coupling).mul_add(cos, c.m11_const);
        let m12 = c.coupling.mul_add(cos, c.m12_const);
        let f1 = (c.coupling * sin).mul_add(
            (2.0 * theta_dot + phi_dot) * phi_dot,
            (-c.c11).mul_add(theta_dot, (-c.c12).mul_add(phi_dot, -theta)),
        );
        let f2 = (-c.coupling * theta_dot * sin).mul_add(theta_dot, (-c.c12).mul_add(theta_dot, -c.c22 * phi_dot));
        let f3 = -c.tire * y[TIRE_DEFLECTION];
        let a11 = m11 - c.inv_1pu;
        let r1 = (-f3).mul_add(c.inv_1pu, f1);
        let inv = 1.0 / a11.mul_add(c.m22, -m12 * m12);
        let theta_acc = c.m22.mul_add(r1, -m12 * f2) * inv;
        let phi_acc = a11.mul_add(f2, -m12 * r1) * inv;
        [theta_acc, phi_acc, (f3 - theta_acc) * self.coef.inv_1pu]
    }
}

/// The channels the quarter car records at every observation; see `observe`.
pub const CHANNELS: [&str; 9] = [
    "theta_dot_sq",
    "phi_dot_sq",
    "psi_us_dot_sq",
    "generator_velocity_sq",
    "sprung_acceleration_sq",
    "tire_deflection_sq",
    "power_ipva",
    "power_pendulum",
    "power_rotor",
];

impl Sde<7> for QuarterCar {
    fn noise_intensity(&self) -> f64 {
        self.coef.d
    }

    /// The road noise enters the tire deflection and the road state only.
    const NOISE_ROWS: [bool; 7] = [false, false, true, false, false, false, true];

    #[inline(always)]
    fn deriv(&self, y: &[f64; 7]) -> Deriv<7> {
        let (sin, cos) = crate::model::trig::sin_cos(y[PHI]);
        let [theta_acc, phi_acc, psi_us_acc] = self.accelerations(y, sin, cos);
        let road_drift = -self.coef.v_c * y[ROAD];
        Deriv {
            drift: [y[THETA_DOT], y[PHI_DOT], y[PSI_US_DOT] - road_drift, theta_acc, phi_acc, psi_us_acc, road_drift],
            gain: [0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0],
            angle_sin: sin,
            angle_cos: cos,
        }
    }

    fn angle(&self) -> Option<usize> {
        Some(PHI)
    }

    fn channels(&self) -> Vec<&'static str> {
        CHANNELS.to_vec()
    }

    const OBSERVED: usize = CHANNELS.len();

    fn signals(&self) -> Vec<&'static str> {
        vec!["generator_velocity", "sprung_acceleration"]
    }

    #[inline(always)]
    fn signal(&self, y: &[f64; 7], d: &Deriv<7>, out: &mut [f64; crate::model::MAX_SIGNALS]) {
        out[0] = y[THETA_DOT] - y[PHI_DOT];
        out[1] = d.drift[THETA_DOT] + d.drift[PSI_US_DOT];
    }

    /// The road noise enters the tire deflection s alone, so a control is Σ g(y_k) ΔW_k with
    /// g = ∂u/∂s. For the linearized system g is a combination of the states; of the states,
    /// the angle's sine and cosine and their products with the states, these five (θ, s, θ',
    /// φ', s cos φ) took the most of the variance that all 16 took on eight points of the
    /// committed studies (a greedy selection; the others added at most 5 %).
    const CONTROLS: usize = 5;

    #[inline(always)]
    fn control(&self, y: &[f64; 7], d: &Deriv<7>, out: &mut Controls) {
        out[0] = y[THETA];
        out[1] = y[TIRE_DEFLECTION];
        out[2] = y[THETA_DOT];
        out[3] = y[PHI_DOT];
        out[4] = y[TIRE_DEFLECTION] * d.angle_cos;
    }

    /// Squared velocities, generator velocity θ' − φ' (eq. 3.27), sprung-mass acceleration
    /// x_s'' / (R ω0²) = θ'' + ψ_us'', tire deflection, and the energy flows of eq. 3.36–3.40 in
    /// the seed's power unit 2 M_s R² ω0³ (eq. 3.41), so that P_e = ξ_e (θ' − φ')².
    #[inline(always)]
    fn observe(&self, y: &[f64; 7], d: &Deriv<7>, out: &mut Channels) {
        let theta = y[THETA];
        let (td, pd, ud) = (y[THETA_DOT], y[PHI_DOT], y[PSI_US_DOT]);
        let (ta, pa, ua) = (d.drift[THETA_DOT], d.drift[PHI_DOT], d.drift[PSI_US_DOT]);
        let generator_velocity = td - pd;
        let sprung_acceleration = ta + ua;
        let (sin, cos) = (d.angle_sin, d.angle_cos);
        let (abs_vel, abs_acc) = (td + pd, ta + pa);
        let eta = self.eta;
        out[0] = td * td;
        out[1] = pd * pd;
        out[2] = ud * ud;
        out[3] = generator_velocity * generator_velocity;
        out[4] = sprung_acceleration * sprung_acceleration;
        out[5] = y[TIRE_DEFLECTION] * y[TIRE_DEFLECTION];
        // Eq. 3.36: power into the IPVA, -(M_s x_s'' + c_m R theta' + k_s R theta) R theta'.
        out[6] = -0.5 * (sprung_acceleration + 2.0 * self.xi * td + theta) * td;
        // Eq. 3.38: power into the pendulum, dT_c/dt.
        out[7] = 0.5
            * self.mu_r
            * (eta * eta * abs_vel * abs_acc - eta * td * pd * sin * abs_vel
                + eta * td * cos * abs_acc
                + eta * ta * cos * abs_vel
                + td * ta);
        // Eq. 3.40: power into the generator rotor, dT_g/dt.
        out[8] = 0.5 * self.mu_g * generator_velocity * (ta - pa);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelKind;

    /// The closed-form solve must satisfy the 3x3 system of eq. 3.2 exactly.
    #[test]
    fn accelerations_solve_the_mass_matrix() {
        let mut params = ParamSet::defaults(ModelKind::QuarterCar);
        for (k, v) in [("alpha", 0.7), ("mu_gear", 0.015), ("mu_p", 0.05), ("xi_f", 0.01), ("xi_p", 0.02)] {
            params.set(k, v).unwrap();
        }
        let m = QuarterCar::new(&params);
        let y = [0.3, 2.2, -0.05, 0.8, -1.7, 0.4, 0.0];
        let (s, c) = f64::sin_cos(y[PHI]);
        let [ta, pa, ua] = m.accelerations(&y, s, c);
        let (eta, mu_r, mu_g) = (0.9, 0.1521, 0.0194511);
        let m11 = 1.0 + 0.7 + 0.015 + 0.05 + mu_g + mu_r * (eta * eta + 2.0 * eta * c + 1.0);
        let m12 = 0.015 + 0.05 + eta * mu_r * (eta + c) - mu_g;
        let m22 = 0.015 + 0.05 + eta * eta * mu_r + mu_g;
        let (xi, xe, xf, xp) = (0.02, 0.0337, 0.01, 0.02);
        let (td, pd) = (y[THETA_DOT], y[PHI_DOT]);
        let row1 = m11 * ta + m12 * pa + ua + 2.0 * (xi + xe + xf) * td - 2.0 * (xe + xf) * pd + y[THETA]
            - mu_r * eta * (2.0 * pd * td + pd * pd) * s;
        let row2 = m12 * ta + m22 * pa - 2.0 * (xe + xf) * td + 2.0 * (xe + xf + xp) * pd + mu_r * eta * td * td * s;
        let uv2 = 0.14 * 4.4137f64.powi(2);
        let row3 = ta + 1.14 * ua + uv2 * y[TIRE_DEFLECTION];
        for r in [row1, row2, row3] {
            assert!(r.abs() < 1e-12, "residual {r}");
        }
    }

    #[test]
    fn noise_enters_the_marked_rows_only() {
        let mut params = ParamSet::defaults(ModelKind::QuarterCar);
        params.set("v_c", 0.3).unwrap();
        let states = [[0.3, 2.2, -0.05, 0.8, -1.7, 0.4, 0.1], [-1.0, -0.4, 0.2, -0.3, 2.5, -0.9, 1.0]];
        crate::model::assert_noise_rows_hold(&QuarterCar::new(&params), &states);
    }

    /// Energy balance: with α = μ_gear = μ_p = 0 the power into the IPVA (eq. 3.36) equals the
    /// rate of change of the pendulum and rotor energies (eq. 3.38, 3.40) plus the electrical,
    /// friction and pivot dissipation, at every state — this checks eq. 3.38 against the EOM.
    #[test]
    fn energy_flows_balance_at_every_state() {
        let mut params = ParamSet::defaults(ModelKind::QuarterCar);
        params.set("xi_f", 0.01).unwrap();
        params.set("xi_p", 0.03).unwrap();
        let m = QuarterCar::new(&params);
        for y in [[0.3, 2.2, -0.05, 0.8, -1.7, 0.4, 0.0], [-1.0, -0.4, 0.2, -0.3, 2.5, -0.9, 1.0]] {
            let d = m.deriv(&y);
            let mut out = [0.0; crate::model::MAX_CHANNELS];
            m.observe(&y, &d, &mut out);
            let g2 = out[3];
            let dissipated = (m.xi_e + m.xi_f) * g2 + m.xi_p * out[1];
            let balance = out[6] - out[7] - out[8] - dissipated;
            assert!(balance.abs() < 1e-12, "energy balance residual {balance}");
        }
    }
}
