//! Newton's method and pseudo-arc-length continuation of h(z; λ) = 0 (eq. 2.14), with
//! detection of the points where det J_z changes sign (eq. 2.15–2.16) and branch switching
//! at a symmetric pitchfork.
//!
//! The seed integrates eq. 2.14 as a differential-algebraic system; here it is solved the
//! usual way, predictor along the tangent t of the solution curve and a Newton corrector on
//! the pseudo-arc-length condition tᵀ(x − x_k) = Δs, x = (z, λ), which is the discrete form
//! of the same equations. Jacobians are central finite differences (the residuals are smooth
//! and cheap; the tests check Newton's convergence with them).

use nalgebra::{DMatrix, DVector};

use super::MomentError;

/// A parametrized system of n equations in n unknowns.
pub trait ContinuationProblem {
    fn dim(&self) -> usize;
    /// h(z; λ), or an error (e.g. a parameter out of its range).
    fn residual(&self, z: &DVector<f64>, lambda: f64) -> Result<DVector<f64>, MomentError>;
}

/// Tolerances and step sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuationSettings {
    /// Initial, smallest and largest arc-length step.
    pub step: f64,
    pub min_step: f64,
    pub max_step: f64,
    /// Points on a branch at most.
    pub max_points: usize,
    /// Newton stops when the update's max-norm falls below `tol` (relative), or, after one
    /// step, when the residual's max-norm falls below `rtol` (near a singular point the update
    /// stalls at the finite-difference noise while the residual is already at rounding level).
    pub tol: f64,
    pub rtol: f64,
    pub max_iter: usize,
}

impl Default for ContinuationSettings {
    fn default() -> Self {
        ContinuationSettings {
            step: 0.01,
            min_step: 1e-6,
            max_step: 0.05,
            max_points: 400,
            tol: 1e-11,
            rtol: 1e-14,
            max_iter: 25,
        }
    }
}

/// ∂h/∂z and ∂h/∂λ by central differences (one-sided in λ at the edge of its range, e.g.
/// at ξ_e = 0).
pub fn jacobian(
    p: &dyn ContinuationProblem,
    z: &DVector<f64>,
    lambda: f64,
) -> Result<(DMatrix<f64>, DVector<f64>), MomentError> {
    let jz = jacobian_z(p, z, lambda)?;
    let h = 1e-6 * (1.0 + lambda.abs());
    let hl = match (p.residual(z, lambda + h), p.residual(z, lambda - h)) {
        (Ok(a), Ok(b)) => (a - b) / (2.0 * h),
        (Ok(a), Err(_)) => (a - p.residual(z, lambda)?) / h,
        (Err(_), Ok(b)) => (p.residual(z, lambda)? - b) / h,
        (Err(e), Err(_)) => return Err(e),
    };
    Ok((jz, hl))
}

/// ∂h/∂z by central differences.
pub fn jacobian_z(p: &dyn ContinuationProblem, z: &DVector<f64>, lambda: f64) -> Result<DMatrix<f64>, MomentError> {
    central_jacobian(z, p.dim(), 1e-6, |z| p.residual(z, lambda))
}

/// The `rows` × dim(x) Jacobian of `f` at `x` by central differences, column j with the step
/// `relative_step` · (1 + |x_j|) (the one finite-difference Jacobian of the moment method's
/// Newton solvers).
pub fn central_jacobian<E>(
    x: &DVector<f64>,
    rows: usize,
    relative_step: f64,
    mut f: impl FnMut(&DVector<f64>) -> Result<DVector<f64>, E>,
) -> Result<DMatrix<f64>, E> {
    let mut jacobian = DMatrix::zeros(rows, x.len());
    for j in 0..x.len() {
        let h = relative_step * (1.0 + x[j].abs());
        let (mut plus, mut minus) = (x.clone(), x.clone());
        plus[j] += h;
        minus[j] -= h;
        let col = (f(&plus)? - f(&minus)?) / (2.0 * h);
        jacobian.set_column(j, &col);
    }
    Ok(jacobian)
}

/// det ∂h/∂z, the limit-point test function of eq. 2.16.
pub fn det_jz(p: &dyn ContinuationProblem, z: &DVector<f64>, lambda: f64) -> Result<f64, MomentError> {
    Ok(jacobian_z(p, z, lambda)?.determinant())
}

/// Newton at fixed λ.
pub fn newton(
    p: &dyn ContinuationProblem,
    z0: &DVector<f64>,
    lambda: f64,
    s: &ContinuationSettings,
) -> Result<DVector<f64>, MomentError> {
    let mut z = z0.clone();
    for it in 0..s.max_iter {
        let r = p.residual(&z, lambda)?;
        if it > 0 && r.amax() < s.rtol {
            return Ok(z);
        }
        let jz = jacobian_z(p, &z, lambda)?;
        let dz = jz.lu().solve(&(-r)).ok_or(MomentError::Singular { lambda })?;
        z += &dz;
        if !z.iter().all(|x| x.is_finite()) {
            break;
        }
        if dz.amax() < s.tol * (1.0 + z.amax()) {
            return Ok(z);
        }
    }
    Err(MomentError::NoConvergence { lambda })
}

