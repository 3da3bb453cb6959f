//! Dense polynomials of degree ≤ 4 in the four states ŷ = (θ, φ, θ', φ') and their exact
//! Gaussian expectations.
//!
//! Why degree 4 is enough: the perturbed drift â of eq. 2.11 is quadratic in the velocities and
//! linear in θ at a frozen angle, plus φ times the same, so degree ≤ 3; the generator of
//! eq. 2.12 applied to a monomial of order ≤ 2 multiplies it by a first derivative (degree ≤ 1),
//! giving degree ≤ 4. The diffusion term ½ Σ̂Σ̂ᵀ : ∇∇g has degree ≤ 2.
//!
//! Gaussian closure (app. B.1) replaces every moment of order > 2 by the moment of a Gaussian
//! with the same means and second moments. Rather than the printed formulas (B.1 has a typo in
//! its third-order line: ⟨y_i⟩⟨y_l⟩⟨y_j y_k⟩ must read ⟨y_i⟩⟨y_j y_k⟩), every Gaussian moment
//! up to order 4 is computed exactly by the Stein / Isserlis recursion
//! E[y_a f(y)] = μ_a E[f] + Σ_b κ_ab E[∂_b f], with κ = m − μμᵀ the covariance.

use std::sync::LazyLock;

/// Number of state variables.
pub const VARS: usize = 4;
/// Highest degree represented.
pub const MAX_DEGREE: usize = 4;
/// Number of monomials of degree ≤ 4 in 4 variables: C(8, 4).
pub const TERMS: usize = 70;

/// The exponent tuples, ordered by degree, then lexicographically descending (θ first), so
/// that index 0 is the constant, 1..5 the first-order monomials in state order, 5..15 the
/// second-order ones in the seed's m_pqrs order (2000, 1100, 1010, 1001, 0200, ...).
pub static EXPONENTS: LazyLock<Vec<[u8; VARS]>> = LazyLock::new(|| {
    let mut out = Vec::with_capacity(TERMS);
    for degree in 0..=MAX_DEGREE as u8 {
        for p in (0..=degree).rev() {
            for q in (0..=degree - p).rev() {
                for r in (0..=degree - p - q).rev() {
                    out.push([p, q, r, degree - p - q - r]);
                }
            }
        }
    }
    out
});

/// The index of an exponent tuple, `None` above degree 4.
pub fn index(e: [u8; VARS]) -> Option<usize> {
    EXPONENTS.iter().position(|x| *x == e)
}

fn degree(e: [u8; VARS]) -> usize {
    e.iter().map(|&x| x as usize).sum()
}

/// Product table: `PRODUCT[i][j]` is the index of monomial i times monomial j, if ≤ degree 4.
static PRODUCT: LazyLock<Vec<[Option<u8>; TERMS]>> = LazyLock::new(|| {
    EXPONENTS
        .iter()
        .map(|a| {
            std::array::from_fn(|j| {
                let b = EXPONENTS[j];
                let e = std::array::from_fn(|v| a[v] + b[v]);
                (degree(e) <= MAX_DEGREE).then(|| index(e).unwrap() as u8)
            })
        })
        .collect()
});

/// A polynomial Σ c_k ŷ^{e_k} over the 70 monomials of degree ≤ 4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly(pub [f64; TERMS]);

impl Default for Poly {
    fn default() -> Self {
        Poly([0.0; TERMS])
    }
}

impl Poly {
    pub fn constant(c: f64) -> Poly {
        Poly::monomial([0; VARS], c)
    }

    /// c ŷ^e.
    pub fn monomial(e: [u8; VARS], c: f64) -> Poly {
        let mut p = Poly::default();
        p.0[index(e).expect("monomial of degree > 4")] = c;
        p
    }

    /// The single variable y_v.
    pub fn var(v: usize) -> Poly {
        let mut e = [0; VARS];
        e[v] = 1;
        Poly::monomial(e, 1.0)
    }

    pub fn add(&self, other: &Poly) -> Poly {
        Poly(std::array::from_fn(|k| self.0[k] + other.0[k]))
    }

    pub fn scale(&self, c: f64) -> Poly {
        Poly(self.0.map(|x| x * c))
    }

    /// The product; panics if a nonzero term would exceed degree 4, which the construction
    /// of the moment equations rules out (see the module docs).
    pub fn mul(&self, other: &Poly) -> Poly {
        let mut out = Poly::default();
        for (i, &a) in self.0.iter().enumerate().filter(|(_, a)| **a != 0.0) {
            for (j, &b) in other.0.iter().enumerate().filter(|(_, b)| **b != 0.0) {
                let k = PRODUCT[i][j].expect("product of degree > 4") as usize;
                out.0[k] += a * b;
            }
        }
        out
    }

    /// ∂/∂y_v.
    pub fn derivative(&self, v: usize) -> Poly {
        let mut out = Poly::default();
        for (k, &c) in self.0.iter().enumerate().filter(|(_, c)| **c != 0.0) {
            let mut e = EXPONENTS[k];
            if e[v] > 0 {
                let n = e[v] as f64;
                e[v] -= 1;
                out.0[index(e).unwrap()] += c * n;
            }
        }
        out
    }

