//! P-bifurcation detectors: methods that say where the pendulum-angle PDF changes its number
//! of peaks without (or before) running Monte Carlo.
//!
//! - [`averaged`]: stochastic averaging of the slow pendulum angle (its momentum identity,
//!   row 2 of eq. 3.2) over the frozen-angle linear system: a 1-D Fokker–Planck density, its
//!   curvature at 0, peak angles and a confidence of its own (`docs/averaged.md`).
//! - [`moments`]: the perturbation + Gaussian-closure moment equations of ch. 2.2.1 and 4.3.1
//!   for the SDOF models, with arc-length continuation of the peak location φ0(λ), limit-point
//!   detection (det J = 0) and limit-point curves in a parameter plane (eq. 2.10–2.17).
//! - [`wpi`]: the Wiener path integration (WPI) sign-of-curvature detector of ch. 3.2.2–3.2.3
//!   (eq. 3.7–3.25, fig. 3.2): the most probable path of the quarter car to a terminal state,
//!   and the curvature ∂²p/∂φ_f² of the first-order path-integral density at φ_f = 0. Measured
//!   against Monte Carlo it does not reproduce the bifurcation (see `wpi`'s docs).

pub mod averaged;
pub mod moments;
pub mod wpi;
