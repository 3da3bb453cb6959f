//! Linear SDEs and their exact stationary statistics.
//!
//! A linear SDE dx = A x dτ + b dW, E[dW²] = q dτ, with A stable, has a Gaussian stationary
//! law whose covariance P solves the Lyapunov equation
//!
//! ```text
//! A P + P Aᵀ + q b bᵀ = 0.
//! ```
//!
//! Every mean square of a linear output cᵀx is then cᵀ P c exactly. The linear benchmarks of
//! the seed (pendulum locked, `benchmark`) are such systems, so their Monte Carlo statistics
//! have closed forms to test against, and the nonlinear results are normalized by them.
//!
//! [`circle`] holds the other exact law the engine tests against: the stationary angle PDF of
//! the test model `langevin-circle`, which is not linear but known in closed form.

pub mod benchmark;
pub mod circle;
pub mod monte_carlo;

use nalgebra::{DMatrix, DVector};

use crate::model::{Channels, Controls, Deriv, MAX_CONTROLS, Sde};

/// A linear SDE with named linear outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub q: f64,
    /// (name, c): the output cᵀ x. Its mean square is the statistic.
    pub outputs: Vec<(&'static str, DVector<f64>)>,
}

/// Why a Lyapunov equation has no stationary solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LyapunovError {
    #[error("the linear system is not asymptotically stable (eigenvalue with real part {} >= 0)", crate::io::number::significant(*.0, 4))]
    Unstable(f64),
    /// The system matrix has a NaN or infinite entry (the parameters overflow it).
    #[error("the linear system has a non-finite entry (the parameters overflow it)")]
    NonFinite,
    /// The solve gave an output a negative (or non-finite) mean square: the Lyapunov equation
    /// is too ill-conditioned at these parameters for its solution to mean anything.
    #[error("the Lyapunov solution gives `{output}` a mean square of {}: too ill-conditioned at these parameters", crate::io::number::significant(*.value, 4))]
    IllConditioned { output: &'static str, value: f64 },
}

impl LinearSystem {
    pub fn dim(&self) -> usize {
        self.b.len()
    }

    /// The stationary covariance P, from the Kronecker form (I ⊗ A + A ⊗ I) vec P = −q vec(b bᵀ).
    pub fn stationary_covariance(&self) -> Result<DMatrix<f64>, LyapunovError> {
        let n = self.dim();
        if self.a.iter().chain(self.b.iter()).any(|v| !v.is_finite()) {
            return Err(LyapunovError::NonFinite);
        }
        let max_real = self.a.complex_eigenvalues().iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max);
        if max_real >= 0.0 {
            return Err(LyapunovError::Unstable(max_real));
        }
        let eye = DMatrix::<f64>::identity(n, n);
        let kron = eye.kronecker(&self.a) + self.a.kronecker(&eye);
        let rhs = -(&self.b * self.b.transpose()) * self.q;
        let rhs = DVector::from_column_slice(rhs.as_slice());
        let solution = kron.lu().solve(&rhs).ok_or(LyapunovError::Unstable(max_real))?;
        let p = DMatrix::from_column_slice(n, n, solution.as_slice());
        // Symmetrize away the rounding of the solve.
        Ok((&p + p.transpose()) * 0.5)
    }

    /// The exact stationary covariance of the *discretized* process that `scheme` produces at
    /// step h: x_{n+1} = F x_n + g ΔW with F = I + hA (EM) or I + hA + h²A²/2 (Heun) and
    /// g = b (EM) or (I + hA/2) b (Heun), so P = F P Fᵀ + q h g gᵀ. The difference from
    /// [`Self::stationary_covariance`] is the scheme's step bias, exactly.
    pub fn discrete_stationary_covariance(&self, scheme: crate::integrate::Scheme, h: f64) -> DMatrix<f64> {
        let n = self.dim();
        let eye = DMatrix::<f64>::identity(n, n);
        let (f, g) = match scheme {
            crate::integrate::Scheme::EulerMaruyama => (&eye + &self.a * h, self.b.clone()),
            crate::integrate::Scheme::Heun => {
                (&eye + &self.a * h + &self.a * &self.a * (0.5 * h * h), (&eye + &self.a * (0.5 * h)) * &self.b)
            }
        };
        let lhs = DMatrix::<f64>::identity(n * n, n * n) - f.kronecker(&f);
        let rhs = &g * g.transpose() * (self.q * h);
        let solution = lhs
            .lu()
            .solve(&DVector::from_column_slice(rhs.as_slice()))
            .unwrap_or_else(|| DVector::from_element(n * n, f64::NAN));
        let p = DMatrix::from_column_slice(n, n, solution.as_slice());
        (&p + p.transpose()) * 0.5
    }

    /// The mean square of every output under covariance `p`.
    pub fn output_mean_squares(&self, p: &DMatrix<f64>) -> Vec<(&'static str, f64)> {
        self.outputs.iter().map(|(name, c)| (*name, (c.transpose() * p * c)[(0, 0)])).collect()
    }

    /// The exact stationary mean square of every output, in output order.
    pub fn mean_squares(&self) -> Result<Vec<(&'static str, f64)>, LyapunovError> {
        let p = self.stationary_covariance()?;
        let squares: Vec<(&'static str, f64)> =
            self.outputs.iter().map(|(name, c)| (*name, (c.transpose() * &p * c)[(0, 0)])).collect();
        match squares.iter().find(|(_, v)| !(*v >= 0.0 && v.is_finite())) {
            Some(&(output, value)) => Err(LyapunovError::IllConditioned { output, value }),
            None => Ok(squares),
        }
    }

    /// The exact mean square of one named output.
    pub fn mean_square(&self, name: &str) -> Result<f64, LyapunovError> {
        Ok(self.mean_squares()?.into_iter().find(|(n, _)| *n == name).map_or(f64::NAN, |(_, v)| v))
    }

    /// The exact one-sided PSD of output `c` at ω/ω0 = `omega`: (q/π)|cᵀ(iωI − A)⁻¹b|², whose
    /// integral over ω ∈ (0, ∞) is the mean square cᵀPc (see `ensemble::spectrum`).
    pub fn psd(&self, output: &str, omega: f64) -> f64 {
        use nalgebra::Complex;
        let Some((_, c)) = self.outputs.iter().find(|(n, _)| *n == output) else { return f64::NAN };
        let n = self.dim();
        let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
            Complex::new(-self.a[(i, j)], if i == j { omega } else { 0.0 })
        });
        let b = DVector::<Complex<f64>>::from_fn(n, |i, _| Complex::new(self.b[i], 0.0));
        let Some(x) = m.lu().solve(&b) else { return f64::NAN };
        let h: Complex<f64> = c.iter().zip(x.iter()).map(|(c, x)| x * *c).sum();
        self.q / std::f64::consts::PI * h.norm_sqr()
    }

    /// A fixed-size view of this system that the ensemble runner can integrate, for Monte
    /// Carlo checks of the Lyapunov solution. `None` when N is not the system's dimension.
    pub fn as_sde<const N: usize>(&self) -> Option<LinearSde<N>> {
        (self.dim() == N).then(|| LinearSde {
            a: std::array::from_fn(|i| std::array::from_fn(|j| self.a[(i, j)])),
            b: std::array::from_fn(|i| self.b[i]),
            q: self.q,
            outputs: self.outputs.iter().map(|(n, c)| (*n, std::array::from_fn(|i| c[i]))).collect(),
        })
    }
}

