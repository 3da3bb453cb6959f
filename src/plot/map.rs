//! The bifurcation map: the φ-PDF class of every cell of a 2-D grid (fig. 3.7a, 4.6), with
//! the class boundaries drawn between cells and the cells on a boundary ringed (on a boundary
//! sweep's map, edges only between determined cells and no rings). For a 1-D
//! sweep, the curvature ∂²p/∂φ² at φ = 0 against the axis (fig. 3.3a), coloured by class,
//! with the class changes (P-bifurcation) marked. Both carry the located boundaries with their
//! 95 % bands ([`super::boundaries`]).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::boundaries::{self, Boundary};
use super::data::{PlotAxis, Sweep};
use super::style::{self, Frame, Swatch};
use super::{DrawResult, Figure, PlotError};
use crate::prune::boundary as fill;

/// A bifurcation-map figure.
pub enum MapFigure<'a> {
    Grid {
        sweep: &'a Sweep,
        boundary: Vec<bool>,
        curves: Vec<Vec<(f64, f64)>>,
        wpi: Option<Vec<Option<String>>>,
        crossings: Vec<Boundary>,
    },
    Curve {
        sweep: &'a Sweep,
        wpi: Option<Vec<Option<String>>>,
        crossings: Vec<Boundary>,
    },
}

pub fn figures(sweep: &Sweep) -> Result<Vec<MapFigure<'_>>, PlotError> {
    let crossings = || boundaries::read(sweep).map(Option::unwrap_or_default);
    match sweep.axes.len() {
        1 => Ok(vec![MapFigure::Curve { sweep, wpi: sweep.wpi_classes()?, crossings: crossings()? }]),
        2 => Ok(vec![MapFigure::Grid {
            sweep,
            boundary: sweep.boundary()?,
            curves: sweep.limit_curves()?.unwrap_or_default(),
            wpi: sweep.wpi_classes()?,
            crossings: crossings()?,
        }]),
        n => {
            Err(PlotError::NotApplicable(format!("a bifurcation map needs a 1-D or 2-D sweep; this one has {n} axes")))
        }
    }
}

impl Figure for MapFigure<'_> {
    fn stem(&self) -> String {
        match self {
            MapFigure::Grid { .. } => "bifurcation_map".into(),
            MapFigure::Curve { .. } => "bifurcation_curvature".into(),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        match self {
            MapFigure::Grid { sweep, boundary, curves, wpi, crossings } => {
                grid(sweep, boundary, curves, wpi.as_deref(), crossings, root)
            }
            MapFigure::Curve { sweep, wpi, crossings } => curve(sweep, wpi.as_deref(), crossings, root),
        }
    }
}

/// The frame of a grid axis: cell edges as the range, ticks at grid values or round values.
pub fn cell_frame(axis: &PlotAxis) -> Frame {
    let edges = axis.edges();
    let (lo, hi) = (edges[0], edges[edges.len() - 1]);
    Frame {
        lo,
        hi,
        ticks: axis.scale.ticks(lo, hi, &axis.grid),
        minor: Vec::new(),
        scale: axis.scale.clone(),
        label: axis.label(),
    }
}

/// Which point sits in cell (i, j) of a 2-D sweep (i along the first axis).
pub fn cells(sweep: &Sweep) -> Vec<Vec<Option<usize>>> {
    let (n0, n1) = (sweep.axes[0].grid.len(), sweep.axes[1].grid.len());
    let mut cells = vec![vec![None; n1]; n0];
    for (k, p) in sweep.points.iter().enumerate() {
        cells[p.coords[0]][p.coords[1]] = Some(k);
    }
    cells
}

/// Along a 1-D sweep, the positions midway between neighbouring grid points of different PDF
/// classes: where the P-bifurcation happens (the vertical line of fig. 3.4).
pub fn class_changes(sweep: &Sweep) -> Vec<f64> {
    changes_along(sweep, |k| Some(sweep.points[k].class.as_str()))
}

