//! The ensemble runner's invariants: bit-identity across threads, chunks, lanes, instruction
//! sets and batches; setting errors; non-finite realizations.

use super::*;
use crate::model::quarter_car::QuarterCar;
use crate::model::sdof::Sdof;
use crate::model::{ModelKind, ParamSet};

fn bits(stats: &EnsembleStats) -> Vec<u64> {
    let (controlled, used) = (&stats.controlled, stats.controlled.used as u64);
    let mut v: Vec<u64> =
        stats.mean.iter().chain(&stats.se).chain(&controlled.mean).chain(&controlled.se).map(|x| x.to_bits()).collect();
    v.push(used);
    v.extend(&stats.histogram);
    v.extend([
        stats.valid,
        stats.full_turn_fraction.to_bits(),
        stats.turn_rate.0.to_bits(),
        stats.turn_rate.1.to_bits(),
    ]);
    v
}

fn run_with<const N: usize, M: Sde<N>>(model: &M, threads: usize, chunk: usize) -> Vec<u64> {
    run_full(model, threads, chunk, 8, Simd::Auto, Noise::ThreePoint)
}

fn run_full<const N: usize, M: Sde<N>>(
    model: &M,
    threads: usize,
    chunk: usize,
    lanes: usize,
    simd: Simd,
    noise: Noise,
) -> Vec<u64> {
    let settings = EnsembleSettings {
        realizations: 37,
        t_end: 60.0,
        burn_in: 10.0,
        chunk,
        lanes: Some(lanes),
        simd,
        noise,
        ..Default::default()
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    bits(&pool.install(|| run(model, &settings, 42, 0xabc, &Silent).unwrap()))
}

/// Invariant 1: the same statistics to the bit for 1 or 2 threads and any chunk size.
#[test]
fn bit_identical_across_threads_and_chunks() {
    let qc = QuarterCar::new(&ParamSet::defaults(ModelKind::QuarterCar));
    let reference = run_with(&qc, 1, 16);
    for (threads, chunk) in [(2, 16), (2, 1), (1, 5), (2, 64)] {
        assert_eq!(run_with(&qc, threads, chunk), reference, "threads {threads}, chunk {chunk}");
    }
    let sdof = Sdof::new(&ParamSet::defaults(ModelKind::Sdof));
    assert_eq!(run_with(&sdof, 2, 3), run_with(&sdof, 1, 37));
}

/// ... and for every lane width and instruction set, with both noises.
#[test]
fn bit_identical_across_lanes_and_instruction_sets() {
    for simd in [Simd::Avx2, Simd::Avx512] {
        if simd.resolve() != simd {
            eprintln!("SKIPPED: {} bit-identity (this CPU lacks it; only the paths it has are compared)", simd.name());
        }
    }
    let qc = QuarterCar::new(&ParamSet::defaults(ModelKind::QuarterCar));
    let sdof = Sdof::new(&ParamSet::defaults(ModelKind::Sdof));
    for noise in [Noise::ThreePoint, Noise::Gaussian] {
        let reference = run_full(&qc, 1, 16, 1, Simd::Portable, noise);
        let sdof_reference = run_full(&sdof, 1, 16, 1, Simd::Portable, noise);
        for lanes in [2, 4, 8, 16] {
            // Only the instruction sets this CPU has: the others resolve to the portable path,
            // and comparing that with itself would say nothing.
            for simd in [Simd::Portable, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.resolve() == *s) {
                assert_eq!(run_full(&qc, 2, 16, lanes, simd, noise), reference, "{lanes} lanes, {simd:?}, {noise}");
                assert_eq!(run_full(&sdof, 1, 5, lanes, simd, noise), sdof_reference, "sdof {lanes} {simd:?}");
            }
        }
    }
}

/// A sequential ensemble's statistics at n are a fixed run's of n, whatever the batches —
/// with spectra too, whose groups the batches must not split.
#[test]
fn grown_in_batches_equals_a_fixed_run() {
    let qc = QuarterCar::new(&ParamSet::defaults(ModelKind::QuarterCar));
    let fixed = |n: u64, spectrum| {
        let settings =
            EnsembleSettings { realizations: n, t_end: 60.0, burn_in: 10.0, chunk: 7, spectrum, ..Default::default() };
        run(&qc, &settings, 42, 0xabc, &Silent).unwrap()
    };
    let settings = EnsembleSettings { realizations: 100, t_end: 60.0, burn_in: 10.0, chunk: 7, ..Default::default() };
    let mut grown = EnsembleRun::new(&qc, &settings, 42, 0xabc).unwrap();
    for n in [3, 10, 37] {
        grown.extend_to(n, &Silent).unwrap();
        assert_eq!(grown.stats(), fixed(n, None), "after growing to {n}");
    }
    let sp = Some(spectrum::SpectrumSettings { segment: 64, interval: 0.1, overlap: 0.5 });
    let settings = EnsembleSettings { spectrum: sp, ..settings };
    let mut grown = EnsembleRun::new(&qc, &settings, 42, 0xabc).unwrap();
    grown.extend_to(64, &Silent).unwrap();
    grown.extend_to(150, &Silent).unwrap();
    assert_eq!(grown.stats(), fixed(150, sp));
}

#[test]
fn bad_settings_name_the_key_and_range() {
    let qc = QuarterCar::new(&ParamSet::defaults(ModelKind::QuarterCar));
    let cases: [(EnsembleSettings, &str); 4] = [
        (EnsembleSettings { realizations: 0, ..Default::default() }, "`realizations`"),
        (EnsembleSettings { dt: 2.0, ..Default::default() }, "too large for the fastest mode"),
        (EnsembleSettings { t_end: 50.0, burn_in: 100.0, ..Default::default() }, "`t_end`"),
        (EnsembleSettings { histogram_bins: 2, ..Default::default() }, "`histogram_bins`"),
    ];
    for (settings, expected) in cases {
        let err = settings.validate(&qc).unwrap_err().to_string();
        assert!(err.contains(expected), "{err}");
    }
}

/// A realization that blows up is counted and excluded, not averaged in.
#[test]
fn non_finite_realizations_are_counted_and_excluded() {
    struct Exploding;
    impl Sde<2> for Exploding {
        fn noise_intensity(&self) -> f64 {
            1.0
        }
        fn deriv(&self, y: &[f64; 2]) -> crate::model::Deriv<2> {
            // Stable at rest (so validation passes) but y0 grows like y0^3: blows up.
            crate::model::Deriv::without_angle([-y[0] + y[0].powi(3), 0.0], [1.0, 0.0])
        }
        fn angle(&self) -> Option<usize> {
            Some(1)
        }
        fn channels(&self) -> Vec<&'static str> {
            vec!["y_sq"]
        }
        fn observe(&self, y: &[f64; 2], _d: &crate::model::Deriv<2>, out: &mut crate::model::Channels) {
            out[0] = y[0] * y[0];
        }
    }
    let settings = EnsembleSettings { realizations: 20, t_end: 200.0, burn_in: 1.0, dt: 0.01, ..Default::default() };
    let stats = run(&Exploding, &settings, 1, 2, &Silent).unwrap();
    assert!(stats.non_finite > 0, "some realizations should blow up");
    assert_eq!(stats.valid + stats.non_finite, 20);
    assert!(stats.mean.iter().all(|m| m.is_finite() || stats.valid < 2));
}

