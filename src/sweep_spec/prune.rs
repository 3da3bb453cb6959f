//! `[prune]`: spend Monte Carlo only where the bifurcation map needs it (issue "WPI pruning",
//! with the fallback the WPI detector's disagreement with Monte Carlo calls for).
//!
//! `method = "mc-refine"` runs in two stages:
//! 1. **coarse**: every `stride`-th value of each axis (both ends included) — see
//!    [`Lattice::coarse`];
//! 2. **refine**: wherever two coarse neighbours along an axis differ in PDF class, every
//!    cell between them and within `band` cells of that segment in every axis — see
//!    [`Lattice::refine`].
//!
//! The other cells take the class of their nearest coarse point ([`Lattice::fill`]); the merged
//! `points.parquet` and map record each cell's `class_source` (`monte-carlo` or `filled`).
//! Every computed cell is bit-identical to the same cell of the unpruned sweep: a point's
//! streams depend only on its key.
//!
//! `method = "screen"` ([`Screen`]) also runs in two stages:
//! 1. **screen**: the averaged pendulum dynamics (`detect::averaged`, `docs/averaged.md`) on
//!    every cell, each with its own `confident` verdict;
//! 2. **monte-carlo**: Monte Carlo (sequential where `[ensemble] adaptive` is set) on every cell
//!    the detector is not confident about, on every cell within `band` cells of a predicted
//!    class change, and on an `audit` fraction of the remaining confident cells, drawn by key;
//!    the audit's agreement is the detector's measured error on this map.
//!
//! Only confident, unaudited cells far from a predicted change keep the detector's class
//! (`class_source = "averaged"`); the detector never fills a cell it is not confident about.
//!
//! `method = "wpi"` is refused: measured on fig. 3.7a, no WPI variant agrees with Monte Carlo
//! on 90 % of the cells (the best, 73 %, against 64 % for "always monomodal"; `docs/wpi.md`).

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
    /// What the results depend on, for the plan's hash (mc-refine's text is the one every
    /// earlier pruned sweep was hashed with).
    pub fn fingerprint(&self) -> String {
        match self {
            Prune::McRefine(l) => format!("prune mc-refine {} {}", l.stride, l.band),
            Prune::Screen(s) => format!("prune screen {:016x} {}", s.audit.to_bits(), s.band),
        }
    }

    pub fn method(&self) -> &'static str {
        match self {
            Prune::McRefine(_) => "mc-refine",
            Prune::Screen(_) => "screen",
        }
    }
}

/// The stages of each method, in order (each names its shard directory, `shards/<stage>/`).
pub const MC_REFINE_STAGES: [&str; 2] = ["coarse", "refine"];
pub const SCREEN_STAGES: [&str; 2] = ["screen", "monte-carlo"];

/// Where a cell's class comes from.
pub const FROM_MONTE_CARLO: &str = "monte-carlo";
pub const FILLED: &str = "filled";
pub const FROM_AVERAGED: &str = "averaged";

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
        "wpi" => Err(src.error(
            p.method.span(),
            "prune.method",
            "\"wpi\" is not offered: no WPI variant reaches the 90 % agreement with Monte Carlo that pruning needs. On fig. 3.7a (ch3-class-f-map), cells where both are determined: the best variant, sensitivity = \"seed\", agrees in 64 of 88 (73 %; calling every cell monomodal agrees in 56), the default in 42 of 88 (48 %), the seed's full reading (sensitivity and pseudo_states \"seed\") in 28 of 58 (docs/wpi.md, section 6); use \"screen\" (the averaged detector) or \"mc-refine\"",
        )),
        other => Err(src.error(p.method.span(), "prune.method", format!("unknown method {other:?}; allowed: mc-refine, screen"))),
    }
}

impl Lattice {
    /// Whether grid index `i` of an axis of `n` values is on the coarse lattice.
    fn on_lattice(&self, i: usize, n: usize) -> bool {
        i.is_multiple_of(self.stride) || i + 1 == n
    }

