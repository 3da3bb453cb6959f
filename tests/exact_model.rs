//! The exact test model `langevin-circle` against its closed form, and the boundary intervals'
//! coverage on it, with independent and with common random numbers. The Monte Carlo runs go
//! through the library (the ensemble, the Monte Carlo evaluator, the boundary estimator); the
//! sweep tests run the real binary.

mod common;

use common::*;
use ipva::boundary::{self, Line, Settings, Status};
use ipva::ensemble::batches::{self, PointBatches};
use ipva::ensemble::pdf::{CurvatureKernel, KernelShape, PdfClass};
use ipva::ensemble::stream::CommonNoise;
use ipva::ensemble::{EnsembleRun, EnsembleSettings, Silent};
use ipva::evaluate::monte_carlo;
use ipva::linear::circle::{CircleLaw, window_fit_boundary};
use ipva::model::langevin::LangevinCircle;
use ipva::model::{Channels, Deriv, ModelKind, ParamSet, PointConfig, Sde, Value};
use nalgebra::{DMatrix, DVector};

/// Coarse bins of the angle for the PDF test (the last is implied by the others).
const BINS: usize = 8;

/// The test model with the indicator of each of the first `BINS − 1` angle bins as a channel:
/// a realization's time average of one is its fraction of time in that bin.
struct Binned(LangevinCircle);

impl Sde<2> for Binned {
    fn noise_intensity(&self) -> f64 {
        self.0.noise_intensity()
    }
    const NOISE_ROWS: [bool; 2] = LangevinCircle::NOISE_ROWS;
    fn deriv(&self, y: &[f64; 2]) -> Deriv<2> {
        self.0.deriv(y)
    }
    fn stability_state(&self) -> [f64; 2] {
        self.0.stability_state()
    }
    fn angle(&self) -> Option<usize> {
        self.0.angle()
    }
    fn channels(&self) -> Vec<&'static str> {
        vec!["omega_sq", "bin_0", "bin_1", "bin_2", "bin_3", "bin_4", "bin_5", "bin_6"]
    }
    fn observe(&self, y: &[f64; 2], d: &Deriv<2>, out: &mut Channels) {
        self.0.observe(y, d, out);
        let bin = ((y[0] + std::f64::consts::PI) / (2.0 * std::f64::consts::PI) * BINS as f64) as usize;
        for k in 0..BINS - 1 {
            out[1 + k] = if bin == k { 1.0 } else { 0.0 };
        }
    }
}

fn params(kappa_2: f64) -> ParamSet {
    let mut p = ParamSet::defaults(ModelKind::LangevinCircle);
    p.set("kappa_2", kappa_2).unwrap();
    p
}

/// Hotelling's T² of the per-realization vectors (time in each of 7 bins, E[ω²], the window-fit
/// curvature) against their exact means: T² = n (x̄ − μ)ᵀ S⁻¹ (x̄ − μ), χ² with 9 degrees of
/// freedom for n = 2000 independent realizations (the F correction is 0.4 %). The threshold
/// 33.72 is χ²₉'s 1 − 10⁻⁴ quantile: each case fails falsely with probability 10⁻⁴, the test
/// 2 · 10⁻⁴. dt = 0.02 with Heun: `ipva converge --model langevin-circle --set kappa_2=-0.5
/// --statistic cos_phi --from-dt 0.1 --levels 4` bounds the step's bias at 0.03 SE of a 4000
/// realization run (docs/common-noise.md).
#[test]
fn stationary_pdf_matches_its_closed_form_within_hotelling_bounds() {
    let settings = EnsembleSettings { realizations: 2000, t_end: 250.0, burn_in: 50.0, ..Default::default() };
    let kernel = settings.kernel();
    for kappa_2 in [-0.9, -0.3] {
        let model = Binned(LangevinCircle::new(&params(kappa_2)));
        let law = CircleLaw::new(model.0.kappa_1, kappa_2);
        let mut run = EnsembleRun::new(&model, &settings, 11, 0xc1c1e).unwrap();
        run.extend_to(settings.realizations, &Silent).unwrap();
        let width = 2.0 * std::f64::consts::PI / BINS as f64;
        let mut columns: Vec<Vec<f64>> = Vec::new();
        let mut exact: Vec<f64> = Vec::new();
        for k in 0..BINS - 1 {
            columns.push(run.batch_means(&format!("bin_{k}"), 1));
            let a = -std::f64::consts::PI + k as f64 * width;
            exact.push(law.probability(a, a + width));
        }
        columns.push(run.batch_means("omega_sq", 1));
        exact.push(model.0.d);
        let curvature = run.batch_means("curvature_k2", 1).iter().map(|&k2| 2.0 * kernel.fit(0.0, k2).0).collect();
        columns.push(curvature);
        exact.push(law.window_fit(&kernel).0);
        let (p, n) = (columns.len(), columns[0].len());
        assert_eq!(n, 2000);
        let mean = DVector::from_fn(p, |i, _| columns[i].iter().sum::<f64>() / n as f64);
        let s = DMatrix::from_fn(p, p, |i, j| {
            columns[i].iter().zip(&columns[j]).map(|(a, b)| (a - mean[i]) * (b - mean[j])).sum::<f64>()
                / (n as f64 - 1.0)
        });
        let diff = &mean - DVector::from_vec(exact.clone());
        let t2 = n as f64 * (diff.transpose() * s.cholesky().unwrap().inverse() * &diff)[(0, 0)];
        assert!(t2 < 33.72, "kappa_2 = {kappa_2}: T^2 = {t2:.2} (chi2_9); means {mean:?} exact {exact:?}");
    }
}

