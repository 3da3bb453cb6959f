//! The ensemble options as a user gives them: one type for a spec's `[ensemble]` table (serde)
//! and for the ensemble flags of `ipva point`, `bench` and `converge` (clap), turned into
//! [`EnsembleSettings`] by one function, so that a key means the same and is refused with the
//! same words wherever it is written. Errors name the key (`adaptive.first`); the spec maps it to
//! its `file:line:column`, the CLI to its flag (`--adaptive-first`).

use serde::Deserialize;

use super::pdf::KernelShape;
use super::sequential::{Adaptive, MetricTarget};
use super::spectrum::SpectrumSettings;
use super::stream::CommonNoise;
use super::{EnsembleError, EnsembleSettings, Simd, setting};
use crate::integrate::Scheme;
use crate::integrate::noise::Noise;

/// The first batch of a sequential ensemble when `adaptive.first` is not given.
pub const DEFAULT_FIRST_BATCH: u64 = 250;

/// `[ensemble]` of a sweep spec, or the ensemble flags. A key left out takes the engine's
/// default ([`EnsembleSettings::default`]).
#[derive(Debug, Clone, Default, PartialEq, clap::Args, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleOptions {
    /// Realizations in the ensemble (the cap of a sequential one).
    #[arg(long)]
    pub realizations: Option<u64>,
    /// End time of each realization, dimensionless (burn-in included).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Dimensionless time discarded before averaging.
    #[arg(long)]
    pub burn_in: Option<f64>,
    /// Dimensionless time step.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Integration scheme: heun (weak order 2) or em (Euler-Maruyama, the seed's).
    #[arg(long)]
    pub scheme: Option<String>,
    /// Bins of the pendulum-angle histogram over [-pi, pi).
    #[arg(long = "bins", value_name = "BINS")]
    pub histogram_bins: Option<u64>,
    /// Half-width (rad) of the window in which the PDF curvature at 0 is fitted.
    #[arg(long)]
    pub curvature_window: Option<f64>,
    /// Weight of the curvature fit in the window: indicator (the default) or biweight
    /// ((1 - phi^2/w^2)^2, smooth at the window's edges).
    #[arg(long)]
    pub curvature_kernel: Option<String>,
    /// Common random numbers: off (the default: every point its own streams) or sweep
    /// (realization i has the same noise at every point of the sweep).
    #[arg(long)]
    pub common_noise: Option<String>,
    /// Realizations per work item of the thread pool (speed only).
    #[arg(long)]
    pub chunk: Option<u64>,
    /// Wiener increments: three-point (default for heun; weak order 2 needs no more) or gaussian.
    #[arg(long)]
    pub noise: Option<String>,
    /// Realizations stepped together in SIMD lanes: 1, 2, 4, 8 or 16 (speed only; default: 16 on AVX-512, 8 on AVX2, 4 portable).
    #[arg(long)]
    pub lanes: Option<u64>,
    /// Instruction set for the lanes: auto (the widest the CPU has), portable, avx2, avx512 (speed only).
    #[arg(long)]
    pub simd: Option<String>,
    /// Time between observations, dimensionless (default 0.1; 0: every step).
    #[arg(long)]
    pub sample_interval: Option<f64>,
    /// Estimate power spectral densities (Welch) with segments of this many samples.
    #[arg(long)]
    pub psd_segment: Option<u64>,
    /// Time between PSD samples, dimensionless (default 0.1).
    #[arg(long)]
    pub psd_interval: Option<f64>,
    /// Overlap of consecutive Welch segments, in [0, 0.9].
    #[arg(long)]
    pub psd_overlap: Option<f64>,
    /// The largest fraction of a point's realizations that may go non-finite (default 0; the
    /// point fails past it, in a sweep as in `ipva point`).
    #[arg(long)]
    pub max_non_finite: Option<f64>,
    /// A sequential ensemble: `realizations` becomes the cap.
    #[command(flatten)]
    #[serde(default)]
    pub adaptive: Option<AdaptiveOptions>,
}