    /// The value at a state.
    pub fn eval(&self, y: &[f64; VARS]) -> f64 {
        self.0
            .iter()
            .zip(EXPONENTS.iter())
            .map(|(c, e)| c * (0..VARS).map(|v| y[v].powi(e[v] as i32)).product::<f64>())
            .sum()
    }

    /// E[p(ŷ)] under a Gaussian law with the given moment table.
    pub fn expect(&self, g: &GaussMoments) -> f64 {
        self.0.iter().zip(g.0.iter()).map(|(c, m)| c * m).sum()
    }
}

/// All moments E[ŷ^e] of degree ≤ 4 of a Gaussian with means μ and raw second moments m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussMoments(pub [f64; TERMS]);

impl GaussMoments {
    /// From the means and the raw second moments m_ij = E[y_i y_j] (symmetric).
    pub fn new(mean: &[f64; VARS], second: &[[f64; VARS]; VARS]) -> GaussMoments {
        let kappa: [[f64; VARS]; VARS] =
            std::array::from_fn(|a| std::array::from_fn(|b| second[a][b] - mean[a] * mean[b]));
        let mut m = [0.0; TERMS];
        m[0] = 1.0;
        // EXPONENTS is ordered by degree, so every lower moment is known when it is needed.
        for k in 1..TERMS {
            let e = EXPONENTS[k];
            let a = (0..VARS).find(|&v| e[v] > 0).unwrap();
            let mut rest = e;
            rest[a] -= 1;
            let mut value = mean[a] * m[index(rest).unwrap()];
            for b in 0..VARS {
                if rest[b] > 0 {
                    let mut lower = rest;
                    lower[b] -= 1;
                    value += kappa[a][b] * rest[b] as f64 * m[index(lower).unwrap()];
                }
            }
            m[k] = value;
        }
        GaussMoments(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_the_seed_order() {
        assert_eq!(EXPONENTS.len(), TERMS);
        assert_eq!(EXPONENTS[1], [1, 0, 0, 0]);
        assert_eq!(EXPONENTS[4], [0, 0, 0, 1]);
        assert_eq!(EXPONENTS[5], [2, 0, 0, 0]);
        assert_eq!(EXPONENTS[6], [1, 1, 0, 0]);
        assert_eq!(EXPONENTS[14], [0, 0, 0, 2]);
    }

    /// Univariate and bivariate closed forms, and app. B.1's (corrected) formulas.
    #[test]
    fn gaussian_moments_are_exact() {
        let (mu, s2) = (0.3, 0.7);
        let mean = [mu, -0.2, 0.1, 0.5];
        let c = [[s2, 0.1, -0.05, 0.02], [0.1, 0.4, 0.03, 0.0], [-0.05, 0.03, 0.9, 0.2], [0.02, 0.0, 0.2, 0.6]];
        let second: [[f64; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| c[i][j] + mean[i] * mean[j]));
        let g = GaussMoments::new(&mean, &second);
        let x4 = mu.powi(4) + 6.0 * mu * mu * s2 + 3.0 * s2 * s2;
        assert!((g.0[index([4, 0, 0, 0]).unwrap()] - x4).abs() < 1e-14);
        let x3 = mu.powi(3) + 3.0 * mu * s2;
        assert!((g.0[index([3, 0, 0, 0]).unwrap()] - x3).abs() < 1e-14);
        // B.1, fourth order: Σ(3) m_ij m_kl − 2 μ_i μ_j μ_k μ_l, here for (i, j, k, l) = (0, 1, 2, 3).
        let m = |i: usize, j: usize| second[i][j];
        let b1 = m(0, 3) * m(1, 2) + m(0, 2) * m(1, 3) + m(0, 1) * m(2, 3) - 2.0 * mean.iter().product::<f64>();
        assert!((g.0[index([1, 1, 1, 1]).unwrap()] - b1).abs() < 1e-14);
        // B.1, third order (corrected): Σ(3) μ_i m_jk − 2 μ_i μ_j μ_k for (0, 2, 3).
        let b1 = mean[0] * m(2, 3) + mean[2] * m(0, 3) + mean[3] * m(0, 2) - 2.0 * mean[0] * mean[2] * mean[3];
        assert!((g.0[index([1, 0, 1, 1]).unwrap()] - b1).abs() < 1e-14);
        // Second moments are returned as given.
        assert!((g.0[index([0, 1, 0, 1]).unwrap()] - second[1][3]).abs() < 1e-15);
    }

    #[test]
    fn algebra_is_consistent_with_evaluation() {
        let p = Poly::var(0).add(&Poly::monomial([0, 1, 1, 0], 2.0));
        let q = Poly::var(3).mul(&Poly::var(2)).add(&Poly::constant(-1.5));
        let y = [0.3, -1.1, 0.7, 2.0];
        assert!((p.mul(&q).eval(&y) - p.eval(&y) * q.eval(&y)).abs() < 1e-14);
        // d/dφ of 2 φ θ' = 2 θ'.
        assert!((p.derivative(1).eval(&y) - 2.0 * y[2]).abs() < 1e-15);
    }
}
