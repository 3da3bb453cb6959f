//! Limit-point curves in a two-parameter plane (eq. 2.17, fig. 2.7, fig. 4.6).
//!
//! Eq. 2.17 appends det ∂h/∂z = 0 to h(z; λ, γ) = 0 and continues the pair in arc length.
//! Because the limit point sits on the trivial branch (φ0 = 0, the seed's own substitution
//! after eq. 2.17), the moments are eliminated here: F(λ, γ) = det J_z at the trivial solution
//! of h(·; λ, γ) = 0 (solved by Newton, warm-started from the previous point), and the curve
//! F = 0 is traced by pseudo-arc-length continuation in the plane, in coordinates scaled by the
//! box so that λ and γ of different magnitudes step alike. The curve is found by scanning
//! F along a few lines γ = const for sign changes; every curve found is traced both ways until
//! it leaves the box, closes, or the trivial solution stops existing.

use std::cell::RefCell;

use nalgebra::{DVector, Matrix2, Vector2};

use super::continuation::{self, ContinuationSettings};
use super::{MomentError, MomentSystem, check_model, trivial_solution};
use crate::model::ParamSet;

/// How to search and trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveSettings {
    /// The box: λ (x) and γ (y) ranges.
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// Arc-length step in box-scaled units (the box is the unit square).
    pub step: f64,
    /// Points per direction at most.
    pub max_points: usize,
    /// Samples on each scan line and number of scan lines (the base γ first).
    pub scan: usize,
    pub levels: usize,
}

impl Default for CurveSettings {
    fn default() -> Self {
        CurveSettings { x_range: (0.0, 1.0), y_range: (0.0, 1.0), step: 0.01, max_points: 400, scan: 40, levels: 5 }
    }
}

/// One point of a limit-point curve, with the trivial-branch moments there (φ0 = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    pub x: f64,
    pub y: f64,
    pub z: DVector<f64>,
}

/// A polyline of limit points in the (x, y) plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub x_name: &'static str,
    pub y_name: &'static str,
    pub points: Vec<CurvePoint>,
    /// Why each end stopped (start end, finish end).
    pub ends: (String, String),
}

struct Plane {
    base: ParamSet,
    x: &'static str,
    y: &'static str,
    s: CurveSettings,
    warm: RefCell<Option<DVector<f64>>>,
}

impl Plane {
    fn unscale(&self, p: Vector2<f64>) -> (f64, f64) {
        let (x0, x1) = self.s.x_range;
        let (y0, y1) = self.s.y_range;
        (x0 + p[0] * (x1 - x0), y0 + p[1] * (y1 - y0))
    }

    fn inside(&self, p: Vector2<f64>) -> bool {
        (0.0..=1.0).contains(&p[0]) && (0.0..=1.0).contains(&p[1])
    }

    /// F and the trivial solution at a scaled point.
    fn eval(&self, p: Vector2<f64>) -> Result<(f64, DVector<f64>), MomentError> {
        let (x, y) = self.unscale(p);
        let mut params = self.base.clone();
        params.set(self.y, y)?;
        let sys = MomentSystem::new(&params, self.x)?;
        let s = ContinuationSettings::default();
        let warm = self.warm.borrow().clone();
        let z = match trivial_solution(&sys, x, warm.as_ref(), &s) {
            Ok(z) => z,
            Err(_) => trivial_solution(&sys, x, None, &s)?,
        };
        let det = continuation::det_jz(&sys, &z, x)?;
        *self.warm.borrow_mut() = Some(z.clone());
        Ok((det, z))
    }

    fn f(&self, p: Vector2<f64>) -> Result<f64, MomentError> {
        Ok(self.eval(p)?.0)
    }

    fn gradient(&self, p: Vector2<f64>) -> Result<Vector2<f64>, MomentError> {
        let h = 1e-5;
        let dx = (self.f(p + Vector2::new(h, 0.0))? - self.f(p - Vector2::new(h, 0.0))?) / (2.0 * h);
        let dy = (self.f(p + Vector2::new(0.0, h))? - self.f(p - Vector2::new(0.0, h))?) / (2.0 * h);
        Ok(Vector2::new(dx, dy))
    }

    /// Roots of F on the scan line at scaled height `v`.
    fn scan(&self, v: f64) -> Vec<Vector2<f64>> {
        let n = self.s.scan.max(2);
        let at = |k: usize| Vector2::new(k as f64 / n as f64, v);
        let mut roots = Vec::new();
        let mut prev: Option<(Vector2<f64>, f64)> = None;
        for k in 0..=n {
            let p = at(k);
            let Ok(fp) = self.f(p) else {
                prev = None;
                continue;
            };
            if let Some((a, fa)) = prev
                && fa.signum() != fp.signum()
                && let Some(r) = self.bisect(a, fa, p)
            {
                roots.push(r);
            }
            prev = Some((p, fp));
        }
        roots
    }