/// `adaptive = { first = 250, z = 3.0, metric = "power_harvested", rel_se = 0.005 }`, or the
/// `--adaptive-*` flags: stop a point once its class is decided at z (and, where given, the
/// metric is known to rel_se).
#[derive(Debug, Clone, Default, PartialEq, clap::Args, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveOptions {
    /// Sequential ensemble: the first batch (then 2x, 4x, ... up to --realizations, the cap).
    #[arg(long = "adaptive-first", id = "adaptive_first", value_name = "N")]
    pub first: Option<u64>,
    /// Sequential ensemble: stop once the PDF class is decided at this significance (SEs).
    #[arg(long = "adaptive-z", id = "adaptive_z", value_name = "Z")]
    pub z: Option<f64>,
    /// Sequential ensemble: stop only once this metric is known to --adaptive-rel-se.
    #[arg(long = "adaptive-metric", id = "adaptive_metric", value_name = "METRIC")]
    pub metric: Option<String>,
    /// Sequential ensemble: the relative standard error --adaptive-metric must reach.
    #[arg(long = "adaptive-rel-se", id = "adaptive_rel_se", value_name = "REL_SE")]
    pub rel_se: Option<f64>,
    /// Sequential ensemble: stop as futile once the chance of deciding the class by the cap is
    /// below this probability.
    #[arg(long = "adaptive-futility", id = "adaptive_futility", value_name = "P")]
    pub futility: Option<f64>,
}

impl EnsembleOptions {
    /// The settings these options give over the defaults. Names are parsed here; ranges are
    /// checked by [`EnsembleSettings::validate`] (they depend on the model).
    pub fn settings(&self) -> Result<EnsembleSettings, EnsembleError> {
        let mut s = EnsembleSettings::default();
        let set = |target: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *target = v;
            }
        };
        if let Some(v) = self.realizations {
            s.realizations = v;
        }
        set(&mut s.t_end, self.t_end);
        set(&mut s.burn_in, self.burn_in);
        set(&mut s.dt, self.dt);
        set(&mut s.curvature_window, self.curvature_window);
        set(&mut s.sample_interval, self.sample_interval);
        if let Some(name) = &self.scheme {
            s.scheme = Scheme::from_name(name).ok_or_else(|| {
                let names: Vec<_> = Scheme::ALL.iter().map(|s| s.name()).collect();
                setting("scheme", format!("{name:?}"), format!("unknown scheme; allowed: {}", names.join(", ")))
            })?;
        }
        // The noise follows the scheme unless it is given.
        s.noise = s.scheme.default_noise();
        if let Some(name) = &self.noise {
            s.noise = Noise::from_name(name).ok_or_else(|| {
                setting("noise", format!("{name:?}"), "unknown noise; allowed: three-point, gaussian")
            })?;
        }
        if let Some(name) = &self.curvature_kernel {
            s.curvature_kernel = KernelShape::from_name(name).ok_or_else(|| {
                setting("curvature_kernel", format!("{name:?}"), "unknown kernel; allowed: indicator, biweight")
            })?;
        }
        if let Some(name) = &self.common_noise {
            s.common_noise = CommonNoise::from_name(name)
                .ok_or_else(|| setting("common_noise", format!("{name:?}"), "allowed: off, sweep"))?;
        }
        if let Some(name) = &self.simd {
            s.simd = Simd::from_name(name).ok_or_else(|| {
                setting("simd", format!("{name:?}"), "unknown instruction set; allowed: auto, portable, avx2, avx512")
            })?;
        }
        let whole = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
        if let Some(v) = self.histogram_bins {
            s.histogram_bins = whole(v);
        }
        if let Some(v) = self.chunk {
            s.chunk = whole(v);
        }
        if let Some(v) = self.lanes {
            s.lanes = Some(whole(v));
        }
        if self.psd_segment.is_some() || self.psd_interval.is_some() || self.psd_overlap.is_some() {
            let mut sp = SpectrumSettings::default();
            if let Some(v) = self.psd_segment {
                sp.segment = whole(v);
            }
            set(&mut sp.interval, self.psd_interval);
            set(&mut sp.overlap, self.psd_overlap);
            s.spectrum = Some(sp);
        }
        s.adaptive = self.adaptive.as_ref().map(AdaptiveOptions::rule).transpose()?;
        Ok(s)
    }

    /// `max_non_finite`: a fraction in [0, 1], 0 by default (any non-finite realization fails
    /// its point).
    pub fn max_non_finite(&self) -> Result<f64, EnsembleError> {
        let x = self.max_non_finite.unwrap_or(0.0);
        if !(0.0..=1.0).contains(&x) {
            return Err(setting("max_non_finite", x, "allowed: a fraction of the realizations in [0, 1]"));
        }
        Ok(x)
    }

    /// The key a command-line user writes for `key`: `--adaptive-first` for `adaptive.first`.
    pub fn flag(key: &str) -> String {
        match key {
            "histogram_bins" => "--bins".to_string(),
            "adaptive" => "--adaptive-*".to_string(),
            _ => format!("--{}", key.replace(['.', '_'], "-")),
        }
    }
}