/// The lines of the coverage test: κ₁ = 2, κ₂ from −0.8 to −0.2 in steps of 0.1, across the
/// window-fit boundary at −0.5176.
const LINE: [f64; 7] = [-0.8, -0.7, -0.6, -0.5, -0.4, -0.3, -0.2];

/// One line's crossing with `seed`: the interval the estimator gives (±∞ when unbounded),
/// or `None` where it finds no single crossing.
fn line_interval(settings: &EnsembleSettings, seed: u64) -> Option<(f64, f64, Status)> {
    let results: Vec<_> = LINE
        .iter()
        .map(|&k2| {
            let point =
                PointConfig::resolve(ModelKind::LangevinCircle, &[("kappa_2".into(), Value::Number(k2))]).unwrap();
            monte_carlo::evaluate(&point, settings, seed, &Silent).unwrap()
        })
        .collect();
    let curvature: Vec<f64> = results.iter().map(|r| r.curvature.second_derivative).collect();
    let points: Vec<PointBatches> = results
        .iter()
        .map(|r| PointBatches {
            se: r.curvature.second_derivative_se,
            realizations: r.stats.valid,
            batch_means: r.curvature_batches.as_ref().map_or(&[][..], |b| b.means.as_slice()),
        })
        .collect();
    let covariance = batches::covariance_row_major(&points);
    let class: Vec<PdfClass> = results.iter().map(|r| r.curvature.class).collect();
    let realizations: Vec<u64> = results.iter().map(|r| r.stats.realizations).collect();
    let line =
        Line { x: &LINE, curvature: &curvature, covariance: &covariance, class: &class, realizations: &realizations };
    let found = boundary::locate(&line, &Settings::default()).unwrap();
    let crossings: Vec<_> = found.iter().filter(|c| c.status != Status::WithinNoise).collect();
    match crossings[..] {
        [c] => Some((c.lower, c.upper, c.status)),
        _ => None,
    }
}

/// Coverage over `lines` independent lines (seeds 1..=lines): (covered, lines with one crossing,
/// median half-width of the bounded intervals).
fn coverage(common_noise: CommonNoise, lines: u64, realizations: u64, t_end: f64) -> (usize, usize, f64) {
    let settings = EnsembleSettings { realizations, t_end, burn_in: 20.0, common_noise, ..Default::default() };
    let exact =
        window_fit_boundary(2.0, &CurvatureKernel::new(settings.curvature_window, KernelShape::Indicator)).unwrap();
    let (mut covered, mut found, mut widths) = (0, 0, Vec::new());
    for seed in 1..=lines {
        // A line without a single crossing gives no interval, and counts as not covering.
        if let Some((lower, upper, _)) = line_interval(&settings, seed) {
            found += 1;
            if lower <= exact && exact <= upper {
                covered += 1;
            }
            if lower.is_finite() && upper.is_finite() {
                widths.push(0.5 * (upper - lower));
            }
        }
    }
    widths.sort_by(f64::total_cmp);
    let median = if widths.is_empty() { f64::NAN } else { widths[widths.len() / 2] };
    (covered, found, median)
}

