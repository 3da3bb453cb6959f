use rand::RngExt;
use rand_distr::StandardNormal;

use super::*;
use crate::ensemble::stream::realization_rng;

fn classes(c: &[f64]) -> Vec<PdfClass> {
    c.iter().map(|&v| if v < 0.0 { PdfClass::Monomodal } else { PdfClass::Bimodal }).collect()
}

fn run(x: &[f64], c: &[f64], covariance: &[f64]) -> Vec<Crossing> {
    let class = classes(c);
    let realizations = vec![100; x.len()];
    let line = Line { x, curvature: c, covariance, class: &class, realizations: &realizations };
    locate(&line, &Settings::default()).unwrap()
}

/// Points on a line without noise: the estimate is the root, inside its interval, and the
/// interval is the closed form of a four-point fit with known SEs.
#[test]
fn exact_line_gives_its_root_and_the_closed_form_interval() {
    let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
    let (b, root, se) = (0.5, 2.3, 0.1);
    let c: Vec<f64> = x.iter().map(|v| b * (v - root)).collect();
    let found = run(&x, &c, &diagonal(&[se; 6]));
    assert_eq!(found.len(), 1);
    let f = &found[0];
    assert_eq!(f.status, Status::Located);
    assert!((f.estimate - root).abs() < 1e-12);
    assert_eq!((f.bracket, f.points_used, f.realizations_used, f.sign_changes), ((2.0, 3.0), 4, 400, 1));
    assert!(f.rising && f.class_below == PdfClass::Monomodal && f.class_above == PdfClass::Bimodal);
    // Points 1..=4, centre 2.5: Var a = se²/4, Var b = se²/Σu² = se²/5, Cov = 0. Fieller:
    // (a + b u)² = z² (Var a + u² Var b), a = b (2.5 − root).
    let (a, va, vb, z2) = (b * (2.5 - root), se * se / 4.0, se * se / 5.0, Z_95 * Z_95);
    let (qa, qb, qc) = (b * b - z2 * vb, a * b, a * a - z2 * va);
    let d = (qb * qb - qa * qc).sqrt();
    assert!((f.lower - (2.5 + (-qb - d) / qa)).abs() < 1e-12);
    assert!((f.upper - (2.5 + (-qb + d) / qa)).abs() < 1e-12);
    assert!(f.misfit.abs() < 1e-20);
}

/// A slope far smaller than its error, between points within noise of zero: the interval is
/// unbounded, and there is no estimate.
#[test]
fn unresolved_slope_gives_an_unbounded_interval_and_no_number() {
    let x = [0.0, 1.0, 2.0, 3.0];
    let c = [-0.5, -0.2, 0.2, 0.5];
    let found = run(&x, &c, &diagonal(&[10.0; 4]));
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].status, Status::Unbounded);
    assert!(found[0].estimate.is_nan());
    assert_eq!((found[0].lower, found[0].upper), (f64::NEG_INFINITY, f64::INFINITY));
}

/// A curvature that jumps or kinks between two grid points (the ch. 2 SDOF map at D = 0.01, where the
/// moment method has a limit point): the local line misfits by χ²/dof ≈ 1600 and does not
/// resolve its slope, but both points around the jump are far from zero, so the crossing is
/// bracketed by them.
#[test]
fn a_jump_between_significant_points_is_bracketed() {
    let x = [0.025, 0.035, 0.045, 0.06];
    let c = [0.1758, 0.3135, 0.8232, -3.4952];
    let found = run(&x, &c, &diagonal(&[0.0078, 0.0067, 0.0124, 0.1205]));
    assert_eq!(found.len(), 1);
    let f = &found[0];
    assert_eq!((f.status, f.lower, f.upper), (Status::Bracketed, 0.045, 0.06));
    assert!(f.estimate.is_nan() && f.misfit > 100.0 && !f.rising);
    // A kink (ch. 2 SDOF against μᵣ: −5.52, −2.46, +0.91, +0.98 at 0.25 … 0.4): the line's root
    // would fall outside the bracket with χ²/dof ≈ 14000; the bracket is what the data say.
    let x = [0.25, 0.3, 0.35, 0.4];
    let found = run(&x, &[-5.519, -2.459, 0.9055, 0.9832], &diagonal(&[0.0156, 0.0197, 0.0107, 0.0056]));
    assert_eq!((found[0].status, found[0].lower, found[0].upper), (Status::Bracketed, 0.3, 0.35));
}

