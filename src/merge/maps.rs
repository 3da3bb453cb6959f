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

use anyhow::{Context, Result};
use arrow::array::{Array, Float64Array, StringArray, UInt32Array};
use arrow::record_batch::RecordBatch;

use crate::ensemble::pdf::PdfClass;
use crate::io::rows;
use crate::io::table::{self, Table};
use crate::spec::Plan;

pub const MAP_FILE: &str = "bifurcation_map.parquet";
pub const SURFACES_FILE: &str = "surfaces.parquet";

/// The quantities of the performance surfaces, in order of preference.
const SURFACES: [&str; 3] = ["power_harvested", "sprung_acceleration_rms", "road_handling_index"];

/// The quantities of the surfaces of a points table: those of [`SURFACES`] it has normalized
/// (`<q>_norm`), else every normalized metric (the sdof model's `theta_dot_ms`).
pub fn surface_quantities(schema: &arrow::datatypes::Schema) -> Vec<String> {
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

fn class_code(name: &str) -> i8 {
    match PdfClass::from_name(name) {
        Some(PdfClass::Monomodal) => 0,
        Some(PdfClass::Bimodal) => 1,
        Some(PdfClass::RotationFlat) => 2,
        _ => -1,
    }
}

/// The columns that locate a cell: identity, the axis columns (and the resolved key of a
/// derived axis), the axis indices; each row `rows[i]` of `points`.
fn cell_columns(plan: &Plan, points: &RecordBatch, rows: &[u32]) -> Result<Table> {
    let take = UInt32Array::from(rows.to_vec());
    let mut t = Table::default();
    let mut names = vec!["point_index".to_string(), "key".to_string()];
    for axis in &plan.axes {
        names.push(axis.column());
        if axis.fraction_of.is_some() {
            names.push(crate::grid::value_column(&axis.key).to_string());
        }
    }
    for name in &names {
        let (i, field) = points
            .schema()
            .column_with_name(name)
            .map(|(i, f)| (i, f.clone()))
            .with_context(|| format!("column `{name}` missing from the points"))?;
        let unit = field.metadata().get("unit").cloned().unwrap_or_default();
        let taken = arrow::compute::take(points.column(i).as_ref(), &take, None)?;
        t.push(name, &unit, taken, field.is_nullable());
    }
    for (a, axis) in plan.axes.iter().enumerate() {
        let index = rows.iter().map(|&r| plan.points[r as usize].coords[a] as u64);
        t.u64(&format!("{}_index", axis.column()), "", index);
    }
    Ok(t)
}

/// Write the bifurcation map and the surfaces of a 2-D sweep; `points` in plan order.
pub fn write(plan: &Plan, points: &RecordBatch, dir: &Path) -> Result<Vec<PathBuf>> {
    let n = points.num_rows();
    let all: Vec<u32> = (0..n as u32).collect();

    let classes = table::column::<StringArray>(points, "pdf_class")?;
    let class: Vec<&str> = (0..n).map(|i| classes.value(i)).collect();
    let lengths = [plan.axes[0].values.len(), plan.axes[1].values.len()];
    let cell = |i: usize, j: usize| i * lengths[1] + j;
    let mut neighbours = Vec::with_capacity(n);
    for p in &plan.points {
        let (i, j) = (p.coords[0], p.coords[1]);
        let mut differ: Vec<&str> = [
            (i > 0).then(|| cell(i - 1, j)),
            (i + 1 < lengths[0]).then(|| cell(i + 1, j)),
            (j > 0).then(|| cell(i, j - 1)),
            (j + 1 < lengths[1]).then(|| cell(i, j + 1)),
        ]
        .into_iter()
        .flatten()
        .map(|c| class[c])
        .filter(|c| *c != class[p.index])
        .collect();
        differ.sort_unstable();
        differ.dedup();
        neighbours.push(differ.join(","));
    }
    let mut map = cell_columns(plan, points, &all)?;
    map.copy(points, "pdf_class")?;
    map.i8("class_code", class.iter().map(|c| class_code(c)));
    // Monte Carlo's evidence for the class; a moment-method sweep has none.
    for name in ["curvature", "curvature_se", "density_at_zero", "full_turn_fraction"] {
        if points.schema().column_with_name(name).is_some() {
            map.copy(points, name)?;
        }
    }
    if points.schema().column_with_name("class_source").is_some() {
        map.copy(points, "class_source")?;
    }
    map.bool("boundary", neighbours.iter().map(|s| !s.is_empty()));
    map.text("neighbour_classes", &neighbours);
    let map_path = dir.join(MAP_FILE);
    let units = map.units_json();
    table::write(&map_path, &map.finish()?, &rows::meta(plan, "bifurcation_map", None, units))?;

    let schema = points.schema();
    let quantities = surface_quantities(&schema);
    if quantities.is_empty() {
        return Ok(vec![map_path]);
    }
    let rows_taken: Vec<u32> = quantities.iter().flat_map(|_| all.iter().copied()).collect();
    let mut s = cell_columns(plan, points, &rows_taken)?;
    s.text("quantity", quantities.iter().flat_map(|q| std::iter::repeat_n(q.as_str(), n)));
    let gather = |suffix: &str| -> Result<Vec<f64>> {
        let mut out = Vec::with_capacity(rows_taken.len());
        for q in &quantities {
            let c = table::column::<Float64Array>(points, &format!("{q}{suffix}"))?;
            out.extend(c.values().iter().copied());
        }
        Ok(out)
    };
    s.f64("value", "1", gather("_norm")?);
    s.f64("se", "1", gather("_norm_se")?);
    s.f64("raw_value", "", gather("")?);
    s.f64("raw_se", "", gather("_se")?);
    let unit_of =
        |q: &str| schema.field_with_name(q).ok().and_then(|f| f.metadata().get("unit").cloned()).unwrap_or_default();
    let units: Vec<String> = quantities.iter().map(|q| unit_of(q)).collect();
    s.text("unit", units.iter().flat_map(|u| std::iter::repeat_n(u.as_str(), n)));
    let surfaces_path = dir.join(SURFACES_FILE);
    let units = s.units_json();
    let batch = s.finish()?;
    debug_assert_eq!(batch.column(0).len(), rows_taken.len());
    table::write(&surfaces_path, &batch, &rows::meta(plan, "surfaces", None, units))?;
    Ok(vec![map_path, surfaces_path])
}