/// One point of a branch.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchPoint {
    pub z: DVector<f64>,
    pub lambda: f64,
    /// det ∂h/∂z at the point (its sign marks limit points, eq. 2.15–2.16).
    pub det: f64,
}

/// A traced branch: its points (the last one may be the first outside the region) and the
/// located sign changes of det J_z between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    pub points: Vec<BranchPoint>,
    pub singular: Vec<BranchPoint>,
    /// Why tracing stopped.
    pub stop: String,
}

fn join(z: &DVector<f64>, lambda: f64) -> DVector<f64> {
    let n = z.len();
    DVector::from_fn(n + 1, |i, _| if i < n { z[i] } else { lambda })
}

fn split(x: &DVector<f64>) -> (DVector<f64>, f64) {
    let n = x.len() - 1;
    (x.rows(0, n).into_owned(), x[n])
}

/// The unit tangent of the branch at x, oriented along `prev`: the null vector of
/// [J_z, h_λ] from the bordered system [J_z h_λ; prevᵀ] t = (0, 1).
fn tangent(p: &dyn ContinuationProblem, x: &DVector<f64>, prev: &DVector<f64>) -> Result<DVector<f64>, MomentError> {
    let (z, lambda) = split(x);
    let n = z.len();
    let (jz, hl) = jacobian(p, &z, lambda)?;
    let mut a = DMatrix::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n)).copy_from(&jz);
    a.view_mut((0, n), (n, 1)).copy_from(&hl);
    a.view_mut((n, 0), (1, n + 1)).copy_from(&prev.transpose());
    let mut rhs = DVector::zeros(n + 1);
    rhs[n] = 1.0;
    let t = a.lu().solve(&rhs).ok_or(MomentError::Singular { lambda })?;
    Ok(t.normalize())
}

/// Newton on h(z; λ) = 0, nᵀ(x − x0) = σ for x = (z, λ).
fn correct(
    p: &dyn ContinuationProblem,
    guess: &DVector<f64>,
    x0: &DVector<f64>,
    normal: &DVector<f64>,
    sigma: f64,
    s: &ContinuationSettings,
) -> Result<DVector<f64>, MomentError> {
    let mut x = guess.clone();
    let n = x.len() - 1;
    for it in 0..s.max_iter {
        let (z, lambda) = split(&x);
        let r = p.residual(&z, lambda)?;
        if it > 0 && r.amax() < s.rtol && (normal.dot(&(&x - x0)) - sigma).abs() < s.tol {
            return Ok(x);
        }
        let (jz, hl) = jacobian(p, &z, lambda)?;
        let mut a = DMatrix::zeros(n + 1, n + 1);
        a.view_mut((0, 0), (n, n)).copy_from(&jz);
        a.view_mut((0, n), (n, 1)).copy_from(&hl);
        a.view_mut((n, 0), (1, n + 1)).copy_from(&normal.transpose());
        let mut rhs = DVector::zeros(n + 1);
        rhs.rows_mut(0, n).copy_from(&(-r));
        rhs[n] = sigma - normal.dot(&(&x - x0));
        let dx = a.lu().solve(&rhs).ok_or(MomentError::Singular { lambda })?;
        x += &dx;
        if !x.iter().all(|v| v.is_finite()) {
            break;
        }
        if dx.amax() < s.tol * (1.0 + x.amax()) {
            return Ok(x);
        }
    }
    Err(MomentError::NoConvergence { lambda: x[n] })
}

fn point(p: &dyn ContinuationProblem, x: &DVector<f64>) -> Result<BranchPoint, MomentError> {
    let (z, lambda) = split(x);
    let det = det_jz(p, &z, lambda)?;
    Ok(BranchPoint { z, lambda, det })
}

/// Bisect on the arc between x0 (with tangent t) and the step σ1 for the sign change of det J_z.
fn locate(
    p: &dyn ContinuationProblem,
    x0: &DVector<f64>,
    t: &DVector<f64>,
    det0: f64,
    sigma1: f64,
    s: &ContinuationSettings,
) -> Result<BranchPoint, MomentError> {
    let (mut lo, mut hi) = (0.0, sigma1);
    let mut best = point(p, x0)?;
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        // Close to a branch point the bordered system is nearly singular; a failed corrector
        // there ends the bisection with the bracket reached so far.
        let Ok(x) = correct(p, &(x0 + t * mid), x0, t, mid, s) else {
            break;
        };
        best = point(p, &x)?;
        if best.det.signum() == det0.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-10 * (1.0 + x.amax()) {
            break;
        }
    }
    Ok(best)
}

