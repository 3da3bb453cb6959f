//! Direct transcription of the most-probable-path problem and its sensitivities.
//!
//! ```text
//! minimize  Σ_k h n_k²/(2d) + g(x_0)
//! subject to c_k = x_{k+1} − x_k − h (f((x_k + x_{k+1})/2) + b n_k) = 0,   k < N,
//!            x_N = x_f,   [x_0 = x_i when the initial state is pinned]
//! ```
//!
//! on a uniform mesh of N intervals (implicit midpoint rule: second order, symplectic, one
//! control per interval, so no control ringing as with trapezoidal nodes). The first-order
//! conditions of its Lagrangian ℒ = J + Σ μ_kᵀ c_k + νᵀ(x_N − x_f) are the discrete
//! Euler–Lagrange equations (eq. 3.12; μ_k ≈ −p, the costates of [`super::dynamics`]), and
//! Newton on them uses the exact symmetric KKT matrix [[∇²ℒ, Aᵀ], [A, 0]], block-banded and
//! factored by faer's sparse LU. This replaces the seed's backward shooting, whose ±λ
//! state–costate eigenvalues make long horizons ill-conditioned (DESIGN.md, WPI caution a).
//!
//! The sensitivity of the path to the terminal angle (the seed's v and ŵ, eq. 3.17–3.22) is
//! one back-solve with the factored matrix: K dz = e_{ν_φ}; the second sensitivity solves
//! K d²z = −D²r[dz, dz] (the directional second derivative of the residual, by a central
//! difference along dz).

use faer::prelude::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, Triplet};

use super::WpiError;
use super::dynamics::ControlledSystem;

/// How the path starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Initial<const D: usize> {
    /// x(0) pinned.
    Fixed([f64; D]),
    /// x(0) free with the cost cᵀ x(0): the natural condition is that the costate at τ = 0
    /// is fixed (the seed's "pseudo-states fixed at τ = 0", fig. 3.2).
    Linear([f64; D]),
    /// x(0) free with the cost ½ x(0)ᵀ W x(0): a Gaussian initial density.
    Quadratic([[f64; D]; D]),
    /// x(0) free and the system's pseudo-states held at τ = 0 (the seed's (λ, λ'), fig. 3.2
    /// l. 12): the costate there is the state-dependent μ(x(0)) of
    /// [`ControlledSystem::costate_of_pseudo`], which differs from a fixed costate once x(0)
    /// moves.
    Pseudo([f64; D]),
}

/// One transcribed problem.
#[derive(Debug, Clone)]
pub struct Problem<'a, S, const D: usize> {
    pub system: &'a S,
    pub horizon: f64,
    pub intervals: usize,
    pub initial: Initial<D>,
    pub terminal: [f64; D],
    /// Terminal states left free (natural condition: their terminal multiplier is 0), for the
    /// marginal density of the pinned ones; the value in `terminal` is then unused.
    pub free_terminal: [bool; D],
}

/// Newton settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    pub max_iterations: usize,
    /// Converged when the residual's max norm is below this.
    pub tolerance: f64,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings { max_iterations: 15, tolerance: 1e-10 }
    }
}

/// A converged path: the unknown vector in the layout of [`Problem`].
#[derive(Debug, Clone, PartialEq)]
pub struct Transcribed {
    pub z: Vec<f64>,
    pub iterations: usize,
    pub residual: f64,
}

/// The factored KKT matrix, with its entries to check each solve: faer's LU does not
/// report a numerically singular matrix, and the KKT matrix of the rest path is singular
/// (see [`super`], "conserved pendulum momentum").
pub(crate) struct Factored {
    lu: Lu<usize, f64>,
    triplets: Vec<Triplet<usize, usize, f64>>,
}

impl Factored {
    /// K⁻¹ rhs, refused when the solve does not reproduce rhs (a singular K).
    fn solve(&self, rhs: &[f64]) -> Result<Vec<f64>, WpiError> {
        let col = faer::Col::from_fn(rhs.len(), |i| rhs[i]);
        let x = self.lu.solve(&col);
        let x: Vec<f64> = (0..rhs.len()).map(|i| x[i]).collect();
        let mut kx = vec![0.0; rhs.len()];
        for e in &self.triplets {
            kx[e.row] += e.val * x[e.col];
        }
        let scale = rhs.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        let err = kx.iter().zip(rhs).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        if err.is_nan() || err > 1e-6 * scale || x.iter().any(|v| !v.is_finite()) {
            return Err(WpiError::Singular(format!(
                "the KKT matrix is numerically singular (solve residual {:.2e} of {scale:.2e})",
                err
            )));
        }
        Ok(x)
    }
}

