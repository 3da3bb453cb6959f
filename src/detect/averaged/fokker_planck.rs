//! The one-dimensional Fokker–Planck equation of the slow angle on the circle.
//!
//! Averaging Φ' = −k sin(Φ + ϕ) g over the fast process (`super::slow`) gives the Itô SDE
//! dΦ = (A₀ + ¼ B') dτ + √B dW with
//!
//! ```text
//! A₀(Φ) = −k sin Φ E[cos ϕ g](Φ),    B(Φ) = 2k² (sin²Φ I₁(Φ) + cos²Φ I₂(Φ)),
//! ```
//!
//! the ¼ B' being the Stratonovich (Wong–Zakai) drift of a slow variable driven by a
//! coloured fast process, exact for F = Σ f_j(Φ) ξ_j(t) with Φ-independent ξ_j. The flux is
//! J = (A₀ − ¼ B') p − ½ B p', so the stationary zero-flux density is
//! p ∝ B^{−1/2} exp ∫ 2A₀/B, and both are periodic because A₀ is odd and B even in Φ.
//!
//! Discretization: N cells of width Δ centred on −π + iΔ (one centred on Φ = 0, where every
//! realization of the Monte Carlo starts), Scharfetter–Gummel fluxes (exact for the stationary
//! zero-flux profile between two faces, stable for any drift/diffusion ratio — at small d the
//! diffusion is O(d³) at Φ = 0 against an O(d) drift), and implicit Euler in time with a
//! cyclic tridiagonal solve. The scheme conserves probability exactly.

use std::f64::consts::PI;

use super::slow::SlowCoefficients;

/// An even function of Φ sampled at Φ_j = jπ/(m−1), interpolated by its cosine series
/// (DCT-I): exact at the nodes, smooth and 2π-periodic.
#[derive(Debug, Clone, PartialEq)]
pub struct EvenSeries {
    coefficients: Vec<f64>,
}

impl EvenSeries {
    pub fn new(samples: &[f64]) -> EvenSeries {
        let m = samples.len();
        let last = (m - 1) as f64;
        let half = |j: usize| if j == 0 || j == m - 1 { 0.5 } else { 1.0 };
        let coefficients = (0..m)
            .map(|k| {
                let s: f64 =
                    (0..m).map(|j| half(j) * samples[j] * (k as f64 * j as f64 * PI / last).cos()).sum::<f64>();
                half(k) * 2.0 * s / last
            })
            .collect();
        EvenSeries { coefficients }
    }

    pub fn value(&self, phi: f64) -> f64 {
        self.coefficients.iter().enumerate().map(|(k, a)| a * (k as f64 * phi).cos()).sum()
    }

    pub fn slope(&self, phi: f64) -> f64 {
        self.coefficients.iter().enumerate().map(|(k, a)| -a * k as f64 * (k as f64 * phi).sin()).sum()
    }
}

/// A₀, B and B' of the averaged slow angle, from the coefficients at the nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct SlowProfile {
    pub gain: f64,
    mean_g: EvenSeries,
    i_even: EvenSeries,
    i_odd: EvenSeries,
    pub angle_variance: EvenSeries,
}

impl SlowProfile {
    /// `nodes[j]` at Φ_j = jπ/(m−1).
    pub fn new(gain: f64, nodes: &[SlowCoefficients]) -> SlowProfile {
        let series = |f: fn(&SlowCoefficients) -> f64| EvenSeries::new(&nodes.iter().map(f).collect::<Vec<_>>());
        SlowProfile {
            gain,
            mean_g: series(|c| c.mean_g),
            i_even: series(|c| c.i_even),
            i_odd: series(|c| c.i_odd),
            angle_variance: series(|c| c.angle_variance),
        }
    }

    pub fn drift(&self, phi: f64) -> f64 {
        -self.gain * phi.sin() * self.mean_g.value(phi)
    }

