//! The boundaries of `boundaries.parquet` (where the curvature at φ = 0 changes sign, with its
//! 95 % interval, [`crate::merge::boundaries`]) drawn over a map or a 1-D curvature plot: on a
//! map, each located crossing a dot on its line with its interval as a dark band along the
//! line; on the curvature plot, a line at the estimate and the interval shaded.

use std::path::Path;

use plotters::prelude::*;

use super::axes::Coords;
use super::data::{PlotAxis, Sweep};
use super::style::{self, Scale, Swatch};
use super::{DrawResult, PlotError};
use crate::boundary::Status;
use crate::io::table;

/// One row of `boundaries.parquet`, in drawing positions ([`Scale::position`]).
#[derive(Debug, Clone)]
pub struct Boundary {
    /// The axis (of [`Sweep::axes`]) the line runs along.
    pub axis: usize,
    /// The line's position on every other axis (NaN on its own).
    pub at: Vec<f64>,
    pub estimate: f64,
    pub lower: f64,
    pub upper: f64,
    /// The interval's half-width in grid steps of the fit scale (NaN without an interval).
    pub half_width_cells: f64,
    pub status: String,
    pub class_below: String,
    pub class_above: String,
    pub points_used: u64,
    pub realizations_used: u64,
}

impl Boundary {
    pub fn located(&self) -> bool {
        self.status == Status::Located.name()
    }

    pub fn bracketed(&self) -> bool {
        self.status == Status::Bracketed.name()
    }
}

fn input(path: &Path, message: impl Into<String>) -> PlotError {
    PlotError::Input { path: path.to_path_buf(), message: message.into() }
}

/// The boundaries of the sweep, where the merge (or `ipva report`, `ipva plot`) wrote them.
pub fn read(sweep: &Sweep) -> Result<Option<Vec<Boundary>>, PlotError> {
    let path = crate::results::ResultsDir::new(&sweep.dir).boundaries();
    if !path.exists() {
        return Ok(None);
    }
    let (batch, _) = table::read(&path).map_err(|e| input(&path, format!("{:#}", e.root_cause())))?;
    let text = |name: &str| table::strings(&batch, name).map_err(|e| input(&path, e.to_string()));
    let floats = |name: &str| -> Result<Vec<f64>, PlotError> {
        let c = table::column::<crate::arrow::array::Float64Array>(&batch, name)
            .map_err(|e| input(&path, e.to_string()))?;
        Ok((0..c.len()).map(|i| if arrow_null(c, i) { f64::NAN } else { c.value(i) }).collect())
    };
    let (axis, status) = (text("axis")?, text("status")?);
    let (below, above) = (text("class_below")?, text("class_above")?);
    let half_width = floats("half_width_cells")?;
    let counts = |name: &str| {
        table::column::<crate::arrow::array::UInt64Array>(&batch, name)
            .map(|c| c.values().to_vec())
            .map_err(|e| input(&path, e.to_string()))
    };
    let (points_used, realizations_used) = (counts("points_used")?, counts("realizations_used")?);
    let (estimate, lower, upper) = (floats("estimate")?, floats("lower")?, floats("upper")?);
    // Each axis column: a value (numeric axis) or a name (category axis), as a drawing position.
    let mut at: Vec<Vec<f64>> = Vec::new();
    for a in &sweep.axes {
        let positions = match &a.scale {
            Scale::Category(names) => text(&a.column)?
                .iter()
                .map(|n| names.iter().position(|m| m == n).map_or(f64::NAN, |p| p as f64))
                .collect(),
            scale => floats(&a.column)?.into_iter().map(|v| scale.position(v)).collect(),
        };
        at.push(positions);
    }
    let mut out = Vec::new();
    for r in 0..batch.num_rows() {
        let Some(a) = sweep.axes.iter().position(|x| x.column == axis[r]) else {
            return Err(input(&path, format!("axis `{}` is not an axis of the sweep", axis[r])));
        };
        let scale = &sweep.axes[a].scale;
        out.push(Boundary {
            axis: a,
            at: (0..sweep.axes.len()).map(|b| if b == a { f64::NAN } else { at[b][r] }).collect(),
            estimate: scale.position(estimate[r]),
            lower: scale.position(lower[r]),
            upper: scale.position(upper[r]),
            half_width_cells: half_width[r],
            status: status[r].clone(),
            class_below: below[r].clone(),
            class_above: above[r].clone(),
            points_used: points_used[r],
            realizations_used: realizations_used[r],
        });
    }
    Ok(Some(out))
}

fn arrow_null(c: &crate::arrow::array::Float64Array, i: usize) -> bool {
    use crate::arrow::array::Array;
    c.is_null(i)
}

/// The band's colour: black at a third of its strength over the class colours.
fn band() -> RGBAColor {
    BLACK.mix(0.35)
}

