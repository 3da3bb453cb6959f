//! The marginal density of the wrapped pendulum angle φ = Φ + ϕ: the slow density of Φ
//! (`super::fokker_planck`) convolved with the fast Gaussian angle fluctuation ϕ, of variance
//! σ²(Φ), wrapped to the circle; and the same functionals of it that the Monte Carlo reports
//! (`ensemble::pdf`): the curvature fit on |φ| < w, the density at 0, E[cos φ], E[cos 2φ].

use std::f64::consts::PI;

/// Cell masses of Φ and the fast angle variance at each cell centre.
#[derive(Debug, Clone, PartialEq)]
pub struct AngleDensity {
    centres: Vec<f64>,
    masses: Vec<f64>,
    variances: Vec<f64>,
}

/// Images ±2π, ±4π of each Gaussian: enough for σ up to about 1.5 rad.
const IMAGES: [f64; 5] = [-4.0 * PI, -2.0 * PI, 0.0, 2.0 * PI, 4.0 * PI];

impl AngleDensity {
    /// `density` is the cell density of Φ (Σ density · width = 1) on `centres`.
    pub fn new(centres: Vec<f64>, density: &[f64], width: f64, variances: Vec<f64>) -> AngleDensity {
        let masses = density.iter().map(|p| p * width).collect();
        AngleDensity { centres, masses, variances }
    }

    /// p(φ) at one angle.
    pub fn at(&self, phi: f64) -> f64 {
        let mut sum = 0.0;
        for ((&c, &m), &s2) in self.centres.iter().zip(&self.masses).zip(&self.variances) {
            if m < 1e-14 {
                continue;
            }
            let norm = m / (2.0 * PI * s2).sqrt();
            for image in IMAGES {
                let x = phi - c + image;
                sum += norm * (-0.5 * x * x / s2).exp();
            }
        }
        sum
    }

    /// E[cos nφ] = Σ mass cos(nΦ) e^{−n²σ²/2}.
    pub fn harmonic(&self, n: f64) -> f64 {
        self.centres
            .iter()
            .zip(&self.masses)
            .zip(&self.variances)
            .map(|((&c, &m), &s2)| m * (n * c).cos() * (-0.5 * n * n * s2).exp())
            .sum()
    }

    /// The kernel means E[1{|φ|<w}] and E[(φ² − w²/3) 1{|φ|<w}] of `ensemble::pdf`, by
    /// Simpson's rule on 161 points.
    pub fn curvature_kernels(&self, window: f64) -> (f64, f64) {
        let n = 160;
        let h = 2.0 * window / n as f64;
        let (mut k0, mut k2) = (0.0, 0.0);
        for i in 0..=n {
            let phi = -window + i as f64 * h;
            let w = super::simpson_weight(i, n, h);
            let p = self.at(phi);
            k0 += w * p;
            k2 += w * p * (phi * phi - window * window / 3.0);
        }
        (k0, k2)
    }

    /// The angles of the local maxima of p(φ) on a grid of `points` over [−π, π), ignoring
    /// maxima below 2 % of the highest (numerical ripples in the tails).
    pub fn peaks(&self, points: usize) -> Vec<f64> {
        let step = 2.0 * PI / points as f64;
        let values: Vec<f64> = (0..points).map(|i| self.at(-PI + i as f64 * step)).collect();
        let top = values.iter().copied().fold(0.0, f64::max);
        (0..points)
            .filter(|&i| {
                let (prev, next) = (values[(i + points - 1) % points], values[(i + 1) % points]);
                values[i] > prev && values[i] >= next && values[i] > 0.02 * top
            })
            .map(|i| -PI + i as f64 * step)
            .collect()
    }
}