    pub fn diffusion(&self, phi: f64) -> f64 {
        let (s, c) = phi.sin_cos();
        2.0 * self.gain * self.gain * (s * s * self.i_even.value(phi) + c * c * self.i_odd.value(phi))
    }

    pub fn diffusion_slope(&self, phi: f64) -> f64 {
        let (s, c) = phi.sin_cos();
        let (i1, i2) = (self.i_even.value(phi), self.i_odd.value(phi));
        2.0 * self.gain
            * self.gain
            * (2.0 * s * c * (i1 - i2) + s * s * self.i_even.slope(phi) + c * c * self.i_odd.slope(phi))
    }
}

/// x/(eˣ − 1), evaluated without overflow.
fn bernoulli(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0 - 0.5 * x
    } else if x > 0.0 {
        x * (-x).exp() / -(-x).exp_m1()
    } else {
        -x / -x.exp_m1()
    }
}

/// The discretized operator: J_{i+½} = α_i p_i − β_i p_{i+1} across the face between cells i
/// and i + 1 (cyclically), and the Péclet numbers (log p_{i+1} − log p_i at zero flux).
#[derive(Debug, Clone, PartialEq)]
pub struct CircleFpe {
    pub width: f64,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    peclet: Vec<f64>,
}

impl CircleFpe {
    pub fn new(profile: &SlowProfile, cells: usize) -> CircleFpe {
        let width = 2.0 * PI / cells as f64;
        let faces: Vec<f64> = (0..cells).map(|i| -PI + (i as f64 + 0.5) * width).collect();
        let b: Vec<f64> = faces.iter().map(|&f| profile.diffusion(f)).collect();
        // B is a variance rate and cannot be negative; a floor keeps Pe finite where the
        // quadrature leaves it at rounding level.
        let floor = 1e-12 * b.iter().copied().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
        let mut fpe = CircleFpe { width, alpha: vec![], beta: vec![], peclet: vec![] };
        for (&f, &bf) in faces.iter().zip(&b) {
            let v = profile.drift(f) - 0.25 * profile.diffusion_slope(f);
            let d = 0.5 * bf.max(floor);
            let pe = v * width / d;
            fpe.alpha.push(d / width * bernoulli(-pe));
            fpe.beta.push(d / width * bernoulli(pe));
            fpe.peclet.push(pe);
        }
        fpe
    }

    pub fn cells(&self) -> usize {
        self.alpha.len()
    }

    /// Cell centres −π + iΔ.
    pub fn centres(&self) -> Vec<f64> {
        (0..self.cells()).map(|i| -PI + i as f64 * self.width).collect()
    }

    /// The probability flux across each face for cell densities `p`.
    pub fn fluxes(&self, p: &[f64]) -> Vec<f64> {
        let n = self.cells();
        (0..n).map(|i| self.alpha[i] * p[i] - self.beta[i] * p[(i + 1) % n]).collect()
    }

    /// The stationary zero-flux density (cell values, Σ p Δ = 1).
    pub fn stationary(&self) -> Vec<f64> {
        let n = self.cells();
        let mut log = vec![0.0; n];
        // Walk outward from Φ = 0 both ways so that rounding is symmetric.
        let zero = n / 2;
        for k in 1..=n / 2 {
            let i = (zero + k) % n;
            log[i] = log[(i + n - 1) % n] + self.peclet[(i + n - 1) % n];
            let j = (zero + n - k) % n;
            log[j] = log[(j + 1) % n] - self.peclet[j];
        }
        normalize(
            log.iter().map(|l| (l - log.iter().copied().fold(f64::NEG_INFINITY, f64::max)).exp()).collect(),
            self.width,
        )
    }

