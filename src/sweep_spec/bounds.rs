//! Limits checked while resolving a spec, each before it could cost anything: a range's count
//! before its values are made, the steps per realization before a step count saturates, and an `output` that
//! stays in the working directory.

use std::path::PathBuf;

use super::plan::{MAX_POINTS, MAX_STEPS};
use super::{Source, SpecError};
use crate::ensemble::EnsembleSettings;
use crate::ensemble::options::EnsembleOptions;

/// A range's ends are finite and its count is one a sweep can hold, checked before any value
/// is made (a `num` of 10^9 would otherwise allocate gigabytes before the grid is refused).
pub(super) fn check_range(r: &super::RangeSpec) -> Result<(), String> {
    if !(r.start.is_finite() && r.stop.is_finite()) {
        return Err(format!("range from {} to {}: allowed: finite start and stop", r.start, r.stop));
    }
    if r.num > MAX_POINTS as u64 {
        return Err(format!("num = {}: allowed: 1 to {MAX_POINTS} (the most points a sweep may have)", r.num));
    }
    Ok(())
}

/// `t_end / dt` steps per realization, at most [`MAX_STEPS`].
pub(super) fn check_steps(src: &Source, e: &EnsembleOptions, s: &EnsembleSettings) -> Result<(), SpecError> {
    let steps = s.t_end / s.dt;
    if s.dt > 0.0 && s.t_end.is_finite() && steps > MAX_STEPS {
        let key = if e.t_end.is_some() || e.dt.is_none() { "t_end" } else { "dt" };
        return Err(src.error_at_key(
            "ensemble",
            key,
            format!(
                "t_end = {} with dt = {} is {steps:.3e} steps per realization; allowed: at most {MAX_STEPS:.0e} (t_end <= {:.4e})",
                s.t_end,
                s.dt,
                MAX_STEPS * s.dt
            ),
        ));
    }
    Ok(())
}

/// The spec's `output`: a relative path that stays inside the working directory, like `name`
/// (an absolute path or `..` is refused; `--out DIR` takes any directory).
pub(super) fn output_dir(src: &Source, output: &toml::Spanned<String>) -> Result<PathBuf, SpecError> {
    use std::path::Component;
    let path = PathBuf::from(output.get_ref());
    let inside = !output.get_ref().is_empty()
        && path.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
    if !inside {
        return Err(src.error(
            output.span(),
            "output",
            format!(
                "{:?}: allowed: a relative path inside the working directory (no `..`, not absolute); give any other directory with --out DIR",
                output.get_ref()
            ),
        ));
    }
    Ok(path)
}
