//! The seed's WPI algorithm (fig. 3.2) on top of the transcription, and the public entry
//! points. See the module docs of [`super`] for the boundary conditions.

use nalgebra::{DMatrix, DVector};

use super::WpiError;
use super::dynamics::{ControlledSystem, PHI, QuarterCarPath, pontryagin_rhs, rk4_step};
use super::settings::{Boundary, HorizonRule, PseudoStates, SensitivityMethod, Terminal, WpiSettings};
use super::transcription::{Initial, Problem, Transcribed};
use crate::linear::LinearSystem;
use crate::model::ParamSet;

/// The detector's answer at one point.
#[derive(Debug, Clone, PartialEq)]
pub struct WpiPoint {
    pub boundary: Boundary,
    /// The horizon the path was solved on (≤ the requested one after shortening).
    pub horizon: f64,
    pub intervals: usize,
    pub newton_iterations: usize,
    /// S, S' and S'' of the density exponent (p ∝ exp(−S)) at φ_f = 0.
    pub action: f64,
    pub ds: f64,
    pub d2s: f64,
    /// (∂²p/∂φ_f²)/p = S'² − S'' (eq. 3.24 without the unknown constant C).
    pub curvature: f64,
    /// sgn(∂²p/∂φ_f²): −1 monomodal, +1 bimodal, 0 flat.
    pub sign: i8,
    /// β of eq. 3.25 = −S'/(S'² − S'').
    pub beta: f64,
    /// sgn(∂²p/∂φ_f²)·log10(1 + |1/β|), the quantity of fig. 3.3a (infinite when β = 0,
    /// 0 when the sign is 0).
    pub value: f64,
    /// |β| < β_ub.
    pub kept: bool,
    /// The largest |state| on the path.
    pub max_state: f64,
    pub seconds: f64,
}

/// A point of a continuation line.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanPoint {
    pub value: f64,
    pub result: Result<WpiPoint, WpiError>,
}

/// What continuation carries from one point to the next.
#[derive(Debug, Clone)]
struct Carry {
    z: Vec<f64>,
    horizon: f64,
    intervals: usize,
    /// The seed's fixed pseudo-states at τ = 0, as the linear initial cost c.
    initial_cost: Option<[f64; 6]>,
    /// The same as the seed's (λ, λ') at the first solution's x(0), when those are held.
    initial_pseudo: Option<[f64; 6]>,
}

fn check(params: &ParamSet) -> Result<(), WpiError> {
    if params.get("v_c") != 0.0 {
        return Err(WpiError::Unsupported(format!(
            "v_c = {}: the WPI detector takes the seed's v_c = 0 (ch. 3.2.3)",
            params.get("v_c")
        )));
    }
    Ok(())
}

/// The Gaussian stationary density of the linearization at rest, as the weight W = P⁻¹ of
/// ½ xᵀ W x; the cyclic angle φ gets weight 0 (its linearized variance grows without bound).
fn stationary_weight(system: &QuarterCarPath) -> Result<[[f64; 6]; 6], WpiError> {
    let (_, j) = system.drift_jacobian(&[0.0; 6]);
    let keep: Vec<usize> = (0..6).filter(|&i| i != PHI).collect();
    let b = system.gain();
    let lin = LinearSystem {
        a: DMatrix::from_fn(5, 5, |r, c| j[keep[r]][keep[c]]),
        b: DVector::from_fn(5, |r, _| b[keep[r]]),
        q: system.intensity(),
        outputs: vec![],
    };
    let p = lin.stationary_covariance()?;
    let w = p.try_inverse().ok_or_else(|| WpiError::Singular("stationary covariance".into()))?;
    let mut out = [[0.0; 6]; 6];
    for (r, &i) in keep.iter().enumerate() {
        for (c, &k) in keep.iter().enumerate() {
            out[i][k] = w[(r, c)];
        }
    }
    Ok(out)
}