    fn bisect(&self, mut a: Vector2<f64>, fa: f64, mut b: Vector2<f64>) -> Option<Vector2<f64>> {
        for _ in 0..40 {
            let m = (a + b) * 0.5;
            let fm = self.f(m).ok()?;
            if fm.signum() == fa.signum() {
                a = m;
            } else {
                b = m;
            }
        }
        Some((a + b) * 0.5)
    }

    /// Newton on F(p) = 0, tᵀ(p − p0) = σ.
    fn correct(&self, p0: Vector2<f64>, t: Vector2<f64>, sigma: f64) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let mut p = p0 + t * sigma;
        for _ in 0..12 {
            let fp = self.f(p).ok()?;
            let g = self.gradient(p).ok()?;
            let j = Matrix2::new(g[0], g[1], t[0], t[1]);
            let rhs = Vector2::new(-fp, sigma - t.dot(&(p - p0)));
            let dp = j.lu().solve(&rhs)?;
            p += dp;
            // F carries the finite-difference noise of J_z (~1e-9 relative), so a root is
            // located to ~1e-8 of the box at best.
            if dp.amax() < 1e-8 {
                return Some((p, g));
            }
        }
        None
    }

    /// Trace from a root along ±(the tangent); returns the points after the root.
    fn trace(&self, root: Vector2<f64>, sign: f64, start: &[Vector2<f64>]) -> (Vec<Vector2<f64>>, String) {
        let perp = |g: Vector2<f64>| Vector2::new(-g[1], g[0]).normalize();
        let Ok(g) = self.gradient(root) else {
            return (Vec::new(), "no gradient at the root".into());
        };
        let mut t = perp(g) * sign;
        let (mut p, mut out, mut step) = (root, Vec::new(), self.s.step);
        while out.len() < self.s.max_points {
            match self.correct(p, t, step) {
                Some((next, g)) => {
                    if !self.inside(next) {
                        return (out, "left the box".into());
                    }
                    if out.len() > 3 && start.iter().any(|q| (q - next).norm() < 0.5 * step) {
                        return (out, "closed".into());
                    }
                    let nt = perp(g);
                    t = if nt.dot(&t) < 0.0 { -nt } else { nt };
                    p = next;
                    out.push(next);
                    step = (step * 1.2).min(self.s.step * 3.0);
                }
                None => {
                    step *= 0.5;
                    if step < 1e-5 {
                        return (out, "the trivial solution or the corrector failed".into());
                    }
                }
            }
        }
        (out, "max_points reached".into())
    }
}

/// The limit-point curves det J_z = 0 (eq. 2.17) of the trivial branch in the plane of the
/// parameters `x` (λ) and `y` (γ), inside the box of `s`. The other parameters are `params`.
pub fn limit_curves(params: &ParamSet, x: &str, y: &str, s: &CurveSettings) -> Result<Vec<Curve>, MomentError> {
    check_model(params)?;
    let (xn, yn) = (params.spec(x)?.name, params.spec(y)?.name);
    if xn == yn {
        return Err(MomentError::Range {
            param: y.to_string(),
            message: format!("the two parameters of the plane must differ (both are `{xn}`)"),
        });
    }
    for (name, (a, b)) in [(xn, s.x_range), (yn, s.y_range)] {
        super::check_range(name, a, b)?;
    }
    let plane = Plane { base: params.clone(), x: xn, y: yn, s: *s, warm: RefCell::new(None) };
    let (y0, y1) = s.y_range;
    let base_level = ((params.get(yn) - y0) / (y1 - y0)).clamp(0.0, 1.0);
    let levels = s.levels.max(1);
    let heights = std::iter::once(base_level).chain((0..levels).map(|k| (k as f64 + 0.5) / levels as f64));
    let mut curves: Vec<Curve> = Vec::new();
    let mut traced: Vec<Vec<Vector2<f64>>> = Vec::new();
    for v in heights {
        for root in plane.scan(v) {
            let known = traced.iter().any(|c| c.iter().any(|q| (q - root).norm() < 3.0 * s.step));
            if known {
                continue;
            }
            let (back, why_back) = plane.trace(root, -1.0, &[root]);
            let (fwd, why_fwd) = plane.trace(root, 1.0, &back.iter().rev().copied().chain([root]).collect::<Vec<_>>());
            let poly: Vec<Vector2<f64>> = back.into_iter().rev().chain([root]).chain(fwd).collect();
            let mut points = Vec::with_capacity(poly.len());
            for p in &poly {
                let (xv, yv) = plane.unscale(*p);
                let z = plane.eval(*p)?.1;
                points.push(CurvePoint { x: xv, y: yv, z });
            }
            traced.push(poly);
            if points.len() < 2 {
                // A sign change that cannot be followed (e.g. at the edge of a range).
                continue;
            }
            curves.push(Curve { x_name: xn, y_name: yn, points, ends: (why_back, why_fwd) });
        }
    }
    Ok(curves)
}