/// Residuals orthogonal to the line (the same fitted a, b) with χ²/dof > 1 widen the interval
/// around the same estimate; with χ²/dof < 1 they leave it as it is.
#[test]
fn misfit_widens_the_interval_and_never_narrows_it() {
    let x = [0.0, 1.0, 2.0, 3.0];
    let line = [-1.4, -0.4, 0.6, 1.6];
    let zigzag = [1.0, -1.0, -1.0, 1.0]; // orthogonal to 1 and x − 1.5
    let se = 0.2;
    let with = |eps: f64| {
        let c: Vec<f64> = line.iter().zip(zigzag).map(|(l, z)| l + eps * z).collect();
        run(&x, &c, &diagonal(&[se; 4])).remove(0)
    };
    let (clean, small, large) = (with(0.0), with(0.05), with(0.4));
    // χ² = 4 ε²/se²: 0.25 (dof 2, below 1) and 16 (χ²/dof = 8).
    assert!((small.misfit - 0.125).abs() < 1e-9 && (large.misfit - 8.0).abs() < 1e-9);
    for f in [&small, &large] {
        assert!((f.estimate - clean.estimate).abs() < 1e-12);
    }
    assert!((small.lower - clean.lower).abs() < 1e-12 && (small.upper - clean.upper).abs() < 1e-12);
    assert!(large.lower < clean.lower - 0.05 && large.upper > clean.upper + 0.05);
}

/// Two real crossings are located apart; a sign flip between points within noise of zero that
/// returns is reported as such, with no number; missing points are skipped.
#[test]
fn several_crossings_noise_and_missing_points() {
    let x: Vec<f64> = (0..12).map(f64::from).collect();
    let c = [-3.0, -2.0, -1.0, f64::NAN, 1.0, 2.0, 3.0, 1.5, 0.5, -0.5, -1.5, -2.5];
    let found = run(&x, &c, &diagonal(&[0.1; 12]));
    assert_eq!(found.len(), 2);
    assert_eq!(found[0].bracket, (2.0, 4.0));
    assert!((found[0].estimate - 3.0).abs() < 1e-9 && found[0].rising);
    assert!((found[1].estimate - 8.5).abs() < 1e-9 && !found[1].rising);
    assert!(found.iter().all(|f| f.status == Status::Located && f.lower < f.estimate && f.estimate < f.upper));

    let touch = [-1.0, -0.3, 0.1, -0.2, -1.0];
    let found = run(&x[..5], &touch, &diagonal(&[0.2; 5]));
    assert_eq!(found.len(), 1);
    assert_eq!((found[0].status, found[0].sign_changes, found[0].bracket), (Status::WithinNoise, 2, (1.0, 3.0)));
    assert!(found[0].estimate.is_nan() && found[0].lower.is_nan() && found[0].upper.is_nan());
    // The same flip at a point beyond noise is a pocket of the other sign: two crossings.
    let pocket = [-1.0, -0.3, 1.0, -0.2, -1.0];
    let found = run(&x[..5], &pocket, &diagonal(&[0.2; 5]));
    assert_eq!(found.len(), 2);
}

