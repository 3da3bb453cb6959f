//! The ensemble runner: realizations, random streams, and fixed-order reductions.
//!
//! One point's Monte Carlo estimate is an ensemble of independent realizations, each started
//! from rest, integrated to `t_end` with a fixed step, and observed every `sample_interval` after
//! `burn_in`. Each realization contributes the time average of every observation channel, so
//! the ensemble mean of those averages estimates the stationary mean and their spread gives an
//! honest standard error (realizations are independent; steps within one are not).
//!
//! Nothing but those per-realization averages and an integer histogram is kept, so memory is
//! independent of `t_end`. Realizations run in parallel chunks (rayon); chunk results are
//! collected in index order and reduced sequentially, and the histogram is an integer sum, so
//! every number is bit-identical for any thread count and chunk size.

pub mod batches;
mod block;
pub mod controls;
pub mod options;
pub mod pdf;
pub mod point;
mod reduce;
pub mod sequential;
mod simd;
pub mod spectrum;
pub mod stream;

pub use reduce::mean_se;
use reduce::reduce;

pub use simd::{Simd, default_lanes};

use rayon::prelude::*;

use crate::integrate::noise::Noise;
use crate::integrate::{self, Scheme};
use crate::model::Sde;
use pdf::{CurvatureKernel, KernelShape};
use stream::CommonNoise;

/// How one point's ensemble is run.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleSettings {
    pub realizations: u64,
    /// End of each realization, dimensionless time τ (burn-in included).
    pub t_end: f64,
    /// Time discarded before observing, τ.
    pub burn_in: f64,
    pub dt: f64,
    pub scheme: Scheme,
    /// Bins of the wrapped pendulum-angle histogram over [−π, π).
    pub histogram_bins: usize,
    /// Half-width w of the window |φ| < w in which the PDF's curvature at φ = 0 is fitted.
    pub curvature_window: f64,
    /// The weight of that fit: the indicator of the window (the default) or the biweight.
    pub curvature_kernel: KernelShape,
    /// Independent streams at every point (the default), or common random numbers.
    pub common_noise: CommonNoise,
    /// Realizations per parallel work unit. Changes speed only, never results.
    pub chunk: usize,
    /// Wiener increments: Gaussian, or three-point variables (weak order 2 suffices).
    pub noise: Noise,
    /// Realizations stepped together in SIMD lanes (1, 2, 4, 8 or 16); `None`: the instruction
    /// set's [`default_lanes`]. Speed only.
    pub lanes: Option<usize>,
    /// Instruction set for the lanes. Speed only: every choice gives the same bits.
    pub simd: Simd,
    /// Time between observations, τ (rounded to a whole number of steps, at least one). The
    /// response decorrelates over τ ~ 1–50, so sampling every 0.1 τ (the default, and every
    /// study's setting) loses nothing measurable: the SEs of the default point are within 1 %
    /// of those observed every step, except the two energy rates dT/dt, whose SE grows from a
    /// telescoped ΔT/T to a still negligible value (`tests::sample_interval_changes_no_standard_error`),
    /// while observing every step costs far more (docs/kernel.md).
    pub sample_interval: f64,
    /// Streaming Welch spectra of the model's signals, where asked for.
    pub spectrum: Option<spectrum::SpectrumSettings>,
    /// A sequential ensemble: `realizations` is then the cap, and each point stops once its
    /// rule holds ([`sequential`]). `None`: every point runs all `realizations`.
    pub adaptive: Option<sequential::Adaptive>,
}

impl Default for EnsembleSettings {
    fn default() -> Self {
        EnsembleSettings {
            realizations: 2000,
            t_end: 600.0,
            burn_in: 100.0,
            dt: 0.02,
            scheme: Scheme::Heun,
            histogram_bins: 180,
            curvature_window: 0.4,
            curvature_kernel: KernelShape::Indicator,
            common_noise: CommonNoise::Off,
            chunk: 64,
            noise: Noise::ThreePoint,
            lanes: None,
            simd: Simd::Auto,
            sample_interval: 0.1,
            spectrum: None,
            adaptive: None,
        }
    }
}

/// Why an ensemble cannot run. Messages name the setting and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnsembleError {
    #[error("`{key}` = {value}: {allowed}")]
    Setting { key: &'static str, value: String, allowed: String },
    /// A stop was requested (`Progress::cancelled`) before every chunk had run.
    #[error("cancelled before the ensemble finished (a stop was requested, e.g. by SIGTERM)")]
    Cancelled,
}

