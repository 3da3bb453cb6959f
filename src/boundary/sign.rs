//! The sign of the curvature field at a point, read from a local quadratic surface over the
//! cells around it.
//!
//! A cell decides its own class when its curvature ∂²p/∂φ² at φ = 0 (the seed's P-bifurcation
//! criterion, ch. 3.2.3) is more than z standard errors from zero. Far from the class boundary
//! on a fine grid the curvature is small compared with its SE at a modest realization count, so
//! whole regions of cells stay undetermined one by one although together they leave no doubt
//! about the sign. The curvature is a smooth function of the parameters; a local quadratic
//! surface fitted to a window of cells pools them (local polynomial regression: Cleveland &
//! Devlin 1988, J. Am. Stat. Assoc. 83, 596; Fan & Gijbels 1996):
//!
//! κ(x) = β₀ + Σ_a β_a x_a + Σ_{a ≤ b} β_ab x_a x_b,
//!
//! fitted by weighted least squares with the cells' variances (independent cells), the
//! parameters' covariance scaled by max(1, χ²/dof) as the line and surface fits of
//! [`super::locate`] and [`super::surface`] are, and the surface rejected where χ² exceeds
//! its 99.9 % quantile (the window holds more than a quadratic: a kink, a class change, a
//! jump). The prediction κ̂(x) and its SE at a point inside the window decide the sign there
//! by the cells' own rule: |κ̂| > z SE.
//!
//! What this assumes beyond the cells' own rule, and what checks it: that the curvature is a
//! quadratic over the window up to terms below the noise (the χ² test, with at least
//! [`MIN_DOF`] degrees of freedom, rejects a misfit the cells can see; a cubic term smaller
//! than the noise biases κ̂ by less than an SE at an interior point). Measured against the
//! exact model and against the uniform class-F map in docs/boundary-adaptive.md.

use nalgebra::{DMatrix, DVector};

use super::chi2_rejects;

/// The fewest degrees of freedom beyond the surface's parameters a fit is used with: χ² must
/// be able to see a misfit.
pub const MIN_DOF: usize = 3;

/// A quadratic surface fitted to cells around a point.
#[derive(Debug, Clone)]
pub struct LocalQuadratic {
    dim: usize,
    beta: DVector<f64>,
    /// The parameters' covariance, scaled by max(1, χ²/dof).
    covariance: DMatrix<f64>,
    chi2: f64,
    dof: usize,
}

/// The monomials of degree ≤ 2 in `x`: 1, x_a, x_a x_b (a ≤ b).
fn monomials(x: &[f64]) -> Vec<f64> {
    let mut g = Vec::with_capacity(1 + x.len() + x.len() * (x.len() + 1) / 2);
    g.push(1.0);
    g.extend_from_slice(x);
    for a in 0..x.len() {
        for b in a..x.len() {
            g.push(x[a] * x[b]);
        }
    }
    g
}

impl LocalQuadratic {
    /// The parameters of a quadratic in `dim` variables.
    pub fn parameters(dim: usize) -> usize {
        1 + dim + dim * (dim + 1) / 2
    }

    /// The weighted least-squares fit to `cells`: (position, curvature, variance), positions of
    /// `dim` coordinates in a common unit around the point of interest. Cells without a finite
    /// curvature or a finite positive variance are left out. `None` with fewer than
    /// [`MIN_DOF`] degrees of freedom or a degenerate design.
    pub fn fit(dim: usize, cells: impl IntoIterator<Item = (Vec<f64>, f64, f64)>) -> Option<LocalQuadratic> {
        let p = Self::parameters(dim);
        let mut normal = DMatrix::<f64>::zeros(p, p);
        let mut rhs = DVector::<f64>::zeros(p);
        let mut used: Vec<(Vec<f64>, f64, f64)> = Vec::new();
        for (x, y, v) in cells {
            if x.len() != dim || !y.is_finite() || !(v.is_finite() && v > 0.0) {
                continue;
            }
            let g = monomials(&x);
            for i in 0..p {
                rhs[i] += g[i] * y / v;
                for j in 0..p {
                    normal[(i, j)] += g[i] * g[j] / v;
                }
            }
            used.push((g, y, v));
        }
        if used.len() < p + MIN_DOF {
            return None;
        }
        let information = normal.cholesky()?.inverse();
        let beta = &information * rhs;
        let chi2: f64 = used
            .iter()
            .map(|(g, y, v)| {
                let r = y - g.iter().zip(beta.iter()).map(|(a, b)| a * b).sum::<f64>();
                r * r / v
            })
            .sum();
        let dof = used.len() - p;
        let scale = (chi2 / dof as f64).max(1.0);
        let fit = LocalQuadratic { dim, beta, covariance: information * scale, chi2, dof };
        (fit.chi2.is_finite() && fit.beta.iter().all(|b| b.is_finite())).then_some(fit)
    }

    /// Whether χ² exceeds its 99.9 % quantile: the window holds more than a quadratic.
    pub fn rejected(&self) -> bool {
        chi2_rejects(self.chi2, self.dof)
    }