    /// The density averaged over τ ∈ (from, to] of the solution that starts as all mass in the
    /// cell at Φ = 0 (the Monte Carlo's initial condition: every realization at rest), by
    /// implicit Euler steps of `dt`.
    pub fn time_averaged(&self, from: f64, to: f64, dt: f64) -> Vec<f64> {
        let n = self.cells();
        let h = dt / self.width;
        let diag: Vec<f64> = (0..n).map(|i| 1.0 + h * (self.alpha[i] + self.beta[(i + n - 1) % n])).collect();
        let upper: Vec<f64> = (0..n).map(|i| -h * self.beta[i]).collect();
        let lower: Vec<f64> = (0..n).map(|i| -h * self.alpha[(i + n - 1) % n]).collect();
        let solver = CyclicTridiagonal::new(&lower, &diag, &upper);
        let mut p = vec![0.0; n];
        p[n / 2] = 1.0 / self.width;
        let mut sum = vec![0.0; n];
        let steps = (to / dt).ceil() as usize;
        let mut counted = 0usize;
        for k in 1..=steps {
            p = solver.solve(&p);
            if k as f64 * dt > from {
                sum.iter_mut().zip(&p).for_each(|(s, x)| *s += x);
                counted += 1;
            }
        }
        if counted == 0 {
            return p;
        }
        normalize(sum, self.width)
    }
}

fn normalize(mut p: Vec<f64>, width: f64) -> Vec<f64> {
    let total: f64 = p.iter().sum::<f64>() * width;
    p.iter_mut().for_each(|x| *x /= total);
    p
}

/// A cyclic tridiagonal system l_i x_{i−1} + d_i x_i + u_i x_{i+1} = r_i (indices mod n),
/// solved by the Thomas algorithm with a Sherman–Morrison correction for the corners.
#[derive(Debug, Clone)]
struct CyclicTridiagonal {
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The modified diagonal (corner-corrected) and its forward-eliminated pivots.
    pivots: Vec<f64>,
    gamma: f64,
    /// The solution of the corrected system with the Sherman–Morrison vector, and its factor.
    z: Vec<f64>,
    factor_den: f64,
}

impl CyclicTridiagonal {
    fn new(lower: &[f64], diag: &[f64], upper: &[f64]) -> CyclicTridiagonal {
        let n = diag.len();
        let gamma = -diag[0];
        let mut d = diag.to_vec();
        d[0] -= gamma;
        d[n - 1] -= lower[0] * upper[n - 1] / gamma;
        let mut pivots = vec![0.0; n];
        pivots[0] = d[0];
        for i in 1..n {
            pivots[i] = d[i] - lower[i] * upper[i - 1] / pivots[i - 1];
        }
        let mut s = CyclicTridiagonal {
            lower: lower.to_vec(),
            upper: upper.to_vec(),
            pivots,
            gamma,
            z: vec![],
            factor_den: 0.0,
        };
        let mut u = vec![0.0; n];
        u[0] = gamma;
        u[n - 1] = upper[n - 1];
        s.z = s.thomas(&u);
        s.factor_den = 1.0 + s.z[0] + lower[0] * s.z[n - 1] / gamma;
        s
    }

    fn thomas(&self, r: &[f64]) -> Vec<f64> {
        let n = r.len();
        let mut y = vec![0.0; n];
        y[0] = r[0];
        for i in 1..n {
            y[i] = r[i] - self.lower[i] * y[i - 1] / self.pivots[i - 1];
        }
        let mut x = vec![0.0; n];
        x[n - 1] = y[n - 1] / self.pivots[n - 1];
        for i in (0..n - 1).rev() {
            x[i] = (y[i] - self.upper[i] * x[i + 1]) / self.pivots[i];
        }
        x
    }

    fn solve(&self, r: &[f64]) -> Vec<f64> {
        let n = r.len();
        let mut y = self.thomas(r);
        let v_y = y[0] + self.lower[0] * y[n - 1] / self.gamma;
        let f = v_y / self.factor_den;
        y.iter_mut().zip(&self.z).for_each(|(y, z)| *y -= f * z);
        y
    }
}
