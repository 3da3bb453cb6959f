//! The seed's numbers (fig. 2.2, 2.7a) and the method's invariants on the SDOF models.

use super::*;
use crate::detect::moments::continuation::det_jz;

fn sdof() -> ParamSet {
    ParamSet::defaults(ModelKind::Sdof)
}

/// Fig. 2.2a: mu_r = 0.3, xi = 0.02, xi_p = 0.07, D = 0.02 (the `sdof` defaults). The seed
/// reads the pitchfork "around eta = 0.65" off the figure and its Monte Carlo turns bimodal
/// between 0.65 and 0.75, so ±0.05 is the seed's resolution.
///
/// The value itself is pinned: eta* = 0.672124399291352, printed by this test
/// (`cargo test --release --lib fig_2_2a -- --nocapture` with the value logged).
/// The bisection stops at a bracket of 1e-10 (1 + |eta|) around a det J_z whose Newton solves
/// converge to 1e-11, so 1e-9 leaves a margin of 5 over the method's own error. The drift's
/// rounding moves it further: the same formula without fused multiply-adds gives
/// 0.672124391095713, 8.2e-9 lower; so a change of the model's arithmetic re-pins this value,
/// and a change of the method must not.
/// (The arc-length continuation of the full system locates the same sign change within 1e-7,
/// `continuation_passes_the_pitchfork_and_switches_branch`.)
#[test]
fn fig_2_2a_critical_eta() {
    let c = critical_value(&sdof(), "eta", 0.4, 0.9).unwrap();
    assert!((c.value - 0.65).abs() < 0.05, "eta* = {}", c.value);
    assert!((c.value - 0.672124399291352).abs() < 1e-9, "eta* = {:.15} moved from 0.672124399291352", c.value);
    assert_eq!(c.z[0], 0.0);
}

/// Fig. 2.2b: eta = 0.65, the pitchfork in mu_r "around mu_r = 0.3" (same resolution).
/// Pinned as fig. 2.2a is: mu_r* = 0.316874779155478 (this test's value; 5.3e-9 lower,
/// 0.316874773846939, without fused multiply-adds in the drift), to 1e-9 (the bisection's
/// 1e-10 bracket).
#[test]
fn fig_2_2b_critical_mu_r() {
    let c = critical_value(&sdof(), "mu_r", 0.1, 0.6).unwrap();
    assert!((c.value - 0.3).abs() < 0.05, "mu_r* = {}", c.value);
    assert!((c.value - 0.316874779155478).abs() < 1e-9, "mu_r* = {:.15} moved from 0.316874779155478", c.value);
}

/// Eq. 2.16: the located value is a sign change of det J_z on the trivial branch, to 1e-7.
#[test]
fn limit_point_is_a_located_sign_change_of_det_j() {
    let c = critical_value(&sdof(), "eta", 0.4, 0.9).unwrap();
    let sys = MomentSystem::new(&sdof(), "eta").unwrap();
    let s = ContinuationSettings::default();
    let det_at = |eta: f64| {
        let z = trivial_solution(&sys, eta, Some(&c.z), &s).unwrap();
        det_jz(&sys, &z, eta).unwrap()
    };
    let (lo, hi) = (det_at(c.value - 1e-7), det_at(c.value + 1e-7));
    assert!(lo.signum() != hi.signum(), "{lo} {hi}");
    // And only one sign change on the range.
    assert_eq!(critical_values(&sdof(), "eta", 0.4, 0.9, 25).unwrap().len(), 1);
}

