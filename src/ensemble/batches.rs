//! Batch means of one statistic, and the covariance between points they give under common
//! random numbers.
//!
//! With common noise ([`super::stream::CommonNoise::Sweep`]) realization i has the same noise at
//! every point, so two points' estimates are correlated and a difference of them (the slope a
//! boundary estimate rests on) is less noisy than independent SEs say. Their covariance is
//!
//! ```text
//! cov(ĉ_a, ĉ_b) = ρ_ab se_a se_b · m / √(n_a n_b),    m = min(n_a, n_b),
//! ```
//!
//! where ρ_ab is the correlation of one realization's estimates at the two points (realizations
//! 0..m are the shared ones: a point uses 0..n). ρ_ab is estimated from means over fixed batches
//! of realizations — batch k is realizations kb..(k+1)b at every point — paired across points:
//! batch means of independent realizations are independent, and each pair is a pair of the same
//! noise. Batches rather than single realizations keep the rows small; with [`BATCHES`] of them
//! ρ is known to about (1 − ρ²)/√64 ≈ 0.03 at ρ = 0.8.

use nalgebra::{DMatrix, SymmetricEigen};

/// A point's curvature means over consecutive batches of `size` realizations (batch k is
/// realizations k·size..(k+1)·size), in 1/rad³ like the curvature.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvatureBatches {
    pub size: u64,
    pub means: Vec<f64>,
}

/// The batch count a fixed ensemble is cut into (a sequential one: its first look).
pub const BATCHES: u64 = 64;

/// The batch size for an ensemble of `realizations` (a sequential one's first look): at least
/// one realization, [`BATCHES`] batches where there are enough.
pub fn batch_size(realizations: u64) -> u64 {
    (realizations / BATCHES).max(1)
}

/// The mean of every whole batch of `batch` consecutive values, in order; `None` values
/// (realizations that went non-finite) are left out of their batch's mean (NaN if a batch has
/// none), and a last partial batch is dropped.
pub fn batch_means(values: impl Iterator<Item = Option<f64>>, batch: u64) -> Vec<f64> {
    let batch = batch.max(1) as usize;
    let values: Vec<Option<f64>> = values.collect();
    values
        .chunks_exact(batch)
        .map(|chunk| {
            let valid: Vec<f64> = chunk.iter().flatten().copied().collect();
            if valid.is_empty() { f64::NAN } else { valid.iter().sum::<f64>() / valid.len() as f64 }
        })
        .collect()
}

/// The sample correlation of two points' paired batch means over the batches both have
/// (finite in both); NaN with fewer than three such pairs or no spread.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let pairs: Vec<(f64, f64)> =
        a.iter().zip(b).map(|(x, y)| (*x, *y)).filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    if pairs.len() < 3 {
        return f64::NAN;
    }
    let n = pairs.len() as f64;
    let (mx, my) = (pairs.iter().map(|p| p.0).sum::<f64>() / n, pairs.iter().map(|p| p.1).sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in &pairs {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
        syy += (y - my) * (y - my);
    }
    let r = sxy / (sxx * syy).sqrt();
    if r.is_finite() { r.clamp(-1.0, 1.0) } else { f64::NAN }
}

/// One point of a line as the covariance needs it: its estimate's SE, the realizations it
/// used, and its batch means (empty with independent streams).
#[derive(Debug, Clone, PartialEq)]
pub struct PointBatches<'a> {
    pub se: f64,
    pub realizations: u64,
    pub batch_means: &'a [f64],
}

/// The covariance matrix of the estimates of a line's points: the SEs squared on the diagonal
/// and, where both points have batch means (common noise), ρ se se m/√(n n) off it, as the module
/// docs say; zero off the diagonal otherwise (independent streams). The matrix of pairwise
/// correlations is made positive semidefinite (negative eigenvalues set to zero, unit diagonal
/// restored), which only matters where points used different numbers of batches.
pub fn covariance(points: &[PointBatches]) -> DMatrix<f64> {
    let k = points.len();
    let mut rho = DMatrix::<f64>::identity(k, k);
    let mut correlated = false;
    for i in 0..k {
        for j in 0..i {
            let r = correlation(points[i].batch_means, points[j].batch_means);
            if r.is_finite() {
                rho[(i, j)] = r;
                rho[(j, i)] = r;
                correlated = true;
            }
        }
    }
    if correlated {
        rho = nearest_correlation(rho);
    }
    DMatrix::from_fn(k, k, |i, j| {
        let (a, b) = (&points[i], &points[j]);
        if i == j {
            return a.se * a.se;
        }
        let (na, nb) = (a.realizations as f64, b.realizations as f64);
        let shared = na.min(nb) / (na * nb).sqrt();
        rho[(i, j)] * a.se * b.se * shared
    })
}

