//! Crossings of a grid's lines read together with their neighbouring lines: a local surface.
//!
//! [`super::locate`] reads one line of a grid alone (four points around each sign change of the
//! curvature ∂²p/∂φ² at φ = 0, the seed's P-bifurcation criterion of ch. 3.2.3). The class
//! boundary is a smooth curve across the grid, so the lines next to a crossing's line carry
//! information about it too. Here every crossing [`super::locate`] finds on a line along an axis
//! u is refitted from a window of the grid around it.
//!
//! ## Method ([`METHOD`])
//!
//! Local polynomial regression (Cleveland & Devlin 1988, J. Am. Stat. Assoc. 83, 596; Fan &
//! Gijbels 1996, *Local polynomial modelling and its applications*) of the curvature field by
//! generalized least squares with the cells' variances (independent cells: a diagonal covariance)
//! over a window of the grid:
//!
//! - along u, the computed cells from the first to the last point of the line's own four-point
//!   fit (the ±2 points around the bracket, as [`super::locate`] uses);
//! - across every other axis v, the computed cells in that u-range on the lines within ±`reach`
//!   of the crossing's line (a neighbouring line with fewer than two such cells is left out, and
//!   an axis v with fewer neighbouring lines than its terms need);
//! - the surface κ(u, v) = a + b u + Σ_v (c_v v + e_v u v + d_v v²), u relative to the mean of
//!   the line's own points, v relative to the line. A boundary u*(v) = u₀ + s v + q v² across a
//!   field κ = b(v)(u − u*(v)) with a slope b(v) linear in v is this surface up to O(v³): the
//!   v² term carries the boundary's own curvature (its bias is what [`Pool::quadratic`] trades
//!   against variance: docs/boundary-adaptive.md).
//!
//! On the line itself (v = 0) the surface is a + b u: the estimate is the root −a/b and the 95 %
//! interval Fieller's from the (a, b) block of the parameters' covariance, scaled by
//! max(1, χ²/dof), exactly as the per-line fit (`LinearFit`, the same code with more
//! columns). The per-line crossing is kept (its `method` says which) where there is no crossing
//! to refit (an even group), the window has fewer than two degrees of freedom beyond its
//! parameters, the covariance or design is singular, χ² rejects the surface at 99.9 % (a kink or
//! a jump in the window: the lines disagree), or the surface does not resolve the slope
//! (Fieller's set unbounded).
//!
//! Positions are in the fit scale of each axis (log10 on a log axis, or grid indices).

use nalgebra::{DMatrix, DVector};

use super::{BoundaryError, Crossing, Line, LinearFit, Settings, Status, locate};
use crate::ensemble::pdf::PdfClass;

/// The pooled estimator's name, as a crossing's `method` records it.
pub const METHOD: &str = "gls-surface-fieller";

/// The cells of a grid, row-major (the first axis slowest, the last fastest).
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// Values along each axis.
    pub lengths: &'a [usize],
    /// Each axis's positions in the fit scale, one per value.
    pub positions: &'a [Vec<f64>],
    /// Each cell's curvature estimate; not finite where the cell was not computed.
    pub curvature: &'a [f64],
    /// Each cell's SE²; a cell without a finite positive variance is left out. The cells are
    /// read as independent (streams correlated by common noise need the full covariance, which
    /// only the per-line [`super::locate`] takes).
    pub variance: &'a [f64],
    pub class: &'a [PdfClass],
    pub realizations: &'a [u64],
}

/// How far the surface reaches across lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pool {
    /// Lines either side of the crossing's line, along every other axis.
    pub reach: usize,
    /// Whether the surface has the v² terms (the boundary's own curvature across lines).
    pub quadratic: bool,
}

impl Default for Pool {
    /// Chosen by measurement (docs/boundary-adaptive.md, "The pooled estimator").
    fn default() -> Self {
        Pool { reach: 2, quadratic: true }
    }
}