/// Eq. 2.14: the arc-length continuation of the full 14-equation system passes the pitchfork
/// on the trivial branch, finds the same critical value as the bisection on the symmetric
/// system, and the switched branch is a genuine solution with φ0 > 0 beyond λ*.
#[test]
fn continuation_passes_the_pitchfork_and_switches_branch() {
    let s = ContinuationSettings::default();
    let r = branch(&sdof(), "eta", 0.5, 0.8, &s).unwrap();
    let last = r.trivial.points.last().unwrap();
    assert!(last.lambda >= 0.8, "stopped at {}: {}", last.lambda, r.trivial.stop);
    assert!(r.trivial.points.iter().all(|p| p.z[0].abs() < 1e-9));
    let located = r.trivial.singular.first().unwrap().lambda;
    assert_eq!(r.critical.len(), 1);
    let critical = r.critical[0].value;
    let bisected = critical_value(&sdof(), "eta", 0.4, 0.9).unwrap().value;
    // Two solvers of the same point: the arc-length bisection on the 14-equation system
    // (`continuation::locate`) and the bisection in eta on the symmetric one. They
    // differ by 9.1e-9: the arc-length bisection brackets to 1e-10, but its corrector
    // works on a bordered system that turns singular at the pitchfork, so the last accepted
    // point is only as good as a Newton solve of a nearly singular system. 1e-7 (was 1e-4) is
    // ten times the measured difference.
    assert!((located - bisected).abs() < 1e-7, "{located} vs {bisected}");
    assert!((critical - bisected).abs() < 1e-8, "{critical} vs {bisected}");
    let b = r.bifurcated.as_ref().unwrap();
    assert!(b.points.len() > 10, "{}", b.stop);
    let sys = MomentSystem::new(&sdof(), "eta").unwrap();
    for p in &b.points {
        assert!(p.z[0] > 0.0 && p.lambda > critical - 1e-9, "{} {}", p.lambda, p.z[0]);
        let res = sys.residual(&p.z, p.lambda).unwrap();
        assert!(res.amax() < 1e-10, "residual {}", res.amax());
    }
    // The bifurcated branch is supercritical: φ0 grows from 0 as eta passes eta*.
    assert!(b.points.iter().any(|p| p.z[0] > 0.5));
}

/// Newton on the full system converges back onto a bifurcated solution from a perturbed
/// guess, and the mirror image −φ0 (all states negated) is a solution too (the symmetry).
#[test]
fn newton_converges_on_the_bifurcated_branch_and_its_mirror() {
    let s = ContinuationSettings::default();
    let r = branch(&sdof(), "eta", 0.6, 0.76, &s).unwrap();
    let b = r.bifurcated.unwrap();
    let p = b.points.iter().rev().find(|p| p.z[0] > 0.3).unwrap();
    let sys = MomentSystem::new(&sdof(), "eta").unwrap();
    let guess = p.z.map(|x| x * 1.02);
    let z = continuation::newton(&sys, &guess, p.lambda, &s).unwrap();
    assert!((&z - &p.z).amax() < 1e-9);
    let mut mirror = z.clone();
    for k in 0..4 {
        mirror[k] = -mirror[k];
    }
    assert!(sys.residual(&mirror, p.lambda).unwrap().amax() < 1e-10);
}

/// The two SDOF models share the equations; only the noise convention differs (q = 2D in
/// ch. 2, eq. 2.8; q = D in ch. 4, eq. 4.15). A harvester with the ch. 4 extras switched off
/// and twice the D has the same moments and the same critical eta.
#[test]
fn harvester_with_ch2_parameters_matches_sdof() {
    let mut h = ParamSet::defaults(ModelKind::SdofHarvester);
    for (k, v) in [
        ("mu_r", 0.3),
        ("mu_p", 0.0),
        ("mu_g", 0.0),
        ("alpha", 0.0),
        ("xi", 0.02),
        ("xi_e", 0.0),
        ("xi_f", 0.0),
        ("xi_p", 0.07),
        ("D", 0.04),
    ] {
        h.set(k, v).unwrap();
    }
    let a = critical_value(&sdof(), "eta", 0.4, 0.9).unwrap();
    let b = critical_value(&h, "eta", 0.4, 0.9).unwrap();
    assert!((a.value - b.value).abs() < 1e-8, "{} {}", a.value, b.value);
    assert!((&a.z - &b.z).amax() < 1e-8);
}

