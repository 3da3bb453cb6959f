//! The exact stationary law of the test model `langevin-circle` (`model::langevin`):
//! p(φ) ∝ exp(κ₁ cos φ + κ₂ cos 2φ), and what the engine estimates from it, by quadrature.
//!
//! Every statistic of that model's Monte Carlo therefore has an exact value: the circular
//! moments, E[ω²] = D, the curvature p″(0) = −(κ₁ + 4κ₂) p(0), and the window-fit curvature the
//! ensemble actually estimates (`ensemble::pdf`), whose zero in κ₂ is not exactly κ₂ = −κ₁/4
//! but is offset by the fit's O(w²) bias ([`window_fit_boundary`]).

use crate::ensemble::pdf::CurvatureKernel;

/// Nodes of the periodic trapezoid rule over [−π, π): exact to rounding for these smooth
/// periodic integrands once the nodes resolve exp(|κ| cos φ), i.e. for |κ| up to ~100.
const PERIODIC_NODES: usize = 2048;
/// Subintervals of the composite Gauss–Legendre rule over the window [−w, w]: its nodes are
/// interior, so the indicator kernel's value inside the window is what is integrated up to ±w.
const WINDOW_INTERVALS: usize = 512;

/// The stationary angle law of `langevin-circle` with these coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleLaw {
    pub kappa_1: f64,
    pub kappa_2: f64,
}

impl CircleLaw {
    pub fn new(kappa_1: f64, kappa_2: f64) -> CircleLaw {
        CircleLaw { kappa_1, kappa_2 }
    }

    /// exp(κ₁ cos φ + κ₂ cos 2φ), unnormalized.
    pub fn unnormalized(&self, phi: f64) -> f64 {
        (self.kappa_1 * phi.cos() + self.kappa_2 * (2.0 * phi).cos()).exp()
    }

    /// ∫ over the circle of the unnormalized density.
    pub fn normalizer(&self) -> f64 {
        periodic(|phi| self.unnormalized(phi))
    }

    /// The normalized density at φ.
    pub fn density(&self, phi: f64) -> f64 {
        self.unnormalized(phi) / self.normalizer()
    }

    /// E[f(φ)] for a smooth 2π-periodic f.
    pub fn mean(&self, f: impl Fn(f64) -> f64) -> f64 {
        periodic(|phi| f(phi) * self.unnormalized(phi)) / self.normalizer()
    }

    /// The probability of the bin [a, b) (inside [−π, π]), by 64-point Gauss–Legendre quadrature.
    pub fn probability(&self, a: f64, b: f64) -> f64 {
        gauss_legendre(a, b, 64, |phi| self.unnormalized(phi)) / self.normalizer()
    }

    /// p″(0) = −(κ₁ + 4κ₂) p(0), exactly.
    pub fn curvature(&self) -> f64 {
        -(self.kappa_1 + 4.0 * self.kappa_2) * self.density(0.0)
    }

    /// What the ensemble's fit estimates: (∂²p/∂φ² at 0 as fitted, twice the fit's c; the fitted
    /// density at 0), from the exact means of the kernel's two terms.
    pub fn window_fit(&self, kernel: &CurvatureKernel) -> (f64, f64) {
        let (k0, k2) = self.kernel_means(kernel);
        let (c, density) = kernel.fit(k0, k2);
        (2.0 * c, density)
    }

    /// E[K(φ)] and E[K(φ)(φ² − centre)] of the kernel's fit terms.
    fn kernel_means(&self, kernel: &CurvatureKernel) -> (f64, f64) {
        let w = kernel.window();
        let z = self.normalizer();
        let term =
            |i: usize| gauss_legendre(-w, w, WINDOW_INTERVALS, |phi| kernel.fit_terms(phi)[i] * self.unnormalized(phi));
        (term(0) / z, term(1) / z)
    }
}

