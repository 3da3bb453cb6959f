//! The fill's second rule: a cell its Monte Carlo neighbours do not decide, decided by the
//! local quadratic surface of the curvature over the computed cells around its box
//! ([`crate::boundary::sign`]).
//!
//! On a fine grid whole regions far from the class boundary stay undetermined cell by cell at
//! the first cap: the curvature ∂²p/∂φ² at φ = 0 is small there against its SE (on the 100 ×
//! 100 class-F map, at ξₑ > 0.08, the uniform map needed 2,000–16,000 realizations a cell).
//! Read together they leave no doubt about its sign. For an uncomputed cell whose finest
//! all-computed lattice box (spacing h) does not decide it:
//!
//! 1. the window: every computed cell within `ext` of the box along each axis, for ext = h,
//!    then h/2, h/4 (at least 1) where the larger window cannot be used — it holds a
//!    rotation-flat cell (that class is not a sign of the curvature), too few cells for a
//!    misfit test, or more than a quadratic (χ² rejects it: a class change, a kink). A window
//!    that fits but does not decide ends the search: a smaller one is not shopped for;
//! 2. the quadratic's prediction at the cell decides its sign at the cells' own significance
//!    (z = 3 SE, [`ClassRule`]'s): positive bimodal, negative monomodal;
//! 3. the decision stands only where no Monte Carlo neighbour of the cell (its box's corners,
//!    the nearest computed cell either side along each line) holds the other determined class
//!    or is rotation-flat.
//!
//! Its cells are marked `boundary-surface` in `class_source`, audited with the other filled
//! cells. Measured on the exact model's plane and against the uniform class-F maps in
//! docs/boundary-adaptive.md.

use std::collections::HashMap;

use super::{Cells, lines};
use crate::boundary::sign::LocalQuadratic;
use crate::ensemble::pdf::{ClassRule, PdfClass};

/// `class_source` of a cell given its class by the local surface.
pub const FROM_SURFACE: &str = "boundary-surface";

/// A lattice box: its low and high corners and its spacing.
pub(super) type LatticeBox = (Vec<usize>, Vec<usize>, usize);

/// The surfaces fitted so far, shared by the cells of one box and window.
#[derive(Default)]
pub(super) struct Surfaces {
    fitted: HashMap<(Vec<usize>, Vec<usize>, usize), Window>,
}

/// What one window gives.
enum Window {
    /// Not usable (a rotation-flat cell, too few cells, a singular design, χ² rejects it).
    Unusable,
    Fit(LocalQuadratic),
}

impl Surfaces {
    /// The class the local surface gives the uncomputed cell `k` of the box `lattice_box`, whose
    /// Monte Carlo neighbours are `neighbours`; `None` where it does not decide.
    pub(super) fn side(
        &mut self,
        cells: &Cells,
        k: usize,
        lattice_box: &LatticeBox,
        neighbours: &[usize],
    ) -> Option<PdfClass> {
        let around: Vec<PdfClass> = neighbours.iter().filter_map(|&j| cells.computed[j].map(|c| c.class)).collect();
        if around.contains(&PdfClass::RotationFlat) {
            return None;
        }
        let (lo, hi, h) = lattice_box;
        let centre: Vec<f64> = lo.iter().zip(hi).map(|(&l, &u)| 0.5 * (l + u) as f64).collect();
        let at: Vec<f64> = cells.coords(k).iter().zip(&centre).map(|(&i, c)| (i as f64 - c) / *h as f64).collect();
        let mut ext = *h;
        let positive = loop {
            let window = self
                .fitted
                .entry((lo.clone(), hi.clone(), ext))
                .or_insert_with(|| fit_window(cells, lo, hi, *h, ext, &centre));
            match window {
                Window::Fit(fit) => break fit.sign_at(&at, ClassRule::default().significance)?,
                Window::Unusable if ext > 1 && ext * 4 > *h => ext /= 2,
                Window::Unusable => return None,
            }
        };
        let (class, other) =
            if positive { (PdfClass::Bimodal, PdfClass::Monomodal) } else { (PdfClass::Monomodal, PdfClass::Bimodal) };
        (!around.contains(&other)).then_some(class)
    }
}