impl EnsembleError {
    /// The spec key the error is about (`ensemble` for a cancellation).
    pub fn key(&self) -> &'static str {
        match self {
            EnsembleError::Setting { key, .. } => key,
            EnsembleError::Cancelled => "ensemble",
        }
    }
}

fn setting(key: &'static str, value: impl ToString, allowed: impl Into<String>) -> EnsembleError {
    EnsembleError::Setting { key, value: value.to_string(), allowed: allowed.into() }
}

impl EnsembleSettings {
    /// The curvature fit these settings ask for.
    pub fn kernel(&self) -> CurvatureKernel {
        CurvatureKernel::new(self.curvature_window, self.curvature_kernel)
    }

    /// The lanes an ensemble is stepped in: `lanes`, else [`default_lanes`] of `simd`.
    pub fn lane_width(&self) -> usize {
        self.lanes.unwrap_or(default_lanes(self.simd))
    }

    /// Steps per realization, and the first observed step.
    pub fn steps(&self) -> (u64, u64) {
        ((self.t_end / self.dt).round() as u64, (self.burn_in / self.dt).round() as u64)
    }

    /// Observe every this many steps.
    pub fn observe_every(&self) -> u64 {
        ((self.sample_interval / self.dt).round() as u64).max(1)
    }

    /// Observations per realization.
    pub fn samples(&self) -> u64 {
        let (steps, burn) = self.steps();
        (steps - burn).div_ceil(self.observe_every())
    }

    /// Check the settings on their own and against the model's fastest linear mode.
    pub fn validate<const N: usize, M: Sde<N>>(&self, model: &M) -> Result<(), EnsembleError> {
        if self.realizations < 2 {
            return Err(setting("realizations", self.realizations, "at least 2 (a standard error needs two)"));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(setting("dt", self.dt, "a step > 0"));
        }
        if !(self.burn_in.is_finite() && self.burn_in >= 0.0) {
            return Err(setting("burn_in", self.burn_in, "a time >= 0"));
        }
        if !(self.t_end.is_finite() && self.t_end > self.burn_in) {
            return Err(setting("t_end", self.t_end, format!("a time > burn_in = {}", self.burn_in)));
        }
        let (steps, burn) = self.steps();
        if steps <= burn {
            return Err(setting("t_end", self.t_end, "at least one step after burn_in"));
        }
        if self.histogram_bins < 8 || self.histogram_bins > 100_000 {
            return Err(setting("histogram_bins", self.histogram_bins, "8 to 100000"));
        }
        if !(self.curvature_window > 0.0 && self.curvature_window < std::f64::consts::PI) {
            return Err(setting("curvature_window", self.curvature_window, "(0, pi) rad"));
        }
        if !(self.sample_interval.is_finite() && self.sample_interval >= 0.0) {
            return Err(setting("sample_interval", self.sample_interval, "a time >= 0 (0: every step)"));
        }
        if self.chunk == 0 {
            return Err(setting("chunk", self.chunk, "at least 1"));
        }
        if let Some(sp) = &self.spectrum {
            if !(sp.segment.is_power_of_two() && (16..=1 << 20).contains(&sp.segment)) {
                return Err(setting("psd_segment", sp.segment, "a power of two from 16 to 1048576"));
            }
            if !(sp.interval.is_finite() && sp.interval > 0.0) {
                return Err(setting("psd_interval", sp.interval, "a time > 0"));
            }
            if !(0.0..=0.9).contains(&sp.overlap) {
                return Err(setting("psd_overlap", sp.overlap, "[0, 0.9]"));
            }
            let every = ((sp.interval / self.dt).round() as u64).max(1);
            let (steps, burn) = self.steps();
            if (steps - burn) / every < sp.segment as u64 {
                return Err(setting(
                    "psd_segment",
                    sp.segment,
                    format!(
                        "longer than the observed run ({} samples): shorten it or raise t_end",
                        (steps - burn) / every
                    ),
                ));
            }
        }
        if let Some(a) = &self.adaptive {
            if let Some(z) = a.z
                && !(z.is_finite() && z > 0.0 && z <= 10.0)
            {
                return Err(setting("adaptive.z", z, "allowed: a significance in (0, 10] standard errors"));
            }
            if let Some(f) = a.futility {
                if !(f.is_finite() && f > 0.0 && f <= 0.5) {
                    return Err(setting(
                        "adaptive.futility",
                        f,
                        "allowed: a probability in (0, 0.5] (stop once the chance of deciding the class by the cap is below it)",
                    ));
                }
                if a.z.is_none() || a.metric.is_some() {
                    return Err(setting(
                        "adaptive.futility",
                        f,
                        "applies to the class rule alone: allowed with z = ... and without metric/rel_se",
                    ));
                }
            }
            if let Some(m) = &a.metric
                && !(m.rel_se.is_finite() && m.rel_se > 0.0 && m.rel_se < 1.0)
            {
                return Err(setting("adaptive.rel_se", m.rel_se, "allowed: a relative standard error in (0, 1)"));
            }
            if a.z.is_none() && a.metric.is_none() {
                return Err(setting(
                    "adaptive",
                    "{}",
                    "a rule: z = ..., or metric = \"...\" with rel_se = ..., or both",
                ));
            }
            // After the rule's own values: a bad z is not reported as the default first batch.
            if a.first < 2 || a.first > self.realizations {
                return Err(setting(
                    "adaptive.first",
                    a.first,
                    format!("allowed: 2 to realizations = {} (the cap)", self.realizations),
                ));
            }
        }
        if let Some(lanes) = self.lanes.filter(|l| ![1, 2, 4, 8, 16].contains(l)) {
            return Err(setting("lanes", lanes, "1, 2, 4, 8 or 16"));
        }
        let modes = integrate::linear_modes(model, &model.stability_state())
            .map_err(|e| setting("dt", self.dt, format!("no step is stable: {e}")))?;
        if !self.scheme.is_stable(&modes, self.dt) {
            let fastest = modes.iter().map(|(re, im)| re.hypot(*im)).fold(0.0, f64::max);
            let largest = self.scheme.largest_stable_step(&modes);
            return Err(setting(
                "dt",
                self.dt,
                format!(
                    "too large for the fastest mode (|lambda| = {}): {} is unstable above dt = {}; use dt <= {}",
                    crate::io::number::significant(fastest, 4),
                    self.scheme,
                    crate::io::number::significant(largest, 4),
                    crate::io::number::significant(0.5 * largest, 4),
                ),
            ));
        }
        Ok(())
    }
}

