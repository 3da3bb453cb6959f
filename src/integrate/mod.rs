//! Fixed-step integrators for the single-noise SDEs of `model`.
//!
//! An integrator knows how to advance one state by one step given the Wiener increment; it
//! knows nothing of realizations or statistics.
//!
//! - **Euler–Maruyama** (`em`): y ← y + a(y) h + b(y) ΔW. The seed's scheme (MATLAB's SDE
//!   solver, ch. 5.3); weak order 1, so its stationary statistics carry an O(h) bias.
//! - **Stochastic Heun** (`heun`): predictor y* = y + a(y) h + b(y) ΔW, corrector
//!   y ← y + ½(a(y) + a(y*)) h + ½(b(y) + b(y*)) ΔW with the same ΔW. It converges to the
//!   Stratonovich solution, which here equals the Itô one (see `model`). It is weak order 2
//!   for additive noise (the quarter car) and also for the SDOF models: their gain b depends on
//!   the angle only and has a zero angle row, so b·∇b = 0 and tr(b bᵀ ∇²b) = 0, and the
//!   remaining order-2 Taylor terms L¹a ΔZ and L⁰b (h ΔW − ΔZ) are matched in their first two
//!   moments by the ½ h ∇a·b ΔW and ½ h ∇b·a ΔW that the corrector produces.

pub mod noise;

use std::f64::consts::PI;

use crate::model::{Deriv, Sde};

/// A fixed-step scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scheme {
    EulerMaruyama,
    Heun,
}

impl Scheme {
    pub const ALL: [Scheme; 2] = [Scheme::EulerMaruyama, Scheme::Heun];

    pub fn name(self) -> &'static str {
        match self {
            Scheme::EulerMaruyama => "em",
            Scheme::Heun => "heun",
        }
    }

    pub fn from_name(name: &str) -> Option<Scheme> {
        match name {
            "em" | "euler-maruyama" => Some(Scheme::EulerMaruyama),
            "heun" => Some(Scheme::Heun),
            _ => None,
        }
    }

    /// The increments a scheme uses unless told otherwise: Gaussian for Euler–Maruyama, which is
    /// there to reproduce the seed; three-point variables for Heun, whose weak order 2 needs no more.
    pub fn default_noise(self) -> noise::Noise {
        match self {
            Scheme::EulerMaruyama => noise::Noise::Gaussian,
            Scheme::Heun => noise::Noise::ThreePoint,
        }
    }

    /// Drift evaluations per step.
    pub fn stages(self) -> u32 {
        match self {
            Scheme::EulerMaruyama => 1,
            Scheme::Heun => 2,
        }
    }

    /// |R(z)|² of the scheme's amplification factor on the test equation y' = λ y, z = λh:
    /// R = 1 + z (EM), 1 + z + z²/2 (Heun).
    fn amplification_sq(self, re: f64, im: f64) -> f64 {
        let (r, i) = match self {
            Scheme::EulerMaruyama => (1.0 + re, im),
            Scheme::Heun => (1.0 + re + 0.5 * (re * re - im * im), im + re * im),
        };
        r * r + i * i
    }

    /// Whether every mode λ of the linearization is damped by one step of size h.
    pub fn is_stable(self, eigenvalues: &[(f64, f64)], h: f64) -> bool {
        // Neutral modes stay neutral: the pendulum angle has no stiffness, and without any
        // pendulum damping (xi_e = xi_f = xi_p = 0) its velocity has none either. That pair is
        // a 2 x 2 Jordan block at 0, so a Jacobian error δ (finite differences, ~1e-10) moves
        // its computed eigenvalues to ±√δ ~ 1e-5: "zero" has to mean small against the fastest
        // mode. A mode that slow cannot destabilize a run of practical length either.
        let scale = eigenvalues.iter().map(|&(re, im)| re.hypot(im)).fold(0.0, f64::max);
        let neutral = 1e-4 * scale.max(1.0);
        eigenvalues.iter().all(|&(re, im)| re.hypot(im) < neutral || self.amplification_sq(re * h, im * h) <= 1.0)
    }

    /// The largest stable step for these modes (bisection on the stability boundary).
    pub fn largest_stable_step(self, eigenvalues: &[(f64, f64)]) -> f64 {
        let (mut lo, mut hi) = (0.0, 1.0);
        while self.is_stable(eigenvalues, hi) && hi < 1e6 {
            lo = hi;
            hi *= 2.0;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.is_stable(eigenvalues, mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Drift and noise gain of L lanes (structure of arrays: `drift[i][l]` is state i of lane l),
/// with the angle's sine and cosine of every lane (see [`Deriv`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneDeriv<const N: usize, const L: usize> {
    pub drift: [[f64; L]; N],
    pub gain: [[f64; L]; N],
    pub angle_sin: [f64; L],
    pub angle_cos: [f64; L],
}

impl<const N: usize, const L: usize> LaneDeriv<N, L> {
    /// Lane `l`'s drift, gain and angle terms, as `Sde::deriv` returned them.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Deriv<N> {
        Deriv {
            drift: gather(&self.drift, l),
            gain: gather(&self.gain, l),
            angle_sin: self.angle_sin[l],
            angle_cos: self.angle_cos[l],
        }
    }
}

/// The state of lane `l`.
#[inline(always)]
#[allow(clippy::needless_range_loop)]
pub fn gather<const N: usize, const L: usize>(y: &[[f64; L]; N], l: usize) -> [f64; N] {
    // A plain loop: `array::from_fn` is not always inlined, and this sits in the hot loop.
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = y[i][l];
    }
    out
}

