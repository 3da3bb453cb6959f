//! The seed's models: their equations of motion as SDEs, their parameters and their units.
//!
//! A model knows its equations and nothing about how they are stepped (`integrate`) or how
//! realizations are combined (`ensemble`). Every model is written as an SDE with one scalar
//! noise source,
//!
//! ```text
//! dy = a(y) dτ + b(y) dW,    E[dW dW] = q dτ,
//! ```
//!
//! and reports `a`, `b` and `q` through [`Sde`]. The three seed systems:
//!
//! | model            | seed                    | states                                  | q      |
//! |------------------|-------------------------|-----------------------------------------|--------|
//! | `sdof`           | ch. 2, eq. 2.6–2.9      | θ, ψ, θ', ψ'                            | 2 D    |
//! | `sdof-harvester` | ch. 4, eq. 4.9–4.10     | θ, ψ, θ', ψ'                            | D      |
//! | `quarter-car`    | ch. 3 eq. 3.2–3.6, ch. 5 eq. 5.16–5.18 | θ, φ, ψ_us − Ψ_r, θ', φ', ψ_us', Ψ_r | d |
//!
//! and one model that is not the seed's: `langevin-circle` (φ, ω; q = 2γD), an angle whose
//! stationary PDF is known exactly, to test the P-bifurcation machinery against ([`langevin`]).
//!
//! **Itô or Stratonovich?** The SDOF models have a state-dependent noise gain
//! b(y) = M(ψ)⁻¹ e₁ σ in the velocity rows (eq. 2.9, A.3). The Itô–Stratonovich correction
//! ½ Σ_j b_j ∂b_i/∂y_j vanishes because b depends only on the angle ψ and the angle row of b
//! is zero (noise enters accelerations, never positions). So the two readings of eq. 2.8 are
//! the same SDE, and a Stratonovich scheme such as stochastic Heun converges to the Itô
//! solution the seed writes. The quarter car's noise is additive (constant b), so the question
//! does not arise there.

pub mod langevin;
pub mod params;
pub mod physical;
pub mod point;
pub mod quarter_car;
pub mod sdof;
pub mod trig;

pub use params::{ParamError, ParamSet};
pub use point::{PointConfig, Value};

/// Which of the seed's systems a point runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ModelKind {
    /// IPVA on a linear oscillator, ch. 2.
    Sdof,
    /// The ch. 4 prototype with generator.
    SdofHarvester,
    /// IPVA energy-harvesting shock absorber in a quarter car, ch. 3 and 5.
    QuarterCar,
    /// The exact test model: Langevin dynamics on the circle ([`langevin`]).
    LangevinCircle,
}

impl ModelKind {
    pub const ALL: [ModelKind; 4] =
        [ModelKind::Sdof, ModelKind::SdofHarvester, ModelKind::QuarterCar, ModelKind::LangevinCircle];

