//! P-bifurcation boundaries located along a line of points, with 95 % confidence intervals.
//!
//! The seed reads the P-bifurcation from the sign of ∂²p/∂φ² at φ = 0 (ch. 3.2.3; its fig. 2.7a,
//! 3.3a, 3.7a and 4.7 draw the boundaries where the sign changes). A sweep estimates that
//! curvature at grid points, each with a standard error; here the points of one line (a 1-D sweep,
//! or the cells of an n-D grid along one axis, the other coordinates fixed) are read together to
//! say where the curvature crosses zero and how well that is known.
//!
//! ## Method ([`METHOD`], justified in docs/boundaries.md)
//!
//! 1. Points whose position, curvature or variance is not finite (or whose variance is not
//!    positive) are left out; the rest are ordered by position.
//! 2. Every change of the estimated curvature's sign between neighbours is a candidate. Sign
//!    changes separated only by points whose curvature is within `z` standard errors of zero
//!    belong to one group: noise can flip the sign there, so they are one event. A group with an
//!    even number of sign changes returns to its sign: [`Status::WithinNoise`], no number. A
//!    group with an odd number is one crossing.
//! 3. A crossing is fitted by generalized least squares, curvature = a + b (x − x̄), over the
//!    group's points and `half_window − 1` more on each side (four points for a single sign change
//!    away from the line's ends), with the points' full covariance matrix (correlated estimates,
//!    such as common random numbers give, are weighted as such).
//! 4. The fit's misfit χ²/dof, where it exceeds 1, scales the parameters' covariance (a local
//!    line that does not describe the points widens the interval; it never narrows it). Where
//!    the misfit rejects the line outright (χ² beyond its 99.9 % quantile: a kink or a jump
//!    between the points, not noise) and the bracket below is significant, the line is not used:
//!    [`Status::Bracketed`].
//! 5. The 95 % interval is Fieller's: the set of x where the fitted curvature's 95 % band
//!    contains zero, (a + b u)² ≤ z² Var(a + b u). It is a bounded interval when the slope is
//!    resolved (b² > z² Var b), and then holds the root −a/b, the estimate. Otherwise the set is
//!    unbounded: no estimate. If the two points that bracket the sign change are then both more
//!    than `z` SE from zero, the crossing lies between them whatever the profile does in between
//!    (each sign is wrong with probability below 2.5 %): [`Status::Bracketed`], the bracket as
//!    the interval. Else [`Status::Unbounded`], bounds ±∞.
//!
//! Positions are in the fit scale: a log axis is passed as log10 of its values, and the
//! estimate and bounds come back in that scale.
//!
//! ## Use
//!
//! ```
//! use ipva::boundary::{self, Line, Settings, Status};
//! use ipva::ensemble::pdf::PdfClass;
//! let x = [0.70, 0.75, 0.80, 0.85, 0.90];
//! let curvature = [-0.1729, -0.0707, 0.0038, 0.0838, 0.1469];
//! let se = [0.0079, 0.0076, 0.0073, 0.0070, 0.0066];
//! let covariance = boundary::diagonal(&se);
//! let class = [PdfClass::Monomodal, PdfClass::Monomodal, PdfClass::Undetermined, PdfClass::Bimodal, PdfClass::Bimodal];
//! let realizations = [10_000; 5];
//! let line = Line { x: &x, curvature: &curvature, covariance: &covariance, class: &class, realizations: &realizations };
//! let found = boundary::locate(&line, &Settings::default()).unwrap();
//! assert_eq!(found.len(), 1);
//! assert_eq!(found[0].status, Status::Located);
//! assert!(found[0].lower < 0.797 && 0.797 < found[0].upper);
//! ```

use nalgebra::{DMatrix, DVector};

use crate::ensemble::pdf::PdfClass;

pub mod sign;
pub mod surface;

pub use surface::{Field, GridCrossing, Pool};

/// The method's name, as the `method` column of `boundaries.parquet` records it.
pub const METHOD: &str = "gls-linear-fieller";

