//! The merged outputs of a 2-D sweep, as tidy tables that one line of pandas, polars or
//! DuckDB pivots into a heat map:
//!
//! - `bifurcation_map.parquet`: one row per grid cell — both axis columns, their indices
//!   (`<axis>_index`), `pdf_class` and `class_code` (monomodal 0, bimodal 1, rotation-flat 2,
//!   undetermined −1), the curvature ± SE, p(0), `full_turn_fraction`, and `boundary` (true
//!   when a 4-neighbour cell has a different class) with `neighbour_classes` (the differing
//!   classes, comma-separated);
//! - `surfaces.parquet`: long format, one row per (cell, quantity) — `quantity`
//!   (power_harvested, sprung_acceleration_rms, road_handling_index where the model has them;
//!   the sdof model's theta_dot_ms), `value` ± `se` normalized by the optimal linear
//!   benchmark, and `raw_value` ± `raw_se` in `unit`.

use std::path::{Path, PathBuf};

use super::{MergeError, io};
use crate::arrow::array::Float64Array;
use crate::arrow::record_batch::RecordBatch;

type Result<T> = std::result::Result<T, MergeError>;

use super::source::Points;
use crate::ensemble::pdf::PdfClass;
use crate::io::stream::StreamWriter;
use crate::io::table::{self, Table};
use crate::results::rows;
use crate::sweep_spec::Plan;

/// The quantities of the performance surfaces, in order of preference.
const SURFACES: [&str; 3] = ["power_harvested", "sprung_acceleration_rms", "road_handling_index"];

/// The quantities of the surfaces of a points table: those of [`SURFACES`] it has normalized
/// (`<q>_norm`), else every normalized metric (the sdof model's `theta_dot_ms`).
pub fn surface_quantities(schema: &crate::arrow::datatypes::Schema) -> Vec<String> {
    let quantities: Vec<String> = SURFACES
        .iter()
        .filter(|q| schema.column_with_name(&format!("{q}_norm")).is_some())
        .map(|q| q.to_string())
        .collect();
    if !quantities.is_empty() {
        return quantities;
    }
    schema.fields().iter().filter_map(|f| f.name().strip_suffix("_norm").map(String::from)).collect()
}

/// The columns that locate a cell: identity, the axis columns (and the resolved key of a
/// derived axis).
fn cell_names(plan: &Plan) -> Vec<String> {
    let mut names = vec!["point_index".to_string(), "key".to_string()];
    for axis in &plan.axes {
        names.push(axis.column());
        if axis.fraction_of.is_some() {
            names.push(crate::grid::value_column(&axis.key).to_string());
        }
    }
    names
}

/// The cell columns of `batch` (rows `start..` of the points, in plan order) and the axis
/// indices (`<axis>_index`).
fn cell_columns(plan: &Plan, batch: &RecordBatch, start: usize) -> Result<Table> {
    let mut t = Table::default();
    for name in &cell_names(plan) {
        t.copy(batch, name).map_err(|e| io(format!("column `{name}` missing from the points: {e:#}")))?;
    }
    let coords: Vec<Vec<usize>> = (start..start + batch.num_rows()).map(|r| plan.coords(r)).collect();
    for (a, axis) in plan.axes.iter().enumerate() {
        t.u64(&format!("{}_index", axis.column()), "", coords.iter().map(|c| c[a] as u64));
    }
    Ok(t)
}

/// The class of every cell, as an index into the distinct class names (a byte a cell, so that
/// the neighbour test needs no other column in memory).
struct Classes {
    names: Vec<String>,
    of_cell: Vec<u8>,
}

impl Classes {
    fn read(points: &Points) -> Result<Classes> {
        let mut c = Classes { names: Vec::new(), of_cell: Vec::new() };
        for batch in points.batches(&["pdf_class"]).map_err(io)? {
            let batch = batch.map_err(io)?;
            let classes = table::strings(&batch, "pdf_class").map_err(io)?;
            for name in &classes {
                let code = match c.names.iter().position(|n| n == name) {
                    Some(k) => k,
                    None => {
                        if c.names.len() >= 255 {
                            return Err(io("more than 255 distinct pdf_class values"));
                        }
                        c.names.push(name.to_string());
                        c.names.len() - 1
                    }
                };
                c.of_cell.push(code as u8);
            }
        }
        Ok(c)
    }

    /// The classes of the 4-neighbours of row `r` that differ from its own, sorted, comma-separated.
    fn differing(&self, lengths: [usize; 2], r: usize) -> String {
        let cell = |i: usize, j: usize| i * lengths[1] + j;
        let (i, j) = (r / lengths[1], r % lengths[1]);
        let own = self.of_cell[r];
        let mut differ: Vec<&str> = [
            (i > 0).then(|| cell(i - 1, j)),
            (i + 1 < lengths[0]).then(|| cell(i + 1, j)),
            (j > 0).then(|| cell(i, j - 1)),
            (j + 1 < lengths[1]).then(|| cell(i, j + 1)),
        ]
        .into_iter()
        .flatten()
        .filter(|&c| self.of_cell[c] != own)
        .map(|c| self.names[self.of_cell[c] as usize].as_str())
        .collect();
        differ.sort_unstable();
        differ.dedup();
        differ.join(",")
    }
}