/// The κ₂ at which the window-fit curvature of `kernel` is zero for this κ₁ (the boundary a
/// sweep along κ₂ estimates), by bisection within ±(0.5 + |κ₁|/2) of the exact boundary
/// κ₂ = −κ₁/4; `None` where the fit does not change sign there.
pub fn window_fit_boundary(kappa_1: f64, kernel: &CurvatureKernel) -> Option<f64> {
    let exact = -kappa_1 / 4.0;
    let reach = 0.5 + 0.5 * kappa_1.abs();
    // Only the sign matters, and the normalizer is positive: the unnormalized E[K (φ² − m)].
    let sign_of = |kappa_2: f64| {
        let law = CircleLaw::new(kappa_1, kappa_2);
        let w = kernel.window();
        gauss_legendre(-w, w, WINDOW_INTERVALS, |phi| kernel.fit_terms(phi)[1] * law.unnormalized(phi))
    };
    let (mut lo, mut hi) = (exact - reach, exact + reach);
    let (f_lo, f_hi) = (sign_of(lo), sign_of(hi));
    if !(f_lo.is_finite() && f_hi.is_finite()) || f_lo.signum() == f_hi.signum() {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if sign_of(mid).signum() == f_lo.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// ∫ f over [−π, π) of a smooth periodic f, by the trapezoid rule (spectrally accurate).
fn periodic(f: impl Fn(f64) -> f64) -> f64 {
    let h = 2.0 * std::f64::consts::PI / PERIODIC_NODES as f64;
    (0..PERIODIC_NODES).map(|k| f(-std::f64::consts::PI + k as f64 * h)).sum::<f64>() * h
}

/// ∫ f over [a, b] by three-point Gauss–Legendre on each of `intervals` equal subintervals
/// (degree 5 exact on each; every node interior).
fn gauss_legendre(a: f64, b: f64, intervals: usize, f: impl Fn(f64) -> f64) -> f64 {
    let h = (b - a) / intervals as f64;
    let offset = 0.5 * h * (0.6f64).sqrt();
    (0..intervals)
        .map(|k| {
            let mid = a + (k as f64 + 0.5) * h;
            (5.0 * f(mid - offset) + 8.0 * f(mid) + 5.0 * f(mid + offset)) * h / 18.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ensemble::pdf::KernelShape;

    /// With κ₂ = 0 the law is von Mises: E[cos φ] = I₁(κ)/I₀(κ), E[cos 2φ] = I₂(κ)/I₀(κ); at κ = 1,
    /// I₀ = 1.2660658777520082, I₁ = 0.5651591039924851, I₂ = 0.1357476697670383 (A&S table 9.8).
    #[test]
    fn von_mises_moments_match_the_bessel_ratios() {
        let law = CircleLaw::new(1.0, 0.0);
        let (i0, i1, i2) = (1.266_065_877_752_008_2, 0.565_159_103_992_485_1, 0.135_747_669_767_038_3);
        assert!((law.normalizer() - 2.0 * std::f64::consts::PI * i0).abs() < 1e-13);
        assert!((law.mean(f64::cos) - i1 / i0).abs() < 1e-14);
        assert!((law.mean(|p| (2.0 * p).cos()) - i2 / i0).abs() < 1e-14);
        assert!((law.probability(-std::f64::consts::PI, std::f64::consts::PI) - 1.0).abs() < 1e-12);
    }

    /// The window fit of the exact density tends to p″(0) as w → 0, with an error of order w².
    #[test]
    fn window_fit_tends_to_the_exact_curvature_as_the_window_shrinks() {
        let law = CircleLaw::new(2.0, -0.2);
        let exact = law.curvature();
        for shape in KernelShape::ALL {
            let error = |w: f64| law.window_fit(&CurvatureKernel::new(w, shape)).0 - exact;
            let (e1, e2) = (error(0.2), error(0.1));
            assert!((e1 / e2 - 4.0).abs() < 0.1, "{shape:?}: errors {e1} at w = 0.2, {e2} at 0.1");
            let density = law.window_fit(&CurvatureKernel::new(0.05, shape)).1;
            assert!((density - law.density(0.0)).abs() < 1e-5 * law.density(0.0), "{shape:?}");
        }
    }

    /// The window-fit boundary lies where its curvature is zero, on the bimodal side of the
    /// exact one (the flat-topped PDF at κ₂ = −κ₁/4 has p⁗(0) < 0): to leading order in w at
    /// −(κ₁/4)(1 + 3w²/14) for the indicator fit. The reference values are an independent
    /// quadrature (NumPy, composite Simpson on 20,000 intervals, bisection; docs/common-noise.md).
    #[test]
    fn window_fit_boundary_is_offset_to_the_bimodal_side() {
        let kernel = CurvatureKernel::new(0.4, KernelShape::Indicator);
        let b = window_fit_boundary(2.0, &kernel).unwrap();
        assert!(CircleLaw::new(2.0, b).window_fit(&kernel).0.abs() < 1e-10);
        let leading = -0.5 * (1.0 + 3.0 * 0.16 / 14.0);
        assert!(b < -0.5 && (b - leading).abs() < 0.05 * (leading + 0.5).abs(), "{b} vs {leading}");
        for (k1, w, shape, reference) in [
            (2.0, 0.4, KernelShape::Indicator, -0.517_553),
            (2.0, 0.4, KernelShape::Biweight, -0.511_059),
            (2.0, 0.2, KernelShape::Indicator, -0.504_311),
            (1.0, 0.4, KernelShape::Indicator, -0.258_777),
        ] {
            let b = window_fit_boundary(k1, &CurvatureKernel::new(w, shape)).unwrap();
            assert!((b - reference).abs() < 2e-6, "{k1} {w} {shape:?}: {b} vs {reference}");
        }
    }
}
