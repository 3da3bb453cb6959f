//! Streaming power spectral densities (Welch) of a model's signals, averaged over realizations.
//!
//! Each realization's signals (the generator velocity θ' − φ', the sprung-mass acceleration,
//! ...) are sampled every `interval` after burn-in into a ring buffer of `segment` samples.
//! Every `segment · (1 − overlap)` samples the latest segment is Hann-windowed and transformed,
//! and |X_k|² is accumulated, so memory is O(lanes × segment), independent of t_end.
//!
//! Normalization (the seed's frequency ω/ω0, one-sided): with Δ the sampling interval,
//! U = Σ w_n² and M the segment length, G(ω_k) = 2Δ|X_k|²/(2π U) at ω_k = 2πk/(MΔ), k ≥ 1 (the
//! DC bin is not doubled), so that ∫₀^∞ G dω ≈ E[x²] — the area under the curve is the mean
//! square, as the seed reads fig. 3.5 ("power is proportional to the area under the curve").
//! The linear benchmark's exact G is (q/π)|cᵀ(iωI − A)⁻¹b|² (`LinearSystem::psd`).
//!
//! Realizations are reduced in fixed groups of [`GROUP`] consecutive indices, each summed in
//! index order, so the mean and its standard error per frequency are bit-identical for any
//! thread count, chunk size or lane width.

use std::f64::consts::PI;
use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

pub use crate::model::MAX_SIGNALS;

/// Realizations per fixed reduction group.
pub const GROUP: u64 = 64;

/// How spectra are estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumSettings {
    /// Samples per Welch segment (a power of two).
    pub segment: usize,
    /// Time between samples, τ (rounded to whole steps).
    pub interval: f64,
    /// Fraction of a segment shared with the next, in [0, 0.9].
    pub overlap: f64,
}

impl Default for SpectrumSettings {
    fn default() -> Self {
        SpectrumSettings { segment: 1024, interval: 0.1, overlap: 0.5 }
    }
}

/// One signal's averaged one-sided PSD.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    pub signal: &'static str,
    /// ω/ω0 of each bin.
    pub omega: Vec<f64>,
    pub psd: Vec<f64>,
    pub se: Vec<f64>,
}

/// What every block shares: the FFT plan, the window and the bin scale.
pub struct WelchPlan {
    pub settings: SpectrumSettings,
    pub every: u64,
    pub hop: usize,
    fft: Arc<dyn Fft<f64>>,
    window: Vec<f64>,
    scale: f64,
    pub bins: usize,
    pub signals: usize,
    pub delta: f64,
}

impl WelchPlan {
    pub fn new(settings: SpectrumSettings, dt: f64, signals: usize) -> WelchPlan {
        let m = settings.segment;
        let every = ((settings.interval / dt).round() as u64).max(1);
        let delta = every as f64 * dt;
        let window: Vec<f64> = (0..m).map(|n| 0.5 - 0.5 * (2.0 * PI * n as f64 / m as f64).cos()).collect();
        let u: f64 = window.iter().map(|w| w * w).sum();
        let hop = ((m as f64 * (1.0 - settings.overlap)).round() as usize).max(1);
        WelchPlan {
            settings,
            every,
            hop,
            fft: FftPlanner::new().plan_fft_forward(m),
            window,
            scale: 2.0 * delta / (2.0 * PI * u),
            bins: m / 2 + 1,
            signals,
            delta,
        }
    }

    /// ω/ω0 of every bin.
    pub fn omega(&self) -> Vec<f64> {
        let m = self.settings.segment as f64;
        (0..self.bins).map(|k| 2.0 * PI * k as f64 / (m * self.delta)).collect()
    }
}

/// The Welch state of one block of L lanes.
pub struct Welch<const L: usize> {
    ring: Vec<[f64; L]>,
    /// Samples written so far (the ring position is `written % segment`).
    written: usize,
    since: usize,
    sums: Vec<[f64; L]>,
    segments: u64,
    scratch: Vec<Complex<f64>>,
}