/// Receives progress reports and may ask for a stop; the defaults do nothing, so a plain run
/// pays nothing.
pub trait Progress: Sync {
    fn realizations_done(&self, _count: u64) {}
    /// Checked before each chunk starts and every 4096 steps within one: `true` abandons the
    /// chunks and the ensemble returns [`EnsembleError::Cancelled`]. A run that is never
    /// cancelled computes exactly what it would without this hook.
    fn cancelled(&self) -> bool {
        false
    }
}

/// No progress reporting.
pub struct Silent;
impl Progress for Silent {}

/// What one realization leaves behind.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Realization {
    /// Time average of every channel over the observed steps.
    pub(crate) means: Vec<f64>,
    /// The martingale controls over the same window (`controls`): mean zero.
    pub(crate) controls: Vec<f64>,
    /// Whether the unwrapped angle spanned at least one full turn while observed.
    pub(crate) full_turn: bool,
    /// Net turns per unit τ while observed.
    pub(crate) turn_rate: f64,
}

/// The reduced statistics of one ensemble.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleStats {
    /// Channel names: the model's, then the curvature kernels where the model has an angle.
    pub channels: Vec<&'static str>,
    /// Ensemble mean and standard error of every channel's time average (plain).
    pub mean: Vec<f64>,
    pub se: Vec<f64>,
    /// The same means estimated with the martingale control variates, and their SEs.
    pub controlled: controls::Controlled,
    pub realizations: u64,
    /// Realizations that finished with finite values and entered the statistics.
    pub valid: u64,
    /// Realizations that went non-finite: counted, excluded, reported.
    pub non_finite: u64,
    /// Observed steps per realization.
    pub samples_per_realization: u64,
    /// Counts of the wrapped angle over [−π, π) (empty without an angle).
    pub histogram: Vec<u64>,
    /// Fraction of valid realizations whose angle made at least one full turn.
    pub full_turn_fraction: f64,
    /// Mean and SE of |net turns| per unit τ.
    pub turn_rate: (f64, f64),
    /// Averaged PSDs of the model's signals, where asked for.
    pub spectra: Vec<spectrum::Spectrum>,
}

