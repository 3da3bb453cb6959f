//! `boundaries.parquet`: where the curvature ∂²p/∂φ² at φ = 0 changes sign along every line of
//! the grid — a 1-D sweep's axis, and for an n-D grid every line along each axis with the other
//! coordinates fixed — located by [`crate::boundary::locate`] with a 95 % interval.
//!
//! One row per group of sign changes (columns in results/README.md): `axis` (the column the
//! line runs along), one column per axis with the line's other coordinates (null on its own
//! axis), `estimate`, `lower`, `upper` in the axis's own units (null where there is no number,
//! ±∞ for an unbounded interval), `half_width_cells` (the half-width in grid steps of the fit
//! scale), `bracket_lower`/`bracket_upper` (the neighbouring grid values between which the sign
//! changes), `class_below`/`class_above`, `curvature_rises`, `sign_changes`, `points_used`,
//! `realizations_used`, `misfit` (χ²/dof), `fit_scale` (`log10` on a log axis, else `linear`),
//! `method` and `status` ([`crate::boundary::Status`]).
//!
//! Written from `points.parquet` alone (read a row group at a time into a few numbers per cell:
//! 25 bytes, for a slab of the grid at a time that holds whole lines, so the cells held do not
//! grow with the grid), so `ipva report` and `ipva plot` rebuild it for a results directory
//! without shards. With independent streams the estimates of
//! different points are independent and a line's covariance is diagonal, SE². With common noise
//! (`[ensemble] common_noise`, whose rows carry `curvature_batch_means`) neighbouring estimates
//! are correlated, and the line's covariance is estimated from the paired batch means
//! ([`crate::ensemble::batches::covariance`]): the fit weights the correlated points as such, so
//! the interval neither overstates nor wastes what common noise buys.

use std::path::{Path, PathBuf};

use crate::arrow::array::{Array, Float64Array, ListArray, UInt64Array};

use super::source::Points;
use super::{MergeError, io};
use crate::boundary::{self, Crossing, Line, Settings};
use crate::ensemble::batches::{self, PointBatches};
use crate::ensemble::pdf::PdfClass;
use crate::io::table::{self, Table};
use crate::results::stored::StoredSweep;

/// One swept axis as the lines need it: its values by grid index, and how it is fitted.
struct Axis {
    column: String,
    /// The value at each grid index (NaN before it is read); for a text axis, `names` instead.
    values: Vec<f64>,
    names: Vec<String>,
    log: bool,
}

impl Axis {
    fn numeric(&self) -> bool {
        self.names.is_empty()
    }

    /// The fit-scale position of a value: log10 on a log axis.
    fn position(&self, value: f64) -> f64 {
        if self.log { value.log10() } else { value }
    }

    fn value(&self, position: f64) -> f64 {
        if self.log { 10f64.powf(position) } else { position }
    }

    /// The mean grid step in the fit scale.
    fn step(&self) -> f64 {
        let n = self.values.len();
        (self.position(self.values[n - 1]) - self.position(self.values[0])) / (n - 1) as f64
    }
}

/// The grid the lines run on: its axes (values by grid index), and the columns a cell is read from.
struct Grid {
    axes: Vec<Axis>,
    /// `<axis>_index` of each axis, in axis order.
    index_columns: Vec<String>,
    /// The realizations column: `realizations_used`, or `realizations` in older files.
    count: &'static str,
    /// Whether the rows carry `curvature_batch_means` (common noise).
    common: bool,
}