/// The quadratic over the computed cells within `ext` of the box `lo`–`hi` (positions relative
/// to `centre`, in units of the box's spacing `h`).
fn fit_window(cells: &Cells, lo: &[usize], hi: &[usize], h: usize, ext: usize, centre: &[f64]) -> Window {
    let (from, to): (Vec<usize>, Vec<usize>) = lo
        .iter()
        .zip(hi)
        .zip(&cells.lengths)
        .map(|((&l, &u), &n)| (l.saturating_sub(ext), (u + ext).min(n - 1)))
        .unzip();
    let mut window = Vec::new();
    for k in lines::box_cells(cells, &from, &to, 1) {
        let Some(c) = cells.computed[k] else { continue };
        if c.class == PdfClass::RotationFlat {
            return Window::Unusable;
        }
        let x = cells.coords(k).iter().zip(centre).map(|(&i, m)| (i as f64 - m) / h as f64).collect();
        window.push((x, c.curvature, c.se * c.se));
    }
    match LocalQuadratic::fit(lo.len(), window) {
        Some(fit) if !fit.rejected() => Window::Fit(fit),
        _ => Window::Unusable,
    }
}

#[cfg(test)]
mod tests {
    use super::super::Computed;
    use super::*;

    /// A 17 × 17 grid whose stride-4 lattice is computed with curvature `field` at SE 1
    /// (exact values, no noise: the test is of the rule, the estimator's noise is
    /// `boundary::sign`'s), each cell's class by the cells' own rule at z = 3.
    fn lattice(field: impl Fn(f64, f64) -> f64) -> Cells {
        let lengths = vec![17, 17];
        let steps = vec![17, 1];
        let mut cells = Cells { lengths, steps, computed: vec![None; 289], spent: 0, decided: (0, 0) };
        for k in 0..289 {
            let (i, j) = (k / 17, k % 17);
            if i % 4 == 0 && j % 4 == 0 {
                let curvature = field(i as f64, j as f64);
                let class = if curvature > 3.0 {
                    PdfClass::Bimodal
                } else if curvature < -3.0 {
                    PdfClass::Monomodal
                } else {
                    PdfClass::Undetermined
                };
                cells.computed[k] = Some(Computed { curvature, se: 1.0, class, level: 0 });
            }
        }
        cells
    }

    fn decide(cells: &Cells, i: usize, j: usize) -> Option<PdfClass> {
        let (lo, hi) = (vec![i - i % 4, j - j % 4], vec![i - i % 4 + 4, j - j % 4 + 4]);
        let neighbours = super::super::lines::corners(cells, &lo, &hi);
        Surfaces::default().side(cells, cells.flat(&[i, j]), &(lo, hi, 4), &neighbours)
    }

    /// Corners at −2 SE each (no single cell decides) give a box a monomodal side; at −0.5 SE
    /// they do not; a positive field the bimodal side.
    #[test]
    fn a_region_of_one_sign_is_decided_where_no_cell_is() {
        let cells = lattice(|_, _| -2.0);
        assert_eq!(decide(&cells, 6, 6), Some(PdfClass::Monomodal));
        assert_eq!(decide(&lattice(|_, _| -0.5), 6, 6), None);
        assert_eq!(decide(&lattice(|i, _| 1.5 + 0.02 * i), 9, 10), Some(PdfClass::Bimodal));
    }

    /// A rotation-flat cell in every window, or a corner of the other class, leaves the cell
    /// to the unresolved; so does a step in the field beside a box whose corners are of one sign
    /// (χ² rejects the quadratic over the large window, the smaller ones have too few cells).
    #[test]
    fn what_vetoes_the_surface() {
        let mut cells = lattice(|_, _| -2.0);
        let corner = cells.flat(&[8, 8]);
        let mut c = cells.computed[corner].unwrap();
        c.class = PdfClass::RotationFlat;
        cells.computed[corner] = Some(c);
        assert_eq!(decide(&cells, 6, 6), None, "a rotation-flat corner");
        c.class = PdfClass::Bimodal;
        cells.computed[corner] = Some(c);
        assert_eq!(decide(&cells, 6, 6), None, "a corner of the other class");
        // −2 at the box's corners (j = 4 and 8) and beyond, 30 SE high at j = 0.
        let kink = lattice(|_, j| if j < 4.0 { 30.0 } else { -2.0 });
        assert!(Surfaces::default().side(&kink, kink.flat(&[6, 6]), &(vec![4, 4], vec![8, 8], 4), &[]).is_none());
    }
}