    /// The name used on the command line and in sweep specs.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Sdof => "sdof",
            ModelKind::SdofHarvester => "sdof-harvester",
            ModelKind::QuarterCar => "quarter-car",
            ModelKind::LangevinCircle => "langevin-circle",
        }
    }

    pub fn from_name(name: &str) -> Option<ModelKind> {
        ModelKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// All model names, for error messages.
    pub fn names() -> String {
        ModelKind::ALL.map(|k| k.name()).join(", ")
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The most observation channels a model may have; the last two slots hold the curvature
/// kernels of the pendulum-angle PDF (`ensemble::pdf`).
pub const MAX_CHANNELS: usize = 16;

/// One sample of every observation channel.
pub type Channels = [f64; MAX_CHANNELS];

/// The most martingale control functions a model may have ([`Sde::control`]).
pub const MAX_CONTROLS: usize = 16;

/// One sample of every control function.
pub type Controls = [f64; MAX_CONTROLS];

/// Drift and noise gain of an SDE at one state: the increment over a step h with Wiener
/// increment ΔW is `drift * h + gain * ΔW`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deriv<const N: usize> {
    pub drift: [f64; N],
    pub gain: [f64; N],
    /// sin and cos of the angle ([`Sde::angle`]) at this state, which the drift needed anyway;
    /// `observe` and the PDF's curvature kernel read them here instead of evaluating them
    /// again. 0 and 1 for a model without an angle.
    pub angle_sin: f64,
    pub angle_cos: f64,
}

impl<const N: usize> Deriv<N> {
    /// The drift and gain of a model without an angle (its angle terms 0 and 1).
    pub fn without_angle(drift: [f64; N], gain: [f64; N]) -> Deriv<N> {
        Deriv { drift, gain, angle_sin: 0.0, angle_cos: 1.0 }
    }
}

/// An SDE with one scalar noise source, dy = a(y) dτ + b(y) dW with E[dW²] = q dτ.
///
/// The most signals a model may offer for spectra ([`Sde::signal`]).
pub const MAX_SIGNALS: usize = 4;

/// `observe` writes the per-step quantities whose stationary means the ensemble estimates
/// (squared velocities, powers, ...); it receives the `Deriv` already computed for the step so
/// accelerations cost nothing extra.
pub trait Sde<const N: usize>: Sync {
    /// Noise intensity q.
    fn noise_intensity(&self) -> f64;
    /// Which rows of the noise gain b(y) can be nonzero. A row marked `false` must have b = 0
    /// at every state (each model's tests check it): the integrators then skip its `0 · ΔW`,
    /// which the compiler may not drop itself (0 · ΔW is −0 for ΔW < 0). In the seed's models
    /// the noise enters the accelerations only, so most rows are noise-free.
    const NOISE_ROWS: [bool; N] = [true; N];
    /// a(y) and b(y).
    fn deriv(&self, y: &[f64; N]) -> Deriv<N>;
    /// The state realizations start from (rest, by default).
    fn initial_state(&self) -> [f64; N] {
        [0.0; N]
    }
    /// The state whose linear modes bound the step (`EnsembleSettings::validate`): the initial
    /// state, unless the model says another one is where its fastest stable motion is.
    fn stability_state(&self) -> [f64; N] {
        self.initial_state()
    }
    /// The index of the pendulum angle, which the runner keeps wrapped to [−π, π).
    fn angle(&self) -> Option<usize>;
    /// Names of the observation channels, in the order `observe` writes them.
    fn channels(&self) -> Vec<&'static str>;
    /// Write one sample of every channel at state `y` (with `d = deriv(y)`) into
    /// `out[..channels().len()]`. A fixed-size buffer keeps the hot loop free of bounds checks.
    fn observe(&self, y: &[f64; N], d: &Deriv<N>, out: &mut Channels);
    /// How many slots `observe` writes, `out[..OBSERVED]` (at least `channels().len()`), as a
    /// constant: the ensemble sums these and the curvature kernel's, not the buffer's unused
    /// zeros (SDOF: 8 of 16 slots at every observation). Every slot unless the model says.
    const OBSERVED: usize = MAX_CHANNELS;
    /// Names of the signals whose power spectral densities can be estimated (none by default).
    fn signals(&self) -> Vec<&'static str> {
        Vec::new()
    }
    /// Write one sample of every signal into `out[..signals().len()]`.
    fn signal(&self, _y: &[f64; N], _d: &Deriv<N>, _out: &mut [f64; MAX_SIGNALS]) {}
    /// How many control functions [`Sde::control`] writes (at most [`MAX_CONTROLS`]; none by
    /// default).
    const CONTROLS: usize = 0;
    /// For each control m, the noise row i whose gain b_i(y) is a factor of g_m
    /// (g_m = f_m b_i, see [`Sde::control`]), or `None` where g_m = f_m. The ensemble then
    /// accumulates f_m(y_k) · (b_i(y_k) ΔW_k), and b_i ΔW_k is one product per row and step
    /// whichever controls share it.
    const CONTROL_GAINS: [Option<usize>; MAX_CONTROLS] = [None; MAX_CONTROLS];
    /// The control functions of the martingale control variates Z_m = (1/T) Σ_k g_m(y_k) ΔW_k
    /// that the ensemble accumulates over the observed window (`ensemble::controls`): their
    /// factors f_m(y) in `out[..CONTROLS]`, at the state y_k a step starts from, with
    /// `d = deriv(y_k)`; g_m = f_m b_i with the row i of [`Sde::CONTROL_GAINS`]. Any g gives
    /// E Z_m = 0, since ΔW_k is independent of y_k; the useful ones are the noise-row
    /// components of ∇u for the u whose Itô martingale ∫ ∇uᵀ b dW cancels a statistic's
    /// fluctuations (the Poisson equation, Henderson & Glynn 2002).
    fn control(&self, _y: &[f64; N], _d: &Deriv<N>, _out: &mut Controls) {}
}

/// Check a model's [`Sde::NOISE_ROWS`]: at every state given, each row marked noise-free has a
/// gain of exactly zero (and no control takes its gain, [`Sde::CONTROL_GAINS`]); and its
/// [`Sde::OBSERVED`]: it covers the channels, and `observe` writes no slot beyond it.
#[cfg(test)]
pub(crate) fn assert_noise_rows_hold<const N: usize, M: Sde<N>>(model: &M, states: &[[f64; N]]) {
    assert!(model.channels().len() <= M::OBSERVED && M::OBSERVED <= MAX_CHANNELS);
    for y in states {
        let mut out = [f64::NAN; MAX_CHANNELS];
        model.observe(y, &model.deriv(y), &mut out);
        let written: Vec<usize> = (M::OBSERVED..MAX_CHANNELS).filter(|&c| !out[c].is_nan()).collect();
        assert!(written.is_empty(), "observe writes slots {written:?}, beyond OBSERVED = {}", M::OBSERVED);
    }
    // A control's gain row must be a noise row: a noise-free row's gain is 0, and so its control.
    for &row in M::CONTROL_GAINS[..M::CONTROLS].iter().flatten() {
        assert!(M::NOISE_ROWS[row], "a control takes the gain of row {row}, which is marked noise-free");
    }
    for y in states {
        let gain = model.deriv(y).gain;
        for (i, (&noisy, &b)) in M::NOISE_ROWS.iter().zip(&gain).enumerate() {
            assert!(noisy || b == 0.0, "row {i} is marked noise-free but has gain {b} at {y:?}");
        }
    }
}