/// The two-sided 95 % quantile of the standard normal distribution.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// One line of points along one axis.
#[derive(Debug, Clone, Copy)]
pub struct Line<'a> {
    /// Axis positions in the fit scale (log10 of the value on a log axis); any order, distinct.
    pub x: &'a [f64],
    /// The curvature estimates ∂²p/∂φ² at φ = 0.
    pub curvature: &'a [f64],
    /// Their covariance, n × n, row-major: the diagonal is SE², the off-diagonal zero for
    /// independent streams.
    pub covariance: &'a [f64],
    /// Each point's PDF class (reported on either side of a crossing; not used in the fit).
    pub class: &'a [PdfClass],
    /// Each point's realizations (summed over the points a crossing uses).
    pub realizations: &'a [u64],
}

/// How crossings are grouped, fitted and bounded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The quantile of the interval and of the grouping test (1.96: 95 %).
    pub z: f64,
    /// Points on each side of a single sign change that its fit uses (2: four points).
    pub half_window: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings { z: Z_95, half_window: 2 }
    }
}

/// What could be said about a crossing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// An estimate inside a bounded 95 % interval.
    Located,
    /// The local line does not locate the crossing (its slope is not resolved, often because
    /// the curvature jumps between the points and the misfit inflates the fit's errors), but the
    /// two points around it are both significant: the interval is the bracket, no estimate.
    Bracketed,
    /// The local slope is not resolved: the interval is unbounded, and there is no estimate.
    Unbounded,
    /// The sign changes an even number of times between points within noise of zero, and
    /// returns: the curvature touches zero there, or noise flipped it; no number.
    WithinNoise,
    /// The points' covariance over the fit's window is not positive definite; no number.
    SingularCovariance,
}

impl Status {
    pub const ALL: [Status; 5] =
        [Status::Located, Status::Bracketed, Status::Unbounded, Status::WithinNoise, Status::SingularCovariance];

    pub fn name(self) -> &'static str {
        match self {
            Status::Located => "located",
            Status::Bracketed => "bracketed",
            Status::Unbounded => "unbounded",
            Status::WithinNoise => "within_noise",
            Status::SingularCovariance => "singular_covariance",
        }
    }
}

/// One group of sign changes along a line and what the fit says about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing {
    pub status: Status,
    /// Where the fitted curvature is zero (fit scale); NaN unless [`Status::Located`].
    pub estimate: f64,
    /// The 95 % interval (fit scale): the bracket when [`Status::Bracketed`], −∞/+∞ when
    /// [`Status::Unbounded`], NaN when there is no fit.
    pub lower: f64,
    pub upper: f64,
    /// The neighbouring points between which the sign changes (the outermost pair of a group).
    pub bracket: (f64, f64),
    /// The classes of the bracket's points, below and above.
    pub class_below: PdfClass,
    pub class_above: PdfClass,
    /// Whether the curvature goes from negative below to positive above.
    pub rising: bool,
    /// Sign changes in the group (odd for a crossing).
    pub sign_changes: usize,
    /// The points the fit used (the group's span when there is no fit) and their realizations.
    pub points_used: usize,
    pub realizations_used: u64,
    /// χ²/dof of the local fit; NaN when the fit has no degrees of freedom or there is none.
    pub misfit: f64,
    pub method: &'static str,
}

/// A line the estimator cannot read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BoundaryError {
    #[error("a line of {points} points was given {what} of length {len} (expected {expected})")]
    Length { points: usize, what: &'static str, len: usize, expected: usize },
    #[error("two points of a line sit at the same position {0}")]
    DuplicatePosition(f64),
    #[error("boundary settings out of range: {0}")]
    Settings(String),
}

/// The covariance matrix of independent estimates with these standard errors.
pub fn diagonal(se: &[f64]) -> Vec<f64> {
    let n = se.len();
    let mut v = vec![0.0; n * n];
    for (k, s) in se.iter().enumerate() {
        v[k * n + k] = s * s;
    }
    v
}

