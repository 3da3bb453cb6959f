//! The slow angle's drift and diffusion at one frozen angle: Gaussian averages over the fast
//! process of [`super::fast`].
//!
//! The slow angle Φ = Q/c22 obeys Φ' = −k sin(Φ + ϕ) g exactly (row 2 of eq. 3.2, k = μ_r η/c22),
//! with g = θ'(θ' + φ') = xᵀGx and ϕ = cᵀx the fast part of the angle. Split
//! sin(Φ + ϕ) g = sin Φ ξ₁ + cos Φ ξ₂ with ξ₁ = cos ϕ g (even in x) and ξ₂ = sin ϕ g (odd). For
//! the stationary Gaussian law of x with covariance P (Lyapunov) and lagged covariance
//! R(τ) = E[x(τ) x(0)ᵀ] = e^{Aτ} P, the shifted-Gaussian identity
//! E[e^{i lᵀy} f(y)] = e^{−lᵀΣl/2} E[f(y + iΣl)] gives everything in closed form at each lag:
//!
//! ```text
//! E[ξ₁] = e^{−σ²/2} (tr GP − mᵀGm),   m = Pc,   σ² = cᵀPc,        E[ξ₂] = 0,
//! E[e^{i(aϕ₀ + bϕ_τ)} g₀ g_τ] = e^{−(σ² + ab cᵀRc)} [E q₀q_τ − (q(m₀) + q(m_τ)) tr GP
//!                                + q(m₀) q(m_τ) − 4 (G m_τ)ᵀ R (G m₀)],
//! m₀ = a Pc + b Rᵀc,  m_τ = a Rc + b Pc,  q(m) = mᵀGm,  E q₀q_τ = (tr GP)² + 2 tr(G R G Rᵀ).
//! ```
//!
//! The correlation integrals I₁ = ∫₀^∞ cov(ξ₁(τ), ξ₁(0)) dτ and I₂ = ∫₀^∞ E[ξ₂(τ) ξ₂(0)] dτ are
//! taken by Simpson's rule on a lag grid reaching 12 decay times of the slowest fast mode.

use nalgebra::DMatrix;

use super::AveragedError;
use super::fast::FastSystem;

/// The averaged quantities at one frozen angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlowCoefficients {
    /// E[cos ϕ g]: the drift is −k sin Φ times this.
    pub mean_g: f64,
    /// E[θ'²], the scale of the drift margin E[cos ϕ g]/E[θ'²].
    pub theta_dot_ms: f64,
    /// I₁ and I₂ (see the module docs): B(Φ) = 2k² (sin²Φ I₁ + cos²Φ I₂).
    pub i_even: f64,
    pub i_odd: f64,
    /// σ² = Var ϕ, the variance of the fast part of the angle.
    pub angle_variance: f64,
    /// 1/(decay rate of the slowest fast mode).
    pub correlation_time: f64,
}

/// The lag grid: step and the cap on its length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagGrid {
    pub step: f64,
    pub decay_times: f64,
    pub max_steps: usize,
}

impl Default for LagGrid {
    fn default() -> Self {
        LagGrid { step: 0.1, decay_times: 12.0, max_steps: 40_000 }
    }
}

/// g = θ'(θ' + φ') as the quadratic form xᵀGx, G = [[1, ½], [½, 0]] on (θ', φ').
#[derive(Debug, Clone, Copy)]
struct QuadForm {
    t: usize,
    p: usize,
}

impl QuadForm {
    /// The nonzero entries (row, column, value) of G.
    fn entries(&self) -> [(usize, usize, f64); 3] {
        [(self.t, self.t, 1.0), (self.t, self.p, 0.5), (self.p, self.t, 0.5)]
    }
    fn eval(&self, m: &[f64]) -> f64 {
        m[self.t] * (m[self.t] + m[self.p])
    }
    fn apply(&self, m: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        out[self.t] = m[self.t] + 0.5 * m[self.p];
        out[self.p] = 0.5 * m[self.t];
    }
    /// tr(G X) for a square matrix X (column-major, n × n).
    fn trace_with(&self, x: &DMatrix<f64>) -> f64 {
        self.entries().iter().map(|&(i, j, g)| g * x[(j, i)]).sum()
    }
    /// tr(G R G Rᵀ) = Σ G_ab R_bc G_cd R_ad.
    fn trace_grgrt(&self, r: &DMatrix<f64>) -> f64 {
        let e = self.entries();
        let mut s = 0.0;
        for &(a, b, g1) in &e {
            for &(c, d, g2) in &e {
                s += g1 * g2 * r[(b, c)] * r[(a, d)];
            }
        }
        s
    }
}

/// The averaged drift and diffusion ingredients at one frozen angle.
pub fn slow_coefficients(fast: &FastSystem, grid: &LagGrid) -> Result<SlowCoefficients, AveragedError> {
    let a = &fast.system.a;
    let n = a.nrows();
    let p = fast.system.stationary_covariance().map_err(|e| AveragedError::Unstable(e.to_string()))?;
    let c = &fast.angle_fluctuation;
    let g = QuadForm { t: fast.theta_dot, p: fast.phi_dot };
    let pc = &p * c;
    let sigma2 = c.dot(&pc);
    let tr_gp = g.trace_with(&p);
    let mean_g = (-0.5 * sigma2).exp() * (tr_gp - g.eval(pc.as_slice()));
    let rate = -a.complex_eigenvalues().iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max);
    let steps = ((grid.decay_times / (rate * grid.step)).ceil() as usize).clamp(2, grid.max_steps);
    let steps = steps + steps % 2;
    let propagator = (a * grid.step).exp();
    let mut r = p.clone();
    let (mut rc, mut rtc) = (vec![0.0; n], vec![0.0; n]);
    let (mut m0, mut mt, mut gm0, mut gmt) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut i_even, mut i_odd) = (0.0, 0.0);
    for k in 0..=steps {
        for i in 0..n {
            rc[i] = (0..n).map(|j| r[(i, j)] * c[j]).sum();
            rtc[i] = (0..n).map(|j| r[(j, i)] * c[j]).sum();
        }
        let crc: f64 = (0..n).map(|i| c[i] * rc[i]).sum();
        let eqq = tr_gp * tr_gp + 2.0 * g.trace_grgrt(&r);
        let mut v = [0.0; 2];
        for (slot, ab) in v.iter_mut().zip([1.0, -1.0]) {
            for i in 0..n {
                m0[i] = pc[i] + ab * rtc[i];
                mt[i] = rc[i] + ab * pc[i];
            }
            let (q0, qt) = (g.eval(&m0), g.eval(&mt));
            g.apply(&m0, &mut gm0);
            g.apply(&mt, &mut gmt);
            let cross: f64 = (0..n).map(|i| gmt[i] * (0..n).map(|j| r[(i, j)] * gm0[j]).sum::<f64>()).sum();
            *slot = (-(sigma2 + ab * crc)).exp() * (eqq - (q0 + qt) * tr_gp + q0 * qt - 4.0 * cross);
        }
        let weight = super::simpson_weight(k, steps, grid.step);
        i_even += weight * (0.5 * (v[0] + v[1]) - mean_g * mean_g);
        i_odd += weight * 0.5 * (v[1] - v[0]);
        r = &propagator * &r;
    }
    Ok(SlowCoefficients {
        mean_g,
        theta_dot_ms: p[(fast.theta_dot, fast.theta_dot)],
        i_even,
        i_odd,
        angle_variance: sigma2,
        correlation_time: 1.0 / rate,
    })
}