impl Grid {
    fn lengths(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.values.len()).collect()
    }

    /// The axes and their values, from the index and axis columns of every row: the grid's
    /// length along an axis is its largest index + 1.
    fn read(
        points: &Points,
        stored: &StoredSweep,
        schema: &crate::arrow::datatypes::Schema,
    ) -> Result<Grid, MergeError> {
        let count =
            if schema.column_with_name("realizations_used").is_some() { "realizations_used" } else { "realizations" };
        let index_columns: Vec<String> = stored.axes.iter().map(|a| format!("{}_index", a.column)).collect();
        let mut axes: Vec<Axis> = stored
            .axes
            .iter()
            .map(|s| Axis { column: s.column.clone(), values: Vec::new(), names: Vec::new(), log: s.log })
            .collect();
        let mut wanted: Vec<&str> = stored.axes.iter().map(|a| a.column.as_str()).collect();
        wanted.extend(index_columns.iter().map(String::as_str));
        for batch in points.batches(&wanted).map_err(io)? {
            let batch = batch.map_err(io)?;
            for (axis, name) in axes.iter_mut().zip(&index_columns) {
                let index = table::column::<UInt64Array>(&batch, name).map_err(io)?;
                let Some(last) = index.values().iter().max().map(|&m| m as usize) else { continue };
                if let Ok(values) = table::column::<Float64Array>(&batch, &axis.column) {
                    axis.values.resize(axis.values.len().max(last + 1), f64::NAN);
                    for (&i, &v) in index.values().iter().zip(values.values()) {
                        axis.values[i as usize] = v;
                    }
                } else {
                    axis.names.resize(axis.names.len().max(last + 1), String::new());
                    for (&i, name) in index.values().iter().zip(table::strings(&batch, &axis.column).map_err(io)?) {
                        axis.names[i as usize] = name;
                    }
                }
            }
        }
        for axis in axes.iter_mut().filter(|a| !a.names.is_empty()) {
            axis.values = vec![f64::NAN; axis.names.len()];
        }
        let common = schema.column_with_name("curvature_batch_means").is_some();
        Ok(Grid { axes, index_columns, count, common })
    }

    /// Every cell of `slab`: its curvature, SE, class and realizations, read a row group at a
    /// time (from a file, only the row groups that hold the slab's rows).
    fn cells(&self, points: &Points, slab: &Slab) -> Result<Cells, MergeError> {
        let n = slab.cells();
        let mut cells = Cells {
            curvature: vec![f64::NAN; n],
            se: vec![f64::NAN; n],
            class: vec![PdfClass::Undetermined; n],
            realizations: vec![0; n],
            batch_means: if self.common { vec![Vec::new(); n] } else { Vec::new() },
        };
        let mut wanted: Vec<&str> = vec!["curvature", "curvature_se", "pdf_class", self.count];
        if self.common {
            wanted.push("curvature_batch_means");
        }
        wanted.extend(self.index_columns.iter().map(String::as_str));
        let within = slab.axis.map(|c| crate::io::stream::Within {
            column: &self.index_columns[c],
            values: slab.range.start as u64..slab.range.end as u64,
        });
        for batch in points.batches_where(&wanted, within).map_err(io)? {
            let batch = batch.map_err(io)?;
            let index: Vec<&UInt64Array> = self
                .index_columns
                .iter()
                .map(|c| table::column::<UInt64Array>(&batch, c).map_err(io))
                .collect::<Result<_, _>>()?;
            let curvature = table::column::<Float64Array>(&batch, "curvature").map_err(io)?;
            let se = table::column::<Float64Array>(&batch, "curvature_se").map_err(io)?;
            let used = table::column::<UInt64Array>(&batch, self.count).map_err(io)?;
            let class = table::strings(&batch, "pdf_class").map_err(io)?;
            let means = if self.common {
                Some(table::column::<ListArray>(&batch, "curvature_batch_means").map_err(io)?)
            } else {
                None
            };
            for (r, class) in class.iter().enumerate() {
                let Some(flat) = slab.local(index.iter().map(|c| c.value(r) as usize)) else { continue };
                let get = |c: &Float64Array| if c.is_null(r) { f64::NAN } else { c.value(r) };
                cells.curvature[flat] = get(curvature);
                cells.se[flat] = get(se);
                cells.class[flat] = PdfClass::from_name(class).unwrap_or(PdfClass::Undetermined);
                cells.realizations[flat] = if used.is_null(r) { 0 } else { used.value(r) };
                if let Some(means) = means.filter(|m| !m.is_null(r)) {
                    let list = means.value(r);
                    let values = list
                        .as_any()
                        .downcast_ref::<Float64Array>()
                        .ok_or_else(|| io("curvature_batch_means: a list of f64 expected"))?;
                    cells.batch_means[flat] =
                        (0..values.len()).map(|k| if values.is_null(k) { f64::NAN } else { values.value(k) }).collect();
                }
            }
        }
        // An axis whose values are not increasing with the index (a `values` list out of order)
        // is still one line: locate sorts it by position.
        Ok(cells)
    }
}