/// Along a 1-D sweep, the midpoints between neighbouring points whose `class` differs,
/// skipping points without one.
fn changes_along<'a>(sweep: &Sweep, class: impl Fn(usize) -> Option<&'a str>) -> Vec<f64> {
    let axis = &sweep.axes[0];
    let mut order: Vec<usize> = (0..sweep.points.len()).filter(|&k| class(k).is_some()).collect();
    order.sort_by_key(|&k| sweep.points[k].coords[0]);
    order
        .windows(2)
        .filter(|w| class(w[0]) != class(w[1]))
        .map(|w| (axis.grid[sweep.points[w[0]].coords[0]] + axis.grid[sweep.points[w[1]].coords[0]]) / 2.0)
        .collect()
}

/// The legend's classes (those `present`), each with what it means for this sweep's method;
/// an averaged-dynamics sweep adds the swatch of the cells its detector is not confident of.
fn class_entries(sweep: &Sweep, present: impl Fn(&str) -> bool) -> Vec<(Swatch, String)> {
    let with_se = sweep.has_curvature_se();
    let mut entries: Vec<(Swatch, String)> = style::CLASSES
        .iter()
        .filter(|c| present(c.0))
        .map(|(name, color, _)| (Swatch::Fill(*color), format!("{name}: {}", style::class_meaning(name, with_se))))
        .collect();
    if sweep.points.iter().any(|p| p.confident == Some(false)) {
        entries.push((
            Swatch::Hatch(style::GREY),
            "not confident: the averaging's conditions fail here, class indicative (docs/averaged.md)".into(),
        ));
    }
    let from = |what: &str| sweep.points.iter().any(|p| p.filled.as_deref() == Some(what));
    if from(fill::FROM_BOUNDARY) || from(fill::FROM_SURFACE) || from(fill::UNRESOLVED) {
        entries.push((
            Swatch::Fill(style::faded(style::CLASSES[0].1)),
            "lighter: no Monte Carlo, the side's class filled by the boundary or its local surface (undetermined: unresolved)".into(),
        ));
    }
    if from(fill::BAND) {
        entries.push((Swatch::Hatch(style::BAND), "band: inside a crossing's 95 % interval, no class".into()));
    }
    entries
}

/// The fill of a point's cell or marker: its class colour, faded where the detector is not
/// confident of it or where a boundary sweep filled it without Monte Carlo; a band cell's is
/// the band's, faded as its legend swatch.
fn point_color(p: &super::data::Point) -> RGBColor {
    let filled = p.filled.as_deref();
    if filled == Some(fill::BAND) {
        return style::faded(style::BAND);
    }
    let c = style::class_color(&p.class);
    let lighter = p.confident == Some(false)
        || matches!(filled, Some(fill::FROM_BOUNDARY | fill::FROM_SURFACE | fill::UNRESOLVED));
    if lighter { style::faded(c) } else { c }
}

/// Whether a cell is drawn hatched: the detector is not confident of it, or it lies in a
/// boundary sweep's band.
fn hatched(p: &super::data::Point) -> bool {
    p.confident == Some(false) || p.filled.as_deref() == Some(fill::BAND)
}

/// The radius and stroke (pixels) of a boundary cell's ring in cells `cell` pixels across
/// at the narrowest: the ring and its stroke inside the cell, at most the legend's 8.
pub fn ring_size(cell: f64) -> (u32, u32) {
    let stroke = if cell >= 24.0 {
        3
    } else if cell >= 12.0 {
        2
    } else {
        1
    };
    let radius = ((cell / 2.0 - stroke as f64 - 1.0).floor() as i64).clamp(1, 8) as u32;
    (radius, stroke)
}