/// [`covariance`] row-major, as `boundary::Line::covariance` takes it.
pub fn covariance_row_major(points: &[PointBatches]) -> Vec<f64> {
    let c = covariance(points);
    let n = c.nrows();
    (0..n * n).map(|k| c[(k / n, k % n)]).collect()
}

/// A symmetric matrix with unit diagonal made positive semidefinite: negative eigenvalues set
/// to zero, then rescaled to a unit diagonal.
fn nearest_correlation(rho: DMatrix<f64>) -> DMatrix<f64> {
    let eigen = SymmetricEigen::new(rho.clone());
    if eigen.eigenvalues.iter().all(|&l| l >= 0.0) {
        return rho;
    }
    let clipped = eigen.eigenvalues.map(|l| l.max(0.0));
    let m = &eigen.eigenvectors * DMatrix::from_diagonal(&clipped) * eigen.eigenvectors.transpose();
    let d: Vec<f64> = (0..m.nrows()).map(|i| m[(i, i)].max(f64::MIN_POSITIVE).sqrt()).collect();
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| if i == j { 1.0 } else { m[(i, j)] / (d[i] * d[j]) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_are_whole_and_skip_non_finite_values() {
        let values = [Some(1.0), Some(3.0), None, Some(5.0), Some(2.0), Some(4.0), Some(9.0)];
        assert_eq!(batch_means(values.into_iter(), 2), vec![2.0, 5.0, 3.0]);
        assert_eq!(batch_size(2000), 31);
        assert_eq!(batch_size(10), 1);
    }

    /// Paired batch means of x and x + small noise: the correlation is near 1 and the
    /// covariance's off-diagonal is ρ se se; without batch means the points are independent.
    #[test]
    fn covariance_follows_the_paired_batches() {
        let a: Vec<f64> = (0..64).map(|k| ((k * 37) % 64) as f64).collect();
        let b: Vec<f64> = a.iter().enumerate().map(|(k, x)| x + if k % 2 == 0 { 0.5 } else { -0.5 }).collect();
        let rho = correlation(&a, &b);
        assert!(rho > 0.99 && rho < 1.0, "{rho}");
        let points = [
            PointBatches { se: 2.0, realizations: 640, batch_means: &a },
            PointBatches { se: 3.0, realizations: 640, batch_means: &b },
        ];
        let c = covariance(&points);
        assert_eq!((c[(0, 0)], c[(1, 1)]), (4.0, 9.0));
        assert!((c[(0, 1)] - rho * 6.0).abs() < 1e-12 && c[(1, 0)] == c[(0, 1)]);
        // A point that stopped at half the realizations shares half of the other's.
        let half = [points[0].clone(), PointBatches { realizations: 320, ..points[1].clone() }];
        assert!((covariance(&half)[(0, 1)] - rho * 6.0 * (0.5f64).sqrt()).abs() < 1e-12);
        let independent = [PointBatches { batch_means: &[], ..points[0].clone() }, points[1].clone()];
        assert_eq!(covariance(&independent)[(0, 1)], 0.0);
    }

    #[test]
    fn an_inconsistent_correlation_matrix_is_made_semidefinite() {
        let rho = DMatrix::from_row_slice(3, 3, &[1.0, 0.9, -0.9, 0.9, 1.0, 0.9, -0.9, 0.9, 1.0]);
        let fixed = nearest_correlation(rho);
        let eigen = SymmetricEigen::new(fixed.clone());
        assert!(eigen.eigenvalues.iter().all(|&l| l > -1e-12), "{:?}", eigen.eigenvalues);
        assert!((0..3).all(|i| (fixed[(i, i)] - 1.0).abs() < 1e-12));
    }
}
