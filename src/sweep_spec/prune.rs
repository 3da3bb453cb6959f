//! `[prune]`, as written and resolved: which staged strategy a sweep runs and its keys,
//! checked with file:line and the allowed range. What each strategy's stages compute is
//! [`crate::prune`]'s; this module only reads the keys.
//!
//! - `method = "mc-refine"` (`stride`, `band`): Monte Carlo on a coarse lattice, refined near
//!   class changes;
//! - `method = "screen"` (`audit`, `band`): the averaged detector on every cell, Monte Carlo
//!   where it is not sure, near its predicted changes and on an audit share;
//! - `method = "boundary"` (`band`, `budget`, `stride`, `audit`): Monte Carlo spent on locating
//!   the class boundary, stage after stage, until every crossing's 95 % interval is narrower
//!   than `band` target cells or the realization `budget` is spent (`crate::prune::boundary`);
//!   `start = "averaged"` (with `start_spacing`) puts a stage of the averaged detector first,
//!   whose predicted class changes add finer lattice cells to the coarse stage;
//! - `method = "wpi"` is refused: measured on fig. 3.7a, no WPI variant agrees with Monte Carlo
//!   on 90 % of the cells (the best, 73 %, against 64 % for "always monomodal"; `docs/wpi.md`);
//! - `method = "test-three-stages"` is not offered to users: a three-stage strategy that the
//!   integration tests run through the real binary, locally and on SLURM, to check the staged
//!   driver with more than two stages.

use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;

use super::{Source, SpecError};
use crate::model::ModelKind;

/// `[prune]`, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PruneSpec {
    pub method: Spanned<String>,
    pub stride: Option<Spanned<u64>>,
    /// A whole number of cells for `mc-refine` and `screen`, a width in cells for `boundary`.
    pub band: Option<Spanned<toml::Value>>,
    pub audit: Option<Spanned<f64>>,
    pub budget: Option<Spanned<u64>>,
    /// `boundary`: where the coarse lattice comes from (`lattice`, `averaged`).
    pub start: Option<Spanned<String>>,
    /// `boundary` with `start = "averaged"`: the spacing of the finer cells it adds.
    pub start_spacing: Option<Spanned<u64>>,
}

/// A resolved `[prune]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prune {
    /// `mc-refine`: Monte Carlo on a coarse lattice, refined near class changes.
    McRefine(Lattice),
    /// `screen`: the averaged detector everywhere, Monte Carlo where it is not sure.
    Screen(Screen),
    /// `boundary`: Monte Carlo spent on locating the class boundary.
    Boundary(Boundary),
    /// `test-three-stages`: the staged driver's test strategy (not offered to users).
    ThreeStages,
}

/// `boundary`'s target and limits (`crate::prune::boundary`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boundary {
    /// The width, in target cells, below which a crossing's 95 % interval counts as located.
    pub band: f64,
    /// Realizations over all stages at most (every row's, superseded ones included).
    pub budget: u64,
    /// The first stage's lattice spacing in target cells (a power of two).
    pub stride: usize,
    /// The fraction of the cells filled by the boundary that Monte Carlo re-runs.
    pub audit: f64,
    /// A cell's first realization cap (level 0); each revisit doubles it, up to `cap`.
    pub start: u64,
    /// The sweep's own cap (`[ensemble] realizations`).
    pub cap: u64,
    /// `start = "averaged"`: the averaged detector's stage first, the coarse lattice finer
    /// where it predicts a class change; `None` (`start = "lattice"`): the stride lattice alone.
    pub detector: Option<DetectorStart>,
}

/// `boundary`'s `start = "averaged"`: a first stage of the averaged detector on every cell
/// (`crate::detect::averaged`, no Monte Carlo), then a coarse stage of the stride lattice and,
/// inside every stride box over which the detector's predicted class is not one, the cells of
/// the `spacing` lattice. Monte Carlo decides every class; the detector fills none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DetectorStart {
    /// The finer cells' lattice spacing in target cells: a power of two below `stride`.
    pub spacing: usize,
}

impl Boundary {
    /// The realization cap of level `level`: `start` doubled `level` times, at most `cap`.
    pub fn cap_of(&self, level: u32) -> u64 {
        self.start.checked_shl(level).unwrap_or(u64::MAX).min(self.cap)
    }

    /// The highest level (the one at the sweep's own cap).
    pub fn top(&self) -> u32 {
        (0..64).find(|&l| self.cap_of(l) >= self.cap).unwrap_or(63)
    }
}