/// The limit-point curves' polylines in plot coordinates (second axis across, first up),
/// each cut where it leaves the drawn cells.
fn curve_paths(sweep: &Sweep, curves: &[Vec<(f64, f64)>]) -> Vec<Vec<(f64, f64)>> {
    let (x, y) = (&sweep.axes[1], &sweep.axes[0]);
    let (xe, ye) = (x.edges(), y.edges());
    let inside = |p: &(f64, f64)| {
        p.0.is_finite()
            && p.1.is_finite()
            && p.0 >= xe[0]
            && p.0 <= xe[xe.len() - 1]
            && p.1 >= ye[0]
            && p.1 <= ye[ye.len() - 1]
    };
    let mut paths = Vec::new();
    for c in curves {
        let mut path = Vec::new();
        for &(first, second) in c {
            let at = (x.scale.position(second), y.scale.position(first));
            if inside(&at) {
                path.push(at);
            } else if !path.is_empty() {
                paths.push(std::mem::take(&mut path));
            }
        }
        if path.len() > 1 {
            paths.push(path);
        }
    }
    paths.retain(|p| p.len() > 1);
    paths
}

/// Along a 1-D sweep, where the WPI class changes between neighbouring points that both have one.
fn wpi_changes(sweep: &Sweep, wpi: &[Option<String>]) -> Vec<f64> {
    changes_along(sweep, |k| wpi[k].as_deref())
}

fn wpi_entry() -> (Swatch, String) {
    (
        Swatch::Line { color: style::WPI, dashed: true, marker: false, width: 4 },
        "WPI sign change (ipva wpi SPEC, eq. 3.24)".into(),
    )
}