/// Trace the branch through the solution (z0, λ0) starting along `direction` (in (z, λ)
/// space, e.g. (0, …, 0, ±1) to move in λ), while `keep` accepts the points.
pub fn trace(
    p: &dyn ContinuationProblem,
    z0: &DVector<f64>,
    lambda0: f64,
    direction: &DVector<f64>,
    s: &ContinuationSettings,
    keep: &dyn Fn(&BranchPoint) -> bool,
) -> Result<Branch, MomentError> {
    let mut x = join(z0, lambda0);
    let first = point(p, &x)?;
    let mut t = tangent(p, &x, &direction.normalize())?;
    let mut points = vec![first];
    let mut singular = Vec::new();
    let mut step = s.step;
    let stop = loop {
        if points.len() >= s.max_points {
            break "max_points reached".to_string();
        }
        let trial = correct(p, &(&x + &t * step), &x, &t, step, s).and_then(|xn| Ok((point(p, &xn)?, xn)));
        let (next, xn) = match trial {
            Ok(v) => v,
            Err(e) => {
                step *= 0.5;
                if step < s.min_step {
                    break format!("step below {}: {e}", s.min_step);
                }
                continue;
            }
        };
        let last = points.last().unwrap();
        if next.det.signum() != last.det.signum() && last.det != 0.0 {
            match locate(p, &x, &t, last.det, step, s) {
                Ok(bp) => singular.push(bp),
                Err(e) => break format!("locating a sign change of det J_z: {e}"),
            }
        }
        if !keep(&next) {
            points.push(next);
            break "left the region".to_string();
        }
        t = match tangent(p, &xn, &t) {
            Ok(t) => t,
            Err(e) => break format!("tangent: {e}"),
        };
        x = xn;
        points.push(next);
        step = (step * 1.3).min(s.max_step);
    };
    Ok(Branch { points, singular, stop })
}

/// Leave a symmetric pitchfork at `bp` along the bifurcating direction: the null vector v of
/// J_z (its component `sign_index` made positive), solving h = 0 with vᵀ(z − z*) = δ, λ free.
/// Returns the first point of the new branch and its direction (v, 0).
pub fn switch_branch(
    p: &dyn ContinuationProblem,
    bp: &BranchPoint,
    sign_index: usize,
    delta: f64,
    s: &ContinuationSettings,
) -> Result<(DVector<f64>, f64, DVector<f64>), MomentError> {
    let jz = jacobian_z(p, &bp.z, bp.lambda)?;
    let svd = jz.svd(false, true);
    let vt = svd.v_t.ok_or(MomentError::Singular { lambda: bp.lambda })?;
    let k = svd.singular_values.imin();
    let mut v: DVector<f64> = vt.row(k).transpose();
    if v[sign_index] < 0.0 {
        v = -v;
    }
    let dir = join(&v, 0.0);
    let x0 = join(&bp.z, bp.lambda);
    let x = correct(p, &(&x0 + &dir * delta), &x0, &dir, delta, s)?;
    let (z, lambda) = split(&x);
    Ok((z, lambda, dir))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pitchfork normal form with a passive second unknown:
    /// h = (z0 (λ − z0²), z1 − λ − z0²), trivial branch z0 = 0, bifurcation at λ = 0,
    /// bifurcated branch z0 = ±√λ.
    struct NormalForm;
    impl ContinuationProblem for NormalForm {
        fn dim(&self) -> usize {
            2
        }
        fn residual(&self, z: &DVector<f64>, l: f64) -> Result<DVector<f64>, MomentError> {
            Ok(DVector::from_vec(vec![z[0] * (l - z[0] * z[0]), z[1] - l - z[0] * z[0]]))
        }
    }

    #[test]
    fn newton_converges_quadratically_enough() {
        let z = newton(&NormalForm, &DVector::from_vec(vec![0.9, 0.0]), 1.0, &ContinuationSettings::default()).unwrap();
        assert!((z[0] - 1.0).abs() < 1e-12 && (z[1] - 2.0).abs() < 1e-12, "{z}");
    }

    #[test]
    fn continuation_passes_and_locates_the_pitchfork_then_switches() {
        let s = ContinuationSettings::default();
        let z0 = DVector::from_vec(vec![0.0, -0.5]);
        let dir = DVector::from_vec(vec![0.0, 0.0, 1.0]);
        let b = trace(&NormalForm, &z0, -0.5, &dir, &s, &|p| p.lambda < 0.5).unwrap();
        assert!(b.points.last().unwrap().lambda >= 0.5, "{}", b.stop);
        assert_eq!(b.singular.len(), 1);
        let bp = &b.singular[0];
        assert!(bp.lambda.abs() < 1e-8, "lambda* = {}", bp.lambda);
        // The trivial branch stayed trivial through the pitchfork.
        assert!(b.points.iter().all(|p| p.z[0] == 0.0));
        let (z, l, dir) = switch_branch(&NormalForm, bp, 0, 0.05, &s).unwrap();
        assert!((z[0] - l.sqrt()).abs() < 1e-10, "{z} {l}");
        let nb = trace(&NormalForm, &z, l, &dir, &s, &|p| p.lambda < 0.5).unwrap();
        for p in &nb.points {
            assert!((p.z[0] - p.lambda.sqrt()).abs() < 1e-9, "{} {}", p.z[0], p.lambda);
        }
        assert!(nb.points.last().unwrap().lambda >= 0.5);
    }
}