/// One crossing of one line of a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct GridCrossing {
    /// The axis along which the line runs.
    pub axis: usize,
    /// The line's cells (flat indices), by index along its axis.
    pub line: Vec<usize>,
    /// The crossing, in the fit scale of `axis`; `method` is [`METHOD`] where the surface
    /// located it, the per-line [`super::METHOD`] where it was kept.
    pub crossing: Crossing,
    /// The cells (flat indices) the fit used, the line's own first.
    pub window: Vec<usize>,
}

impl Field<'_> {
    fn cells(&self) -> usize {
        self.lengths.iter().product()
    }

    fn check(&self) -> Result<(), BoundaryError> {
        let n = self.cells();
        let length = |what, len, expected| {
            if len == expected { Ok(()) } else { Err(BoundaryError::Length { points: n, what, len, expected }) }
        };
        length("axes of positions", self.positions.len(), self.lengths.len())?;
        for (p, &l) in self.positions.iter().zip(self.lengths) {
            length("positions along an axis", p.len(), l)?;
        }
        length("curvatures", self.curvature.len(), n)?;
        length("variances", self.variance.len(), n)?;
        length("classes", self.class.len(), n)?;
        length("realization counts", self.realizations.len(), n)
    }

    fn steps(&self) -> Vec<usize> {
        (0..self.lengths.len()).map(|a| self.lengths[a + 1..].iter().product()).collect()
    }

    fn usable(&self, k: usize) -> bool {
        let v = self.variance[k];
        self.curvature[k].is_finite() && v.is_finite() && v > 0.0
    }
}

/// Every crossing of every line along every axis of at least two values, in order of axis,
/// line and position: the per-line crossings of [`super::locate`], each refitted by the local
/// surface where `pool` is given and the surface locates it.
pub fn locate_grid(field: &Field, settings: &Settings, pool: Option<Pool>) -> Result<Vec<GridCrossing>, BoundaryError> {
    field.check()?;
    let steps = field.steps();
    let mut out = Vec::new();
    for a in (0..field.lengths.len()).filter(|&a| field.lengths[a] >= 2) {
        let n = field.lengths[a];
        // The lines start where the coordinate along `a` is 0.
        for start in (0..field.cells()).filter(|&f| f % (steps[a] * n) < steps[a]) {
            let line: Vec<usize> = (0..n).map(|i| start + i * steps[a]).collect();
            let usable: Vec<usize> = (0..n).filter(|&i| field.usable(line[i])).collect();
            if usable.len() < 2 {
                continue;
            }
            let x: Vec<f64> = usable.iter().map(|&i| field.positions[a][i]).collect();
            let curvature: Vec<f64> = usable.iter().map(|&i| field.curvature[line[i]]).collect();
            let se: Vec<f64> = usable.iter().map(|&i| field.variance[line[i]].sqrt()).collect();
            let covariance = super::diagonal(&se);
            let class: Vec<PdfClass> = usable.iter().map(|&i| field.class[line[i]]).collect();
            let realizations: Vec<u64> = usable.iter().map(|&i| field.realizations[line[i]]).collect();
            let one = Line {
                x: &x,
                curvature: &curvature,
                covariance: &covariance,
                class: &class,
                realizations: &realizations,
            };
            for crossing in locate(&one, settings)? {
                // The line's own fit points, as `locate` chose them (indices into `usable`).
                let below = x.iter().position(|&p| p == crossing.bracket.0).unwrap_or(0);
                let above = x.iter().position(|&p| p == crossing.bracket.1).unwrap_or(x.len() - 1);
                let odd = !crossing.sign_changes.is_multiple_of(2);
                let (lo, hi) = if odd {
                    (
                        (below + 1).saturating_sub(settings.half_window),
                        (above + settings.half_window - 1).min(x.len() - 1),
                    )
                } else {
                    (below, above)
                };
                let own: Vec<usize> = usable[lo..=hi].to_vec();
                let mut found = GridCrossing {
                    axis: a,
                    window: own.iter().map(|&i| line[i]).collect(),
                    line: line.clone(),
                    crossing,
                };
                let refit = matches!(found.crossing.status, Status::Located | Status::Bracketed | Status::Unbounded);
                if let Some(pool) = pool.filter(|_| odd && refit)
                    && let Some((crossing, window)) =
                        surface(field, &steps, a, &line, &own, &found.crossing, settings, pool)
                {
                    (found.crossing, found.window) = (crossing, window);
                }
                out.push(found);
            }
        }
    }
    Ok(out)
}

