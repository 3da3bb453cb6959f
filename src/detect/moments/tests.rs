use super::*;

fn sdof() -> ParamSet {
    ParamSet::defaults(ModelKind::Sdof)
}

/// Fig. 2.2a: mu_r = 0.3, xi = 0.02, xi_p = 0.07, D = 0.02 (the `sdof` defaults); the seed
/// reads the pitchfork "around eta = 0.65" off the figure, so ±0.05 is its resolution.
#[test]
fn fig_2_2a_critical_eta() {
    let c = critical_value(&sdof(), "eta", 0.4, 0.9).unwrap();
    assert!((c.value - 0.65).abs() < 0.05, "eta* = {}", c.value);
    assert_eq!(c.z[0], 0.0);
}