fn grid<DB: DrawingBackend>(
    sweep: &Sweep,
    boundary: &[bool],
    curves: &[Vec<(f64, f64)>],
    wpi: Option<&[Option<String>]>,
    crossings: &[Boundary],
    root: &DrawingArea<DB, Shift>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let area = style::titled(root, "P-bifurcation map: shape of the marginal PDF of φ at φ = 0", &sweep.subtitle())?;
    let mut entries = class_entries(sweep, |_| true);
    // A boundary sweep's filled cells are drawn lighter instead (`point_color`). Its map shows
    // the boundary as its located crossings: class edges only between two determined cells
    // (an unresolved box is not a class change) and no rings, which on a fine grid hide the
    // cells.
    let boundary_fill = [fill::FROM_BOUNDARY, fill::FROM_SURFACE, fill::BAND, fill::UNRESOLVED];
    let boundary_sweep = sweep.points.iter().any(|p| p.filled.as_deref().is_some_and(|f| boundary_fill.contains(&f)));
    let edge_width = if boundary_sweep { 2 } else { 4 };
    if boundary_sweep {
        let line = Swatch::Line { color: BLACK, dashed: false, marker: false, width: edge_width };
        entries.push((line, "class boundary between two determined cells".into()));
    } else {
        entries.push((Swatch::Line { color: BLACK, dashed: false, marker: false, width: 4 }, "class boundary".into()));
        entries.push((Swatch::Ring(BLACK), "boundary cell (a 4-neighbour differs)".into()));
    }
    let paths = curve_paths(sweep, curves);
    let filled: Vec<(f64, f64)> = sweep
        .points
        .iter()
        .filter(|p| p.filled.as_deref().is_some_and(|f| !boundary_fill.contains(&f)))
        .map(|p| (sweep.axes[1].grid[p.coords[1]], sweep.axes[0].grid[p.coords[0]]))
        .collect();
    if !filled.is_empty() {
        let averaged = sweep.points.iter().any(|p| p.filled.as_deref() == Some(crate::prune::cells::FROM_AVERAGED));
        let text = if averaged {
            "class from the averaged detector, no Monte Carlo ([prune] screen)"
        } else {
            "class filled from the nearest computed cell ([prune])"
        };
        entries.push((Swatch::Dot(style::GREY), text.into()));
    }
    if wpi.is_some() {
        entries.push(wpi_entry());
    }
    if !paths.is_empty() {
        entries.push((
            Swatch::Line { color: style::CURVE, dashed: true, marker: false, width: 4 },
            "limit-point curve, moment method (eq. 2.17)".into(),
        ));
    }
    entries.extend(boundaries::map_entries(crossings));
    let (w, h) = area.dim_in_pixel();
    let (plot, legend) = area.split_vertically(h - style::legend_height(&entries, w));
    // The first axis varies slowest and goes up (d in fig. 3.7a), the second across (ξₑ).
    let (x, y) = (&sweep.axes[1], &sweep.axes[0]);
    let (xe, ye) = (x.edges(), y.edges());
    let mut chart = style::chart(&plot, &cell_frame(x), &cell_frame(y), false)?;
    let cells = cells(sweep);
    for (i, row) in cells.iter().enumerate() {
        for (j, cell) in row.iter().enumerate() {
            let color = cell.map_or(WHITE, |k| point_color(&sweep.points[k]));
            chart.draw_series(std::iter::once(Rectangle::new(
                [(xe[j], ye[i]), (xe[j + 1], ye[i + 1])],
                color.filled(),
            )))?;
            if cell.is_some_and(|k| hatched(&sweep.points[k])) {
                let lines = style::hatch_lines((xe[j], ye[i]), (xe[j + 1], ye[i + 1]));
                chart.draw_series(
                    lines.into_iter().map(|l| PathElement::new(l.to_vec(), style::HATCH.stroke_width(1))),
                )?;
            }
        }
    }
    let class = |(i, j): (usize, usize)| cells[i][j].map(|k| sweep.points[k].class.as_str());
    let determined = |c: Option<&str>| c.is_some_and(|c| c != "undetermined" && c != fill::BAND_CLASS);
    let differ = |a, b| class(a) != class(b) && (!boundary_sweep || (determined(class(a)) && determined(class(b))));
    chart.draw_series(
        cell_edges(&cells, &xe, &ye, differ).into_iter().map(|e| PathElement::new(e, BLACK.stroke_width(edge_width))),
    )?;
    if let Some(wpi) = wpi {
        // Only between cells that both have a kept WPI sign.
        let wpi_class = |(i, j): (usize, usize)| cells[i][j].and_then(|k| wpi[k].as_deref());
        let edges = cell_edges(&cells, &xe, &ye, |a, b| {
            wpi_class(a).is_some() && wpi_class(b).is_some() && wpi_class(a) != wpi_class(b)
        });
        for e in edges {
            chart.draw_series(DashedLineSeries::new(e, 10, 6, style::WPI.stroke_width(4)))?;
        }
    }
    let rings: Vec<(f64, f64)> = sweep
        .points
        .iter()
        .zip(boundary)
        .filter(|(_, b)| **b && !boundary_sweep)
        .map(|(p, _)| (x.grid[p.coords[1]], y.grid[p.coords[0]]))
        .collect();
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let narrowest = |e: &[f64], pixels: u32| {
        let span = e[e.len() - 1] - e[0];
        e.windows(2).map(|w| (w[1] - w[0]) / span * pixels as f64).fold(f64::INFINITY, f64::min)
    };
    let (radius, stroke) = ring_size(narrowest(&xe, pw).min(narrowest(&ye, ph)));
    chart.draw_series(rings.iter().map(|c| Circle::new(*c, radius, WHITE.filled())))?;
    chart.draw_series(rings.iter().map(|c| Circle::new(*c, radius, BLACK.stroke_width(stroke))))?;
    chart.draw_series(filled.iter().map(|c| Circle::new(*c, radius.div_ceil(2), style::GREY.filled())))?;
    for path in paths {
        chart.draw_series(DashedLineSeries::new(path, 14, 8, style::CURVE.stroke_width(4)))?;
    }
    boundaries::draw_on_map(&mut chart, sweep, crossings)?;
    style::legend(&legend, &entries)
}

