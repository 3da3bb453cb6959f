//! `[prune]`: spend Monte Carlo only where the bifurcation map needs it (issue "WPI pruning",
//! with the fallback the WPI detector's disagreement with Monte Carlo calls for).
//!
//! `method = "mc-refine"` runs in two stages:
//! 1. **coarse**: every `stride`-th value of each axis (both ends included) — see
//!    [`Prune::coarse`];
//! 2. **refine**: wherever two coarse neighbours along an axis differ in PDF class, every
//!    cell between them and within `band` cells of that segment in every axis — see
//!    [`Prune::refine`].
//!
//! The other cells take the class of their nearest coarse point ([`Prune::fill`]); the merged
//! `points.parquet` and map record each cell's `class_source` (`monte-carlo` or `filled`).
//! Every computed cell is bit-identical to the same cell of the unpruned sweep: a point's
//! streams depend only on its key.
//!
//! `method = "wpi"` is refused: measured on fig. 3.7a, the first-order WPI sign agrees with
//! Monte Carlo at about chance level and costs more per point than the Monte Carlo it would
//! save (see `detect::wpi`).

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
}

/// A resolved `[prune]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Prune {
    pub stride: usize,
    pub band: usize,
}

/// Where a cell's class comes from.
pub const FROM_MONTE_CARLO: &str = "monte-carlo";
pub const FILLED: &str = "filled";

pub fn resolve(src: &Source, spec: Option<&Spanned<PruneSpec>>, lengths: &[usize]) -> Result<Option<Prune>, SpecError> {
    let Some(spanned) = spec else {
        return Ok(None);
    };
    let p = spanned.get_ref();
    match p.method.get_ref().as_str() {
        "mc-refine" => {}
        "wpi" => {
            return Err(src.error(
                p.method.span(),
                "prune.method",
                "\"wpi\" is not offered: on fig. 3.7a (results/ch3-class-f-map/wpi_map.parquet) the first-order WPI sign agrees with Monte Carlo in 42 of 87 cells and costs 1.8 s per point against 1.2 s for the Monte Carlo it would replace; use \"mc-refine\"",
            ));
        }
        other => {
            return Err(src.error(
                p.method.span(),
                "prune.method",
                format!("unknown method {other:?}; allowed: mc-refine"),
            ));
        }
    }
    let span = |s: &Option<Spanned<u64>>| s.as_ref().map_or_else(|| spanned.span(), |s| s.span());
    let stride = p.stride.as_ref().map_or(2, |s| *s.get_ref()) as usize;
    if !(2..=64).contains(&stride) {
        return Err(src.error(span(&p.stride), "prune.stride", format!("{stride}: allowed: 2 to 64")));
    }
    let band = p.band.as_ref().map_or(1, |s| *s.get_ref()) as usize;
    if band > 16 {
        return Err(src.error(span(&p.band), "prune.band", format!("{band}: allowed: 0 to 16")));
    }
    if lengths.is_empty() || lengths.iter().all(|&n| n <= stride) {
        return Err(src.error(
            spanned.span(),
            "prune",
            format!("a grid of {lengths:?} values has nothing to prune with stride {stride}; allowed: an axis longer than the stride"),
        ));
    }
    Ok(Some(Prune { stride, band }))
}

impl Prune {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n0: usize, n1: usize) -> Vec<Vec<usize>> {
        (0..n0).flat_map(|i| (0..n1).map(move |j| vec![i, j])).collect()
    }

    #[test]
    fn coarse_lattice_keeps_every_stride_and_the_ends() {
        let p = Prune { stride: 2, band: 0 };
        let coords = grid(6, 5);
        let coarse = p.coarse(&[6, 5], &coords);
        // Axis 0: 0, 2, 4, 5; axis 1: 0, 2, 4.
        assert_eq!(coarse.len(), 4 * 3);
        assert!(coarse.iter().all(|&k| [0, 2, 4, 5].contains(&coords[k][0]) && [0, 2, 4].contains(&coords[k][1])));
    }

    /// Run the two stages on a grid whose true map has a straight class boundary after
    /// column `edge`; return the fraction of cells computed, after checking that filling from
    /// the nearest coarse point reproduces the true map everywhere.
    fn pruned_fraction(n: usize, edge: usize, p: Prune) -> f64 {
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
        let fill = Prune::fill(&coords, &class);
        for (k, c) in coords.iter().enumerate() {
            let got = class[k].unwrap_or_else(|| class[fill[k].unwrap()].unwrap());
            assert_eq!(got, truth(c), "cell {c:?} with {p:?}");
        }
        (coarse.len() + refine.len()) as f64 / coords.len() as f64
    }

    #[test]
    fn refinement_covers_the_boundary_and_filling_recovers_the_map() {
        assert!(pruned_fraction(9, 4, Prune { stride: 2, band: 1 }) < 0.8);
        // The saving grows with the grid and the stride.
        let f = pruned_fraction(17, 8, Prune { stride: 4, band: 1 });
        assert!(f < 0.5, "computed fraction {f}");
        assert!(pruned_fraction(33, 13, Prune { stride: 4, band: 1 }) < 0.35);
    }
}