    /// The coarse lattice's indices along an axis of `n` values, ascending.
    fn lattice(&self, n: usize) -> Vec<usize> {
        (0..n).filter(|&i| self.on_lattice(i, n)).collect()
    }

    /// The points (by grid coordinates) of the coarse stage.
    pub fn coarse(&self, lengths: &[usize], coords: &[Vec<usize>]) -> Vec<usize> {
        (0..coords.len()).filter(|&k| coords[k].iter().zip(lengths).all(|(&i, &n)| self.on_lattice(i, n))).collect()
    }

    /// The points of the refine stage: given the coarse points' classes, every point between
    /// two coarse neighbours of different class, widened by `band` in every axis, that is not
    /// coarse itself. `class[k]` is `Some` for coarse points.
    pub fn refine(&self, lengths: &[usize], coords: &[Vec<usize>], class: &[Option<&str>]) -> Vec<usize> {
        let index: std::collections::HashMap<&[usize], usize> =
            coords.iter().enumerate().map(|(k, c)| (c.as_slice(), k)).collect();
        let mut boxes: Vec<Vec<Range<usize>>> = Vec::new();
        for (k, c) in coords.iter().enumerate() {
            let Some(here) = class[k] else { continue };
            for (a, &n) in lengths.iter().enumerate() {
                let lattice = self.lattice(n);
                let Some(pos) = lattice.iter().position(|&i| i == c[a]) else { continue };
                let Some(&next) = lattice.get(pos + 1) else { continue };
                let mut other = c.clone();
                other[a] = next;
                let Some(&o) = index.get(other.as_slice()) else { continue };
                if class[o].is_some_and(|there| there != here) {
                    boxes.push(
                        (0..lengths.len())
                            .map(|b| {
                                let (lo, hi) = if b == a { (c[a], next) } else { (c[b], c[b]) };
                                lo.saturating_sub(self.band)..(hi + self.band + 1).min(lengths[b])
                            })
                            .collect(),
                    );
                }
            }
        }
        (0..coords.len())
            .filter(|&k| class[k].is_none())
            .filter(|&k| boxes.iter().any(|r| coords[k].iter().zip(r).all(|(i, range)| range.contains(i))))
            .collect()
    }

    /// For each point without a class, the nearest point with one (grid-index distance,
    /// ties to the lower point index).
    pub fn fill(coords: &[Vec<usize>], class: &[Option<&str>]) -> Vec<Option<usize>> {
        let known: Vec<usize> = (0..coords.len()).filter(|&k| class[k].is_some()).collect();
        let distance =
            |a: &[usize], b: &[usize]| -> usize { a.iter().zip(b).map(|(&x, &y)| x.abs_diff(y).pow(2)).sum() };
        (0..coords.len())
            .map(|k| match class[k] {
                Some(_) => None,
                None => known.iter().copied().min_by_key(|&j| (distance(&coords[k], &coords[j]), j)),
            })
            .collect()
    }
}

/// Why the screen sends a cell to Monte Carlo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScreenReason {
    /// The detector is not confident here (or refused the point).
    Unconfident,
    /// Within `band` of two neighbouring confident cells of different predicted class.
    ClassChange,
    /// Drawn for the audit of the detector's confident verdicts.
    Audit,
}

impl ScreenReason {
    pub const ALL: [ScreenReason; 3] = [ScreenReason::Unconfident, ScreenReason::ClassChange, ScreenReason::Audit];

    pub fn name(self) -> &'static str {
        match self {
            ScreenReason::Unconfident => "unconfident",
            ScreenReason::ClassChange => "class-change",
            ScreenReason::Audit => "audit",
        }
    }
}

/// A screened cell's verdict, as the screen stage wrote it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellVerdict<'a> {
    pub class: &'a str,
    pub confident: bool,
}