/// Value, first and second derivative of the density exponent S (p ∝ exp(−S)) with respect
/// to the terminal angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensitivity {
    pub s: f64,
    pub ds: f64,
    pub d2s: f64,
    /// −ν: the envelope-theorem value of dJ/dx_f (equals `ds` when S is the whole objective).
    pub multiplier: f64,
}

impl<S: ControlledSystem<D>, const D: usize> Problem<'_, S, D> {
    fn stride(&self) -> usize {
        2 * D + 1
    }
    pub fn x_index(&self, k: usize) -> usize {
        k * self.stride()
    }
    pub fn n_index(&self, k: usize) -> usize {
        k * self.stride() + D
    }
    pub fn mu_index(&self, k: usize) -> usize {
        k * self.stride() + D + 1
    }
    fn nu_index(&self) -> usize {
        self.intervals * self.stride() + D
    }
    fn nu0_index(&self) -> usize {
        self.nu_index() + D
    }
    pub fn unknowns(&self) -> usize {
        let fixed = matches!(self.initial, Initial::Fixed(_));
        self.nu_index() + D + if fixed { D } else { 0 }
    }
    pub fn step(&self) -> f64 {
        self.horizon / self.intervals as f64
    }
    pub fn state(&self, z: &[f64], k: usize) -> [f64; D] {
        let i = self.x_index(k);
        std::array::from_fn(|j| z[i + j])
    }
    fn mu(&self, z: &[f64], k: usize) -> [f64; D] {
        let i = self.mu_index(k);
        std::array::from_fn(|j| z[i + j])
    }
    fn midpoint(&self, z: &[f64], k: usize) -> [f64; D] {
        let (a, b) = (self.state(z, k), self.state(z, k + 1));
        std::array::from_fn(|j| 0.5 * (a[j] + b[j]))
    }

    /// The KKT residual ∇ℒ (rows in the layout of the unknowns).
    pub fn residual(&self, z: &[f64]) -> Vec<f64> {
        self.assemble(z, false).0
    }

    /// Residual and (optionally) the KKT matrix as triplets.
    fn assemble(&self, z: &[f64], matrix: bool) -> (Vec<f64>, Vec<Triplet<usize, usize, f64>>) {
        let h = self.step();
        let d = self.system.intensity();
        let b = self.system.gain();
        let mut r = vec![0.0; self.unknowns()];
        let mut t = Vec::new();
        // Every structural entry is pushed, zero or not, so that the pattern (and with it the
        // symbolic factorization, reused across Newton iterations) never changes.
        let push = |t: &mut Vec<Triplet<usize, usize, f64>>, i: usize, j: usize, v: f64| {
            if matrix {
                t.push(Triplet::new(i, j, v));
            }
        };
        for k in 0..self.intervals {
            let (xa, xb, mu) = (self.x_index(k), self.x_index(k + 1), self.mu_index(k));
            let ni = self.n_index(k);
            let m = self.midpoint(z, k);
            let mu_k = self.mu(z, k);
            let (f, jac) = self.system.drift_jacobian(&m);
            let n = z[ni];
            for i in 0..D {
                // c_k
                r[mu + i] = z[xb + i] - z[xa + i] - h * (f[i] + b[i] * n);
                // -(h/2) J^T mu, shared by x_k and x_{k+1}
                let jt_mu: f64 = (0..D).map(|l| jac[l][i] * mu_k[l]).sum();
                r[xa + i] += -mu_k[i] - 0.5 * h * jt_mu;
                r[xb + i] += mu_k[i] - 0.5 * h * jt_mu;
            }
            let bt_mu: f64 = (0..D).map(|i| b[i] * mu_k[i]).sum();
            r[ni] = h * n / d - h * bt_mu;
            if matrix {
                let hess = self.system.costate_hessian(&m, &mu_k);
                for i in 0..D {
                    for j in 0..D {
                        let v = -0.25 * h * hess[i][j];
                        for (a, c) in [(xa, xa), (xa, xb), (xb, xa), (xb, xb)] {
                            push(&mut t, a + i, c + j, v);
                        }
                        let eye = if i == j { 1.0 } else { 0.0 };
                        let half = 0.5 * h * jac[i][j];
                        // rows mu_k: dc/dx_k = -I - h/2 J, dc/dx_{k+1} = I - h/2 J
                        push(&mut t, mu + i, xa + j, -eye - half);
                        push(&mut t, mu + i, xb + j, eye - half);
                        push(&mut t, xa + j, mu + i, -eye - half);
                        push(&mut t, xb + j, mu + i, eye - half);
                    }
                    push(&mut t, mu + i, ni, -h * b[i]);
                    push(&mut t, ni, mu + i, -h * b[i]);
                }
                push(&mut t, ni, ni, h / d);
            }
        }
        let (x0, xn, nu) = (self.x_index(0), self.x_index(self.intervals), self.nu_index());
        for i in 0..D {
            r[xn + i] += z[nu + i];
            push(&mut t, xn + i, nu + i, 1.0);
            if self.free_terminal[i] {
                r[nu + i] = z[nu + i];
                push(&mut t, nu + i, nu + i, 1.0);
            } else {
                r[nu + i] = z[xn + i] - self.terminal[i];
                push(&mut t, nu + i, xn + i, 1.0);
            }
        }
        match &self.initial {
            Initial::Fixed(x_i) => {
                let nu0 = self.nu0_index();
                for i in 0..D {
                    r[x0 + i] += z[nu0 + i];
                    r[nu0 + i] = z[x0 + i] - x_i[i];
                    push(&mut t, x0 + i, nu0 + i, 1.0);
                    push(&mut t, nu0 + i, x0 + i, 1.0);
                }
            }
            Initial::Linear(c) => (0..D).for_each(|i| r[x0 + i] += c[i]),
            Initial::Pseudo(pseudo) => {
                // A system without the map (only the test oscillator) gives a non-finite
                // residual, which Newton reports.
                let x = self.state(z, 0);
                let (c, dc) = self.system.costate_of_pseudo(&x, pseudo).unwrap_or(([f64::NAN; D], [[f64::NAN; D]; D]));
                for (i, (ci, row)) in c.iter().zip(&dc).enumerate() {
                    r[x0 + i] += ci;
                    for (j, &v) in row.iter().enumerate() {
                        push(&mut t, x0 + i, x0 + j, v);
                    }
                }
            }
            Initial::Quadratic(w) => {
                for i in 0..D {
                    for j in 0..D {
                        r[x0 + i] += w[i][j] * z[x0 + j];
                        push(&mut t, x0 + i, x0 + j, w[i][j]);
                    }
                }
            }
        }
        (r, t)
    }

    /// Residual and factored KKT matrix at `z`; the symbolic analysis (fill-reducing
    /// ordering, elimination tree) depends only on the pattern and is computed once.
    fn factor(&self, z: &[f64], symbolic: &mut Option<SymbolicLu<usize>>) -> Result<(Vec<f64>, Factored), WpiError> {
        let (r, triplets) = self.assemble(z, true);
        Ok((r, self.factor_triplets(triplets, symbolic)?))
    }

    fn factor_triplets(
        &self,
        triplets: Vec<Triplet<usize, usize, f64>>,
        symbolic: &mut Option<SymbolicLu<usize>>,
    ) -> Result<Factored, WpiError> {
        let n = self.unknowns();
        let k = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| WpiError::Singular(format!("{e:?}")))?;
        let sym = match symbolic {
            Some(s) => s.clone(),
            None => {
                let s = SymbolicLu::try_new(k.symbolic()).map_err(|e| WpiError::Singular(format!("{e:?}")))?;
                *symbolic = Some(s.clone());
                s
            }
        };
        let lu = Lu::try_new_with_symbolic(sym, k.as_ref()).map_err(|e| WpiError::Singular(format!("{e:?}")))?;
        Ok(Factored { lu, triplets })
    }

    /// Damped Newton on the KKT system from the guess `z` (backtracking on ‖r‖₂).
    pub fn solve(&self, mut z: Vec<f64>, settings: &NewtonSettings) -> Result<Transcribed, WpiError> {
        if z.len() != self.unknowns() {
            z.resize(self.unknowns(), 0.0);
        }
        let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let max = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut symbolic = None;
        for iteration in 0..=settings.max_iterations {
            let (r, lu) = self.factor(&z, &mut symbolic)?;
            let res = max(&r);
            if !res.is_finite() {
                return Err(WpiError::NonFinite);
            }
            if res < settings.tolerance {
                return Ok(Transcribed { z, iterations: iteration, residual: res });
            }
            if iteration == settings.max_iterations {
                break;
            }
            let neg: Vec<f64> = r.iter().map(|v| -v).collect();
            let step = lu.solve(&neg)?;
            let base = norm(&r);
            let mut alpha = 1.0;
            loop {
                let trial: Vec<f64> = z.iter().zip(&step).map(|(a, s)| a + alpha * s).collect();
                let rt = self.residual(&trial);
                let nt = norm(&rt);
                if nt.is_finite() && nt <= (1.0 - 1e-4 * alpha) * base {
                    z = trial;
                    break;
                }
                alpha *= 0.5;
                if alpha < 1e-6 {
                    return Err(WpiError::NotConverged { iterations: iteration, residual: res });
                }
            }
        }
        let res = max(&self.residual(&z));
        Err(WpiError::NotConverged { iterations: settings.max_iterations, residual: res })
    }

    /// Σ h n_k²/(2d): the action of eq. 3.9/3.14 (v_c = 0).
    pub fn action(&self, z: &[f64]) -> f64 {
        let (h, d) = (self.step(), self.system.intensity());
        (0..self.intervals).map(|k| h * z[self.n_index(k)].powi(2) / (2.0 * d)).sum()
    }

    /// The density exponent S and its first two derivatives with respect to terminal state
    /// `index` at the converged path (eq. 3.21–3.24), differentiating the boundary-value
    /// problem's solution family: the τ = 0 conditions hold while x_f moves.
    /// `with_initial_cost` adds g(x_0) to S (a Gaussian initial density is part of the path's
    /// probability; the seed's linear cost is a device to fix the costate, not a density, so
    /// eq. 3.14 leaves it out).
    pub fn sensitivity(
        &self,
        path: &Transcribed,
        index: usize,
        with_initial_cost: bool,
    ) -> Result<Sensitivity, WpiError> {
        self.check_pinned(index)?;
        let (r0, lu) = self.factor(&path.z, &mut None)?;
        let (dz, d2z) = self.variations(&path.z, &r0, &lu, index, None)?;
        Ok(self.exponent(&path.z, &dz, &d2z, index, with_initial_cost))
    }

    /// The seed's sensitivities (eq. 3.17–3.22): the variational equations v' = (∂g/∂q) v and
    /// ŵ' = ∂²g[v, v] + (∂g/∂q) ŵ along the converged path as a terminal-value problem,
    /// v(τ_f) = e_index and ŵ(τ_f) = 0 for every state and costate, integrated back to τ = 0
    /// with nothing imposed there. Discretely: the linearized Euler–Lagrange rows of the
    /// transcription, with the D rows of the τ = 0 condition replaced by "terminal multiplier
    /// ν held" (ν is the discrete terminal costate), so v and ŵ are exact variations of the
    /// discrete terminal-value flow. S', S'' then follow from eq. 3.23–3.24 (the action only).
    /// Needs x(0) free ([`Initial::Linear`] or [`Initial::Pseudo`]) and every terminal state
    /// pinned.
    pub fn terminal_value_sensitivity(&self, path: &Transcribed, index: usize) -> Result<Sensitivity, WpiError> {
        self.check_pinned(index)?;
        if !matches!(self.initial, Initial::Linear(_) | Initial::Pseudo(_)) || self.free_terminal.iter().any(|&f| f) {
            return Err(WpiError::Unsupported(
                "the terminal-value sensitivity needs x(0) free and every terminal state pinned".into(),
            ));
        }
        let (r0, triplets) = self.assemble(&path.z, true);
        let (x0, nu) = (self.x_index(0), self.nu_index());
        let held = x0..x0 + D;
        let mut flow: Vec<_> = triplets.into_iter().filter(|t| !held.contains(&t.row)).collect();
        flow.extend((0..D).map(|i| Triplet::new(x0 + i, nu + i, 1.0)));
        let lu = self.factor_triplets(flow, &mut None)?;
        let (dz, d2z) = self.variations(&path.z, &r0, &lu, index, Some(held))?;
        Ok(self.exponent(&path.z, &dz, &d2z, index, false))
    }

    fn check_pinned(&self, index: usize) -> Result<(), WpiError> {
        if index >= D || self.free_terminal[index] {
            return Err(WpiError::Unsupported(format!("terminal state {index} is not pinned")));
        }
        Ok(())
    }

    /// dz = K⁻¹ e (the first variation for a unit change of terminal state `index`) and
    /// d²z = −K⁻¹ D²r[dz, dz] (the second, D²r by a central difference along dz), with the
    /// rows in `held` (conditions replaced by "this stays fixed") given zero second variation.
    fn variations(
        &self,
        z: &[f64],
        r0: &[f64],
        lu: &Factored,
        index: usize,
        held: Option<std::ops::Range<usize>>,
    ) -> Result<(Vec<f64>, Vec<f64>), WpiError> {
        let mut e = vec![0.0; self.unknowns()];
        e[self.nu_index() + index] = 1.0;
        let dz = lu.solve(&e)?;
        let scale = dz.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        let eps = 1e-4 / scale;
        let shifted = |s: f64| -> Vec<f64> {
            let zz: Vec<f64> = z.iter().zip(&dz).map(|(a, b)| a + s * b).collect();
            self.residual(&zz)
        };
        let (rp, rm) = (shifted(eps), shifted(-eps));
        let mut curv: Vec<f64> = (0..r0.len()).map(|i| -(rp[i] + rm[i] - 2.0 * r0[i]) / (eps * eps)).collect();
        for i in held.into_iter().flatten() {
            curv[i] = 0.0;
        }
        let d2z = lu.solve(&curv)?;
        Ok((dz, d2z))
    }

    /// S, S', S'' from the path and its variations (eq. 3.23–3.24: dL/dφ_f = n/d dn/dφ_f,
    /// d²L = (dn)²/d + n/d d²n), with the initial cost when asked.
    fn exponent(&self, z: &[f64], dz: &[f64], d2z: &[f64], index: usize, with_initial_cost: bool) -> Sensitivity {
        let (h, d) = (self.step(), self.system.intensity());
        let (mut s, mut ds, mut d2s) = (0.0, 0.0, 0.0);
        for k in 0..self.intervals {
            let i = self.n_index(k);
            s += h * z[i] * z[i] / (2.0 * d);
            ds += h * z[i] * dz[i] / d;
            d2s += h * (dz[i] * dz[i] + z[i] * d2z[i]) / d;
        }
        if with_initial_cost {
            let x0 = self.x_index(0);
            match &self.initial {
                Initial::Fixed(_) | Initial::Pseudo(_) => {}
                Initial::Linear(c) => {
                    for i in 0..D {
                        s += c[i] * z[x0 + i];
                        ds += c[i] * dz[x0 + i];
                        d2s += c[i] * d2z[x0 + i];
                    }
                }
                Initial::Quadratic(w) => {
                    for i in 0..D {
                        for j in 0..D {
                            let wij = w[i][j];
                            s += 0.5 * wij * z[x0 + i] * z[x0 + j];
                            ds += wij * z[x0 + i] * dz[x0 + j];
                            d2s += wij * (dz[x0 + i] * dz[x0 + j] + z[x0 + i] * d2z[x0 + j]);
                        }
                    }
                }
            }
        }
        Sensitivity { s, ds, d2s, multiplier: -z[self.nu_index() + index] }
    }

    /// The discrete terminal costate ν at the converged path (the multipliers of x_N = x_f;
    /// ν ≈ p(τ_f), the Pontryagin costate of [`super::dynamics`]).
    pub fn terminal_multiplier(&self, z: &[f64]) -> [f64; D] {
        let nu = self.nu_index();
        std::array::from_fn(|i| z[nu + i])
    }

    /// K·v with the assembled KKT matrix (for the derivation test).
    pub fn jacobian_times(&self, z: &[f64], v: &[f64]) -> Vec<f64> {
        let (_, t) = self.assemble(z, true);
        let mut out = vec![0.0; v.len()];
        for e in t {
            out[e.row] += e.val * v[e.col];
        }
        out
    }

    /// The largest |state| on the path (the seed's σ test, fig. 3.2 line 25).
    pub fn max_state(&self, z: &[f64]) -> f64 {
        (0..=self.intervals).flat_map(|k| self.state(z, k)).fold(0.0f64, |m, v| m.max(v.abs()))
    }
}