/// A linear SDE of fixed dimension, integrated like any model.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSde<const N: usize> {
    a: [[f64; N]; N],
    b: [f64; N],
    q: f64,
    outputs: Vec<(&'static str, [f64; N])>,
}

impl<const N: usize> Sde<N> for LinearSde<N> {
    fn noise_intensity(&self) -> f64 {
        self.q
    }

    #[inline(always)]
    fn deriv(&self, y: &[f64; N]) -> Deriv<N> {
        let drift = std::array::from_fn(|i| (0..N).map(|j| self.a[i][j] * y[j]).sum());
        Deriv::without_angle(drift, self.b)
    }

    fn angle(&self) -> Option<usize> {
        None
    }

    fn channels(&self) -> Vec<&'static str> {
        self.outputs.iter().map(|(n, _)| *n).collect()
    }

    #[inline(always)]
    fn signals(&self) -> Vec<&'static str> {
        self.outputs.iter().take(crate::model::MAX_SIGNALS).map(|(n, _)| *n).collect()
    }

    fn signal(&self, y: &[f64; N], _d: &Deriv<N>, out: &mut [f64; crate::model::MAX_SIGNALS]) {
        for (o, (_, c)) in out.iter_mut().zip(&self.outputs) {
            *o = c.iter().zip(y).map(|(c, y)| c * y).sum();
        }
    }

    /// Every state: for a quadratic u = xᵀ S x, ∇uᵀ b = 2 xᵀ S b is a combination of them, so
    /// with fitted coefficients they hold the martingale of each output's Poisson solution.
    const CONTROLS: usize = {
        assert!(N <= MAX_CONTROLS, "a linear SDE with controls has at most MAX_CONTROLS states");
        N
    };

    #[inline(always)]
    fn control(&self, y: &[f64; N], _d: &Deriv<N>, out: &mut Controls) {
        out[..N].copy_from_slice(y);
    }

    fn observe(&self, y: &[f64; N], _d: &Deriv<N>, out: &mut Channels) {
        for (o, (_, c)) in out.iter_mut().zip(&self.outputs) {
            let v: f64 = c.iter().zip(y).map(|(c, y)| c * y).sum();
            *o = v * v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit oscillator x'' + 2ζ x' + x = W, E[WW] = q: <x²> = q/(4ζ), <x'²> = q/(4ζ).
    #[test]
    fn oscillator_covariance_is_exact() {
        let zeta = 0.07;
        let sys = LinearSystem {
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, -2.0 * zeta]),
            b: DVector::from_column_slice(&[0.0, 1.0]),
            q: 0.3,
            outputs: vec![
                ("x", DVector::from_column_slice(&[1.0, 0.0])),
                ("v", DVector::from_column_slice(&[0.0, 1.0])),
            ],
        };
        let ms = sys.mean_squares().unwrap();
        assert!((ms[0].1 - 0.3 / (4.0 * zeta)).abs() < 1e-12);
        assert!((ms[1].1 - 0.3 / (4.0 * zeta)).abs() < 1e-12);
        let unstable = LinearSystem { a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, 0.0]), ..sys };
        assert!(unstable.stationary_covariance().is_err());
    }
}