/// The first look's cap of a boundary sweep: a sixteenth of the sweep's (four doublings reach
/// it), at least the sequential ensemble's first batch, at least 32 realizations, at most the cap.
pub fn boundary_start(settings: &crate::ensemble::EnsembleSettings) -> u64 {
    let first = settings.adaptive.as_ref().map_or(32, |a| a.first);
    (settings.realizations / 16).max(first).max(32).min(settings.realizations)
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

impl Lattice {
    /// The cells of the coarse lattice of a grid of `lengths`.
    pub fn coarse_count(&self, lengths: &[usize]) -> usize {
        lengths.iter().map(|&n| (0..n).filter(|&i| self.on_lattice(i, n)).count()).product()
    }
}

impl Prune {
    /// What the results depend on, for the plan's hash.
    pub fn fingerprint(&self) -> String {
        match self {
            Prune::McRefine(l) => format!("prune mc-refine {} {}", l.stride, l.band),
            Prune::Screen(s) => format!("prune screen {:016x} {}", s.audit.to_bits(), s.band),
            // The lattice start keeps the string it had before the detector start existed, so
            // that the committed boundary studies keep their hashes.
            Prune::Boundary(b) => format!(
                "prune boundary {:016x} {} {} {:016x} {} {}{}",
                b.band.to_bits(),
                b.budget,
                b.stride,
                b.audit.to_bits(),
                b.start,
                b.cap,
                b.detector.map_or(String::new(), |d| format!(" start averaged {}", d.spacing))
            ),
            Prune::ThreeStages => "prune test-three-stages".to_string(),
        }
    }

    pub fn method(&self) -> &'static str {
        match self {
            Prune::McRefine(_) => "mc-refine",
            Prune::Screen(_) => "screen",
            Prune::Boundary(_) => "boundary",
            Prune::ThreeStages => "test-three-stages",
        }
    }
}