/// One row of the surface's window: the cell, its u, and its line's offset (axis slot, v).
struct Row {
    cell: usize,
    u: f64,
    across: Option<(usize, f64)>,
}

/// The surface's refit of `per_line`, found on `line` along axis `a` from the points `own`
/// (indices along the line); `None` where the per-line crossing stands.
#[allow(clippy::too_many_arguments)]
fn surface(
    field: &Field,
    steps: &[usize],
    a: usize,
    line: &[usize],
    own: &[usize],
    per_line: &Crossing,
    settings: &Settings,
    pool: Pool,
) -> Option<(Crossing, Vec<usize>)> {
    let (first, last) = (*own.first()?, *own.last()?);
    let pos = &field.positions[a];
    let centre = own.iter().map(|&i| pos[i]).sum::<f64>() / own.len() as f64;
    let mut rows: Vec<Row> = own.iter().map(|&i| Row { cell: line[i], u: pos[i] - centre, across: None }).collect();
    let terms = if pool.quadratic { 3 } else { 2 };
    let mut slots = 0;
    for b in (0..field.lengths.len()).filter(|&b| b != a && field.lengths[b] >= 2) {
        let j = line[0] / steps[b] % field.lengths[b];
        let mut neighbours: Vec<Row> = Vec::new();
        let mut lines = 0;
        for jj in j.saturating_sub(pool.reach)..=(j + pool.reach).min(field.lengths[b] - 1) {
            if jj == j {
                continue;
            }
            let start = line[0] - j * steps[b] + jj * steps[b];
            let v = field.positions[b][jj] - field.positions[b][j];
            let cells: Vec<Row> = (first..=last)
                .map(|i| (i, start + i * steps[a]))
                .filter(|&(_, k)| field.usable(k))
                .map(|(i, k)| Row { cell: k, u: pos[i] - centre, across: Some((slots, v)) })
                .collect();
            if cells.len() >= 2 {
                lines += 1;
                neighbours.extend(cells);
            }
        }
        // The terms of v need as many lines beside the own one: a line, a slope, a parabola.
        if lines >= terms - 1 {
            rows.extend(neighbours);
            slots += 1;
        }
    }
    let p = 2 + terms * slots;
    let m = rows.len();
    if slots == 0 || m < p + 2 {
        return None;
    }
    let design = DMatrix::from_fn(m, p, |r, col| {
        let row = &rows[r];
        match col {
            0 => 1.0,
            1 => row.u,
            _ => {
                let (slot, term) = ((col - 2) / terms, (col - 2) % terms);
                match row.across {
                    Some((s, v)) if s == slot => [v, row.u * v, v * v][term],
                    _ => 0.0,
                }
            }
        }
    });
    let y = DVector::from_iterator(m, rows.iter().map(|r| field.curvature[r.cell]));
    let v = DMatrix::from_diagonal(&DVector::from_iterator(m, rows.iter().map(|r| field.variance[r.cell])));
    let fit = LinearFit::gls(centre, &design, &y, v)?;
    if fit.rejected() {
        return None;
    }
    let (lower, upper) = fit.fieller(settings.z)?;
    let mut c = per_line.clone();
    c.status = Status::Located;
    c.estimate = fit.centre - fit.a / fit.b;
    (c.lower, c.upper) = (fit.centre + lower, fit.centre + upper);
    c.points_used = m;
    c.realizations_used = rows.iter().map(|r| field.realizations[r.cell]).sum();
    c.misfit = fit.misfit();
    c.method = METHOD;
    Some((c, rows.iter().map(|r| r.cell).collect()))
}

#[cfg(test)]
#[path = "surface_tests.rs"]
mod tests;