/// What the lines read of every cell of a slab, by the slab's flat index (last axis fastest).
struct Cells {
    curvature: Vec<f64>,
    se: Vec<f64>,
    class: Vec<PdfClass>,
    realizations: Vec<u64>,
    /// Each cell's curvature batch means under common noise; empty with independent streams.
    batch_means: Vec<Vec<f64>>,
}

impl Cells {
    fn common_noise(&self) -> bool {
        !self.batch_means.is_empty()
    }
}

/// The cells whose index along `axis` is in `range` (every cell of a one-axis grid, `axis`
/// `None`): the lines along any other axis are whole in it, so they are located a slab at a
/// time and the cells held do not grow with the grid.
struct Slab {
    axis: Option<usize>,
    range: std::ops::Range<usize>,
    /// The slab's length along each axis.
    lengths: Vec<usize>,
    /// The whole grid's.
    grid: Vec<usize>,
}

impl Slab {
    /// The slabs, in grid order, that hold the lines along axis `a` of a grid of `lengths`, each
    /// of at most `budget` cells unless one index of the slab axis alone holds more. The slab
    /// axis is the first other than `a`, so the lines' starts come slab after slab in grid
    /// order, and the rows of `boundaries.parquet` in the order of one pass over the whole grid.
    fn along(lengths: &[usize], a: usize, budget: usize) -> Vec<Slab> {
        let whole = |axis, range| Slab { axis, range, lengths: lengths.to_vec(), grid: lengths.to_vec() };
        let Some(c) = (0..lengths.len()).find(|&b| b != a) else { return vec![whole(None, 0..0)] };
        let per_index: usize = lengths.iter().enumerate().filter(|&(b, _)| b != c).map(|(_, n)| n).product();
        let per = (budget / per_index.max(1)).max(1);
        (0..lengths[c])
            .step_by(per)
            .map(|lo| {
                let hi = lo.saturating_add(per).min(lengths[c]);
                let mut slab = whole(Some(c), lo..hi);
                slab.lengths[c] = hi - lo;
                slab
            })
            .collect()
    }

    fn cells(&self) -> usize {
        self.lengths.iter().product()
    }

    /// Whether the slab is the whole grid (its cells then have the grid's flat indices,
    /// whatever its axis).
    fn is_whole(&self) -> bool {
        self.lengths == self.grid
    }

    /// The slab's flat index of the cell at grid indices `at`, if the slab holds it.
    fn local(&self, at: impl Iterator<Item = usize>) -> Option<usize> {
        let mut flat = 0;
        for (b, i) in at.enumerate() {
            let i = match self.axis {
                Some(c) if c == b => i.checked_sub(self.range.start).filter(|&i| i < self.lengths[c])?,
                _ => i,
            };
            flat = flat * self.lengths[b] + i;
        }
        Some(flat)
    }

    /// The grid's flat index of the slab's cell `local`.
    fn global(&self, local: usize) -> usize {
        let mut at = coords_in(&self.lengths, local);
        if let Some(c) = self.axis {
            at[c] += self.range.start;
        }
        at.iter().zip(&self.grid).fold(0, |f, (&i, &n)| f * n + i)
    }

    /// The step of the slab's flat index along axis `a`.
    fn stride(&self, a: usize) -> usize {
        self.lengths[a + 1..].iter().product()
    }

    /// The slab's flat index of the first cell of every line along axis `a` (index 0 there).
    fn line_starts(&self, a: usize) -> impl Iterator<Item = usize> + use<'_> {
        let stride = self.stride(a);
        (0..self.cells()).filter(move |f| (f / stride).is_multiple_of(self.lengths[a]))
    }
}