/// The segments between 4-neighbouring cells (i, j) that `differ`.
pub(super) fn cell_edges(
    cells: &[Vec<Option<usize>>],
    xe: &[f64],
    ye: &[f64],
    differ: impl Fn((usize, usize), (usize, usize)) -> bool,
) -> Vec<Vec<(f64, f64)>> {
    let mut edges = Vec::new();
    for i in 0..cells.len() {
        for j in 0..cells[i].len() {
            if j + 1 < cells[i].len() && differ((i, j), (i, j + 1)) {
                edges.push(vec![(xe[j + 1], ye[i]), (xe[j + 1], ye[i + 1])]);
            }
            if i + 1 < cells.len() && differ((i, j), (i + 1, j)) {
                edges.push(vec![(xe[j], ye[i + 1]), (xe[j + 1], ye[i + 1])]);
            }
        }
    }
    edges
}

fn curve<DB: DrawingBackend>(
    sweep: &Sweep,
    wpi: Option<&[Option<String>]>,
    crossings: &[Boundary],
    root: &DrawingArea<DB, Shift>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let axis = &sweep.axes[0];
    let mut order: Vec<usize> = (0..sweep.points.len()).collect();
    order.sort_by_key(|&k| sweep.points[k].coords[0]);
    let xs = |k: usize| axis.grid[sweep.points[k].coords[0]];
    let finite: Vec<usize> = order.iter().copied().filter(|&k| sweep.points[k].curvature.is_finite()).collect();
    // A moment-method sweep has classes but no curvature: show the classes on the axis; so
    // too the cells a pruned sweep filled without Monte Carlo (the class changes count them).
    let predicted = finite.is_empty();
    let on_axis: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&k| predicted || (sweep.points[k].filled.is_some() && !sweep.points[k].curvature.is_finite()))
        .collect();
    let title = if predicted {
        "Predicted class of the marginal PDF of φ (moment method, eq. 2.16)"
    } else {
        "Curvature of the marginal PDF of φ at φ = 0"
    };
    let area = style::titled(root, title, &sweep.subtitle())?;
    let se = |k: usize| {
        let s = sweep.points[k].curvature_se;
        if s.is_finite() { s } else { 0.0 }
    };
    let lo = finite.iter().map(|&k| sweep.points[k].curvature - se(k)).fold(0.0, f64::min);
    let hi = finite.iter().map(|&k| sweep.points[k].curvature + se(k)).fold(0.0, f64::max);
    let (lo, hi) = style::padded(lo, hi, 0.06);
    let x = cell_frame(axis);
    let y = Frame::linear(lo, hi, "∂²p/∂φ² at φ = 0 [1/rad³]");
    let changes = class_changes(sweep);
    let mut entries = class_entries(sweep, |c| sweep.points.iter().any(|p| p.class == c));
    if !changes.is_empty() {
        entries.push((
            Swatch::Line { color: style::GREY, dashed: false, marker: false, width: 3 },
            "class changes (P-bifurcation)".into(),
        ));
    }
    if sweep.has_curvature_se() {
        entries
            .push((Swatch::Line { color: BLACK, dashed: false, marker: false, width: 1 }, "± 1 standard error".into()));
    }
    if !predicted && !on_axis.is_empty() {
        let averaged =
            on_axis.iter().any(|&k| sweep.points[k].filled.as_deref() == Some(crate::prune::cells::FROM_AVERAGED));
        let text = if averaged {
            "class from the averaged detector, no Monte Carlo ([prune] screen): on the zero line"
        } else {
            "class filled from the nearest computed cell ([prune]): on the zero line"
        };
        entries.push((Swatch::Ring(style::GREY), text.into()));
    }
    let wpi_at = wpi.map(|w| wpi_changes(sweep, w));
    if wpi_at.is_some() {
        entries.push(wpi_entry());
    }
    entries.extend(boundaries::curve_entries(axis, crossings));
    let (w, h) = area.dim_in_pixel();
    let (plot, legend) = area.split_vertically(h - style::legend_height(&entries, w));
    let mut chart = style::chart(&plot, &x, &y, true)?;
    boundaries::draw_on_curve(&mut chart, (x.lo, x.hi), (y.lo, y.hi), crossings)?;
    chart.draw_series(DashedLineSeries::new(vec![(x.lo, 0.0), (x.hi, 0.0)], 10, 6, BLACK.stroke_width(2)))?;
    chart.draw_series(
        changes.iter().map(|&at| PathElement::new(vec![(at, y.lo), (at, y.hi)], style::GREY.stroke_width(3))),
    )?;
    for &at in wpi_at.iter().flatten() {
        chart.draw_series(DashedLineSeries::new(vec![(at, y.lo), (at, y.hi)], 10, 6, style::WPI.stroke_width(4)))?;
    }
    // A filled cell's marker is ringed grey, as its legend entry, apart from the predicted
    // classes of a moment-method sweep.
    let axis_ring = if predicted { BLACK.stroke_width(1) } else { style::GREY.stroke_width(3) };
    chart.draw_series(on_axis.iter().map(|&k| Circle::new((xs(k), 0.0), 9, point_color(&sweep.points[k]).filled())))?;
    chart.draw_series(on_axis.iter().map(|&k| Circle::new((xs(k), 0.0), 9, axis_ring)))?;
    chart.draw_series(LineSeries::new(finite.iter().map(|&k| (xs(k), sweep.points[k].curvature)), style::GREY))?;
    chart.draw_series(finite.iter().map(|&k| {
        let c = sweep.points[k].curvature;
        ErrorBar::new_vertical(xs(k), c - se(k), c, c + se(k), BLACK.stroke_width(1), 10)
    }))?;
    chart.draw_series(
        finite
            .iter()
            .map(|&k| Circle::new((xs(k), sweep.points[k].curvature), 7, point_color(&sweep.points[k]).filled())),
    )?;
    chart.draw_series(
        finite.iter().map(|&k| Circle::new((xs(k), sweep.points[k].curvature), 7, BLACK.stroke_width(1))),
    )?;
    style::legend(&legend, &entries)
}