/// RK4 of the Pontryagin system x' = f − d b bᵀp, p' = −Jᵀp backward from x(τ_f) = 0 and
/// the perturbed pseudo-state (fig. 3.2 line 8), as a transcription guess with the linear
/// initial cost that makes τ = 0 its natural boundary.
fn backward_guess(
    system: &QuarterCarPath,
    horizon: f64,
    intervals: usize,
    settings: &WpiSettings,
) -> Result<(Vec<f64>, [f64; 6], f64), WpiError> {
    let d = system.intensity();
    let b = system.gain();
    let mut p_f = [0.0; 6];
    match settings.perturbed {
        // n = −d bᵀp and b = −e_s, so Ψ_r' = n = d p_s.
        0 => p_f[super::dynamics::TIRE] = settings.perturbation / d,
        i @ 1..=6 => p_f[i - 1] = settings.perturbation,
        i => {
            return Err(WpiError::Unsupported(format!(
                "perturbed pseudo-state {i}: allowed 0 (Psi_r') or 1..=6 (costates)"
            )));
        }
    }
    let h = -horizon / intervals as f64;
    let mut q = [0.0; 12];
    q[6..].copy_from_slice(&p_f);
    let mut nodes = vec![q; intervals + 1];
    let mut max_state = 0.0f64;
    for k in (0..intervals).rev() {
        q = rk4_step(&q, h, |q| pontryagin_rhs(system, q));
        if q.iter().any(|v| !v.is_finite()) {
            return Err(WpiError::NonFinite);
        }
        max_state = q[..6].iter().fold(max_state, |m, v| m.max(v.abs()));
        nodes[k] = q;
    }
    let problem = Problem {
        system,
        horizon,
        intervals,
        initial: Initial::Linear([0.0; 6]),
        terminal: [0.0; 6],
        free_terminal: [false; 6],
    };
    let mut z = vec![0.0; problem.unknowns()];
    for (k, node) in nodes.iter().enumerate() {
        let xi = problem.x_index(k);
        z[xi..xi + 6].copy_from_slice(&node[..6]);
        if k < intervals {
            // mu ≈ −p at the interval midpoint; n = d bᵀ mu.
            let mu: [f64; 6] = std::array::from_fn(|i| -0.5 * (node[6 + i] + nodes[k + 1][6 + i]));
            let mi = problem.mu_index(k);
            z[mi..mi + 6].copy_from_slice(&mu);
            z[problem.n_index(k)] = d * (0..6).map(|i| b[i] * mu[i]).sum::<f64>();
        }
    }
    // Discrete transversality at τ = 0: c = (I + h/2 J_0ᵀ) mu_0.
    let hh = horizon / intervals as f64;
    let x0 = problem.state(&z, 0);
    let x1 = problem.state(&z, 1);
    let m: [f64; 6] = std::array::from_fn(|i| 0.5 * (x0[i] + x1[i]));
    let (_, j) = system.drift_jacobian(&m);
    let mi = problem.mu_index(0);
    let c = std::array::from_fn(|i| z[mi + i] + 0.5 * hh * (0..6).map(|l| j[l][i] * z[mi + l]).sum::<f64>());
    Ok((z, c, max_state))
}

fn initial_for(settings: &WpiSettings, system: &QuarterCarPath, carry: &Carry) -> Result<Initial<6>, WpiError> {
    Ok(match settings.boundary {
        Boundary::Seed => match carry.initial_pseudo {
            Some(pseudo) if settings.pseudo_states == PseudoStates::Seed => Initial::Pseudo(pseudo),
            _ => Initial::Linear(carry.initial_cost.unwrap_or([0.0; 6])),
        },
        Boundary::Rest => Initial::Fixed([0.0; 6]),
        Boundary::Stationary => Initial::Quadratic(stationary_weight(system)?),
    })
}