impl Screen {
    /// The cells Monte Carlo runs on, ascending, each with its reason. `verdict[k]` is `None`
    /// where the detector has no row for cell k; `keys` are the cells' keys, which draw the
    /// audit sample reproducibly (the `audit` fraction of the remaining confident cells, at
    /// least one where the fraction is positive, with the smallest hash of (seed, key)).
    pub fn select(
        &self,
        lengths: &[usize],
        coords: &[Vec<usize>],
        verdict: &[Option<CellVerdict>],
        keys: &[u64],
        seed: u64,
    ) -> Vec<(usize, ScreenReason)> {
        let index: std::collections::HashMap<&[usize], usize> =
            coords.iter().enumerate().map(|(k, c)| (c.as_slice(), k)).collect();
        let confident = |k: usize| verdict[k].filter(|v| v.confident);
        let mut reason: Vec<Option<ScreenReason>> =
            (0..coords.len()).map(|k| confident(k).is_none().then_some(ScreenReason::Unconfident)).collect();
        // Both cells of every neighbouring pair whose confident classes differ, widened by band.
        let mut centres = Vec::new();
        for (k, c) in coords.iter().enumerate() {
            let Some(here) = confident(k) else { continue };
            for a in 0..lengths.len() {
                let mut other = c.clone();
                other[a] += 1;
                let Some(&o) = index.get(other.as_slice()) else { continue };
                if confident(o).is_some_and(|there| there.class != here.class) {
                    centres.extend([k, o]);
                }
            }
        }
        for (k, c) in coords.iter().enumerate() {
            if reason[k].is_none()
                && centres.iter().any(|&j| coords[j].iter().zip(c).all(|(&x, &y)| x.abs_diff(y) <= self.band))
            {
                reason[k] = Some(ScreenReason::ClassChange);
            }
        }
        let mut rest: Vec<(u64, usize)> =
            (0..coords.len()).filter(|&k| reason[k].is_none()).map(|k| (audit_draw(seed, keys[k]), k)).collect();
        rest.sort_unstable();
        let audited = if self.audit > 0.0 { ((self.audit * rest.len() as f64).ceil() as usize).max(1) } else { 0 };
        for &(_, k) in rest.iter().take(audited) {
            reason[k] = Some(ScreenReason::Audit);
        }
        reason.iter().enumerate().filter_map(|(k, r)| r.map(|r| (k, r))).collect()
    }
}

