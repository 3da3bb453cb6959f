//! `[prune]`, as written and resolved: which staged strategy a sweep runs and its keys,
//! checked with file:line and the allowed range. What each strategy's stages compute is
//! [`crate::prune`]'s; this module only reads the keys.
//!
//! - `method = "mc-refine"` (`stride`, `band`): Monte Carlo on a coarse lattice, refined near
//!   class changes;
//! - `method = "screen"` (`audit`, `band`): the averaged detector on every cell, Monte Carlo
//!   where it is not sure, near its predicted changes and on an audit share;
//! - `method = "wpi"` is refused: measured on fig. 3.7a, no WPI variant agrees with Monte Carlo
//!   on 90 % of the cells (the best, 73 %, against 64 % for "always monomodal"; `docs/wpi.md`);
//! - `method = "test-three-stages"` is not offered to users: a three-stage strategy that the
//!   integration tests run through the real binary, locally and on SLURM, to check the staged
//!   driver with more than two stages.

use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;

use super::{Source, SpecError};

/// `[prune]`, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PruneSpec {
    pub method: Spanned<String>,
    pub stride: Option<Spanned<u64>>,
    pub band: Option<Spanned<u64>>,
    pub audit: Option<Spanned<f64>>,
}

/// A resolved `[prune]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prune {
    /// `mc-refine`: Monte Carlo on a coarse lattice, refined near class changes.
    McRefine(Lattice),
    /// `screen`: the averaged detector everywhere, Monte Carlo where it is not sure.
    Screen(Screen),
    /// `test-three-stages`: the staged driver's test strategy (not offered to users).
    ThreeStages,
}

/// `mc-refine`'s coarse lattice and refinement band.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lattice {
    pub stride: usize,
    pub band: usize,
}

/// `screen`'s choice of the Monte Carlo cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Screen {
    /// The fraction of the confident cells (far from a predicted change) that Monte Carlo
    /// audits.
    pub audit: f64,
    /// Cells within this many grid steps (in every axis) of a predicted class change run
    /// Monte Carlo.
    pub band: usize,
}

impl Prune {
    /// What the results depend on, for the plan's hash.
    pub fn fingerprint(&self) -> String {
        match self {
            Prune::McRefine(l) => format!("prune mc-refine {} {}", l.stride, l.band),
            Prune::Screen(s) => format!("prune screen {:016x} {}", s.audit.to_bits(), s.band),
            Prune::ThreeStages => "prune test-three-stages".to_string(),
        }
    }

    pub fn method(&self) -> &'static str {
        match self {
            Prune::McRefine(_) => "mc-refine",
            Prune::Screen(_) => "screen",
            Prune::ThreeStages => "test-three-stages",
        }
    }
}

pub fn resolve(src: &Source, spec: Option<&Spanned<PruneSpec>>, lengths: &[usize]) -> Result<Option<Prune>, SpecError> {
    let Some(spanned) = spec else {
        return Ok(None);
    };
    let p = spanned.get_ref();
    let span = |s: Option<Range<usize>>| s.unwrap_or_else(|| spanned.span());
    let band_of = |default: u64| -> Result<usize, SpecError> {
        let band = p.band.as_ref().map_or(default, |s| *s.get_ref()) as usize;
        if band > 16 {
            return Err(src.error(
                span(p.band.as_ref().map(|s| s.span())),
                "prune.band",
                format!("{band}: allowed: 0 to 16"),
            ));
        }
        Ok(band)
    };
    let only = |key: &str, given: Option<Range<usize>>, method: &str| match given {
        Some(at) => Err(src.error(at, key, format!("applies to another method than {method:?}; remove it"))),
        None => Ok(()),
    };
    match p.method.get_ref().as_str() {
        "mc-refine" => {
            only("prune.audit", p.audit.as_ref().map(|s| s.span()), "mc-refine")?;
            let stride = p.stride.as_ref().map_or(2, |s| *s.get_ref()) as usize;
            if !(2..=64).contains(&stride) {
                return Err(src.error(span(p.stride.as_ref().map(|s| s.span())), "prune.stride", format!("{stride}: allowed: 2 to 64")));
            }
            let band = band_of(1)?;
            if lengths.is_empty() || lengths.iter().all(|&n| n <= stride) {
                return Err(src.error(
                    spanned.span(),
                    "prune",
                    format!("a grid of {lengths:?} values has nothing to prune with stride {stride}; allowed: an axis longer than the stride"),
                ));
            }
            Ok(Some(Prune::McRefine(Lattice { stride, band })))
        }
        "screen" => {
            only("prune.stride", p.stride.as_ref().map(|s| s.span()), "screen")?;
            let audit = p.audit.as_ref().map_or(0.1, |s| *s.get_ref());
            if !(0.0..=1.0).contains(&audit) {
                return Err(src.error(span(p.audit.as_ref().map(|s| s.span())), "prune.audit", format!("{audit}: allowed: 0 to 1 (the fraction of confident cells Monte Carlo checks)")));
            }
            let band = band_of(1)?;
            if lengths.is_empty() {
                return Err(src.error(spanned.span(), "prune", "a sweep without axes has nothing to prune; allowed: a grid with at least one axis"));
            }
            Ok(Some(Prune::Screen(Screen { audit, band })))
        }
        "test-three-stages" => {
            only("prune.stride", p.stride.as_ref().map(|s| s.span()), "test-three-stages")?;
            only("prune.band", p.band.as_ref().map(|s| s.span()), "test-three-stages")?;
            only("prune.audit", p.audit.as_ref().map(|s| s.span()), "test-three-stages")?;
            if lengths.is_empty() {
                return Err(src.error(spanned.span(), "prune", "a sweep without axes has nothing to stage; allowed: a grid with at least one axis"));
            }
            Ok(Some(Prune::ThreeStages))
        }
        "wpi" => Err(src.error(
            p.method.span(),
            "prune.method",
            "\"wpi\" is not offered: no WPI variant reaches the 90 % agreement with Monte Carlo that pruning needs. On fig. 3.7a (ch3-class-f-map), cells where both are determined: the best variant, sensitivity = \"seed\", agrees in 64 of 88 (73 %; calling every cell monomodal agrees in 56), the default in 42 of 88 (48 %), the seed's full reading (sensitivity and pseudo_states \"seed\") in 28 of 58 (docs/wpi.md, section 6); use \"screen\" (the averaged detector) or \"mc-refine\"",
        )),
        other => Err(src.error(p.method.span(), "prune.method", format!("unknown method {other:?}; allowed: mc-refine, screen"))),
    }
}