/// The transcribed problem at the carried horizon and mesh: terminal rest at φ_f = 0, every
/// state pinned (joint) or only φ (marginal).
fn problem<'a>(
    system: &'a QuarterCarPath,
    settings: &WpiSettings,
    carry: &Carry,
) -> Result<Problem<'a, QuarterCarPath, 6>, WpiError> {
    let free_terminal = std::array::from_fn(|i| settings.terminal == Terminal::Marginal && i != PHI);
    Ok(Problem {
        system,
        horizon: carry.horizon,
        intervals: carry.intervals,
        initial: initial_for(settings, system, carry)?,
        terminal: [0.0; 6],
        free_terminal,
    })
}

fn trace() -> bool {
    std::env::var_os("IPVA_WPI_TRACE").is_some()
}

/// One Newton solve at `params` from the path in `carry` (updated on success).
fn attempt(
    params: &ParamSet,
    settings: &WpiSettings,
    carry: &mut Carry,
) -> Result<(Transcribed, QuarterCarPath), WpiError> {
    let system = QuarterCarPath::new(params);
    let problem = problem(&system, settings, carry)?;
    let result = problem.solve(carry.z.clone(), &settings.newton);
    if trace() {
        let state = result.as_ref().map(|p| (p.iterations, problem.max_state(&p.z)));
        eprintln!(
            "wpi: xi_e {} eta {} d {} tau_f {:.3}: {state:?}",
            params.get("xi_e"),
            params.get("eta"),
            params.get("d"),
            carry.horizon
        );
    }
    let path = result?;
    carry.z.clone_from(&path.z);
    Ok((path, system))
}

/// Continuation of `key` from its value in `params` to `to` with the previous path as the
/// guess (fig. 3.2 l. 13–18). The parameter step adapts (halved on failure, grown by 1.5 on
/// success); when it falls below 1/8 of the distance, the horizon is shortened by N instead
/// (fig. 3.2 l. 19–21), until `min_horizon`. With [`HorizonRule::Seed`] every failure
/// shortens the horizon and the step stays the whole distance, as in fig. 3.2.
fn advance(
    params: &mut ParamSet,
    key: &str,
    to: f64,
    settings: &WpiSettings,
    rule: HorizonRule,
    carry: &mut Carry,
) -> Result<(Transcribed, QuarterCarPath), WpiError> {
    let mut current = params.get(key);
    let total = (to - current).abs();
    let mut step = to - current;
    loop {
        let next = if (to - current).abs() <= step.abs() { to } else { current + step };
        params.set(key, next)?;
        let saved = carry.clone();
        match attempt(params, settings, carry) {
            Ok(done) if next == to => return Ok(done),
            Ok(_) => {
                current = next;
                step *= 1.5;
            }
            Err(e) => {
                *carry = saved;
                params.set(key, current)?;
                step *= 0.5;
                if rule == HorizonRule::Seed || step.abs() < total / 8.0 || total == 0.0 {
                    carry.horizon *= settings.shrink;
                    step = to - current;
                    if trace() {
                        eprintln!("wpi: {e}; horizon shortened to {:.3}", carry.horizon);
                    }
                    if carry.horizon < settings.min_horizon {
                        return Err(WpiError::HorizonExhausted { min: settings.min_horizon });
                    }
                }
            }
        }
    }
}

/// Solve at `params` (no continuation): [`advance`] with nothing to continue.
fn solve_point(
    params: &ParamSet,
    settings: &WpiSettings,
    carry: &mut Carry,
) -> Result<(Transcribed, QuarterCarPath), WpiError> {
    let mut p = params.clone();
    advance(&mut p, "xi_e", params.get("xi_e"), settings, settings.horizon_rule, carry)
}

