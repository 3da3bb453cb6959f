//! Detectors of the P-bifurcation of the pendulum-angle PDF that are cheaper than Monte Carlo.
//!
//! - [`wpi`]: the Wiener path integration (WPI) sign-of-curvature detector of ch. 3.2.2–3.2.3
//!   (eq. 3.7–3.25, fig. 3.2): the most probable path of the quarter car to a terminal state,
//!   and the curvature ∂²p/∂φ_f² of the first-order path-integral density at φ_f = 0.

pub mod wpi;