impl AdaptiveOptions {
    /// The stopping rule: which keys need which (ranges are checked with the other settings).
    fn rule(&self) -> Result<Adaptive, EnsembleError> {
        let metric = match (&self.metric, self.rel_se) {
            (Some(name), Some(rel_se)) => Some(MetricTarget { name: name.clone(), rel_se }),
            (None, None) => None,
            (Some(name), None) => {
                return Err(setting(
                    "adaptive.metric",
                    format!("{name:?}"),
                    "needs `rel_se` beside it (the relative SE to reach)",
                ));
            }
            (None, Some(rel_se)) => {
                return Err(setting("adaptive.rel_se", rel_se, "needs `metric` beside it (which metric's SE)"));
            }
        };
        if self.z.is_none() && metric.is_none() {
            return Err(setting(
                "adaptive",
                "{ .. }",
                "no stopping rule; allowed: z = ... (class decided), metric = \"...\" with rel_se = ..., or both",
            ));
        }
        Ok(Adaptive { first: self.first.unwrap_or(DEFAULT_FIRST_BATCH), z: self.z, metric, futility: self.futility })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_options_are_the_defaults_and_the_noise_follows_the_scheme() {
        assert_eq!(EnsembleOptions::default().settings().unwrap(), EnsembleSettings::default());
        let em = EnsembleOptions { scheme: Some("em".into()), ..Default::default() }.settings().unwrap();
        assert_eq!(em.noise, Scheme::EulerMaruyama.default_noise());
        let given =
            EnsembleOptions { scheme: Some("em".into()), noise: Some("three-point".into()), ..Default::default() };
        assert_eq!(given.settings().unwrap().noise, Noise::ThreePoint);
    }

    #[test]
    fn a_rule_needs_its_partner_keys_and_each_error_names_its_key() {
        let adaptive = |a: AdaptiveOptions| EnsembleOptions { adaptive: Some(a), ..Default::default() }.settings();
        let key = |r: Result<EnsembleSettings, EnsembleError>| r.unwrap_err().key();
        assert_eq!(key(adaptive(AdaptiveOptions { first: Some(32), ..Default::default() })), "adaptive");
        assert_eq!(
            key(adaptive(AdaptiveOptions { z: Some(3.0), metric: Some("x".into()), ..Default::default() })),
            "adaptive.metric"
        );
        assert_eq!(key(adaptive(AdaptiveOptions { rel_se: Some(0.01), ..Default::default() })), "adaptive.rel_se");
        let rule = adaptive(AdaptiveOptions { z: Some(3.0), ..Default::default() }).unwrap().adaptive.unwrap();
        assert_eq!(rule.first, DEFAULT_FIRST_BATCH);
        let bad = EnsembleOptions { scheme: Some("rk4".into()), ..Default::default() };
        assert!(bad.settings().unwrap_err().to_string().contains("unknown scheme; allowed: em, heun"));
        assert_eq!(EnsembleOptions::flag("adaptive.rel_se"), "--adaptive-rel-se");
        assert_eq!(EnsembleOptions::flag("histogram_bins"), "--bins");
    }

    #[test]
    fn kernel_and_common_noise_are_parsed_by_name() {
        let s = EnsembleOptions {
            curvature_kernel: Some("biweight".into()),
            common_noise: Some("sweep".into()),
            ..Default::default()
        }
        .settings()
        .unwrap();
        assert_eq!((s.curvature_kernel, s.common_noise), (KernelShape::Biweight, CommonNoise::Sweep));
        let bad = EnsembleOptions { common_noise: Some("line".into()), ..Default::default() };
        assert_eq!(bad.settings().unwrap_err().key(), "common_noise");
        let bad = EnsembleOptions { curvature_kernel: Some("box".into()), ..Default::default() };
        assert!(bad.settings().unwrap_err().to_string().contains("allowed: indicator, biweight"));
    }
}