impl EnsembleStats {
    /// Plain mean and SE of a channel by name.
    pub fn channel(&self, name: &str) -> (f64, f64) {
        match self.channels.iter().position(|c| *c == name) {
            Some(i) => (self.mean[i], self.se[i]),
            None => (f64::NAN, f64::NAN),
        }
    }

    /// Controlled mean and SE of a channel by name (`controls`).
    pub fn channel_controlled(&self, name: &str) -> (f64, f64) {
        match self.channels.iter().position(|c| *c == name) {
            Some(i) => (self.controlled.mean[i], self.controlled.se[i]),
            None => (f64::NAN, f64::NAN),
        }
    }
}

/// Run the ensemble of one point. `seed` is the spec's seed and `point_key` the point's key:
/// together with the realization index they fix every random number.
pub fn run<const N: usize, M: Sde<N>>(
    model: &M,
    settings: &EnsembleSettings,
    seed: u64,
    point_key: u64,
    progress: &dyn Progress,
) -> Result<EnsembleStats, EnsembleError> {
    let mut run = EnsembleRun::new(model, settings, seed, point_key)?;
    run.extend_to(settings.realizations, progress)?;
    Ok(run.stats())
}

/// One point's ensemble, grown in batches: realizations 0..n, reduced at any n. The
/// statistics after growing to n are those of a fixed run of n realizations, to the bit,
/// whatever the batches were (results are kept per realization and reduced in index order;
/// batches must not split a spectral group, see [`sequential::Adaptive::looks`]).
pub struct EnsembleRun<'a, const N: usize, M: Sde<N>> {
    model: &'a M,
    settings: &'a EnsembleSettings,
    seed: u64,
    point_key: u64,
    channels: Vec<&'static str>,
    kernel: Option<CurvatureKernel>,
    slots: Vec<usize>,
    signals: Vec<&'static str>,
    spectrum: Option<spectrum::WelchPlan>,
    results: Vec<ChunkResult>,
    done: u64,
}

impl<'a, const N: usize, M: Sde<N>> EnsembleRun<'a, N, M> {
    /// Check the settings against the model; nothing runs yet.
    pub fn new(model: &'a M, settings: &'a EnsembleSettings, seed: u64, point_key: u64) -> Result<Self, EnsembleError> {
        settings.validate(model)?;
        let mut channels = model.channels();
        let kernel = model.angle().map(|_| settings.kernel());
        let mut slots: Vec<usize> = (0..channels.len()).collect();
        assert!(
            slots.len() <= CurvatureKernel::SLOTS[0],
            "a model may observe at most {} channels",
            CurvatureKernel::SLOTS[0]
        );
        if kernel.is_some() {
            channels.extend(CurvatureKernel::CHANNELS);
            slots.extend(CurvatureKernel::SLOTS);
        }
        let signals = model.signals();
        let spectrum = settings.spectrum.map(|sp| spectrum::WelchPlan::new(sp, settings.dt, signals.len()));
        Ok(EnsembleRun {
            model,
            settings,
            seed,
            point_key: settings.common_noise.stream_key(point_key),
            channels,
            kernel,
            slots,
            signals,
            spectrum,
            results: Vec::new(),
            done: 0,
        })
    }

    /// Realizations run so far.
    pub fn done(&self) -> u64 {
        self.done
    }