/// Crossings held before `boundaries.parquet` is written a batch at a time (about 16 MB);
/// `IPVA_BOUNDARY_SPILL_ROWS` sets another count (a test writes a small sweep's file in batches).
const SPILL_ROWS: usize = 1 << 15;

/// Cells whose lines are located at once at most (a slab of the grid, 25 bytes a cell: about
/// 6 MB); `IPVA_BOUNDARY_SLAB_CELLS` sets another count (a test cuts a small grid into slabs).
const SLAB_CELLS: usize = 1 << 18;

/// A positive count from the environment variable `name`, else `default`.
fn count_from_env(name: &str, default: usize) -> usize {
    let set = std::env::var(name).ok().and_then(|v| v.parse().ok());
    set.filter(|&n: &usize| n > 0).unwrap_or(default)
}

/// Write `boundaries.parquet` beside the `points.parquet` of `dir`, and return its path; `None`
/// (and no file) when the points carry no Monte Carlo curvature (a moment-method sweep) or no
/// numeric axis has two values.
pub fn write(dir: &Path) -> Result<Option<PathBuf>, MergeError> {
    let results = crate::results::ResultsDir::new(dir);
    let points_path = results.points();
    let (_, meta) = crate::io::stream::footer(&points_path).map_err(io)?;
    let points = Points::File(points_path.clone());
    let schema = points.schema().map_err(io)?;
    let path = results.boundaries();
    if schema.column_with_name("curvature").is_none() || schema.column_with_name("curvature_se").is_none() {
        return Ok(None);
    }
    let stored = StoredSweep::read(&meta, |_| None).map_err(|e| io(format!("{}: {e}", points_path.display())))?;
    let grid = Grid::read(&points, &stored, &schema)?;
    let axes = &grid.axes;
    if !axes.iter().any(|a| a.numeric() && a.values.len() >= 2) {
        return Ok(None);
    }
    let settings = Settings::default();
    let covariance_note = if grid.common {
        "common noise: curvature_se squared, correlations from the paired curvature_batch_means"
    } else {
        "diagonal: curvature_se squared (independent streams)"
    };
    let mut out_meta = meta.clone();
    out_meta.insert("ipva.content".into(), "boundaries".into());
    out_meta.insert("ipva.units".into(), Rows::default().table(axes).units_json());
    let method = serde_json::json!({
        "method": boundary::METHOD,
        "level": 0.95,
        "z": settings.z,
        "half_window": settings.half_window,
        "covariance": covariance_note,
    });
    out_meta.insert("ipva.boundary".into(), method.to_string());
    // Past `SPILL_ROWS` the rows are written a batch at a time, so the merge's memory does not
    // grow with them (at 10^6 cells of a two-realization sweep, a crossing every third cell:
    // 180 MB held whole); below it the file is written whole, as it always was (the same bytes
    // and checksum for every committed study).
    let spill = count_from_env("IPVA_BOUNDARY_SPILL_ROWS", SPILL_ROWS);
    let slab_cells = count_from_env("IPVA_BOUNDARY_SLAB_CELLS", SLAB_CELLS);
    let lengths = grid.lengths();
    let mut out: Option<crate::io::stream::StreamWriter> = None;
    let mut rows = Rows::default();
    // A grid that fits in one slab (every study but the largest) is read once for the lines
    // along every axis; a larger one a slab at a time for each axis, so that what is held stays
    // bounded.
    let mut whole: Option<Cells> = None;
    for (a, axis) in axes.iter().enumerate().filter(|(_, a)| a.numeric() && a.values.len() >= 2) {
        let x: Vec<f64> = axis.values.iter().map(|&v| axis.position(v)).collect();
        for slab in Slab::along(&lengths, a, slab_cells) {
            if slab.is_whole() && whole.is_none() {
                whole = Some(grid.cells(&points, &slab)?);
            }
            let read;
            let cells = match &whole {
                Some(cells) if slab.is_whole() => cells,
                _ => {
                    read = grid.cells(&points, &slab)?;
                    &read
                }
            };
            let stride = slab.stride(a);
            for start in slab.line_starts(a) {
                let flat: Vec<usize> = (0..axis.values.len()).map(|i| start + i * stride).collect();
                let curvature: Vec<f64> = flat.iter().map(|&f| cells.curvature[f]).collect();
                let se: Vec<f64> = flat.iter().map(|&f| cells.se[f]).collect();
                let class: Vec<PdfClass> = flat.iter().map(|&f| cells.class[f]).collect();
                let realizations: Vec<u64> = flat.iter().map(|&f| cells.realizations[f]).collect();
                let covariance = if cells.common_noise() {
                    let points: Vec<PointBatches> = flat
                        .iter()
                        .map(|&f| PointBatches {
                            se: cells.se[f],
                            realizations: cells.realizations[f],
                            batch_means: &cells.batch_means[f],
                        })
                        .collect();
                    batches::covariance_row_major(&points)
                } else {
                    boundary::diagonal(&se)
                };
                let line = Line {
                    x: &x,
                    curvature: &curvature,
                    covariance: &covariance,
                    class: &class,
                    realizations: &realizations,
                };
                let first = slab.global(start);
                let found = boundary::locate(&line, &settings)
                    .map_err(|e| io(format!("the line along {} starting at cell {first}: {e}", axis.column)))?;
                for crossing in found {
                    rows.push(axes, a, first, &crossing);
                }
                if rows.len() >= spill {
                    let batch = rows.table(axes).finish().map_err(io)?;
                    if out.is_none() {
                        let writer = crate::io::stream::StreamWriter::create(&path, &batch.schema(), &out_meta);
                        out = Some(writer.map_err(io)?);
                    }
                    out.as_mut().map_or(Ok(()), |w| w.write(&batch)).map_err(io)?;
                    rows = Rows::default();
                }
            }
        }
    }
    let batch = rows.table(axes).finish().map_err(io)?;
    match out {
        Some(mut writer) => {
            writer.write(&batch).map_err(io)?;
            writer.finish().map_err(io)?;
        }
        None => table::write(&path, &batch, &out_meta).map_err(io)?,
    }
    Ok(Some(path))
}