    /// The surface at `x` and its SE (with the misfit's scale).
    pub fn predict(&self, x: &[f64]) -> (f64, f64) {
        debug_assert_eq!(x.len(), self.dim);
        let g = DVector::from_vec(monomials(x));
        let value = g.dot(&self.beta);
        let variance = (&self.covariance * &g).dot(&g);
        (value, variance.max(0.0).sqrt())
    }

    /// The sign of the curvature at `x` where the surface decides it at `z` SE: `Some(true)`
    /// positive, `Some(false)` negative, `None` within z SE of zero.
    pub fn sign_at(&self, x: &[f64], z: f64) -> Option<bool> {
        let (value, se) = self.predict(x);
        if value > z * se {
            Some(true)
        } else if value < -z * se {
            Some(false)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use rand_distr::StandardNormal;
    use rand_xoshiro::Xoshiro256PlusPlus as Rng64;

    use crate::ensemble::stream::realization_rng;

    /// Cells of a field on a square window of (2r + 1)² integer positions with independent
    /// normal noise of SD `sd`.
    fn noisy(field: impl Fn(f64, f64) -> f64, r: i32, sd: f64, rng: &mut Rng64) -> Vec<(Vec<f64>, f64, f64)> {
        let mut out = Vec::new();
        for i in -r..=r {
            for j in -r..=r {
                let e: f64 = rng.sample(StandardNormal);
                let (x, y) = (i as f64, j as f64);
                out.push((vec![x, y], field(x, y) + sd * e, sd * sd));
            }
        }
        out
    }

    #[test]
    fn an_exact_quadratic_is_recovered_with_the_variance_of_its_fit() {
        let field = |x: f64, y: f64| 0.3 - 0.1 * x + 0.05 * y + 0.02 * x * x - 0.01 * x * y + 0.03 * y * y;
        let cells: Vec<_> = (-2..=2)
            .flat_map(|i| (-2..=2).map(move |j| (vec![i as f64, j as f64], field(i as f64, j as f64), 0.04)))
            .collect();
        let fit = LocalQuadratic::fit(2, cells).unwrap();
        assert!(!fit.rejected());
        let (value, se) = fit.predict(&[0.5, -0.5]);
        assert!((value - field(0.5, -0.5)).abs() < 1e-12);
        // 25 cells of SD 0.2 pool to an SE well below one cell's and above 0.2/5.
        assert!(se > 0.2 / 5.0 && se < 0.2 * 0.6, "se {se}");
    }

    /// Where the field is a quadratic of one sign at 1.5 cell-SE from zero everywhere (no
    /// single cell decides at z = 3), the pooled surface decides it, and never wrongly. The
    /// pooled SE at (0.3, 0.4) of a 5 × 5 window is 0.38 cell-SE, so the field is 3.9 pooled SE
    /// below zero: decided at z = 3 with probability about 0.8 (less where the misfit scale
    /// exceeds 1); a wrong sign needs an error of 6.9 pooled SE (probability 3e-12 a trial).
    #[test]
    fn a_small_curvature_of_one_sign_is_decided_by_the_pooled_surface_and_never_wrongly() {
        let mut rng = realization_rng(34, 0, 0);
        let (trials, mut right, mut wrong, mut rejected) = (2_000, 0, 0, 0);
        let field = |x: f64, y: f64| -0.15 + 0.01 * x - 0.005 * y + 0.002 * x * y;
        for _ in 0..trials {
            let fit = LocalQuadratic::fit(2, noisy(field, 2, 0.1, &mut rng)).unwrap();
            if fit.rejected() {
                rejected += 1;
                continue;
            }
            match fit.sign_at(&[0.3, 0.4], 3.0) {
                Some(false) => right += 1,
                Some(true) => wrong += 1,
                None => {}
            }
        }
        // χ² rejects a true quadratic at 0.1 %: 2 expected of 2,000, 8 is a tail of 1e-3.
        assert!(rejected <= 8, "rejected {rejected}");
        assert!(right > trials * 6 / 10, "decided right in {right} of {trials}");
        assert_eq!(wrong, 0, "decided wrong in {wrong} of {trials}");
    }

    #[test]
    fn a_kink_in_the_window_is_rejected_not_decided() {
        // A class change inside the window: |x| − 1 bends sharply at the centre, far beyond a
        // quadratic at this noise.
        let mut rng = realization_rng(7, 0, 0);
        let fit =
            LocalQuadratic::fit(2, noisy(|x, _| (x.abs() - 1.0) * 0.5 + (x > 0.0) as i32 as f64, 3, 0.02, &mut rng))
                .unwrap();
        assert!(fit.rejected());
    }

    #[test]
    fn too_few_cells_for_a_misfit_test_give_no_surface() {
        let cells: Vec<_> = (0..8).map(|i| (vec![i as f64, (i % 3) as f64], 1.0, 1.0)).collect();
        assert!(LocalQuadratic::fit(2, cells).is_none(), "6 parameters and 8 cells leave 2 dof");
    }
}