fn finish(
    path: &Transcribed,
    system: &QuarterCarPath,
    params: &ParamSet,
    settings: &WpiSettings,
    carry: &mut Carry,
    started: std::time::Instant,
) -> Result<WpiPoint, WpiError> {
    let _ = params;
    let problem = problem(system, settings, carry)?;
    let sens = match settings.sensitivity {
        SensitivityMethod::Bvp => problem.sensitivity(path, PHI, settings.boundary == Boundary::Stationary)?,
        SensitivityMethod::Seed => problem.terminal_value_sensitivity(path, PHI)?,
    };
    let curvature = sens.ds * sens.ds - sens.d2s;
    let sign = if curvature.abs() < settings.flat_tolerance {
        0
    } else if curvature > 0.0 {
        1
    } else {
        -1
    };
    let beta = -sens.ds / curvature;
    // A flat density (sign 0) plots as 0 whatever β (0/0 there).
    let value = if sign == 0 { 0.0 } else { f64::from(sign) * (1.0 + (1.0 / beta).abs()).log10() };
    let max_state = problem.max_state(&path.z);
    let point = WpiPoint {
        boundary: settings.boundary,
        horizon: carry.horizon,
        intervals: carry.intervals,
        newton_iterations: path.iterations,
        action: sens.s,
        ds: sens.ds,
        d2s: sens.d2s,
        curvature,
        sign,
        beta,
        value,
        kept: beta.abs() < settings.beta_ub,
        max_state,
        seconds: started.elapsed().as_secs_f64(),
    };
    // Fig. 3.2 l. 25–26: a path that left [−σ, σ] shortens the next horizon.
    if max_state > settings.sigma {
        carry.horizon *= settings.shrink;
    }
    Ok(point)
}

/// The seed's first solution (fig. 3.2 l. 6–11) at ξ_e = 0, continued in ξ_e to `params`.
fn first_solution(params: &ParamSet, settings: &WpiSettings) -> Result<Carry, WpiError> {
    let intervals = ((settings.horizon / settings.step).round() as usize).max(4);
    let mut carry =
        Carry { z: Vec::new(), horizon: settings.horizon, intervals, initial_cost: None, initial_pseudo: None };
    match settings.boundary {
        Boundary::Seed => {
            let mut p = params.clone();
            let target = params.get("xi_e");
            p.set("xi_e", 0.0)?;
            // Fig. 3.2 l. 25–26 on the first backward integration too: its states grow like the
            // unstable half of the state–costate spectrum, so a long horizon (the seed's
            // "50 seconds" read as τ_f ≈ 780) leaves [−σ, σ] or overflows; shorten it by N
            // (the mesh step kept) until the backward path stays within σ.
            // And as l. 19–20 on a failed solve: a shorter horizon, the first solution again.
            let system = QuarterCarPath::new(&p);
            loop {
                carry.intervals = ((carry.horizon / settings.step).round() as usize).max(4);
                let solved = match backward_guess(&system, carry.horizon, carry.intervals, settings) {
                    Ok((z, c, max_state)) if max_state <= settings.sigma => {
                        carry.z = z;
                        carry.initial_cost = Some(c);
                        attempt(&p, settings, &mut carry)
                    }
                    Ok(_) => Err(WpiError::NonFinite),
                    Err(e) => Err(e),
                };
                match solved {
                    Ok(_) => {
                        if settings.pseudo_states == PseudoStates::Seed {
                            let x0 = std::array::from_fn(|i| carry.z[i]);
                            let c = carry.initial_cost.unwrap_or([0.0; 6]);
                            carry.initial_pseudo = Some(system.pseudo_from_costate(&x0, &c).ok_or_else(|| {
                                WpiError::Singular("the mass matrix at the first solution's x(0)".into())
                            })?);
                        }
                        break;
                    }
                    Err(WpiError::NonFinite | WpiError::NotConverged { .. }) => {
                        carry.horizon *= settings.shrink;
                        if carry.horizon < settings.min_horizon {
                            return Err(WpiError::HorizonExhausted { min: settings.min_horizon });
                        }
                    }
                    Err(e) => return Err(e),
                }
            }
            // The seed continues its first solution to ξ_e "in small perturbations" (ch. 3.2.3):
            // step halving, whichever rule the line uses.
            advance(&mut p, "xi_e", target, settings, HorizonRule::Halving, &mut carry)?;
        }
        Boundary::Rest | Boundary::Stationary => {}
    }
    Ok(carry)
}

