use rand::RngExt;
use rand_distr::StandardNormal;

use super::*;
use crate::ensemble::stream::realization_rng;

/// A synthetic curvature field on `lines` × `points` cells (grid-index positions, u the last
/// axis): κ = b(v) w + bend w², w = u − g(v), g(v) = u₀ + s v + q v² (v relative to the middle
/// line), b(v) = slope (1 + tilt v), Gaussian noise of SE `se` on every cell.
#[derive(Debug, Clone, Copy)]
struct Case {
    name: &'static str,
    slope: f64,
    tilt: f64,
    bend: f64,
    s: f64,
    q: f64,
    se: f64,
}

const LINES: usize = 9;
const POINTS: usize = 16;
const MIDDLE: usize = LINES / 2;

impl Case {
    fn boundary(&self, u0: f64, v: f64) -> f64 {
        u0 + self.s * v + self.q * v * v
    }

    fn exact(&self, u0: f64, u: f64, v: f64) -> f64 {
        let w = u - self.boundary(u0, v);
        self.slope * (1.0 + self.tilt * v) * w + self.bend * w * w
    }
}

/// The field's cells and their variances: `value(line, point)`, NaN where not computed.
fn field_of(value: impl Fn(usize, usize) -> f64, se: f64) -> (Vec<f64>, Vec<f64>) {
    let curvature: Vec<f64> = (0..LINES * POINTS).map(|k| value(k / POINTS, k % POINTS)).collect();
    let variance = curvature.iter().map(|c| if c.is_finite() { se * se } else { f64::NAN }).collect();
    (curvature, variance)
}

/// The crossings of the middle line along u (axis 1).
fn middle(curvature: &[f64], variance: &[f64], pool: Option<Pool>) -> Vec<Crossing> {
    let lengths = [LINES, POINTS];
    let positions = vec![(0..LINES).map(|i| i as f64).collect(), (0..POINTS).map(|i| i as f64).collect()];
    let class: Vec<PdfClass> =
        curvature.iter().map(|&c| if c < 0.0 { PdfClass::Monomodal } else { PdfClass::Bimodal }).collect();
    let realizations = vec![1; LINES * POINTS];
    let field = Field {
        lengths: &lengths,
        positions: &positions,
        curvature,
        variance,
        class: &class,
        realizations: &realizations,
    };
    locate_grid(&field, &Settings::default(), pool)
        .unwrap()
        .into_iter()
        .filter(|g| g.axis == 1 && g.line[0] == MIDDLE * POINTS)
        .map(|g| g.crossing)
        .collect()
}

/// A field that is the surface itself (a boundary curving across lines, the slope varying
/// linearly across them), without noise: the surface's root is the boundary to rounding, the
/// window holds the neighbouring lines' cells, and its interval is narrower than the line's.
#[test]
fn an_exact_surface_gives_the_curved_boundary() {
    let case = Case { name: "exact", slope: 0.5, tilt: 0.1, bend: 0.0, s: 0.7, q: 0.15, se: 0.1 };
    let u0 = 7.3;
    let (c, v) = field_of(|l, p| case.exact(u0, p as f64, l as f64 - MIDDLE as f64), case.se);
    let pooled = middle(&c, &v, Some(Pool::default()));
    let single = middle(&c, &v, None);
    assert_eq!((pooled.len(), single.len()), (1, 1));
    let (p, s) = (&pooled[0], &single[0]);
    assert_eq!((p.method, s.method), (METHOD, super::super::METHOD));
    assert!((p.estimate - u0).abs() < 1e-9 && (s.estimate - u0).abs() < 1e-9, "{p:?}");
    // Four points on each of five lines.
    assert_eq!(p.points_used, 20);
    assert!(p.upper - p.lower < 0.75 * (s.upper - s.lower), "{p:?} against {s:?}");
}

/// Where the neighbouring lines are not computed, or jump (the field is not one smooth surface
/// across them: χ² rejects it), the per-line crossing stands, and says so.
#[test]
fn without_neighbours_or_across_a_jump_the_line_stands() {
    let case = Case { name: "jump", slope: 0.5, tilt: 0.0, bend: 0.0, s: 0.0, q: 0.0, se: 0.02 };
    let alone = |l: usize, p: usize| if l == MIDDLE { case.exact(7.3, p as f64, 0.0) } else { f64::NAN };
    let (c, v) = field_of(alone, case.se);
    let found = middle(&c, &v, Some(Pool::default()));
    assert_eq!(found, middle(&c, &v, None));
    assert_eq!(found[0].method, super::super::METHOD);
    // Every other line's boundary two cells away from the middle line's.
    let jump = |l: usize, p: usize| case.exact(if l == MIDDLE { 7.3 } else { 9.3 }, p as f64, 0.0);
    let (c, v) = field_of(jump, case.se);
    let found = middle(&c, &v, Some(Pool::default()));
    assert_eq!(found, middle(&c, &v, None));
}