/// The resolved `[prune]` of a grid of `lengths` of the model `kind` run with `settings`.
pub fn resolve(
    src: &Source,
    spec: Option<&Spanned<PruneSpec>>,
    lengths: &[usize],
    settings: &crate::ensemble::EnsembleSettings,
    kind: ModelKind,
) -> Result<Option<Prune>, SpecError> {
    let Some(spanned) = spec else {
        return Ok(None);
    };
    let p = spanned.get_ref();
    let span = |s: Option<Range<usize>>| s.unwrap_or_else(|| spanned.span());
    let band_at = span(p.band.as_ref().map(|s| s.span()));
    let band_of = |default: u64| -> Result<usize, SpecError> {
        let band = match p.band.as_ref().map(|s| s.get_ref()) {
            None => default,
            Some(toml::Value::Integer(b)) if *b >= 0 => *b as u64,
            Some(other) => {
                return Err(src.error(
                    band_at.clone(),
                    "prune.band",
                    format!("{other}: allowed: a whole number of cells, 0 to 16"),
                ));
            }
        } as usize;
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
    if p.method.get_ref() != "boundary" {
        only("prune.budget", p.budget.as_ref().map(|s| s.span()), p.method.get_ref())?;
        only("prune.start", p.start.as_ref().map(|s| s.span()), p.method.get_ref())?;
        only("prune.start_spacing", p.start_spacing.as_ref().map(|s| s.span()), p.method.get_ref())?;
    }
    match p.method.get_ref().as_str() {
        "boundary" => boundary(src, spanned, lengths, settings, kind).map(|b| Some(Prune::Boundary(b))),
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
        other => Err(src.error(p.method.span(), "prune.method", format!("unknown method {other:?}; allowed: mc-refine, screen, boundary"))),
    }
}

/// `[prune] method = "boundary"`: its keys, each checked against its allowed range.
fn boundary(
    src: &Source,
    spanned: &Spanned<PruneSpec>,
    lengths: &[usize],
    settings: &crate::ensemble::EnsembleSettings,
    kind: ModelKind,
) -> Result<Boundary, SpecError> {
    let p = spanned.get_ref();
    let at = |s: Option<Range<usize>>| s.unwrap_or_else(|| spanned.span());
    if lengths.is_empty() || lengths.iter().all(|&n| n < 3) {
        return Err(src.error(
            spanned.span(),
            "prune",
            format!("a grid of {lengths:?} values has no boundary to locate; allowed: an axis of at least 3 values"),
        ));
    }
    if settings.common_noise != crate::ensemble::stream::CommonNoise::Off {
        return Err(src.error(
            spanned.span(),
            "prune",
            "method = \"boundary\" fits each line with independent points (a diagonal covariance); allowed: [ensemble] common_noise = \"off\"",
        ));
    }
    let band = match p.band.as_ref().map(|s| s.get_ref()) {
        None => 0.5,
        Some(toml::Value::Float(b)) => *b,
        Some(toml::Value::Integer(b)) => *b as f64,
        Some(_) => f64::NAN,
    };
    if !(band.is_finite() && band > 0.0 && band <= 16.0) {
        let given = p.band.as_ref().map_or_else(String::new, |s| s.get_ref().to_string());
        return Err(src.error(
            at(p.band.as_ref().map(|s| s.span())),
            "prune.band",
            format!("{given}: allowed: a width in target cells, above 0 and at most 16 (the 95 % interval every crossing is located to)"),
        ));
    }
    let stride = p.stride.as_ref().map_or(4, |s| *s.get_ref());
    if !(2..=32).contains(&stride) || !stride.is_power_of_two() {
        return Err(src.error(
            at(p.stride.as_ref().map(|s| s.span())),
            "prune.stride",
            format!("{stride}: allowed: 2, 4, 8, 16 or 32 (the first lattice's spacing, halved stage by stage)"),
        ));
    }
    let audit = p.audit.as_ref().map_or(0.05, |s| *s.get_ref());
    if !(0.0..=1.0).contains(&audit) {
        return Err(src.error(
            at(p.audit.as_ref().map(|s| s.span())),
            "prune.audit",
            format!("{audit}: allowed: 0 to 1 (the fraction of boundary-filled cells Monte Carlo re-runs)"),
        ));
    }
    let cells: u64 = lengths.iter().map(|&n| n as u64).product();
    let start = boundary_start(settings);
    let coarse = Lattice { stride: stride as usize, band: 0 }.coarse_count(lengths) as u64;
    let first = coarse * start;
    let budget = p.budget.as_ref().map_or(cells * settings.realizations, |s| *s.get_ref());
    if budget < first {
        return Err(src.error(
            at(p.budget.as_ref().map(|s| s.span())),
            "prune.budget",
            format!(
                "{budget}: below the first stage's bound, {coarse} lattice cells x {start} realizations = {first}; allowed: at least {first}"
            ),
        ));
    }
    let detector = detector_start(src, spanned, stride as usize, kind)?;
    Ok(Boundary { band, budget, stride: stride as usize, audit, start, cap: settings.realizations, detector })
}

/// `boundary`'s `start` and `start_spacing`: `None` for the stride lattice alone (the default).
fn detector_start(
    src: &Source,
    spanned: &Spanned<PruneSpec>,
    stride: usize,
    kind: ModelKind,
) -> Result<Option<DetectorStart>, SpecError> {
    let p = spanned.get_ref();
    let spacing_at = p.start_spacing.as_ref().map(|s| s.span());
    let from_detector = match p.start.as_ref() {
        None => false,
        Some(s) => match s.get_ref().as_str() {
            "lattice" => false,
            "averaged" if !crate::detect::averaged::reduces(kind) => {
                return Err(src.error(
                    s.span(),
                    "prune.start",
                    format!(
                        "\"averaged\" {}; this sweep's model is {}; allowed: \"lattice\"",
                        crate::detect::averaged::NEEDS,
                        kind.name()
                    ),
                ));
            }
            "averaged" => true,
            other => {
                return Err(src.error(
                    s.span(),
                    "prune.start",
                    format!("{other:?}: allowed: \"lattice\" (the stride lattice, the default) or \"averaged\" (finer where the averaged detector predicts a class change)"),
                ));
            }
        },
    };
    if !from_detector {
        return match spacing_at {
            Some(at) => Err(src.error(at, "prune.start_spacing", "applies to start = \"averaged\" alone; remove it")),
            None => Ok(None),
        };
    }
    let spacing = p.start_spacing.as_ref().map_or(stride as u64 / 2, |s| *s.get_ref());
    if !(spacing >= 1 && spacing < stride as u64 && spacing.is_power_of_two()) {
        let allowed: Vec<String> =
            (0..).map(|e| 1usize << e).take_while(|&h| h < stride).map(|h| h.to_string()).collect();
        return Err(src.error(
            spacing_at.unwrap_or_else(|| spanned.span()),
            "prune.start_spacing",
            format!(
                "{spacing}: allowed: {} (a power of two below the stride {stride}: the finer cells' spacing where the detector predicts a class change)",
                allowed.join(", ")
            ),
        ));
    }
    Ok(Some(DetectorStart { spacing: spacing as usize }))
}