/// Every group of sign changes of the curvature along `line`, in order of position.
pub fn locate(line: &Line, settings: &Settings) -> Result<Vec<Crossing>, BoundaryError> {
    let n = line.x.len();
    let check = |what, len, expected| {
        if len == expected { Ok(()) } else { Err(BoundaryError::Length { points: n, what, len, expected }) }
    };
    check("curvatures", line.curvature.len(), n)?;
    check("a covariance", line.covariance.len(), n * n)?;
    check("classes", line.class.len(), n)?;
    check("realization counts", line.realizations.len(), n)?;
    if !(settings.z.is_finite() && settings.z > 0.0) || settings.half_window == 0 {
        return Err(BoundaryError::Settings(format!(
            "z = {} must be positive and finite, half_window = {} at least 1",
            settings.z, settings.half_window
        )));
    }
    let variance = |k: usize| line.covariance[k * n + k];
    let mut order: Vec<usize> = (0..n)
        .filter(|&k| {
            line.x[k].is_finite() && line.curvature[k].is_finite() && variance(k).is_finite() && variance(k) > 0.0
        })
        .collect();
    order.sort_by(|&a, &b| line.x[a].total_cmp(&line.x[b]));
    if let Some(w) = order.windows(2).find(|w| line.x[w[0]] == line.x[w[1]]) {
        return Err(BoundaryError::DuplicatePosition(line.x[w[0]]));
    }
    let c = |p: usize| line.curvature[order[p]];
    let positive = |p: usize| c(p) > 0.0;
    let significant = |p: usize| c(p).abs() > settings.z * variance(order[p]).sqrt();
    // A sign change at position p is between order[p] and order[p + 1].
    let changes: Vec<usize> = (0..order.len().saturating_sub(1)).filter(|&p| positive(p) != positive(p + 1)).collect();
    let mut groups: Vec<(usize, usize, usize)> = Vec::new(); // (first change, last change, count)
    for &p in &changes {
        match groups.last_mut() {
            Some((_, last, count)) if (*last + 1..=p).all(|q| !significant(q)) => {
                *last = p;
                *count += 1;
            }
            _ => groups.push((p, p, 1)),
        }
    }
    Ok(groups.into_iter().map(|(first, last, count)| crossing(line, &order, first, last, count, settings)).collect())
}

/// The report of one group of `count` sign changes from position `first` to `last` (indices into
/// `order`, the line's usable points by position).
fn crossing(line: &Line, order: &[usize], first: usize, last: usize, count: usize, settings: &Settings) -> Crossing {
    let (below, above) = (order[first], order[last + 1]);
    let window = if !count.is_multiple_of(2) {
        let lo = (first + 1).saturating_sub(settings.half_window);
        let hi = (last + settings.half_window).min(order.len() - 1);
        &order[lo..=hi]
    } else {
        &order[first..=last + 1]
    };
    let mut out = Crossing {
        status: Status::WithinNoise,
        estimate: f64::NAN,
        lower: f64::NAN,
        upper: f64::NAN,
        bracket: (line.x[below], line.x[above]),
        class_below: line.class[below],
        class_above: line.class[above],
        rising: line.curvature[below] < 0.0,
        sign_changes: count,
        points_used: window.len(),
        realizations_used: window.iter().map(|&k| line.realizations[k]).sum(),
        misfit: f64::NAN,
        method: METHOD,
    };
    if count.is_multiple_of(2) {
        return out;
    }
    let Some(fit) = LinearFit::new(line, window) else {
        out.status = Status::SingularCovariance;
        return out;
    };
    out.misfit = fit.misfit();
    let n = line.x.len();
    let significant = |k: usize| line.curvature[k].abs() > settings.z * line.covariance[k * n + k].sqrt();
    let bracketed = significant(below) && significant(above);
    if bracketed && fit.rejected() {
        (out.status, out.lower, out.upper) = (Status::Bracketed, out.bracket.0, out.bracket.1);
        return out;
    }
    match fit.fieller(settings.z) {
        Some((lower, upper)) => {
            out.status = Status::Located;
            out.estimate = fit.centre - fit.a / fit.b;
            out.lower = fit.centre + lower;
            out.upper = fit.centre + upper;
        }
        None => {
            (out.status, out.lower, out.upper) = if bracketed {
                (Status::Bracketed, out.bracket.0, out.bracket.1)
            } else {
                (Status::Unbounded, f64::NEG_INFINITY, f64::INFINITY)
            };
        }
    }
    out
}

/// The generalized least-squares line curvature = a + b (x − centre) through some points of a
/// line, with the parameters' covariance scaled by the misfit where it exceeds one. The same
/// fit with more columns in the design (nuisance terms beside 1 and x − centre) is the local
/// surface of [`surface`]: (a, b) are then the line's own intercept and slope.
#[derive(Debug, Clone, Copy)]
struct LinearFit {
    centre: f64,
    a: f64,
    b: f64,
    /// Covariance of (a, b): aa, ab, bb (scaled by max(1, χ²/dof)).
    s: [f64; 3],
    chi2: f64,
    dof: usize,
}