#[cfg(test)]
mod tests {
    use super::{fill, hatched, point_color, ring_size, style};
    use crate::plot::data::Point;

    fn cell(class: &str, filled: Option<&str>) -> Point {
        Point {
            index: 0,
            key: String::new(),
            coords: vec![0, 0],
            class: class.into(),
            curvature: f64::NAN,
            curvature_se: f64::NAN,
            histogram: Vec::new(),
            filled: filled.map(str::to_string),
            confident: None,
        }
    }

    /// A boundary sweep's cells: Monte Carlo's in their class colour, the boundary's fill
    /// lighter in the same hue, band cells hatched in the band's colour (no class colour).
    #[test]
    fn boundary_fill_and_band_cells_are_drawn_apart_from_monte_carlo_cells() {
        let monte_carlo = cell("bimodal", None);
        let filled = cell("bimodal", Some(fill::FROM_BOUNDARY));
        let band = cell(fill::BAND_CLASS, Some(fill::BAND));
        let unresolved = cell("undetermined", Some(fill::UNRESOLVED));
        assert_eq!(point_color(&monte_carlo), style::class_color("bimodal"));
        assert_eq!(point_color(&filled), style::faded(style::class_color("bimodal")));
        assert_eq!(point_color(&unresolved), style::faded(style::class_color("undetermined")));
        assert_eq!(point_color(&band), style::faded(style::BAND));
        assert!(style::CLASSES.iter().all(|c| style::faded(c.1) != point_color(&band)));
        assert!(hatched(&band) && !hatched(&filled) && !hatched(&monte_carlo));
    }

    /// A ring with its stroke fits inside the cell (cells 10 to 60 pixels across), and on
    /// large cells is the legend's.
    #[test]
    fn boundary_rings_fit_their_cells() {
        for cell in [10.0, 12.0, 16.7, 20.0, 24.0, 34.0, 60.0] {
            let (r, stroke) = ring_size(cell);
            assert!(2.0 * r as f64 + stroke as f64 <= cell, "cell {cell}: radius {r}, stroke {stroke}");
        }
        assert_eq!(ring_size(60.0), (8, 3));
    }
}