impl<const L: usize> Welch<L> {
    pub fn new(plan: &WelchPlan) -> Welch<L> {
        Welch {
            ring: vec![[0.0; L]; plan.settings.segment * plan.signals],
            written: 0,
            since: 0,
            sums: vec![[0.0; L]; plan.bins * plan.signals],
            segments: 0,
            scratch: vec![Complex::new(0.0, 0.0); plan.settings.segment],
        }
    }

    /// Add one sample of every signal of every lane.
    #[allow(clippy::needless_range_loop)] // the ring and the sample are indexed by the same signal
    pub fn push(&mut self, plan: &WelchPlan, sample: &[[f64; L]; MAX_SIGNALS]) {
        let m = plan.settings.segment;
        let pos = self.written % m;
        for s in 0..plan.signals {
            self.ring[s * m + pos] = sample[s];
        }
        self.written += 1;
        self.since += 1;
        if self.written >= m && self.since >= plan.hop {
            self.since = 0;
            self.segment(plan);
        }
    }

    fn segment(&mut self, plan: &WelchPlan) {
        let m = plan.settings.segment;
        let oldest = self.written % m;
        for s in 0..plan.signals {
            for l in 0..L {
                for n in 0..m {
                    let x = self.ring[s * m + (oldest + n) % m][l];
                    self.scratch[n] = Complex::new(x * plan.window[n], 0.0);
                }
                plan.fft.process(&mut self.scratch);
                for k in 0..plan.bins {
                    // DC and Nyquist have no negative-frequency twin to fold in.
                    let fold = if k == 0 || 2 * k == m { 0.5 } else { 1.0 };
                    self.sums[s * plan.bins + k][l] += fold * plan.scale * self.scratch[k].norm_sqr();
                }
            }
        }
        self.segments += 1;
    }

    /// The mean periodogram of lane l (signals × bins), or None if no segment was complete.
    pub fn lane(&self, l: usize) -> Option<Vec<f64>> {
        (self.segments > 0).then(|| self.sums.iter().map(|s| s[l] / self.segments as f64).collect())
    }
}

/// Sums over one fixed group of realizations, in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSum {
    pub group: u64,
    pub count: u64,
    pub sum: Vec<f64>,
    pub sum_sq: Vec<f64>,
}

impl GroupSum {
    pub fn add(groups: &mut Vec<GroupSum>, index: u64, lane: &[f64]) {
        let group = index / GROUP;
        if groups.last().is_none_or(|g| g.group != group) {
            groups.push(GroupSum { group, count: 0, sum: vec![0.0; lane.len()], sum_sq: vec![0.0; lane.len()] });
        }
        let g = groups.last_mut().expect("just pushed");
        g.count += 1;
        for (i, x) in lane.iter().enumerate() {
            g.sum[i] += x;
            g.sum_sq[i] += x * x;
        }
    }
}

