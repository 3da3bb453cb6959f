//! The marginal PDF of the wrapped pendulum angle and its shape class.
//!
//! The seed reads P-bifurcation from the sign of ∂²p/∂φ² at φ = 0 (ch. 3.2.3): negative is
//! monomodal, positive bimodal, and near zero with rotation the flat PDF of region I (fig. 3.7a).
//! Here the curvature is the least-squares fit p(φ) ≈ b₀ + c (φ² − w²/3) on |φ| < w. Because
//! 1 and φ² − w²/3 are orthogonal on [−w, w], the fit is a linear functional of the density,
//!
//! ```text
//! c = 45/(8 w⁵) · E[(φ² − w²/3) 1{|φ|<w}],    b₀ = E[1{|φ|<w}] / (2w),
//! ```
//!
//! i.e. a stationary mean like any other. Its standard error therefore comes from the spread
//! of the per-realization time averages, which are independent — unlike histogram bins, whose
//! counts are correlated in time and would give a far too small error.
//!
//! The fit may instead be weighted by the biweight K(φ) = (1 − φ²/w²)² on |φ| < w
//! ([`KernelShape::Biweight`]), which is continuous with its first derivative at ±w. Then
//! 1 and φ² − w²/7 are the K-orthogonal pair, ∫K = 16w/15, ∫K (φ² − w²/7)² = 64w⁵/2205, and
//!
//! ```text
//! c = 2205/(64 w⁵) · E[K(φ) (φ² − w²/7)],    b₀ = E[K(φ)] / (16w/15).
//! ```
//!
//! Both fits estimate p″(0)/2 up to terms of order w² p⁗(0) (docs/common-noise.md gives each
//! one's offset on the exact model). Under common random numbers the biweight's estimates at
//! neighbouring parameters move together more closely: a realization's time average no longer
//! jumps when its path crosses ±w.

/// The observation channels whose means give the curvature fit and the flatness test: the
/// fit's two kernels, and the first two circular moments E[cos φ], E[cos 2φ] (both zero for the
/// uniform PDF of a rotating pendulum, and far from zero for any PDF with peaks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvatureKernel {
    window: f64,
    shape: KernelShape,
    /// w², and the fit's centre: w²/3 (indicator) or w²/7 (biweight), computed once here
    /// rather than at every observation (the same operations, so the same bits).
    window_sq: f64,
    centre: f64,
}

/// The weight of the curvature fit over |φ| < w.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum KernelShape {
    /// Unweighted least squares: the indicator 1{|φ| < w}, discontinuous at ±w.
    #[default]
    Indicator,
    /// Weighted by (1 − φ²/w²)², which vanishes with its first derivative at ±w.
    Biweight,
}

impl KernelShape {
    pub const ALL: [KernelShape; 2] = [KernelShape::Indicator, KernelShape::Biweight];