    /// Run realizations `done..n`. Cancelled between chunks: the realizations of this call are
    /// then dropped, and the run stays as it was.
    pub fn extend_to(&mut self, n: u64, progress: &dyn Progress) -> Result<(), EnsembleError> {
        let (model, settings) = (self.model, self.settings);
        let job = block::BlockJob {
            settings,
            kernel: self.kernel.as_ref(),
            slots: self.slots.clone(),
            seed: self.seed,
            point_key: self.point_key,
            spectrum: self.spectrum.as_ref(),
            progress,
        };
        // Spectra are reduced in fixed groups of realizations; chunks must not split a group.
        let chunk = if job.spectrum.is_some() {
            (settings.chunk as u64).div_ceil(spectrum::GROUP) * spectrum::GROUP
        } else {
            settings.chunk as u64
        };
        let start = self.done;
        let chunks = n.saturating_sub(start).div_ceil(chunk);
        let (simd, lanes) = (settings.simd.resolve(), settings.lane_width());
        let results: Option<Vec<ChunkResult>> = (0..chunks)
            .into_par_iter()
            .map(|c| {
                if progress.cancelled() {
                    return None;
                }
                let range = start + c * chunk..(start + (c + 1) * chunk).min(n);
                let wanted = range.end - range.start;
                let r = match lanes {
                    1 => run_chunk::<N, 1, M>(model, &job, range, simd),
                    2 => run_chunk::<N, 2, M>(model, &job, range, simd),
                    4 => run_chunk::<N, 4, M>(model, &job, range, simd),
                    16 => run_chunk::<N, 16, M>(model, &job, range, simd),
                    _ => run_chunk::<N, 8, M>(model, &job, range, simd),
                };
                // Cut short by a stop request (see `block::realize_block`): discarded.
                if r.0.len() as u64 != wanted {
                    return None;
                }
                progress.realizations_done(r.0.len() as u64);
                Some(r)
            })
            .collect();
        self.results.extend(results.ok_or(EnsembleError::Cancelled)?);
        self.done = self.done.max(n);
        Ok(())
    }

    /// The means of channel `name` over consecutive batches of `batch` realizations
    /// (see [`batches`]).
    pub fn batch_means(&self, name: &str, batch: u64) -> Vec<f64> {
        let Some(channel) = self.channels.iter().position(|c| *c == name) else {
            return Vec::new();
        };
        let realizations = self.results.iter().flat_map(|r| r.0.iter());
        batches::batch_means(realizations.map(|r| r.as_ref().map(|r| r.means[channel])), batch)
    }

    /// The statistics of realizations 0..done.
    pub fn stats(&self) -> EnsembleStats {
        let mut stats = reduce(self.channels.clone(), self.settings, self.done, &self.results);
        if let Some(plan) = &self.spectrum {
            let groups: Vec<spectrum::GroupSum> = self.results.iter().flat_map(|r| r.2.iter().cloned()).collect();
            stats.spectra = spectrum::reduce(plan, &self.signals, &groups);
        }
        stats
    }
}

type ChunkResult = (Vec<Option<Realization>>, Vec<u64>, Vec<spectrum::GroupSum>);

/// One chunk of realizations in blocks of L lanes, on the chosen instruction set.
fn run_chunk<const N: usize, const L: usize, M: Sde<N>>(
    model: &M,
    job: &block::BlockJob,
    range: std::ops::Range<u64>,
    simd: Simd,
) -> ChunkResult {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: `Simd::resolve` only returns these variants where the CPU has the feature.
        match simd {
            Simd::Avx512 => return unsafe { chunk_avx512::<N, L, M>(model, job, range) },
            Simd::Avx2 => return unsafe { chunk_avx2::<N, L, M>(model, job, range) },
            _ => {}
        }
    }
    let _ = simd;
    chunk_portable::<N, L, M>(model, job, range)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn chunk_avx2<const N: usize, const L: usize, M: Sde<N>>(
    model: &M,
    job: &block::BlockJob,
    range: std::ops::Range<u64>,
) -> ChunkResult {
    chunk_portable::<N, L, M>(model, job, range)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn chunk_avx512<const N: usize, const L: usize, M: Sde<N>>(
    model: &M,
    job: &block::BlockJob,
    range: std::ops::Range<u64>,
) -> ChunkResult {
    chunk_portable::<N, L, M>(model, job, range)
}

#[inline(always)]
fn chunk_portable<const N: usize, const L: usize, M: Sde<N>>(
    model: &M,
    job: &block::BlockJob,
    range: std::ops::Range<u64>,
) -> ChunkResult {
    let bins = if job.kernel.is_some() { job.settings.histogram_bins } else { 0 };
    let mut histogram = vec![0u64; bins];
    let mut out = Vec::with_capacity((range.end - range.start) as usize);
    let mut groups = Vec::new();
    let mut first = range.start;
    while first < range.end {
        let count = ((range.end - first) as usize).min(L);
        block::realize_block::<N, L, M>(model, job, first, count, &mut histogram, &mut out, &mut groups);
        first += count as u64;
    }
    (out, histogram, groups)
}

#[cfg(test)]
mod selection;
#[cfg(test)]
mod tests;