/// The seed's converged path at `params` (for tests): unknowns, linear initial cost, horizon
/// and intervals.
#[cfg(test)]
pub(crate) fn seed_path(
    params: &ParamSet,
    settings: &WpiSettings,
) -> Result<(Vec<f64>, [f64; 6], f64, usize), WpiError> {
    let mut carry = first_solution(params, settings)?;
    solve_point(params, settings, &mut carry)?;
    Ok((carry.z, carry.initial_cost.unwrap_or([0.0; 6]), carry.horizon, carry.intervals))
}

/// The detector at one resolved point (v_c must be 0). Parameters: the model's
/// [`ParamSet`] as resolved by [`crate::model::PointConfig::resolve`].
pub fn evaluate(params: &ParamSet, settings: &WpiSettings) -> Result<WpiPoint, WpiError> {
    check(params)?;
    let started = std::time::Instant::now();
    let mut carry = first_solution(params, settings)?;
    let (path, system) = solve_point(params, settings, &mut carry)?;
    finish(&path, &system, params, settings, &mut carry, started)
}

/// A continuation through a sequence of resolved parameter sets (a grid line of a sweep):
/// between neighbours every parameter that differs is continued in turn, each from the
/// previous path. A failed point keeps the last good path as the guess for the next.
pub fn scan_sets(sets: &[ParamSet], settings: &WpiSettings) -> Result<Vec<Result<WpiPoint, WpiError>>, WpiError> {
    let Some(first) = sets.first() else {
        return Ok(Vec::new());
    };
    for p in sets {
        check(p)?;
    }
    let started = std::time::Instant::now();
    let mut carry = first_solution(first, settings)?;
    let setup = started.elapsed().as_secs_f64();
    let mut params = first.clone();
    let mut out = Vec::with_capacity(sets.len());
    for (i, target) in sets.iter().enumerate() {
        let started = std::time::Instant::now();
        let saved = carry.clone();
        let changed: Vec<&'static str> =
            target.iter().filter(|&(k, v)| params.get(k).to_bits() != v.to_bits()).map(|(k, _)| k).collect();
        let mut step = |p: &mut ParamSet| -> Result<(Transcribed, QuarterCarPath), WpiError> {
            let mut last = None;
            for key in &changed {
                last = Some(advance(p, key, target.get(key), settings, settings.horizon_rule, &mut carry)?);
            }
            match last {
                Some(done) => Ok(done),
                None => solve_point(p, settings, &mut carry),
            }
        };
        let mut trial = params.clone();
        let result = step(&mut trial)
            .and_then(|(path, system)| finish(&path, &system, target, settings, &mut carry, started))
            .map(|mut p| {
                if i == 0 {
                    p.seconds += setup;
                }
                p
            });
        if result.is_err() {
            carry = saved;
        }
        params = target.clone();
        out.push(result);
    }
    Ok(out)
}

/// A continuation line: `key` takes `values` in order, every other parameter from `base`;
/// each point starts from the previous path (fig. 3.2 l. 13–18). A failed point keeps the
/// last good path as the guess for the next.
pub fn scan(base: &ParamSet, key: &str, values: &[f64], settings: &WpiSettings) -> Result<Vec<ScanPoint>, WpiError> {
    check(base)?;
    let mut params = base.clone();
    let Some(&first) = values.first() else {
        return Ok(Vec::new());
    };
    params.set(key, first)?;
    let started = std::time::Instant::now();
    let mut carry = first_solution(&params, settings)?;
    let setup = started.elapsed().as_secs_f64();
    let mut out = Vec::with_capacity(values.len());
    for (i, &v) in values.iter().enumerate() {
        let started = std::time::Instant::now();
        let saved = carry.clone();
        let result = advance(&mut params, key, v, settings, settings.horizon_rule, &mut carry)
            .and_then(|(path, system)| finish(&path, &system, &params, settings, &mut carry, started));
        let result = result.map(|mut p| {
            if i == 0 {
                p.seconds += setup;
            }
            p
        });
        if result.is_err() {
            carry = saved;
        }
        params.set(key, v)?;
        out.push(ScanPoint { value: v, result });
    }
    Ok(out)
}