/// 80 independent lines of 7 points, 200 realizations each at τ = 100: the share of 95 %
/// intervals containing the exact window-fit boundary (`linear::circle::window_fit_boundary`),
/// with independent and with common streams. Fails below 68 of 80, the issue's floor of 85 %:
/// with exact 95 % coverage that happens with probability P(Bin(80, 0.95) ≤ 67) = 1.6 · 10⁻⁴
/// for each mode, 3.3 · 10⁻⁴ for the test.
#[test]
fn boundary_intervals_cover_the_exact_boundary() {
    for mode in CommonNoise::ALL {
        let (covered, found, half_width) = coverage(mode, 80, 200, 100.0);
        eprintln!(
            "{}: {covered} of 80 intervals cover ({found} lines with one crossing), median half-width {half_width:.4}",
            mode.name()
        );
        assert!(covered >= 68, "{}: {covered} of 80 intervals cover the exact boundary", mode.name());
    }
}

/// The larger measurement for docs/common-noise.md (not run by default):
/// `cargo test --release --test exact_model coverage_measurement -- --ignored --nocapture`.
#[test]
#[ignore]
fn coverage_measurement() {
    for mode in CommonNoise::ALL {
        let (covered, found, half_width) = coverage(mode, 120, 400, 100.0);
        eprintln!(
            "{}: {covered} of 120 cover ({found} with one crossing), median half-width {half_width:.4}",
            mode.name()
        );
    }
}

/// A 95 % interval's bounds.
type Interval = (f64, f64);

/// κ₁ of the pooled coverage test's planes: the line of [`coverage`] (κ₁ = 2) and two either
/// side, 0.2 apart (the window-fit boundary moves by about half a κ₂ step between them).
const KAPPA_1: [f64; 5] = [1.6, 1.8, 2.0, 2.2, 2.4];

/// κ₂ of the planes: the middle five of [`LINE`], the four-point fit's window and one more.
const KAPPA_2: [f64; 5] = [-0.7, -0.6, -0.5, -0.4, -0.3];

/// The middle line's crossing on the κ₁ × κ₂ plane of [`KAPPA_1`] × [`KAPPA_2`] with `seed`
/// (independent streams): its interval per line and pooled by the local surface
/// (`boundary::surface`, [`boundary::Pool::default`]), and the pooled one's method; `None`
/// where the line has no single crossing.
fn plane_intervals(settings: &EnsembleSettings, seed: u64) -> Option<(Interval, Interval, &'static str)> {
    let mut cells = Vec::new();
    for &k1 in &KAPPA_1 {
        for &k2 in &KAPPA_2 {
            let at = [("kappa_1".into(), Value::Number(k1)), ("kappa_2".into(), Value::Number(k2))];
            let point = PointConfig::resolve(ModelKind::LangevinCircle, &at).unwrap();
            cells.push(monte_carlo::evaluate(&point, settings, seed, &Silent).unwrap());
        }
    }
    let curvature: Vec<f64> = cells.iter().map(|r| r.curvature.second_derivative).collect();
    let variance: Vec<f64> = cells.iter().map(|r| r.curvature.second_derivative_se.powi(2)).collect();
    let class: Vec<PdfClass> = cells.iter().map(|r| r.curvature.class).collect();
    let realizations: Vec<u64> = cells.iter().map(|r| r.stats.realizations).collect();
    let positions = vec![KAPPA_1.to_vec(), KAPPA_2.to_vec()];
    let lengths = [KAPPA_1.len(), KAPPA_2.len()];
    let field = boundary::Field {
        lengths: &lengths,
        positions: &positions,
        curvature: &curvature,
        variance: &variance,
        class: &class,
        realizations: &realizations,
    };
    let middle = |pool| {
        let found = boundary::surface::locate_grid(&field, &Settings::default(), pool).unwrap();
        let on: Vec<_> = found
            .into_iter()
            .filter(|g| g.axis == 1 && g.line[0] == 2 * KAPPA_2.len() && g.crossing.status != Status::WithinNoise)
            .collect();
        match &on[..] {
            [g] => Some(((g.crossing.lower, g.crossing.upper), g.crossing.method)),
            _ => None,
        }
    };
    let (single, _) = middle(None)?;
    let (pooled, method) = middle(Some(boundary::Pool::default()))?;
    Some((single, pooled, method))
}