/// A cell's audit draw: SplitMix64 of (seed, key), so the sample is fixed by the spec.
fn audit_draw(seed: u64, key: u64) -> u64 {
    let mut z = seed ^ key.rotate_left(32) ^ 0x5c72_eee4_a0d1_3b0f;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n0: usize, n1: usize) -> Vec<Vec<usize>> {
        (0..n0).flat_map(|i| (0..n1).map(move |j| vec![i, j])).collect()
    }

    #[test]
    fn coarse_lattice_keeps_every_stride_and_the_ends() {
        let p = Lattice { stride: 2, band: 0 };
        let coords = grid(6, 5);
        let coarse = p.coarse(&[6, 5], &coords);
        // Axis 0: 0, 2, 4, 5; axis 1: 0, 2, 4.
        assert_eq!(coarse.len(), 4 * 3);
        assert!(coarse.iter().all(|&k| [0, 2, 4, 5].contains(&coords[k][0]) && [0, 2, 4].contains(&coords[k][1])));
    }

    /// Run the two stages on a grid whose true map has a straight class boundary after
    /// column `edge`; return the fraction of cells computed, after checking that filling from
    /// the nearest coarse point reproduces the true map everywhere.
    fn pruned_fraction(n: usize, edge: usize, p: Lattice) -> f64 {
        let lengths = [n, n];
        let coords = grid(n, n);
        let truth = |c: &[usize]| if c[1] <= edge { "bimodal" } else { "monomodal" };
        let coarse = p.coarse(&lengths, &coords);
        let mut class: Vec<Option<&str>> = vec![None; coords.len()];
        for &k in &coarse {
            class[k] = Some(truth(&coords[k]));
        }
        let refine = p.refine(&lengths, &coords, &class);
        let near = |c: &[usize]| c[1] + p.stride + p.band > edge && c[1] <= edge + p.stride + p.band;
        assert!(refine.iter().all(|&k| near(&coords[k])), "refined only near the boundary");
        for &k in &refine {
            class[k] = Some(truth(&coords[k]));
        }
        let fill = Lattice::fill(&coords, &class);
        for (k, c) in coords.iter().enumerate() {
            let got = class[k].unwrap_or_else(|| class[fill[k].unwrap()].unwrap());
            assert_eq!(got, truth(c), "cell {c:?} with {p:?}");
        }
        (coarse.len() + refine.len()) as f64 / coords.len() as f64
    }

    #[test]
    fn refinement_covers_the_boundary_and_filling_recovers_the_map() {
        assert!(pruned_fraction(9, 4, Lattice { stride: 2, band: 1 }) < 0.8);
        // The saving grows with the grid and the stride.
        let f = pruned_fraction(17, 8, Lattice { stride: 4, band: 1 });
        assert!(f < 0.5, "computed fraction {f}");
        assert!(pruned_fraction(33, 13, Lattice { stride: 4, band: 1 }) < 0.35);
    }

    fn verdicts(
        coords: &[Vec<usize>],
        f: impl Fn(&[usize]) -> (&'static str, bool),
    ) -> Vec<Option<CellVerdict<'static>>> {
        coords.iter().map(|c| f(c)).map(|(class, confident)| Some(CellVerdict { class, confident })).collect()
    }

    /// A straight predicted boundary after column 4 of a 10 × 10 grid, one unconfident cell:
    /// Monte Carlo on that cell, on the two columns either side of the boundary (band 0) or
    /// four (band 1), and on the audit share of the rest, drawn the same way every time.
    #[test]
    fn screen_runs_monte_carlo_where_the_detector_is_not_sure() {
        let coords = grid(10, 10);
        let keys: Vec<u64> = (0..100u64).map(|k| k.wrapping_mul(0x9e37_79b9_7f4a_7c15)).collect();
        let v = verdicts(&coords, |c| (if c[1] <= 4 { "bimodal" } else { "monomodal" }, c != [7, 1]));
        let pick = |audit: f64, band: usize| Screen { audit, band }.select(&[10, 10], &coords, &v, &keys, 7);
        let chosen = pick(0.0, 0);
        let at = |r: ScreenReason| {
            chosen.iter().filter(|(_, x)| *x == r).map(|(k, _)| coords[*k].clone()).collect::<Vec<_>>()
        };
        assert_eq!(at(ScreenReason::Unconfident), vec![vec![7, 1]]);
        let change = at(ScreenReason::ClassChange);
        assert_eq!(change.len(), 20);
        assert!(change.iter().all(|c| c[1] == 4 || c[1] == 5));
        assert_eq!(pick(0.0, 1).len(), 1 + 40);
        // Audit: 10 % of the 79 remaining confident cells, rounded up; reproducible, and only
        // from cells not chosen for another reason.
        let audited = pick(0.1, 0);
        let audit: Vec<usize> = audited.iter().filter(|(_, r)| *r == ScreenReason::Audit).map(|(k, _)| *k).collect();
        assert_eq!(audit.len(), 8);
        assert!(audit.iter().all(|&k| coords[k][1] != 4 && coords[k][1] != 5 && coords[k] != [7, 1]));
        assert_eq!(audited, pick(0.1, 0));
        assert_ne!(
            audit,
            Screen { audit: 0.1, band: 0 }
                .select(&[10, 10], &coords, &v, &keys, 8)
                .iter()
                .filter(|(_, r)| *r == ScreenReason::Audit)
                .map(|(k, _)| *k)
                .collect::<Vec<_>>()
        );
        // A cell without a verdict (refused) is unconfident; everything audited at 1.
        let mut missing = v.clone();
        missing[0] = None;
        let all = Screen { audit: 1.0, band: 0 }.select(&[10, 10], &coords, &missing, &keys, 7);
        assert_eq!(all.len(), 100);
        assert_eq!(all[0], (0, ScreenReason::Unconfident));
    }
}