/// `η* = 0.797 (95 % CI 0.78–0.81)` for one crossing of a 1-D sweep.
pub fn describe(axis: &PlotAxis, b: &Boundary) -> String {
    let v = |p: f64| style::number(axis.scale.value(p));
    let symbol = style::symbol(&axis.column);
    if b.located() {
        format!("{symbol}* = {} (95 % CI {}–{})", v(b.estimate), v(b.lower), v(b.upper))
    } else {
        format!("{symbol}* between {} and {} (bracketed)", v(b.lower), v(b.upper))
    }
}

/// The legend entries of the boundaries drawn on a map.
pub fn map_entries(boundaries: &[Boundary]) -> Vec<(Swatch, String)> {
    let located = boundaries.iter().filter(|b| b.located()).count();
    let bracketed = boundaries.iter().filter(|b| b.bracketed()).count();
    let other = boundaries.len() - located - bracketed;
    if boundaries.is_empty() {
        return Vec::new();
    }
    let mut text = format!("curvature = 0 along each line: {located} located (dot, 95 % CI band)");
    if bracketed > 0 {
        text.push_str(&format!(", {bracketed} bracketed (band)"));
    }
    if other > 0 {
        text.push_str(&format!(", {other} not located (boundaries.parquet)"));
    }
    vec![(Swatch::Line { color: BLACK, dashed: false, marker: true, width: 8 }, text)]
}

/// Draw the located and bracketed crossings of a 2-D map (second axis across, first up): the
/// band along the line, a third of a cell wide, and a dot at the estimate.
pub fn draw_on_map<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Coords>,
    sweep: &Sweep,
    boundaries: &[Boundary],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (x, y) = (&sweep.axes[1], &sweep.axes[0]);
    let (xe, ye) = (x.edges(), y.edges());
    let clip = |v: f64, e: &[f64]| v.clamp(e[0], e[e.len() - 1]);
    // Half the band's width across its line: a sixth of the cell there.
    let half = |axis: &PlotAxis, edges: &[f64], p: f64| {
        let i = axis.grid.iter().position(|g| *g == p).unwrap_or(0);
        (edges[i + 1] - edges[i]) / 6.0
    };
    let mut dots = Vec::new();
    for b in boundaries.iter().filter(|b| b.located() || b.bracketed()) {
        let rect = if b.axis == 1 {
            let (row, h) = (b.at[0], half(y, &ye, b.at[0]));
            dots.push((b.estimate, row));
            [(clip(b.lower, &xe), row - h), (clip(b.upper, &xe), row + h)]
        } else {
            let (column, w) = (b.at[1], half(x, &xe, b.at[1]));
            dots.push((column, b.estimate));
            [(column - w, clip(b.lower, &ye)), (column + w, clip(b.upper, &ye))]
        };
        chart.draw_series(std::iter::once(Rectangle::new(rect, band().filled())))?;
    }
    let dots: Vec<(f64, f64)> = dots.into_iter().filter(|(u, v)| u.is_finite() && v.is_finite()).collect();
    chart.draw_series(dots.iter().map(|&d| Circle::new(d, 5, WHITE.filled())))?;
    chart.draw_series(dots.iter().map(|&d| Circle::new(d, 3, BLACK.filled())))?;
    Ok(())
}

/// The legend entries of the crossings of a 1-D sweep.
pub fn curve_entries(axis: &PlotAxis, boundaries: &[Boundary]) -> Vec<(Swatch, String)> {
    boundaries
        .iter()
        .filter(|b| b.located() || b.bracketed())
        .map(|b| {
            let swatch =
                Swatch::Line { color: BLACK, dashed: false, marker: false, width: if b.located() { 2 } else { 12 } };
            (swatch, format!("P-bifurcation {}", describe(axis, b)))
        })
        .collect()
}

/// Shade each located or bracketed crossing's interval over the whole height of a 1-D
/// curvature plot, with a line at the estimate.
pub fn draw_on_curve<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Coords>,
    (x_lo, x_hi): (f64, f64),
    (y_lo, y_hi): (f64, f64),
    boundaries: &[Boundary],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    for b in boundaries.iter().filter(|b| b.located() || b.bracketed()) {
        let (lo, hi) = (b.lower.clamp(x_lo, x_hi), b.upper.clamp(x_lo, x_hi));
        chart.draw_series(std::iter::once(Rectangle::new([(lo, y_lo), (hi, y_hi)], BLACK.mix(0.15).filled())))?;
        if b.located() {
            let line = vec![(b.estimate, y_lo), (b.estimate, y_hi)];
            chart.draw_series(std::iter::once(PathElement::new(line, BLACK.stroke_width(2))))?;
        }
    }
    Ok(())
}