impl LinearFit {
    /// The fit over the points `window` (indices into the line); `None` when their covariance
    /// is not positive definite or the design is degenerate.
    fn new(line: &Line, window: &[usize]) -> Option<LinearFit> {
        let (n, m) = (line.x.len(), window.len());
        let centre = window.iter().map(|&k| line.x[k]).sum::<f64>() / m as f64;
        let v = DMatrix::from_fn(m, m, |i, j| {
            let (p, q) = (window[i], window[j]);
            0.5 * (line.covariance[p * n + q] + line.covariance[q * n + p])
        });
        let design = DMatrix::from_fn(m, 2, |i, j| if j == 0 { 1.0 } else { line.x[window[i]] - centre });
        let y = DVector::from_iterator(m, window.iter().map(|&k| line.curvature[k]));
        LinearFit::gls(centre, &design, &y, v)
    }

    /// The GLS fit of `y` (covariance `v`) on `design`, whose first two columns are 1 and
    /// x − centre; `None` when `v` is not positive definite, the design is degenerate or has
    /// more columns than points.
    fn gls(centre: f64, design: &DMatrix<f64>, y: &DVector<f64>, v: DMatrix<f64>) -> Option<LinearFit> {
        let (m, p) = design.shape();
        if m < p || p < 2 || v.iter().any(|e| !e.is_finite()) {
            return None;
        }
        let chol = v.cholesky()?;
        let vinv_design = chol.solve(design);
        let vinv_y = chol.solve(y);
        let normal = design.transpose() * &vinv_design;
        let information = normal.try_inverse()?;
        let beta = &information * (design.transpose() * &vinv_y);
        let residual = y - design * &beta;
        let chi2 = residual.dot(&chol.solve(&residual));
        let dof = m - p;
        let scale = if dof > 0 { (chi2 / dof as f64).max(1.0) } else { 1.0 };
        let s = [information[(0, 0)] * scale, information[(0, 1)] * scale, information[(1, 1)] * scale];
        let fit = LinearFit { centre, a: beta[0], b: beta[1], s, chi2, dof };
        (fit.a.is_finite() && fit.b.is_finite() && s.iter().all(|e| e.is_finite())).then_some(fit)
    }

    /// Whether χ² exceeds its 99.9 % quantile: the line is wrong, not noisy.
    fn rejected(&self) -> bool {
        chi2_rejects(self.chi2, self.dof)
    }

    fn misfit(&self) -> f64 {
        if self.dof > 0 { self.chi2 / self.dof as f64 } else { f64::NAN }
    }

    /// Fieller's set {u : (a + b u)² ≤ z² (s_aa + 2 u s_ab + u² s_bb)} relative to the centre,
    /// when it is a bounded interval (the slope resolved: b² > z² s_bb).
    fn fieller(&self, z: f64) -> Option<(f64, f64)> {
        let z2 = z * z;
        let [saa, sab, sbb] = self.s;
        let qa = self.b * self.b - z2 * sbb;
        let qb = self.a * self.b - z2 * sab;
        let qc = self.a * self.a - z2 * saa;
        if qa <= 0.0 {
            return None;
        }
        // Non-negative whenever qa > 0 (Cauchy–Schwarz); clamped against rounding.
        let root = (qb * qb - qa * qc).max(0.0).sqrt();
        Some(((-qb - root) / qa, (-qb + root) / qa))
    }
}

/// Whether `chi2` exceeds the 99.9 % quantile of the χ² law with `dof` degrees of freedom
/// (tabulated to 10, Wilson–Hilferty beyond, within 0.2 % there): the fitted form is wrong,
/// not noisy. Never with no degrees of freedom.
pub(crate) fn chi2_rejects(chi2: f64, dof: usize) -> bool {
    const Q999: [f64; 10] = [10.828, 13.816, 16.266, 18.467, 20.515, 22.458, 24.322, 26.124, 27.877, 29.588];
    let quantile = match dof {
        0 => return false,
        k @ 1..=10 => Q999[k - 1],
        k => {
            let h = 2.0 / (9.0 * k as f64);
            k as f64 * (1.0 - h + 3.090_232 * h.sqrt()).powi(3)
        }
    };
    chi2 > quantile
}

#[cfg(test)]
mod tests;