/// The default observation interval (0.1, every 5th step at dt = 0.02) against observing every
/// step, on the default quarter car with the same streams: every channel's mean agrees within
/// 3 SE and every SE within 2 % (measured: 0.3 % at most, 0.8 % for the curvature kernel). The
/// channels decorrelate over τ ~ 1–50, so the samples left out carry almost no information.
/// The exceptions are the two energy rates, `power_pendulum` and `power_rotor` (dT/dt, mean zero
/// in stationarity): observed every step their time average telescopes to ΔT/T, so subsampling
/// raises their SE (measured 1.6× and 2.4×), yet it stays below 1e-4 of the power into the IPVA.
#[test]
fn sample_interval_changes_no_standard_error() {
    let qc = QuarterCar::new(&ParamSet::defaults(ModelKind::QuarterCar));
    let at = |sample_interval: f64| {
        let settings = EnsembleSettings {
            realizations: 2000,
            t_end: 400.0,
            burn_in: 100.0,
            sample_interval,
            ..Default::default()
        };
        run(&qc, &settings, 7, 0x5a3, &Silent).unwrap()
    };
    let (every_step, default) = (at(0.0), at(EnsembleSettings::default().sample_interval));
    assert_eq!(default.samples_per_realization * 5, every_step.samples_per_realization);
    let power_ipva = default.channel("power_ipva").0;
    for (i, name) in default.channels.iter().enumerate() {
        let (m0, s0) = (every_step.mean[i], every_step.se[i]);
        let (m1, s1) = (default.mean[i], default.se[i]);
        if ["power_pendulum", "power_rotor"].contains(name) {
            assert!(s1 < 1e-4 * power_ipva, "{name}: SE {s1} against the power into the IPVA {power_ipva}");
            continue;
        }
        assert!((m1 - m0).abs() < 3.0 * s0, "{name}: mean {m1} against {m0} ± {s0}");
        assert!((s1 / s0 - 1.0).abs() < 0.02, "{name}: SE {s1} against {s0} ({:+.2} %)", 100.0 * (s1 / s0 - 1.0));
    }
}