    /// The name in a spec (`curvature_kernel = "biweight"`) and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            KernelShape::Indicator => "indicator",
            KernelShape::Biweight => "biweight",
        }
    }

    pub fn from_name(name: &str) -> Option<KernelShape> {
        KernelShape::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl CurvatureKernel {
    pub const CHANNELS: [&'static str; 4] = ["curvature_k0", "curvature_k2", "cos_phi", "cos_2phi"];

    /// The slots of the channel buffer the kernels use: the last four.
    pub const SLOTS: [usize; 4] = [
        crate::model::MAX_CHANNELS - 4,
        crate::model::MAX_CHANNELS - 3,
        crate::model::MAX_CHANNELS - 2,
        crate::model::MAX_CHANNELS - 1,
    ];

    pub fn new(window: f64, shape: KernelShape) -> CurvatureKernel {
        let centre = match shape {
            KernelShape::Indicator => window * window / 3.0,
            KernelShape::Biweight => window * window / 7.0,
        };
        CurvatureKernel { window, shape, window_sq: window * window, centre }
    }

    pub fn window(&self) -> f64 {
        self.window
    }

    pub fn shape(&self) -> KernelShape {
        self.shape
    }

    /// The four kernel terms of L lanes at angles `phi`, whose cosines `cos` the drift has
    /// already computed (`Deriv::angle_cos`), in the order of [`CurvatureKernel::CHANNELS`]:
    /// `terms[j][l]` is term j of lane l. The shape is matched once, outside the lanes: matched
    /// per lane, the compiler computed both shapes (two vector divisions) and blended them.
    #[inline(always)]
    pub fn lane_terms<const L: usize>(&self, phi: &[f64; L], cos: &[f64; L]) -> [[f64; L]; 4] {
        match self.shape {
            KernelShape::Indicator => lanes(phi, cos, |phi| self.indicator_terms(phi)),
            KernelShape::Biweight => lanes(phi, cos, |phi| self.biweight_terms(phi)),
        }
    }

    /// The fit's two terms at `phi`: the weight K(φ) and K(φ) (φ² − centre), whose means give
    /// the fitted level and curvature ([`CurvatureKernel::fit`]).
    #[inline(always)]
    pub fn fit_terms(&self, phi: f64) -> [f64; 2] {
        match self.shape {
            KernelShape::Indicator => self.indicator_terms(phi),
            KernelShape::Biweight => self.biweight_terms(phi),
        }
    }

    /// The indicator's terms 1{|φ| < w} and 1{|φ| < w} (φ² − w²/3).
    #[inline(always)]
    fn indicator_terms(&self, phi: f64) -> [f64; 2] {
        let inside = if phi.abs() < self.window { 1.0 } else { 0.0 };
        [inside, inside * (phi * phi - self.centre)]
    }

    /// The biweight's terms K(φ) = (1 − φ²/w²)² on |φ| < w and K(φ) (φ² − w²/7).
    #[inline(always)]
    fn biweight_terms(&self, phi: f64) -> [f64; 2] {
        let inside = if phi.abs() < self.window { 1.0 } else { 0.0 };
        let u = 1.0 - phi * phi / self.window_sq;
        let weight = inside * u * u;
        [weight, weight * (phi * phi - self.centre)]
    }

    /// The fitted curvature c of p ≈ b₀ + c (φ² − centre) and the fitted density at 0,
    /// b₀ − c · centre, from the means of the two fit terms. Both are linear in the means, so
    /// `fit(0, se(k2)).0` is the SE of c.
    pub fn fit(&self, k0: f64, k2: f64) -> (f64, f64) {
        let w = self.window;
        match self.shape {
            KernelShape::Indicator => {
                let c = k2 * (45.0 / (8.0 * w.powi(5)));
                (c, k0 / (2.0 * w) - c * w * w / 3.0)
            }
            KernelShape::Biweight => {
                let c = k2 * (2205.0 / (64.0 * w.powi(5)));
                (c, k0 / (16.0 * w / 15.0) - c * w * w / 7.0)
            }
        }
    }
}

/// [`CurvatureKernel::lane_terms`] with the fit's terms `fit` of one shape.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn lanes<const L: usize>(phi: &[f64; L], cos: &[f64; L], fit: impl Fn(f64) -> [f64; 2]) -> [[f64; L]; 4] {
    let mut terms = [[0.0f64; L]; 4];
    for l in 0..L {
        let [k0, k2] = fit(phi[l]);
        terms[0][l] = k0;
        terms[1][l] = k2;
        terms[2][l] = cos[l];
        terms[3][l] = 2.0 * cos[l] * cos[l] - 1.0;
    }
    terms
}

/// The shape of the marginal PDF of φ around φ = 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PdfClass {
    /// Curvature at 0 significantly negative: one peak at φ = 0.
    Monomodal,
    /// Curvature at 0 significantly positive: a dip at 0 between two peaks.
    Bimodal,
    /// Most realizations rotate and the PDF is flat over the circle (region I of fig. 3.7a).
    RotationFlat,
    /// The curvature is not distinguishable from zero with this many samples.
    Undetermined,
}

