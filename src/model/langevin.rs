//! The exact test model: underdamped Langevin dynamics of an angle on the circle
//! (`langevin-circle`), whose stationary angle PDF is known in closed form and changes from one
//! peak to two at a known parameter value. It is not a system of the seed; it runs through the
//! same integrators, ensembles and sweeps, so that the P-bifurcation machinery (the curvature
//! fit, boundaries and their intervals) can be checked against an exact answer.
//!
//! ```text
//! dφ = ω dτ,
//! dω = (−γ ω − U′(φ)) dτ + √(2γD) dW,    U(φ) = −D (κ₁ cos φ + κ₂ cos 2φ),   E[dW²] = dτ.
//! ```
//!
//! With H = ω²/2 + U(φ), the density exp(−H/D) is stationary for any γ > 0, D > 0 (its
//! Fokker–Planck flux vanishes: the Hamiltonian part −ω ∂_φ p + U′ ∂_ω p is zero, and the
//! damping and diffusion parts γ ∂_ω (ω p + D ∂_ω p) cancel), so the angle's marginal is
//!
//! ```text
//! p(φ) ∝ exp(κ₁ cos φ + κ₂ cos 2φ),    p″(0) = −(κ₁ + 4κ₂) p(0),
//! ```
//!
//! and ω is Gaussian with E[ω²] = D, independent of φ. The PDF is monomodal at 0 for
//! κ₁ + 4κ₂ > 0 and has a dip at 0 between two peaks for κ₁ + 4κ₂ < 0: the boundary is
//! κ₂ = −κ₁/4 (docs/common-noise.md derives it, and the window-fit curvature's own zero).
//! The noise enters the ω row only and is additive, so Itô and Stratonovich agree.

use super::{Channels, Deriv, ParamSet, Sde};

/// The Langevin model on the circle; see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct LangevinCircle {
    pub kappa_1: f64,
    pub kappa_2: f64,
    pub gamma: f64,
    /// The temperature D: E[ω²] = D in the stationary law.
    pub d: f64,
}

/// State indices.
pub const PHI: usize = 0;
pub const OMEGA: usize = 1;

impl LangevinCircle {
    /// Build from a validated parameter set of `langevin-circle`.
    pub fn new(params: &ParamSet) -> LangevinCircle {
        LangevinCircle {
            kappa_1: params.get("kappa_1"),
            kappa_2: params.get("kappa_2"),
            gamma: params.get("gamma"),
            d: params.get("D"),
        }
    }

    /// The unnormalized stationary density of the angle, exp(κ₁ cos φ + κ₂ cos 2φ).
    pub fn density(&self, phi: f64) -> f64 {
        (self.kappa_1 * phi.cos() + self.kappa_2 * (2.0 * phi).cos()).exp()
    }

    /// κ₂ at which p″(0) = 0 for this κ₁: −κ₁/4.
    pub fn curvature_boundary(kappa_1: f64) -> f64 {
        -kappa_1 / 4.0
    }

    /// A minimum of U on the circle: φ = 0 where U″(0) ≥ 0 (κ₁ + 4κ₂ ≥ 0), else the wells at
    /// cos φ = −κ₁/(4κ₂) where those exist, else φ = π. Its linear modes bound the step.
    pub fn potential_minimum(&self) -> f64 {
        let (k1, k2) = (self.kappa_1, self.kappa_2);
        if k1 + 4.0 * k2 >= 0.0 {
            0.0
        } else if k2 < 0.0 && (k1 / (4.0 * k2)).abs() <= 1.0 {
            (-k1 / (4.0 * k2)).acos()
        } else {
            std::f64::consts::PI
        }
    }
}

impl Sde<2> for LangevinCircle {
    fn noise_intensity(&self) -> f64 {
        2.0 * self.gamma * self.d
    }

    /// The noise drives the velocity only.
    const NOISE_ROWS: [bool; 2] = [false, true];