/// Fig. 2.7a: for mu_r = 0.3, eta = 0.6, D = 0.05 the seed reads xi_p ≈ 0.01 and ≈ 0.04 on
/// the limit-point curve; and the traced curve passes through those points. The two values
/// are pinned too: 0.00996480870743593 and 0.0385250152458747, as this test computes them,
/// to 1e-9 (the bisection's 1e-10 bracket); `tests/moments_sweep.rs` checks the sweep's
/// polyline against them.
#[test]
fn fig_2_7a_limit_points_in_xi_p() {
    let mut p = sdof();
    p.set("eta", 0.6).unwrap();
    p.set("D", 0.05).unwrap();
    let xs: Vec<f64> = critical_values(&p, "xi_p", 0.002, 0.1, 30).unwrap().iter().map(|c| c.value).collect();
    assert_eq!(xs.len(), 2, "{xs:?}");
    assert!((xs[0] - 0.01).abs() < 0.005, "{xs:?}");
    assert!((xs[1] - 0.04).abs() < 0.005, "{xs:?}");
    assert!((xs[0] - 0.00996480870743593).abs() < 1e-9 && (xs[1] - 0.0385250152458747).abs() < 1e-9, "{xs:?}");
    let s = CurveSettings { x_range: (0.002, 0.1), y_range: (0.01, 0.09), step: 0.02, ..CurveSettings::default() };
    let curves = limit_curves(&p, "xi_p", "D", &s).unwrap();
    assert_eq!(curves.len(), 1);
    let c = &curves[0];
    let sys = |q: &CurvePoint| {
        let mut pp = p.clone();
        pp.set("D", q.y).unwrap();
        MomentSystem::new(&pp, "xi_p").unwrap()
    };
    for q in c.points.iter().step_by(7) {
        // On the curve: the trivial solution there has a near-zero det compared with a
        // step away along xi_p.
        let s0 = sys(q);
        let d0 = det_jz(&s0, &q.z, q.x).unwrap();
        let z1 = trivial_solution(&s0, q.x * 1.1, Some(&q.z), &ContinuationSettings::default()).unwrap();
        let d1 = det_jz(&s0, &z1, q.x * 1.1).unwrap();
        assert!(d0.abs() < 1e-4 * d1.abs(), "{} {}: {d0} vs {d1}", q.x, q.y);
    }
    // Both readings at D = 0.05 lie on the polyline.
    for x in xs {
        let near = c.points.iter().any(|q| (q.x - x).abs() < 0.01 && (q.y - 0.05).abs() < 0.01);
        assert!(near, "xi_p = {x} not on the curve");
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let err = |p: &ParamSet, name: &str, a: f64, b: f64| critical_value(p, name, a, b).unwrap_err().to_string();
    let e = err(&ParamSet::defaults(ModelKind::QuarterCar), "eta", 0.4, 0.9);
    assert!(e.contains("quarter-car") && e.contains("sdof"), "{e}");
    let e = err(&sdof(), "zeta", 0.4, 0.9);
    assert!(e.contains("unknown parameter `zeta`"), "{e}");
    let e = err(&sdof(), "eta", 0.5, 1.2);
    assert!(e.contains("`eta`") && e.contains("(0, 1)"), "{e}");
    let e = err(&sdof(), "eta", 0.5, 0.5);
    assert!(e.contains("two different"), "{e}");
    let e = critical_value(&sdof(), "eta", 0.3, 0.5).unwrap_err();
    assert!(matches!(e, MomentError::NoLimitPoint { .. }), "{e}");
    let e = limit_curves(&sdof(), "D", "D", &CurveSettings::default()).unwrap_err();
    assert!(e.to_string().contains("must differ"), "{e}");
}

/// Fig. 4.6 (3.9 ohm fit of table 4.4, 0.8 g RMS, D = 0.2687): the bifurcation region in
/// xi_e holds the 10 ohm and 3.9 ohm markers (0.02, 0.037, table 4.1), leaves the open
/// circuit (0) on its left and the short circuit on its right, and its right edge sits at
/// the 1 ohm marker (0.0637) — the seed's "right bifurcation boundary predicted reasonably
/// well". Both edges are pinned too, 0.00883605908602476 and 0.0646354286000133 (as this
/// test computes them), to 1e-9 (the bisection's 1e-10 bracket).
#[test]
fn fig_4_6_harvester_region_in_xi_e() {
    let p = ParamSet::defaults(ModelKind::SdofHarvester);
    let xs: Vec<f64> = critical_values(&p, "xi_e", 0.0, 0.2, 40).unwrap().iter().map(|c| c.value).collect();
    assert_eq!(xs.len(), 2, "{xs:?}");
    assert!(0.0 < xs[0] && xs[0] < 0.02, "{xs:?}");
    assert!(0.037 < xs[1] && xs[1] < 0.073, "{xs:?}");
    assert!((xs[1] - 0.0637).abs() < 0.005, "{xs:?}");
    assert!((xs[0] - 0.00883605908602476).abs() < 1e-9 && (xs[1] - 0.0646354286000133).abs() < 1e-9, "{xs:?}");
}

/// The closed equations are polynomial and have spurious roots; a cold start that lands on
/// one (E[φ²] < 0 here) is refused and the physical root is found instead.
#[test]
fn spurious_roots_are_refused() {
    let mut p = ParamSet::defaults(ModelKind::SdofHarvester);
    p.set("D", 0.2).unwrap();
    let sys = MomentSystem::new(&p, "xi_e").unwrap();
    let s = ContinuationSettings::default();
    let reduced = TrivialSystem(&sys);
    let g = sys.guess(0.0075).unwrap().rows(4, MOMENTS - 4).into_owned();
    let spurious = TrivialSystem::full(&continuation::newton(&reduced, &g, 0.0075, &s).unwrap());
    assert!(!is_physical(&spurious) && spurious[8] < 0.0, "{spurious}");
    let cold = trivial_solution(&sys, 0.0075, None, &s).unwrap();
    let warm0 = trivial_solution(&sys, 0.0065, None, &s).unwrap();
    let warm = trivial_solution(&sys, 0.0075, Some(&warm0), &s).unwrap();
    assert!(is_physical(&cold) && (&cold - &warm).amax() < 1e-10);
}

/// A small Monte Carlo (crate::evaluate::monte_carlo) on both sides of the predicted eta* = 0.672: the
/// angle PDF is monomodal at 0.55 and bimodal at 0.85. Burn-in 300: from rest the pendulum
/// takes a few hundred time units to settle into its wells (a 100-unit burn-in still reads
/// monomodal at 0.75).
#[test]
fn monte_carlo_classes_on_both_sides_of_the_critical_eta() {
    use crate::ensemble::pdf::PdfClass;
    use crate::ensemble::{EnsembleSettings, Silent};
    let c = critical_value(&sdof(), "eta", 0.4, 0.9).unwrap().value;
    let settings = EnsembleSettings { realizations: 400, t_end: 700.0, burn_in: 300.0, ..EnsembleSettings::default() };
    for (eta, want) in [(0.55, PdfClass::Monomodal), (0.85, PdfClass::Bimodal)] {
        assert_eq!(eta < c, want == PdfClass::Monomodal);
        let point = crate::model::PointConfig::resolve(
            ModelKind::Sdof,
            &[("eta".to_string(), crate::model::Value::Number(eta))],
        )
        .unwrap();
        let r = crate::evaluate::monte_carlo::evaluate(&point, &settings, 1, &Silent).unwrap();
        assert_eq!(r.curvature.class, want, "eta {eta}: {:?}", r.curvature);
    }
}

/// Ch. 4: in ξ_e the harvester's bifurcated branch is a loop from the left edge of the fig. 4.6
/// region to its right edge: the continuation leaves one pitchfork and closes on the other.
#[test]
fn harvester_branch_closes_on_the_second_pitchfork() {
    let p = ParamSet::defaults(ModelKind::SdofHarvester);
    let r = branch(&p, "xi_e", 0.0, 0.1, &ContinuationSettings::default()).unwrap();
    assert_eq!(r.critical.len(), 2);
    let b = r.bifurcated.unwrap();
    let last = b.points.last().unwrap();
    assert!(last.z[0] <= 0.0, "{}", b.stop);
    assert!((last.lambda - r.critical[1].value).abs() < 1e-3);
    // Where the branch crosses φ0 = 0, from its last two points (one each side): by the
    // mirror symmetry λ(φ0) is even, λ = λ* − φ0²/a + O(φ0⁴), so the parabola through the two
    // points gives λ* up to the φ0⁴ term; with |φ0| < 0.04 there it is 2.7e-9 off the bisected
    // pitchfork. 1e-7 is the bound, against a continuation step of 4.6e-5
    // that the last point alone (the check above) is off by.
    let prev = &b.points[b.points.len() - 2];
    assert!(prev.z[0] > 0.0, "the last two points straddle the pitchfork: {} {}", prev.z[0], last.z[0]);
    let (zp, zl) = (prev.z[0].powi(2), last.z[0].powi(2));
    let crossing = (prev.lambda * zl - last.lambda * zp) / (zl - zp);
    assert!((crossing - r.critical[1].value).abs() < 1e-7, "{crossing} vs {}", r.critical[1].value);
    assert!(b.points.iter().any(|p| p.z[0] > 0.9));
}

/// One point's verdict, counted from a monomodal reference (a shorter pendulum).
#[test]
fn predict_classifies_points_on_both_sides() {
    let at = |eta: f64| {
        let mut p = sdof();
        p.set("eta", eta).unwrap();
        predict(&p, "eta", 0.4).unwrap()
    };
    let (lo, hi) = (at(0.55), at(0.75));
    assert!(!lo.bimodal && lo.crossings.is_empty());
    // The reference itself is monomodal by definition, with nothing crossed.
    let at_reference = at(0.4);
    assert!(!at_reference.bimodal && at_reference.crossings.is_empty());
    assert!(hi.bimodal && hi.crossings.len() == 1);
    assert!(is_physical(&hi.trivial));
}