/// 60 independent planes of 5 × 5 points, 200 realizations each at τ = 100: the share of the
/// middle line's pooled 95 % intervals containing the exact window-fit boundary. Fails below 51
/// of 60, the issue's floor of 85 %: with exact 95 % coverage that happens with probability
/// P(Bin(60, 0.95) ≤ 50) = 7.4 · 10⁻⁴. And the pooled median half-width is below the per-line
/// one at the same data by the margin measured (docs/boundary-adaptive.md).
#[test]
fn pooled_boundary_intervals_cover_the_exact_boundary() {
    let settings = EnsembleSettings { realizations: 200, t_end: 100.0, burn_in: 20.0, ..Default::default() };
    let exact =
        window_fit_boundary(2.0, &CurvatureKernel::new(settings.curvature_window, KernelShape::Indicator)).unwrap();
    let (mut covered, mut found, mut surface) = (0, 0, 0);
    let (mut single, mut pooled) = (Vec::new(), Vec::new());
    for seed in 1..=60 {
        // A plane whose middle line has no single crossing counts as not covering.
        let Some((s, p, method)) = plane_intervals(&settings, seed) else { continue };
        found += 1;
        covered += usize::from(p.0 <= exact && exact <= p.1);
        surface += usize::from(method == boundary::surface::METHOD);
        for (interval, widths) in [(s, &mut single), (p, &mut pooled)] {
            if interval.0.is_finite() && interval.1.is_finite() {
                widths.push(0.5 * (interval.1 - interval.0));
            }
        }
    }
    let median = |w: &mut Vec<f64>| {
        w.sort_by(f64::total_cmp);
        if w.is_empty() { f64::NAN } else { w[w.len() / 2] }
    };
    let (single, pooled) = (median(&mut single), median(&mut pooled));
    eprintln!(
        "{covered} of 60 pooled intervals cover ({found} with one crossing, {surface} by the surface); median half-width pooled {pooled:.4}, per line {single:.4}"
    );
    assert!(covered >= 51, "{covered} of 60 pooled intervals cover the exact boundary");
    assert!(pooled < 0.85 * single, "median half-width pooled {pooled}, per line {single}");
}

const LINE_SPEC: &str = r#"name = "circle"
model = "langevin-circle"
seed = 5
{extra}

[fixed]
kappa_1 = 2.0

[[axis]]
key = "kappa_2"
values = [-0.54, -0.52, -0.5, -0.48, -0.46]

[ensemble]
realizations = 128
t_end = 100.0
burn_in = 10.0
dt = 0.02
{ensemble}
"#;

fn line_spec(extra: &str, ensemble: &str) -> String {
    LINE_SPEC.replace("{extra}", extra).replace("{ensemble}", ensemble)
}

/// A float list column by name.
fn float_lists(batch: &ipva::arrow::record_batch::RecordBatch, name: &str) -> Vec<Vec<f64>> {
    use ipva::arrow::array::{Array, Float64Array, ListArray};
    let c = batch.column_by_name(name).unwrap_or_else(|| panic!("no column `{name}`"));
    let lists = c.as_any().downcast_ref::<ListArray>().unwrap();
    (0..lists.len())
        .map(|i| lists.value(i).as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec())
        .collect()
}

/// With common noise the sweep's values are the same bits for any thread count and sharding,
/// the batch means are written, and they are strongly correlated between neighbouring points
/// (the same noise drives both); without it, no batch column. The points are 0.02 apart in κ₂,
/// where common streams correlate by ~0.94 (0.98 at 0.01, 0.3 at 0.08: docs/common-noise.md);
/// the threshold 0.5 is reached by 64 independent pairs with probability below 10⁻⁵.
#[test]
fn common_noise_sweep_is_bit_identical_across_threads_and_shards() {
    let dir = temp_dir("exact_common_noise");
    write(&dir, "one.toml", &line_spec("", "common_noise = \"sweep\""));
    write(&dir, "three.toml", &line_spec("shards = 3", "common_noise = \"sweep\""));
    write(&dir, "off.toml", &line_spec("", ""));
    run_ok(&dir, &["run", "one.toml", "--out", "t1", "--threads", "1"]);
    run_ok(&dir, &["run", "one.toml", "--out", "t2", "--threads", "2"]);
    for i in 0..3 {
        run_ok(&dir, &["run", "three.toml", "--out", "three", "--shard", &format!("{i}/3")]);
    }
    run_ok(&dir, &["merge", "three"]);
    run_ok(&dir, &["run", "off.toml", "--out", "off"]);
    let reference = read(&dir.join("t1/points.parquet"));
    assert_eq!(reference.num_rows(), 5);
    for other in ["t2", "three"] {
        assert_same_values(&reference, &read(&dir.join(other).join("points.parquet")));
    }
    let means = float_lists(&reference, "curvature_batch_means");
    assert!(means.iter().all(|m| m.len() == 64), "64 batches of 2 realizations");
    for pair in means.windows(2) {
        let rho = batches::correlation(&pair[0], &pair[1]);
        assert!(rho > 0.5, "neighbouring points' batch means correlate by {rho}");
    }
    let off = read(&dir.join("off/points.parquet"));
    assert!(off.column_by_name("curvature_batch_means").is_none());
    assert_ne!(floats(&off, "curvature"), floats(&reference, "curvature"), "the streams differ");
}