#[allow(clippy::needless_range_loop)]
/// `model.deriv` on every lane. With the model inlined and branch-free, the compiler turns this
/// loop over lanes into SIMD; each lane computes exactly what the scalar call would.
#[inline(always)]
pub fn deriv_lanes<const N: usize, const L: usize, M: Sde<N>>(model: &M, y: &[[f64; L]; N]) -> LaneDeriv<N, L> {
    let mut out = LaneDeriv { drift: [[0.0; L]; N], gain: [[0.0; L]; N], angle_sin: [0.0; L], angle_cos: [1.0; L] };
    for l in 0..L {
        let d = model.deriv(&gather(y, l));
        for i in 0..N {
            out.drift[i][l] = d.drift[i];
            out.gain[i][l] = d.gain[i];
        }
        out.angle_sin[l] = d.angle_sin;
        out.angle_cos[l] = d.angle_cos;
    }
    out
}

#[allow(clippy::needless_range_loop)] // arrays of states and lanes indexed together read clearest as indices
/// Advance every lane of `y` by one step of size `h` with Wiener increments `dw`;
/// `d0 = deriv_lanes(model, y)` is passed in because the runner has already used it to observe.
#[inline(always)]
pub fn step<const N: usize, const L: usize, M: Sde<N>>(
    scheme: Scheme,
    model: &M,
    y: &mut [[f64; L]; N],
    d0: &LaneDeriv<N, L>,
    h: f64,
    dw: &[f64; L],
) {
    // Lanes outer, states inner, in every loop here: the state loop is then unrolled and the
    // lane loop becomes one vector operation per state (the other order vectorizes across
    // states with gathers and scatters: docs/kernel.md); the same bits either way.
    // A noise-free row (`Sde::NOISE_ROWS`) leaves out its b · ΔW = ±0. Adding that zero could
    // only turn an increment of −0 into +0, and no statistic sees the sign of a zero. The noise
    // term and the corrector's ½ are fused multiply-adds: one rounding each, on every
    // instruction set (see `model::trig`).
    match scheme {
        Scheme::EulerMaruyama => euler_step::<N, L, M>(y, d0, h, dw),
        Scheme::Heun => {
            let mut predictor = *y;
            euler_step::<N, L, M>(&mut predictor, d0, h, dw);
            let d1 = deriv_lanes(model, &predictor);
            for l in 0..L {
                for i in 0..N {
                    let mut increment = (d0.drift[i][l] + d1.drift[i][l]) * h;
                    if M::NOISE_ROWS[i] {
                        increment = (d0.gain[i][l] + d1.gain[i][l]).mul_add(dw[l], increment);
                    }
                    y[i][l] = increment.mul_add(0.5, y[i][l]);
                }
            }
        }
    }
}