/// The grid index along each axis of flat index `flat`.
fn coords(axes: &[Axis], flat: usize) -> Vec<usize> {
    coords_in(&axes.iter().map(|a| a.values.len()).collect::<Vec<_>>(), flat)
}

/// The index along each axis of flat index `flat` of a grid of `lengths` (last axis fastest).
fn coords_in(lengths: &[usize], flat: usize) -> Vec<usize> {
    let mut out = vec![0; lengths.len()];
    let mut rest = flat;
    for (a, &n) in lengths.iter().enumerate().rev() {
        out[a] = rest % n;
        rest /= n;
    }
    out
}

/// The rows of `boundaries.parquet`, column by column.
#[derive(Default)]
struct Rows {
    axis: Vec<usize>,
    at: Vec<Vec<usize>>,
    crossings: Vec<Crossing>,
}

impl Rows {
    fn len(&self) -> usize {
        self.crossings.len()
    }

    fn push(&mut self, axes: &[Axis], a: usize, start: usize, crossing: &Crossing) {
        self.axis.push(a);
        self.at.push(coords(axes, start));
        self.crossings.push(crossing.clone());
    }

    fn table(&self, axes: &[Axis]) -> Table {
        let mut t = Table::default();
        t.text("axis", self.axis.iter().map(|&a| axes[a].column.as_str()));
        for (b, axis) in axes.iter().enumerate() {
            let on_other = |k: usize| self.axis[k] != b;
            if axis.numeric() {
                t.opt_f64(&axis.column, "", (0..self.len()).map(|k| on_other(k).then(|| axis.values[self.at[k][b]])));
            } else {
                t.opt_text(
                    &axis.column,
                    (0..self.len()).map(|k| on_other(k).then(|| axis.names[self.at[k][b]].as_str())),
                );
            }
        }
        let value = |k: usize, v: f64| if v.is_nan() { None } else { Some(axes[self.axis[k]].value(v)) };
        let c = &self.crossings;
        t.opt_f64("estimate", "", (0..self.len()).map(|k| value(k, c[k].estimate)));
        t.opt_f64("lower", "", (0..self.len()).map(|k| value(k, c[k].lower)));
        t.opt_f64("upper", "", (0..self.len()).map(|k| value(k, c[k].upper)));
        t.opt_f64(
            "half_width_cells",
            "1",
            (0..self.len()).map(|k| {
                let w = (c[k].upper - c[k].lower) / 2.0 / axes[self.axis[k]].step();
                (!w.is_nan()).then_some(w)
            }),
        );
        t.f64("bracket_lower", "", (0..self.len()).map(|k| axes[self.axis[k]].value(c[k].bracket.0)));
        t.f64("bracket_upper", "", (0..self.len()).map(|k| axes[self.axis[k]].value(c[k].bracket.1)));
        t.dictionary("class_below", c.iter().map(|f| f.class_below.name()));
        t.dictionary("class_above", c.iter().map(|f| f.class_above.name()));
        t.bool("curvature_rises", c.iter().map(|f| f.rising));
        t.u64("sign_changes", "", c.iter().map(|f| f.sign_changes as u64));
        t.u64("points_used", "", c.iter().map(|f| f.points_used as u64));
        t.u64("realizations_used", "", c.iter().map(|f| f.realizations_used));
        t.opt_f64("misfit", "1", c.iter().map(|f| (!f.misfit.is_nan()).then_some(f.misfit)));
        t.text("fit_scale", (0..self.len()).map(|k| if axes[self.axis[k]].log { "log10" } else { "linear" }));
        t.text("method", c.iter().map(|f| f.method));
        t.dictionary("status", c.iter().map(|f| f.status.name()));
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lines along each axis, slab after slab, are every line of the grid once, in the
    /// grid's order, each with its cells where the whole grid has them; and a slab holds at most
    /// the budget's cells unless one index value of its axis alone holds more.
    #[test]
    fn slabs_hold_every_line_once_in_grid_order() {
        let lengths = [4usize, 3, 5];
        let whole = Slab::along(&lengths, 0, usize::MAX).remove(0);
        for budget in [1, 7, 16, 30, 60, usize::MAX] {
            for a in 0..lengths.len() {
                let slabs = Slab::along(&lengths, a, budget);
                let mut starts = Vec::new();
                for slab in &slabs {
                    let per_index = slab.cells() / slab.lengths[slab.axis.unwrap()];
                    assert!(slab.cells() <= budget.max(per_index), "{budget} {a} {:?}", slab.range);
                    for start in slab.line_starts(a) {
                        let cells: Vec<usize> =
                            (0..lengths[a]).map(|i| slab.global(start + i * slab.stride(a))).collect();
                        let want: Vec<usize> =
                            (0..lengths[a]).map(|i| slab.global(start) + i * whole.stride(a)).collect();
                        assert_eq!(cells, want, "budget {budget}, axis {a}");
                        let at = coords_in(&lengths, cells[1]);
                        assert_eq!(slab.local(at.into_iter()), Some(start + slab.stride(a)));
                        starts.push(slab.global(start));
                    }
                }
                assert_eq!(starts, whole.line_starts(a).collect::<Vec<_>>(), "budget {budget}, axis {a}");
                // One slab is the whole grid, with the grid's own flat indices, along any axis.
                assert_eq!(slabs.len() == 1, slabs[0].is_whole(), "budget {budget}, axis {a}");
                if slabs[0].is_whole() {
                    assert!((0..60).all(|f| slabs[0].global(f) == f && whole.global(f) == f));
                }
            }
        }
        // A one-axis grid is one slab, the whole line.
        let line = Slab::along(&[6], 0, 2);
        assert_eq!((line.len(), line[0].axis, line[0].line_starts(0).collect::<Vec<_>>()), (1, None, vec![0]));
    }
}