/// The merge locates a common-noise line's crossing with the covariance its batch means give
/// (the correlated points weighted as such), not with the diagonal one: `boundaries.parquet`
/// holds exactly the interval `boundary::locate` gives from the points' batch covariance, and
/// says so in its metadata. The line is the coverage test's, 7 points across the boundary.
#[test]
fn merged_boundaries_use_the_common_noise_covariance() {
    let dir = temp_dir("exact_common_boundaries");
    let values = format!("{LINE:?}");
    let spec = line_spec("", "common_noise = \"sweep\"")
        .replace("[-0.54, -0.52, -0.5, -0.48, -0.46]", &values)
        .replace("realizations = 128", "realizations = 256");
    write(&dir, "line.toml", &spec);
    run_ok(&dir, &["run", "line.toml", "--out", "out"]);
    let points = read(&dir.join("out/points.parquet"));
    let x = floats(&points, "kappa_2");
    let curvature = floats(&points, "curvature");
    let se = floats(&points, "curvature_se");
    let means = float_lists(&points, "curvature_batch_means");
    let class: Vec<PdfClass> = texts(&points, "pdf_class").iter().map(|c| PdfClass::from_name(c).unwrap()).collect();
    let realizations = vec![256; x.len()];
    let batches_of: Vec<PointBatches> =
        (0..x.len()).map(|k| PointBatches { se: se[k], realizations: 256, batch_means: &means[k] }).collect();
    let correlated = batches::covariance_row_major(&batches_of);
    let diagonal = boundary::diagonal(&se);
    let locate = |covariance: &[f64]| {
        let line = Line { x: &x, curvature: &curvature, covariance, class: &class, realizations: &realizations };
        boundary::locate(&line, &Settings::default()).unwrap()
    };
    let expected = locate(&correlated);
    let independent = locate(&diagonal);
    let path = dir.join("out/boundaries.parquet");
    let merged = read(&path);
    assert!(metadata(&path, "ipva.boundary").unwrap().contains("common noise"));
    assert_eq!(merged.num_rows(), expected.len());
    assert!(!expected.is_empty(), "the line crosses the boundary at -0.518");
    let nullable = |name: &str| -> Vec<f64> {
        use ipva::arrow::array::{Array, Float64Array};
        let c = merged.column_by_name(name).unwrap().as_any().downcast_ref::<Float64Array>().unwrap();
        (0..c.len()).map(|k| if c.is_null(k) { f64::NAN } else { c.value(k) }).collect()
    };
    let (lower, upper) = (nullable("lower"), nullable("upper"));
    for (k, c) in expected.iter().enumerate() {
        let same = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || a == b;
        assert!(
            same(lower[k], c.lower) && same(upper[k], c.upper),
            "{k}: merged {} to {}, expected {} to {}",
            lower[k],
            upper[k],
            c.lower,
            c.upper
        );
    }
    // The correlations matter: the diagonal covariance gives another interval.
    let moved = expected.iter().zip(&independent).any(|(a, b)| a.lower != b.lower || a.upper != b.upper);
    assert!(moved || expected.len() != independent.len(), "the common-noise covariance changed nothing");
}