/// y ← y + a h + b ΔW on every lane: Euler–Maruyama, and Heun's predictor (see `step`).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
fn euler_step<const N: usize, const L: usize, M: Sde<N>>(
    y: &mut [[f64; L]; N],
    d: &LaneDeriv<N, L>,
    h: f64,
    dw: &[f64; L],
) {
    for l in 0..L {
        for i in 0..N {
            let mut increment = d.drift[i][l] * h;
            if M::NOISE_ROWS[i] {
                increment = d.gain[i][l].mul_add(dw[l], increment);
            }
            y[i][l] += increment;
        }
    }
}

/// Keep an angle in [−π, π), counting the turns it made. One step never moves the angle by
/// more than a turn, so one branch-free correction suffices. Returns false for a non-finite
/// angle (which it leaves alone).
#[inline(always)]
pub fn wrap_angle(angle: &mut f64, turns: &mut f64) -> bool {
    let up = *angle >= PI;
    let down = *angle < -PI;
    *angle -= if up {
        2.0 * PI
    } else if down {
        -2.0 * PI
    } else {
        0.0
    };
    *turns += f64::from(u8::from(up)) - f64::from(u8::from(down));
    angle.is_finite()
}

/// Why the linearization at rest has no eigenvalues to bound the step with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModesError {
    /// An entry of the Jacobian is NaN, infinite or so large that the eigenvalues overflow.
    #[error(
        "the linearization at rest has an entry of {entry:e}: the parameters make the drift overflow (no step size is stable)"
    )]
    Overflow { entry: f64 },
    /// The QR iteration did not converge within its budget.
    #[error("the eigenvalues of the linearization at rest did not converge in {iterations} QR iterations")]
    NotConverged { iterations: usize },
}

/// The largest |entry| of a Jacobian whose eigenvalues [`linear_modes`] computes: any larger
/// (or non-finite) and |λ|² or the stability polynomial of a step overflows.
pub const MAX_JACOBIAN_ENTRY: f64 = 1e100;

/// QR iterations per row allowed to the eigen-solve (LAPACK's `dhseqr` allows 30): a
/// Hessenberg matrix of finite entries converges in a few per eigenvalue.
const QR_ITERATIONS_PER_ROW: usize = 30;

/// Eigenvalues (re, im) of the drift's Jacobian at `y`, by central differences. At rest this
/// is the linearization whose fastest mode bounds the step. A Jacobian with a non-finite or
/// overflowing entry, or one whose QR iteration does not converge in a bounded number of
/// iterations, is an error, never an endless loop.
pub fn linear_modes<const N: usize, M: Sde<N>>(model: &M, y: &[f64; N]) -> Result<Vec<(f64, f64)>, ModesError> {
    let eps = 1e-6;
    let mut jac = nalgebra::DMatrix::<f64>::zeros(N, N);
    for j in 0..N {
        let (mut plus, mut minus) = (*y, *y);
        plus[j] += eps;
        minus[j] -= eps;
        let (dp, dm) = (model.deriv(&plus).drift, model.deriv(&minus).drift);
        for i in 0..N {
            jac[(i, j)] = (dp[i] - dm[i]) / (2.0 * eps);
        }
    }
    if let Some(&entry) = jac.iter().find(|v| !v.is_finite() || v.abs() > MAX_JACOBIAN_ENTRY) {
        return Err(ModesError::Overflow { entry });
    }
    // The eigenvalues are most of the cost of planning a sweep, and along a noise axis (d, D)
    // the drift does not change: the same Jacobian, to the bit, has the same eigenvalues.
    let bits: Vec<u64> = jac.iter().map(|v| v.to_bits()).collect();
    MODES.with(|cache| {
        let mut cache = cache.borrow_mut();
        if let Some(modes) = cache.get(&bits) {
            return Ok(modes.clone());
        }
        // The real Schur form by the implicit double-shift QR method, as
        // `complex_eigenvalues` computes it, but with a bounded number of iterations.
        let iterations = QR_ITERATIONS_PER_ROW * N.max(1);
        let schur = nalgebra::linalg::Schur::try_new(jac, f64::EPSILON, iterations)
            .ok_or(ModesError::NotConverged { iterations })?;
        let modes: Vec<(f64, f64)> = schur.complex_eigenvalues().iter().map(|l| (l.re, l.im)).collect();
        if let Some(&(re, im)) = modes.iter().find(|(re, im)| {
            let size = re.hypot(*im);
            !size.is_finite() || size > MAX_JACOBIAN_ENTRY * N as f64
        }) {
            return Err(ModesError::Overflow { entry: re.hypot(im) });
        }
        if cache.len() >= 4096 {
            cache.clear();
        }
        cache.insert(bits, modes.clone());
        Ok(modes)
    })
}