    #[inline(always)]
    fn deriv(&self, y: &[f64; 2]) -> Deriv<2> {
        let [phi, omega] = *y;
        let (sin, cos) = crate::model::trig::sin_cos(phi);
        // U′(φ) = D (κ₁ sin φ + 2κ₂ sin 2φ) = D sin φ (κ₁ + 4κ₂ cos φ).
        let force = self.d * sin * (4.0 * self.kappa_2).mul_add(cos, self.kappa_1);
        Deriv { drift: [omega, (-self.gamma).mul_add(omega, -force)], gain: [0.0, 1.0], angle_sin: sin, angle_cos: cos }
    }

    /// Starting at rest at φ = 0 for every κ: the stationary law does not depend on the start,
    /// and the burn-in forgets it.
    fn initial_state(&self) -> [f64; 2] {
        [0.0, 0.0]
    }

    /// At a minimum of U the linear modes are stable; at φ = 0 of a bimodal PDF they are not
    /// (U″(0) < 0), which says nothing about the step.
    fn stability_state(&self) -> [f64; 2] {
        [self.potential_minimum(), 0.0]
    }

    fn angle(&self) -> Option<usize> {
        Some(PHI)
    }

    fn channels(&self) -> Vec<&'static str> {
        vec!["omega_sq"]
    }

    #[inline(always)]
    fn observe(&self, y: &[f64; 2], _d: &Deriv<2>, out: &mut Channels) {
        out[0] = y[OMEGA] * y[OMEGA];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelKind;

    fn model(kappa_1: f64, kappa_2: f64) -> LangevinCircle {
        let mut p = ParamSet::defaults(ModelKind::LangevinCircle);
        p.set("kappa_1", kappa_1).unwrap();
        p.set("kappa_2", kappa_2).unwrap();
        LangevinCircle::new(&p)
    }

    #[test]
    fn noise_enters_the_marked_rows_only() {
        let states = [[0.3, 1.1], [-2.5, -0.2], [3.0, 2.1]];
        crate::model::assert_noise_rows_hold(&model(2.0, -0.5), &states);
    }

    /// The drift's force is −U′(φ) of U = −D(κ₁ cos φ + κ₂ cos 2φ), by central differences.
    #[test]
    fn force_is_minus_the_potential_gradient() {
        let m = model(1.7, -0.6);
        let u = |phi: f64| -m.d * (m.kappa_1 * phi.cos() + m.kappa_2 * (2.0 * phi).cos());
        for phi in [-2.9, -1.0, 0.2, 1.3, 2.7] {
            let h = 1e-5;
            let gradient = (u(phi + h) - u(phi - h)) / (2.0 * h);
            let drift = m.deriv(&[phi, 0.0]).drift[OMEGA];
            assert!((drift + gradient).abs() < 1e-8, "phi {phi}: {drift} vs {}", -gradient);
        }
    }

    /// p″(0) = −(κ₁ + 4κ₂) p(0): by central differences of the closed form.
    #[test]
    fn the_density_curvature_at_zero_changes_sign_at_the_boundary() {
        for (k1, k2) in [(2.0, -0.3), (2.0, -0.5), (2.0, -0.8), (0.5, 0.4)] {
            let m = model(k1, k2);
            let h = 1e-4;
            let second = (m.density(h) - 2.0 * m.density(0.0) + m.density(-h)) / (h * h);
            let exact = -(k1 + 4.0 * k2) * m.density(0.0);
            assert!((second - exact).abs() < 1e-6 * (1.0 + exact.abs()), "{k1} {k2}: {second} vs {exact}");
        }
        assert_eq!(LangevinCircle::curvature_boundary(2.0), -0.5);
    }

    /// The stability state is a minimum of U: U′ = 0 and U″ ≥ 0 there.
    #[test]
    fn stability_state_is_a_potential_minimum() {
        for (k1, k2) in [(2.0, -0.3), (2.0, -0.9), (-1.0, 0.1), (0.0, -1.0)] {
            let m = model(k1, k2);
            let phi = m.potential_minimum();
            let force = m.deriv(&[phi, 0.0]).drift[OMEGA];
            let curvature = m.d * (k1 * phi.cos() + 4.0 * k2 * (2.0 * phi).cos());
            assert!(force.abs() < 1e-12 && curvature >= -1e-12, "{k1} {k2}: phi {phi}, U'' {curvature}");
        }
    }
}