impl PdfClass {
    pub fn name(self) -> &'static str {
        match self {
            PdfClass::Monomodal => "monomodal",
            PdfClass::Bimodal => "bimodal",
            PdfClass::RotationFlat => "rotation-flat",
            PdfClass::Undetermined => "undetermined",
        }
    }

    /// The class as a small integer, the same in every file (`class_code` in the points and
    /// the map): 0 monomodal, 1 bimodal, 2 rotation-flat, −1 undetermined (or a name ipva
    /// does not know).
    pub fn code_of(name: &str) -> i8 {
        PdfClass::from_name(name).map_or(-1, PdfClass::code)
    }

    /// This class's code (see [`PdfClass::code_of`]).
    pub fn code(self) -> i8 {
        match self {
            PdfClass::Monomodal => 0,
            PdfClass::Bimodal => 1,
            PdfClass::RotationFlat => 2,
            PdfClass::Undetermined => -1,
        }
    }

    pub fn from_name(name: &str) -> Option<PdfClass> {
        [PdfClass::Monomodal, PdfClass::Bimodal, PdfClass::RotationFlat, PdfClass::Undetermined]
            .into_iter()
            .find(|c| c.name() == name)
    }
}

/// How the class is decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassRule {
    /// A curvature counts as nonzero beyond this many standard errors.
    pub significance: f64,
    /// "Flat": |E[cos φ]| and |E[cos 2φ]| both below this (0 for the uniform PDF; a wrapped
    /// Gaussian of width 1.3 rad already has E[cos φ] = 0.43).
    pub flat_harmonic: f64,
    /// "Rotating": at least this fraction of realizations made a full turn.
    pub rotating_fraction: f64,
}

impl Default for ClassRule {
    fn default() -> Self {
        ClassRule { significance: 3.0, flat_harmonic: 0.1, rotating_fraction: 0.5 }
    }
}

/// The curvature estimate at φ = 0 and the class it implies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curvature {
    /// ∂²p/∂φ² at 0 (twice the fitted c), with its standard error.
    pub second_derivative: f64,
    pub second_derivative_se: f64,
    /// The fitted density at φ = 0.
    pub density_at_zero: f64,
    pub class: PdfClass,
}

/// Curvature and class from the kernel means (k0, k2) with their SEs, the circular moments
/// (E[cos φ], E[cos 2φ]), and the fraction of realizations that made a full turn.
pub fn classify(
    kernel: &CurvatureKernel,
    k0: (f64, f64),
    k2: (f64, f64),
    harmonics: (f64, f64),
    full_turn_fraction: f64,
    rule: &ClassRule,
) -> Curvature {
    let (c, density_at_zero) = kernel.fit(k0.0, k2.0);
    let c_se = kernel.fit(0.0, k2.1).0;
    let flat = harmonics.0.abs() < rule.flat_harmonic && harmonics.1.abs() < rule.flat_harmonic;
    let class = if !(c.is_finite() && c_se.is_finite()) {
        PdfClass::Undetermined
    } else if full_turn_fraction >= rule.rotating_fraction && flat {
        // Region I before the curvature's sign: its "∂²p/∂φ² ≈ 0" is a statement of size. A
        // rotating pendulum passes φ = 0 fastest, so its density always dips there and the
        // dip is resolved once n is large enough; the shape-first order would make this label
        // depend on n (results/REPRODUCTION.md, "Rotation-flat cells whose curvature is decided").
        PdfClass::RotationFlat
    } else if c > rule.significance * c_se {
        PdfClass::Bimodal
    } else if c < -rule.significance * c_se {
        PdfClass::Monomodal
    } else {
        PdfClass::Undetermined
    };
    Curvature { second_derivative: 2.0 * c, second_derivative_se: 2.0 * c_se, density_at_zero, class }
}

/// Whether the class of a sequential point is decided at `rule.significance` (z): either the
/// PDF is flat with rotation beyond doubt — the full-turn fraction's lower bound at least
/// `rotating_fraction` and both circular moments' upper bounds below `flat_harmonic` — or
/// flatness is excluded beyond doubt (one bound on the other side) and the curvature at 0 is
/// more than z standard errors from zero. Between the two the point needs more realizations:
/// the rotation-flat label is decided from its own statistics, not from point estimates.
///
/// The full-turn fraction's SE is the Agresti–Coull one, (k + 2)/(n + 4), which stays
/// positive when no realization, or every one, rotates.
pub fn decided(curvature: &Curvature, stats: &super::EnsembleStats, rule: &ClassRule) -> bool {
    let (flat, not_flat) = flatness(stats, rule);
    let (c, se) = (curvature.second_derivative, curvature.second_derivative_se);
    flat || (not_flat && c.is_finite() && se.is_finite() && c.abs() > rule.significance * se)
}