/// Mean and SE per bin over all groups, reduced in group order.
pub fn reduce(plan: &WelchPlan, names: &[&'static str], groups: &[GroupSum]) -> Vec<Spectrum> {
    let len = plan.bins * plan.signals;
    let (mut n, mut sum, mut sum_sq) = (0u64, vec![0.0; len], vec![0.0; len]);
    for g in groups {
        n += g.count;
        sum.iter_mut().zip(&g.sum).for_each(|(a, b)| *a += b);
        sum_sq.iter_mut().zip(&g.sum_sq).for_each(|(a, b)| *a += b);
    }
    let nf = n as f64;
    let omega = plan.omega();
    names
        .iter()
        .enumerate()
        .map(|(s, name)| {
            let range = s * plan.bins..(s + 1) * plan.bins;
            let psd: Vec<f64> = sum[range.clone()].iter().map(|x| x / nf).collect();
            let se = sum_sq[range]
                .iter()
                .zip(&psd)
                .map(|(q, m)| (((q - nf * m * m) / (nf - 1.0)).max(0.0) / nf).sqrt())
                .collect();
            Spectrum { signal: name, omega: omega.clone(), psd, se }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use crate::ensemble::{self, EnsembleSettings, Silent, Simd};
    use crate::linear::benchmark;
    use crate::model::{ModelKind, ParamSet};

    use super::SpectrumSettings;

    /// The exact benchmark PSD integrates to the Lyapunov mean square.
    #[test]
    fn exact_psd_integrates_to_the_mean_square() {
        let system = benchmark::quarter_car_locked(&ParamSet::defaults(ModelKind::QuarterCar));
        for output in ["theta_dot", "sprung_acceleration", "tire_deflection"] {
            let dw = 1e-3;
            let area: f64 = (0..200_000).map(|k| system.psd(output, (k as f64 + 0.5) * dw) * dw).sum();
            let exact = system.mean_square(output).unwrap();
            assert!((area / exact - 1.0).abs() < 2e-3, "{output}: area {area} vs {exact}");
        }
    }

    /// Welch on Monte Carlo of a linear benchmark: the area is the mean square, and above the
    /// resonance (away from the peak, whose window leakage dominates the small PSD below it)
    /// each bin agrees with the exact PSD within 3 SE plus 3 %.
    #[test]
    fn welch_matches_the_exact_psd_of_a_linear_system() {
        let system = benchmark::sdof_harvester_locked(&ParamSet::defaults(ModelKind::SdofHarvester));
        let sde = system.as_sde::<2>().unwrap();
        let settings = EnsembleSettings {
            realizations: 256,
            t_end: 2100.0,
            burn_in: 100.0,
            dt: 0.05,
            spectrum: Some(SpectrumSettings { segment: 512, interval: 0.2, overlap: 0.5 }),
            ..Default::default()
        };
        let stats = ensemble::run(&sde, &settings, 5, 6, &Silent).unwrap();
        let sp = stats.spectra.iter().find(|s| s.signal == "theta_dot").unwrap();
        let dw = sp.omega[1];
        let area: f64 = sp.psd.iter().map(|g| g * dw).sum();
        let exact = system.mean_square("theta_dot").unwrap();
        assert!((area / exact - 1.0).abs() < 0.02, "area {area} vs mean square {exact}");
        let mut checked = 0;
        for (k, &w) in sp.omega.iter().enumerate() {
            if (0.6..3.0).contains(&w) {
                let g = system.psd("theta_dot", w);
                assert!(
                    (sp.psd[k] - g).abs() < 3.0 * sp.se[k] + 0.03 * g,
                    "omega {w}: {} +- {} vs {g}",
                    sp.psd[k],
                    sp.se[k]
                );
                checked += 1;
            }
        }
        assert!(checked > 20);
    }

    #[test]
    fn spectra_are_bit_identical_across_chunks_lanes_and_threads() {
        let qc = crate::model::quarter_car::QuarterCar::new(&ParamSet::defaults(ModelKind::QuarterCar));
        let run = |threads: usize, chunk: usize, lanes: usize, simd: Simd| {
            let settings = EnsembleSettings {
                realizations: 150,
                t_end: 120.0,
                burn_in: 10.0,
                chunk,
                lanes: Some(lanes),
                simd,
                spectrum: Some(SpectrumSettings { segment: 256, interval: 0.1, overlap: 0.5 }),
                ..Default::default()
            };
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let stats = pool.install(|| ensemble::run(&qc, &settings, 1, 2, &Silent).unwrap());
            stats.spectra.iter().flat_map(|s| s.psd.iter().chain(&s.se).map(|x| x.to_bits())).collect::<Vec<_>>()
        };
        let reference = run(1, 64, 1, Simd::Portable);
        assert!(!reference.is_empty());
        // Only the instruction sets this CPU has (the others resolve to the portable path, and
        // comparing that with itself would say nothing); the missing ones are named.
        for simd in [Simd::Avx2, Simd::Avx512] {
            if simd.resolve() == simd {
                assert_eq!(run(2, 10, 16, simd), reference, "{simd:?}");
            } else {
                eprintln!("SKIPPED: {} spectrum bit-identity (this CPU lacks it)", simd.name());
            }
        }
        assert_eq!(run(2, 200, 4, Simd::Auto), reference);
    }
}