#[test]
fn bad_lines_are_refused() {
    let class = [PdfClass::Monomodal; 2];
    let x = [0.0, 0.0];
    let cov = diagonal(&[1.0, 1.0]);
    let line = Line { x: &x, curvature: &[-1.0, 1.0], covariance: &cov, class: &class, realizations: &[1, 1] };
    assert_eq!(locate(&line, &Settings::default()), Err(BoundaryError::DuplicatePosition(0.0)));
    let short = Line { covariance: &cov[..3], x: &[0.0, 1.0], ..line };
    assert!(matches!(locate(&short, &Settings::default()), Err(BoundaryError::Length { what: "a covariance", .. })));
    // A covariance that is not positive definite over the window gives no number.
    let bad = [1.0, 2.0, 2.0, 1.0];
    let singular = Line { covariance: &bad, x: &[0.0, 1.0], ..line };
    let found = locate(&singular, &Settings::default()).unwrap();
    assert_eq!(found[0].status, Status::SingularCovariance);
    assert!(found[0].estimate.is_nan());
}

/// What [`coverage`] counts over its synthetic lines.
struct Coverage {
    lines: usize,
    /// Lines whose x* some crossing's interval holds (an unbounded one included).
    covered: usize,
    /// Located crossings, and those whose bounded interval holds x*.
    located: usize,
    located_covered: usize,
    bracketed: usize,
    median_half_width: f64,
}

/// Synthetic lines c(x) = b (x − x*) + noise on the points of `se` over [0, 1), x* uniform over
/// [0.3, 0.7], the noise of SE `se` with correlation `rho` between any two points (a common part
/// √ρ·g and an own part √(1 − ρ)·e_k). The estimator is given the true covariance, or with
/// `ignore_correlation` only its diagonal.
fn coverage(lines: usize, b: f64, se: &[f64], rho: f64, ignore_correlation: bool, seed: u64) -> Coverage {
    let n = se.len();
    let x: Vec<f64> = (0..n).map(|k| k as f64 / n as f64).collect();
    let truth: Vec<f64> = (0..n * n).map(|e| se[e / n] * se[e % n] * if e / n == e % n { 1.0 } else { rho }).collect();
    let given = if ignore_correlation { diagonal(se) } else { truth.clone() };
    let mut out =
        Coverage { lines, covered: 0, located: 0, located_covered: 0, bracketed: 0, median_half_width: f64::NAN };
    let mut widths = Vec::new();
    for line in 0..lines as u64 {
        let mut rng = realization_rng(seed, 0xB0DA, line);
        let root = 0.3 + 0.4 * rng.random::<f64>();
        let g: f64 = rng.sample(StandardNormal);
        let c: Vec<f64> = (0..n)
            .map(|k| {
                let e: f64 = rng.sample(StandardNormal);
                b * (x[k] - root) + se[k] * (rho.sqrt() * g + (1.0 - rho).sqrt() * e)
            })
            .collect();
        let found = run(&x, &c, &given);
        let holds = |f: &Crossing| f.lower <= root && root <= f.upper;
        out.covered += usize::from(found.iter().any(holds));
        out.bracketed += found.iter().filter(|f| f.status == Status::Bracketed).count();
        for f in found.iter().filter(|f| f.status == Status::Located) {
            out.located += 1;
            out.located_covered += usize::from(holds(f));
            widths.push((f.upper - f.lower) / 2.0);
        }
    }
    widths.sort_by(f64::total_cmp);
    out.median_half_width = widths.get(widths.len() / 2).copied().unwrap_or(f64::NAN);
    out
}

/// The binomial lower limit below which a coverage of at least 95 % over `lines` lines is
/// refused: 4 SE below 0.95, a false failure rate of 3e-5 for a method that covers 95 %.
fn floor(lines: usize) -> f64 {
    0.95 - 4.0 * (0.95 * 0.05 / lines as f64).sqrt()
}