/// Whether the rotation-flat label is excluded beyond doubt at `rule.significance` (the
/// class then rests on the curvature alone; see [`decided`]).
pub fn flat_excluded(stats: &super::EnsembleStats, rule: &ClassRule) -> bool {
    flatness(stats, rule).1
}

/// (flat beyond doubt, flat excluded beyond doubt), as [`decided`] describes.
fn flatness(stats: &super::EnsembleStats, rule: &ClassRule) -> (bool, bool) {
    let z = rule.significance;
    let n = stats.valid as f64;
    let turned = stats.full_turn_fraction * n;
    let p = (turned + 2.0) / (n + 4.0);
    let turn_se = (p * (1.0 - p) / (n + 4.0)).sqrt();
    let f = stats.full_turn_fraction;
    let harmonics = [stats.channel("cos_phi"), stats.channel("cos_2phi")];
    let flat = f - z * turn_se >= rule.rotating_fraction
        && harmonics.iter().all(|(m, se)| m.abs() + z * se < rule.flat_harmonic);
    let not_flat = f + z * turn_se < rule.rotating_fraction
        || harmonics.iter().any(|(m, se)| m.abs() - z * se >= rule.flat_harmonic);
    (flat, not_flat)
}

/// The density of each histogram bin (counts / (total · bin width)), integrating to one.
pub fn density(histogram: &[u64]) -> Vec<f64> {
    let total: u64 = histogram.iter().sum();
    let width = 2.0 * std::f64::consts::PI / histogram.len() as f64;
    histogram.iter().map(|&c| c as f64 / (total as f64 * width)).collect()
}

/// Bin centres over [−π, π).
pub fn bin_centres(bins: usize) -> Vec<f64> {
    let width = 2.0 * std::f64::consts::PI / bins as f64;
    (0..bins).map(|i| -std::f64::consts::PI + (i as f64 + 0.5) * width).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact kernel means for p(φ) = a + c φ² recover c and p(0) = a.
    #[test]
    fn fit_recovers_a_quadratic_density() {
        let (w, a, c) = (0.4f64, 0.3, -0.25);
        let kernel = CurvatureKernel::new(w, KernelShape::Indicator);
        // E[1{|φ|<w}] = 2aw + 2cw³/3; E[(φ² − w²/3) 1] = c · 8w⁵/45.
        let k0 = 2.0 * a * w + 2.0 * c * w.powi(3) / 3.0;
        let k2 = c * 8.0 * w.powi(5) / 45.0;
        let r = classify(&kernel, (k0, 1e-6), (k2, 1e-6), (0.5, 0.1), 0.0, &ClassRule::default());
        assert!((r.second_derivative - 2.0 * c).abs() < 1e-12);
        assert!((r.density_at_zero - a).abs() < 1e-12);
        assert_eq!(r.class, PdfClass::Monomodal);
        let uniform = (2.0 * w / (2.0 * std::f64::consts::PI), 1e-6);
        let flat = classify(&kernel, uniform, (1e-9, 1e-9), (0.01, -0.02), 0.9, &ClassRule::default());
        assert_eq!(flat.class, PdfClass::RotationFlat);
        // The same rotating, flat PDF with its shallow dip at 0 resolved (ch. 5 at ξe = 0.08:
        // 82 SE, harmonics 0.078 and −0.070) stays rotation-flat: region I is decided by size.
        let dip = classify(&kernel, uniform, (1e-6, 1e-8), (0.078, -0.070), 1.0, &ClassRule::default());
        assert_eq!(dip.class, PdfClass::RotationFlat);
        // Without rotation the dip is a bimodal PDF.
        let still = classify(&kernel, uniform, (1e-6, 1e-8), (0.078, -0.070), 0.2, &ClassRule::default());
        assert_eq!(still.class, PdfClass::Bimodal);
        // A wide monomodal PDF that rotates is not flat: its circular moment is large.
        let wide = classify(&kernel, uniform, (-1e-4, 1e-6), (0.43, 0.03), 0.9, &ClassRule::default());
        assert_eq!(wide.class, PdfClass::Monomodal);
        let noisy = classify(&kernel, (k0, 1e-3), (k2, 1.0), (0.5, 0.1), 0.0, &ClassRule::default());
        assert_eq!(noisy.class, PdfClass::Undetermined);
    }
}