/// Bad keys of the test model and of the new ensemble options are refused with file:line.
#[test]
fn bad_keys_are_refused_with_file_and_line() {
    let dir = temp_dir("exact_bad_keys");
    for (case, text, needles) in [
        (
            "param",
            line_spec("", "").replace("kappa_1 = 2.0", "kappa_3 = 2.0"),
            vec!["bad.toml:7:", "unknown parameter `kappa_3`", "allowed: kappa_1, kappa_2, gamma, D"],
        ),
        (
            "range",
            line_spec("", "").replace("kappa_1 = 2.0", "gamma = -1.0"),
            vec!["bad.toml:7:", "`gamma`", "(0, 100]"],
        ),
        (
            "noise",
            line_spec("", "common_noise = \"line\""),
            vec!["bad.toml:18:", "common_noise", "allowed: off, sweep"],
        ),
        (
            "kernel",
            line_spec("", "curvature_kernel = \"box\""),
            vec!["bad.toml:18:", "curvature_kernel", "allowed: indicator, biweight"],
        ),
    ] {
        write(&dir, "bad.toml", &text);
        let out = run(&dir, &["run", "bad.toml", "--out", "out"]);
        let err = stderr(&out);
        assert!(!out.status.success() && !err.contains("panicked"), "{case}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{case}: expected {needle:?} in\n{err}");
        }
        assert!(!dir.join("out").exists(), "{case}");
    }
}

/// The crossings of a 1-D sweep's `points.parquet` (path in `IPVA_POINTS`, axis column in
/// `IPVA_AXIS`), each line's covariance from its batch means where the rows have them: the
/// measurement of docs/common-noise.md on ch3-eta (not run by default):
/// `IPVA_POINTS=... IPVA_AXIS=eta cargo test --release --test exact_model crossings_of -- --ignored --nocapture`.
#[test]
#[ignore]
fn crossings_of_a_points_file() {
    let (Ok(path), Ok(axis)) = (std::env::var("IPVA_POINTS"), std::env::var("IPVA_AXIS")) else {
        eprintln!("set IPVA_POINTS and IPVA_AXIS");
        return;
    };
    let t = read(std::path::Path::new(&path));
    let x = floats(&t, &axis);
    let curvature = floats(&t, "curvature");
    let se = floats(&t, "curvature_se");
    let means = t.column_by_name("curvature_batch_means").map(|_| float_lists(&t, "curvature_batch_means"));
    let class: Vec<PdfClass> = texts(&t, "pdf_class").iter().map(|c| PdfClass::from_name(c).unwrap()).collect();
    let realizations = vec![floats(&t, "curvature").len() as u64; x.len()];
    let points: Vec<PointBatches> = (0..x.len())
        .map(|k| PointBatches {
            se: se[k],
            realizations: 1,
            batch_means: means.as_ref().map_or(&[][..], |m| m[k].as_slice()),
        })
        .collect();
    let covariance = batches::covariance_row_major(&points);
    let line =
        Line { x: &x, curvature: &curvature, covariance: &covariance, class: &class, realizations: &realizations };
    for c in boundary::locate(&line, &Settings::default()).unwrap() {
        eprintln!(
            "{}: estimate {:.4} (95 % {:.4} to {:.4}, half-width {:.4}), misfit {:.2}",
            c.status.name(),
            c.estimate,
            c.lower,
            c.upper,
            0.5 * (c.upper - c.lower),
            c.misfit
        );
    }
}

/// A common-noise sweep killed (SIGKILL) after its first checkpoint and run again ends with the
/// same bits as one uninterrupted run.
#[test]
fn common_noise_sweep_resumes_bit_identically() {
    use std::time::{Duration, Instant};
    let dir = temp_dir("exact_common_noise_resume");
    let spec = line_spec("", "common_noise = \"sweep\"")
        .replace("realizations = 128", "realizations = 256")
        .replace("t_end = 100.0", "t_end = 1500.0");
    write(&dir, "s.toml", &spec);
    let mut child = spawn_quiet(&dir, &["run", "s.toml", "--out", "killed", "--threads", "2"]);
    let ckpt = dir.join("killed/shards/shard-0000-of-0001.ckpt");
    let has_checkpoint = || {
        std::fs::read_dir(&ckpt)
            .map(|d| d.filter_map(|e| e.ok()).any(|e| e.file_name().to_string_lossy().starts_with("point-")))
            .unwrap_or(false)
    };
    let started = Instant::now();
    while !has_checkpoint() {
        assert!(started.elapsed() < Duration::from_secs(60), "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "run ended before it could be killed");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!dir.join("killed/points.parquet").exists(), "killed mid-run");
    let rerun = run_ok(&dir, &["run", "s.toml", "--out", "killed", "--threads", "2"]);
    assert!(stderr(&rerun).contains("resuming:"), "{}", stderr(&rerun));
    run_ok(&dir, &["run", "s.toml", "--out", "whole", "--threads", "1"]);
    assert_same_values(&read(&dir.join("whole/points.parquet")), &read(&dir.join("killed/points.parquet")));
}