/// Eigenvalues (re, im) by the bits of the Jacobian they are of.
type ModeCache = std::collections::HashMap<Vec<u64>, Vec<(f64, f64)>>;

thread_local! {
    /// [`linear_modes`] by the bits of the Jacobian.
    static MODES: std::cell::RefCell<ModeCache> = std::cell::RefCell::new(ModeCache::new());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stability_boundaries_are_the_textbook_ones() {
        // y' = -y: EM is stable for h <= 2, Heun (RK2) for h <= 2.
        let modes = [(-1.0, 0.0)];
        assert!((Scheme::EulerMaruyama.largest_stable_step(&modes) - 2.0).abs() < 1e-9);
        assert!((Scheme::Heun.largest_stable_step(&modes) - 2.0).abs() < 1e-9);
        // Lightly damped oscillator, zeta = 0.02, omega = 1: EM needs h <= 2 zeta = 0.04.
        let z = 0.02f64;
        let osc = [(-z, (1.0 - z * z).sqrt()), (-z, -(1.0 - z * z).sqrt())];
        assert!((Scheme::EulerMaruyama.largest_stable_step(&osc) - 2.0 * z).abs() < 1e-6);
        assert!(Scheme::Heun.largest_stable_step(&osc) > 0.5);
    }

    #[test]
    fn modes_zero_to_rounding_are_neutral_but_slow_real_modes_are_not() {
        // Without pendulum damping the angle and its velocity are both neutral; the computed
        // eigenvalues come out as ±√(rounding) (a Jordan block at 0).
        let modes = [(-1.0, 0.0), (3e-6, 0.0), (-3e-6, 0.0), (-2e-13, 1e-13)];
        assert!((Scheme::Heun.largest_stable_step(&modes) - 2.0).abs() < 1e-9);
        // A slow mode well above rounding still bounds the step (y' = -1e-3 y: h <= 2000,
        // but y' = -50 y: h <= 0.04).
        let modes = [(-50.0, 0.0), (-1e-3, 0.0)];
        assert!((Scheme::EulerMaruyama.largest_stable_step(&modes) - 0.04).abs() < 1e-9);
    }

    /// y' = A y with the entries of A given: the drift's Jacobian is A to rounding.
    struct Linear(f64);
    impl Sde<2> for Linear {
        fn noise_intensity(&self) -> f64 {
            1.0
        }
        fn deriv(&self, y: &[f64; 2]) -> crate::model::Deriv<2> {
            let a = self.0;
            crate::model::Deriv::without_angle([-y[0] + a * y[1], -a * y[0] - y[1]], [0.0, 1.0])
        }
        fn angle(&self) -> Option<usize> {
            None
        }
        fn channels(&self) -> Vec<&'static str> {
            vec![]
        }
        fn observe(&self, _y: &[f64; 2], _d: &crate::model::Deriv<2>, _out: &mut crate::model::Channels) {}
    }

    #[test]
    fn eigen_solve_refuses_non_finite_and_overflowing_jacobians() {
        // A damped rotation: eigenvalues -1 ± 3i.
        let modes = linear_modes(&Linear(3.0), &[0.0; 2]).unwrap();
        assert!(modes.iter().all(|&(re, im)| (re + 1.0).abs() < 1e-6 && (im.abs() - 3.0).abs() < 1e-6), "{modes:?}");
        for a in [f64::NAN, f64::INFINITY, 1e300] {
            let err = linear_modes(&Linear(a), &[0.0; 2]).unwrap_err();
            assert!(matches!(err, ModesError::Overflow { .. }), "a = {a}: {err}");
        }
    }

    #[test]
    fn wrapping_counts_turns() {
        let (mut a, mut t) = (3.5, 0.0);
        assert!(wrap_angle(&mut a, &mut t));
        assert!((a - (3.5 - 2.0 * PI)).abs() < 1e-15 && t == 1.0);
        let mut b = f64::NAN;
        assert!(!wrap_angle(&mut b, &mut t));
    }
}