/// What [`replicate`] measured over its fields.
#[derive(Debug)]
struct Measured {
    covered: usize,
    located: usize,
    median_half_width: f64,
}

/// `reps` fields of `case` (u₀ uniform in [7, 8), seeds of (case, replication)): how often the
/// middle line's 95 % interval holds the true crossing (a line without one crossing near it
/// counts as not covering; an unbounded interval covers), how often it is bounded, and the
/// median half-width of the bounded ones.
fn replicate(case: &Case, seed: u64, reps: u64, pool: Option<Pool>) -> Measured {
    let (mut covered, mut widths) = (0, Vec::new());
    for rep in 0..reps {
        let mut rng = realization_rng(seed, 34, rep);
        let u0 = 7.0 + rng.random::<f64>();
        let noise: Vec<f64> = (0..LINES * POINTS).map(|_| rng.sample::<f64, _>(StandardNormal)).collect();
        let value =
            |l: usize, p: usize| case.exact(u0, p as f64, l as f64 - MIDDLE as f64) + case.se * noise[l * POINTS + p];
        let (c, v) = field_of(value, case.se);
        let found = middle(&c, &v, pool);
        let near = found
            .iter()
            .filter(|x| !x.sign_changes.is_multiple_of(2))
            .min_by(|x, y| (x.bracket.0 - u0).abs().total_cmp(&(y.bracket.0 - u0).abs()));
        let Some(x) = near else { continue };
        covered += usize::from(x.lower <= u0 && u0 <= x.upper);
        if x.lower.is_finite() && x.upper.is_finite() {
            widths.push(0.5 * (x.upper - x.lower));
        }
    }
    widths.sort_by(f64::total_cmp);
    let median_half_width = if widths.is_empty() { f64::NAN } else { widths[widths.len() / 2] };
    Measured { covered, located: widths.len(), median_half_width }
}

/// The cases, in grid cells: a steep slope (3.3 SE per cell), a shallow one (0.8 SE per cell:
/// signs flip over several cells), a boundary curving at the 100-grid's scale (radius of
/// curvature ≈ 26 cells, κ bending along u and its slope changing across lines), and one
/// curving within a few cells (radius ≈ 4.5 cells).
const CASES: [Case; 4] = [
    Case { name: "steep", slope: 1.0, tilt: 0.0, bend: 0.0, s: 0.4, q: 0.0, se: 0.3 },
    Case { name: "shallow", slope: 0.25, tilt: 0.0, bend: 0.0, s: -0.3, q: 0.0, se: 0.3 },
    Case { name: "curved-100", slope: 0.5, tilt: 0.05, bend: 0.05, s: 0.8, q: 0.04, se: 0.2 },
    Case { name: "curved-tight", slope: 0.5, tilt: 0.0, bend: 0.0, s: 1.0, q: 0.2, se: 0.2 },
];

/// 2000 fields per case: the pooled 95 % interval covers the true crossing at least 1700 times
/// (the floor of 85 %; with a true coverage of 90 % that fails with probability
/// P(Bin(2000, 0.9) < 1700) < 10⁻¹², so a failure means the interval is not honest), and its
/// median half-width is below `NARROWER` of the per-line interval's at the same data.
#[test]
fn pooled_intervals_cover_and_are_narrower_than_the_lines() {
    const NARROWER: f64 = 0.75;
    for (n, case) in CASES.iter().enumerate() {
        let pooled = replicate(case, n as u64, 2000, Some(Pool::default()));
        let single = replicate(case, n as u64, 2000, None);
        eprintln!("{}: pooled {pooled:?}, per line {single:?}", case.name);
        assert!(pooled.covered >= 1700, "{}: {pooled:?}", case.name);
        assert!(
            pooled.median_half_width < NARROWER * single.median_half_width,
            "{}: pooled {pooled:?}, per line {single:?}",
            case.name
        );
        assert!(pooled.located >= single.located, "{}: pooled {pooled:?}, per line {single:?}", case.name);
    }
}

/// The measurement behind [`Pool::default`] (docs/boundary-adaptive.md):
/// `cargo test --release --lib surface::tests::pool_measurement -- --ignored --nocapture`.
#[test]
#[ignore]
fn pool_measurement() {
    let pools = [
        None,
        Some(Pool { reach: 1, quadratic: false }),
        Some(Pool { reach: 2, quadratic: false }),
        Some(Pool { reach: 2, quadratic: true }),
        Some(Pool { reach: 3, quadratic: false }),
        Some(Pool { reach: 3, quadratic: true }),
        Some(Pool { reach: 4, quadratic: true }),
    ];
    for (n, case) in CASES.iter().enumerate() {
        for pool in pools {
            let m = replicate(case, n as u64, 4000, pool);
            eprintln!(
                "{:<13} {:<40} covered {:.4} located {:.4} median half-width {:.4}",
                case.name,
                format!("{pool:?}"),
                m.covered as f64 / 4000.0,
                m.located as f64 / 4000.0,
                m.median_half_width
            );
        }
    }
}