/// Batches of rows to one streamed file, opened with the first (its schema and units).
struct Output<'a> {
    plan: &'a Plan,
    path: PathBuf,
    content: &'static str,
    writer: Option<StreamWriter>,
}

impl<'a> Output<'a> {
    fn new(plan: &'a Plan, path: PathBuf, content: &'static str) -> Output<'a> {
        Output { plan, path, content, writer: None }
    }

    fn write(&mut self, t: Table) -> Result<()> {
        let units = t.units_json();
        let batch = t.finish().map_err(io)?;
        if self.writer.is_none() {
            let meta = rows::meta(self.plan, self.content, None, units);
            self.writer = Some(StreamWriter::create(&self.path, &batch.schema(), &meta).map_err(io)?);
        }
        self.writer.as_mut().map_or(Ok(()), |w| w.write(&batch)).map_err(io)
    }

    fn finish(self) -> Result<PathBuf> {
        self.writer.ok_or_else(|| io("no rows to write"))?.finish().map_err(io)?;
        Ok(self.path)
    }
}

/// The columns of Monte Carlo's evidence for the class that the map carries where the points
/// have them (a moment-method sweep has none), and where the class came from.
const EVIDENCE: [&str; 5] = ["curvature", "curvature_se", "density_at_zero", "full_turn_fraction", "class_source"];

/// Write the bifurcation map and the surfaces of a 2-D sweep from its points (in plan order),
/// read a row group at a time.
pub fn write(plan: &Plan, points: &Points, dir: &Path) -> Result<Vec<PathBuf>> {
    let classes = Classes::read(points)?;
    let lengths = [plan.axes[0].values.len(), plan.axes[1].values.len()];
    let cells = cell_names(plan);
    let mut wanted: Vec<&str> = cells.iter().map(String::as_str).collect();
    wanted.push("pdf_class");
    wanted.extend(EVIDENCE);
    let mut map = Output::new(plan, crate::results::ResultsDir::new(dir).map(), "bifurcation_map");
    let mut start = 0;
    for batch in points.batches(&wanted).map_err(io)? {
        let batch = batch.map_err(io)?;
        let rows = start..start + batch.num_rows();
        let mut t = cell_columns(plan, &batch, start)?;
        t.copy(&batch, "pdf_class").map_err(io)?;
        t.i8("class_code", rows.clone().map(|r| PdfClass::code_of(&classes.names[classes.of_cell[r] as usize])));
        for name in EVIDENCE {
            if batch.schema().column_with_name(name).is_some() {
                t.copy(&batch, name).map_err(io)?;
            }
        }
        let neighbours: Vec<String> = rows.map(|r| classes.differing(lengths, r)).collect();
        t.bool("boundary", neighbours.iter().map(|s| !s.is_empty()));
        t.text("neighbour_classes", &neighbours);
        map.write(t)?;
        start += batch.num_rows();
    }
    let map_path = map.finish()?;

    let schema = points.schema().map_err(io)?;
    let quantities = surface_quantities(&schema);
    if quantities.is_empty() {
        return Ok(vec![map_path]);
    }
    let unit_of =
        |q: &str| schema.field_with_name(q).ok().and_then(|f| f.metadata().get("unit").cloned()).unwrap_or_default();
    let mut surfaces = Output::new(plan, crate::results::ResultsDir::new(dir).surfaces(), "surfaces");
    // Long format, quantity after quantity: one pass over the points for each.
    for q in &quantities {
        let columns = [format!("{q}_norm"), format!("{q}_norm_se"), q.clone(), format!("{q}_se")];
        let mut wanted: Vec<&str> = cells.iter().map(String::as_str).collect();
        wanted.extend(columns.iter().map(String::as_str));
        let unit = unit_of(q);
        let mut start = 0;
        for batch in points.batches(&wanted).map_err(io)? {
            let batch = batch.map_err(io)?;
            let n = batch.num_rows();
            let mut t = cell_columns(plan, &batch, start)?;
            t.text("quantity", std::iter::repeat_n(q.as_str(), n));
            for (name, column, unit) in [
                ("value", &columns[0], "1"),
                ("se", &columns[1], "1"),
                ("raw_value", &columns[2], ""),
                ("raw_se", &columns[3], ""),
            ] {
                let c = table::column::<Float64Array>(&batch, column).map_err(io)?;
                t.f64(name, unit, c.values().iter().copied());
            }
            t.text("unit", std::iter::repeat_n(unit.as_str(), n));
            surfaces.write(t)?;
            start += n;
        }
    }
    Ok(vec![map_path, surfaces.finish()?])
}