/// Coverage of the 95 % intervals over many synthetic lines with independent noise, in two
/// regimes: the crossing resolved within a grid step (slope per step 5 SE), and noise that
/// flips signs over several points (slope per step 1 SE, so points within 2 SE of zero span
/// about four steps). Both the share of lines covered (unbounded intervals count as covering)
/// and the share of located intervals that cover are held to [`floor`]: a method that covers
/// 95 % fails each with probability below 3e-5. Where the slope is resolved to 11 SE over a
/// four-point fit, every crossing is located (or bracketed where the misfit test rejects the
/// line by chance).
#[test]
fn intervals_cover_a_known_linear_boundary() {
    let lines = 4000;
    for (se, name) in [([0.02; 20], "resolved"), ([0.1; 20], "noisy")] {
        let heteroscedastic: Vec<f64> = se.iter().enumerate().map(|(k, s)| s * (0.7 + 0.03 * k as f64)).collect();
        for (se, kind) in [(se.to_vec(), "equal SEs"), (heteroscedastic, "unequal SEs")] {
            let r = coverage(lines, 2.0, &se, 0.0, false, 7);
            let share = r.covered as f64 / lines as f64;
            let located = r.located_covered as f64 / r.located as f64;
            eprintln!(
                "{name}, {kind}: lines covered {share:.4}, {} located crossings of which {located:.4} cover, median half-width {:.4}, {} bracketed",
                r.located, r.median_half_width, r.bracketed
            );
            assert!(share >= floor(r.lines), "{name}, {kind}: coverage {share} below {}", floor(r.lines));
            assert!(located >= floor(r.located), "{name}, {kind}: located coverage {located}");
            if name == "resolved" {
                // The line is rejected by its misfit at a rate of 1e-3 (about 4 of 4000 lines),
                // and those crossings are bracketed: refused beyond 20 (Poisson(4), below 1e-8).
                assert_eq!(r.located + r.bracketed, lines, "{name}, {kind}: every crossing located once");
                assert!(r.bracketed <= 20, "{name}, {kind}: {} bracketed", r.bracketed);
            }
        }
    }
}

/// Correlated estimates (a common part, correlation 0.8 between every pair of points, as common
/// random numbers give): with their covariance the intervals cover (false failure rate below
/// 3e-5 as above); read as independent they are too narrow, since the common part moves the
/// whole line and the root with it, and cover far less (about 70 % expected: the root's
/// variance is (0.2/4 + 0.8) σ²/b² against the σ²/(4 b²) the diagonal assumes; refused only
/// above 85 %, which a 70 % coverage reaches over 4000 lines with probability far below 1e-9).
#[test]
fn correlated_estimates_are_weighted_by_their_covariance() {
    let lines = 4000;
    let se = [0.02; 20];
    let with = coverage(lines, 2.0, &se, 0.8, false, 11);
    let without = coverage(lines, 2.0, &se, 0.8, true, 11);
    let share = |r: &Coverage| r.covered as f64 / r.lines as f64;
    let (with, without) = (share(&with), share(&without));
    eprintln!("correlation 0.8: coverage {with:.4} with the covariance, {without:.4} read as independent");
    assert!(with >= floor(lines), "coverage {with} with the covariance");
    assert!(without < 0.85, "coverage {without} ignoring the correlation");
}

/// Where the points' errors differ, GLS is not the unweighted fit: a point known far better
/// than the others pulls the line through itself.
#[test]
fn generalized_least_squares_weights_the_points() {
    let x = [0.0, 1.0, 2.0, 3.0];
    let c = [-1.0, -0.1, 0.5, 1.0];
    let equal = run(&x, &c, &diagonal(&[0.1; 4])).remove(0);
    let sharp = run(&x, &c, &diagonal(&[0.1, 1e-4, 0.1, 0.1])).remove(0);
    // The unweighted fit: b = Σ u c / Σ u² = 3.3/5 = 0.66, a = 0.1 at x̄ = 1.5: root 1.5 − 0.1/0.66.
    assert!((equal.estimate - (1.5 - 0.1 / 0.66)).abs() < 1e-9);
    assert!((sharp.estimate - equal.estimate).abs() > 0.05);
    // Through (1, −0.1) nearly exactly: the root is 1 + 0.1/b' with b' the weighted slope.
    assert!(sharp.estimate > 1.0 && sharp.estimate < equal.estimate);
}
