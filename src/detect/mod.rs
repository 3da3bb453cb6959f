//! P-bifurcation detectors: methods that say where the pendulum-angle PDF changes its number
//! of peaks without (or before) running Monte Carlo.
//!
//! - [`moments`]: the perturbation + Gaussian-closure moment equations of ch. 2.2.1 and 4.3.1
//!   for the SDOF models, with arc-length continuation of the peak location φ0(λ), limit-point
//!   detection (det J = 0) and limit-point curves in a parameter plane (eq. 2.10–2.17).

pub mod moments;
