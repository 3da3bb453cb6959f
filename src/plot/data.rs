//! A results directory read for plotting: the axes of the sweep (as the metadata stores
//! them, [`crate::results::stored`]), one [`Point`] per row of `points.parquet`, and typed access
//! to metric columns, the bifurcation map, the surfaces and the spectra.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::arrow::array::{Array, BooleanArray, Float64Array, ListArray, StringArray, UInt64Array};
use crate::arrow::record_batch::RecordBatch;

use super::PlotError;
use super::style::{self, Scale};
use crate::io::table::{self, Meta};
use crate::merge::maps;
use crate::results::stored::{StoredAxis, StoredSweep};

/// A curve in the plane of a 2-D sweep: (first-axis value, second-axis value) per vertex.
pub type Polyline = Vec<(f64, f64)>;

/// One swept axis as drawn.
#[derive(Debug, Clone)]
pub struct PlotAxis {
    /// The Parquet column of the swept value (`d`, `xi_e_fraction`, `speed_m_s`, ...).
    pub column: String,
    /// For a derived axis, the name of what its values are fractions of.
    pub fraction_of: Option<String>,
    pub scale: Scale,
    /// The grid's positions along the axis (see [`Scale::position`]), ascending.
    pub grid: Vec<f64>,
}

impl PlotAxis {
    pub fn label(&self) -> String {
        style::axis_label(&self.column, self.fraction_of.as_deref())
    }

    /// `symbol = value` of grid position `i`, for legends.
    pub fn describe(&self, i: usize) -> String {
        let value = self.scale.label(self.grid[i]);
        match (&self.scale, &self.fraction_of) {
            (Scale::Category(_), _) => format!("{} {value}", style::symbol(&self.column)),
            (_, Some(_)) => format!("{}/ref = {value}", style::symbol(self.column.trim_end_matches("_fraction"))),
            _ => format!("{} = {value}", style::symbol(&self.column)),
        }
    }

    /// Cell edges around each grid position: midpoints, and half a step beyond the ends.
    pub fn edges(&self) -> Vec<f64> {
        let g = &self.grid;
        match g.len() {
            0 => Vec::new(),
            1 => {
                let half = if matches!(self.scale, Scale::Linear) { (g[0].abs() * 0.1).max(0.5) } else { 0.5 };
                vec![g[0] - half, g[0] + half]
            }
            n => {
                let mut e = vec![g[0] - (g[1] - g[0]) / 2.0];
                e.extend(g.windows(2).map(|w| (w[0] + w[1]) / 2.0));
                e.push(g[n - 1] + (g[n - 1] - g[n - 2]) / 2.0);
                e
            }
        }
    }
}

/// One row of `points.parquet`.
#[derive(Debug, Clone)]
pub struct Point {
    pub index: u64,
    pub key: String,
    /// Grid index along each axis.
    pub coords: Vec<usize>,
    pub class: String,
    pub curvature: f64,
    pub curvature_se: f64,
    pub histogram: Vec<u64>,
    /// Where a pruned sweep took a class it did not compute by Monte Carlo (`filled` from
    /// the nearest computed cell, `averaged` from the screen's detector; `boundary`,
    /// `boundary-band` or `unresolved` from a boundary sweep's fill); `None` if computed.
    pub filled: Option<String>,
    /// The detector's verdict on its own class (`confident` of an averaged-dynamics sweep,
    /// docs/averaged.md); `None` where the method gives none (Monte Carlo, moments).
    pub confident: Option<bool>,
}

/// A normalized metric for every point: value and standard error, in point order.
#[derive(Debug, Clone)]
pub struct Quantity {
    pub name: String,
    pub value: Vec<f64>,
    pub se: Vec<f64>,
}

/// The PSD of one quantity at one point, and the linear benchmark's.
#[derive(Debug, Clone)]
pub struct StoredSpectrum {
    pub key: String,
    pub quantity: String,
    pub omega: Vec<f64>,
    pub psd: Vec<f64>,
    pub psd_linear: Vec<f64>,
}

/// A results directory, read.
#[derive(Debug)]
pub struct Sweep {
    pub dir: PathBuf,
    pub name: String,
    pub model: String,
    /// Realizations per point: the largest cap of a sequential sweep.
    pub realizations: u64,
    /// The smallest cap of a sequential sweep's computed points (below `realizations` where a
    /// staged sweep revisits cells at doubled caps).
    pub first_cap: u64,
    /// Whether points stopped sequentially (`realizations_cap`, `stop_reason` columns).
    pub sequential: bool,
    pub axes: Vec<PlotAxis>,
    pub points: Vec<Point>,
    /// Bin edges of `phi_histogram` (rad).
    pub edges: Vec<f64>,
    batch: RecordBatch,
}

fn input(path: &Path, message: impl Into<String>) -> PlotError {
    PlotError::Input { path: path.to_path_buf(), message: message.into() }
}

fn read(path: &Path) -> Result<(RecordBatch, Meta), PlotError> {
    table::read(path).map_err(|e| input(path, format!("{:#}", e.root_cause())))
}

fn floats(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f64>, PlotError> {
    let c = table::column::<Float64Array>(batch, name).map_err(|e| input(path, e.to_string()))?;
    Ok((0..c.len()).map(|i| if c.is_null(i) { f64::NAN } else { c.value(i) }).collect())
}

fn texts(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<String>, PlotError> {
    table::strings(batch, name).map_err(|e| input(path, e.to_string()))
}

impl Sweep {
    /// Read `dir/points.parquet` (written by `ipva run` or `ipva merge`).
    pub fn read(dir: &Path) -> Result<Sweep, PlotError> {
        let path = crate::results::ResultsDir::new(dir).points();
        if !path.exists() {
            return Err(input(&path, "not found; merge the sweep first: ipva merge DIR (or ipva run SPEC)"));
        }
        let (batch, meta) = read(&path)?;
        if batch.num_rows() == 0 {
            return Err(input(&path, "holds no points"));
        }
        let stored =
            StoredSweep::read(&meta, |column| floats(&batch, column, &path).ok()).map_err(|e| input(&path, e))?;
        let mut axes = Vec::new();
        let mut positions = Vec::new();
        for StoredAxis { column, log, fraction_of } in stored.axes {
            let column = &column;
            let (axis, at) = if let Ok(values) = floats(&batch, column, &path) {
                if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                    return Err(input(&path, format!("axis column `{column}` holds {bad}")));
                }
                let scale = if log && values.iter().all(|v| *v > 0.0) { Scale::Log } else { Scale::Linear };
                let at: Vec<f64> = values.iter().map(|v| scale.position(*v)).collect();
                let mut grid = at.clone();
                grid.sort_by(f64::total_cmp);
                grid.dedup();
                (PlotAxis { column: column.clone(), fraction_of, scale, grid }, at)
            } else {
                let names = texts(&batch, column, &path)?;
                let mut order: Vec<String> = Vec::new();
                for n in &names {
                    if !order.contains(n) {
                        order.push(n.clone());
                    }
                }
                let at = names.iter().map(|n| order.iter().position(|o| o == n).unwrap_or(0) as f64).collect();
                let grid = (0..order.len()).map(|i| i as f64).collect();
                (PlotAxis { column: column.clone(), fraction_of, scale: Scale::Category(order), grid }, at)
            };
            axes.push(axis);
            positions.push(at);
        }
        let index = table::column::<UInt64Array>(&batch, "point_index").map_err(|e| input(&path, e.to_string()))?;
        let keys = texts(&batch, "key", &path)?;
        let classes = texts(&batch, "pdf_class", &path)?;
        // A moment-method sweep has a class per point but no curvature or histogram; the
        // averaged detector's has a curvature without a standard error.
        let monte_carlo = batch.schema().column_with_name("phi_histogram").is_some();
        let optional = |name: &str| match monte_carlo || batch.schema().column_with_name(name).is_some() {
            true => floats(&batch, name, &path),
            false => Ok(vec![f64::NAN; batch.num_rows()]),
        };
        let curvature = optional("curvature")?;
        let curvature_se = optional("curvature_se")?;
        let histograms = match monte_carlo {
            true => Some(table::column::<ListArray>(&batch, "phi_histogram").map_err(|e| input(&path, e.to_string()))?),
            false => None,
        };
        let source = texts(&batch, "class_source", &path).ok();
        let confident = table::column::<BooleanArray>(&batch, "confident").ok();
        let mut points = Vec::with_capacity(batch.num_rows());
        for row in 0..batch.num_rows() {
            let coords = axes
                .iter()
                .zip(&positions)
                .map(|(axis, at)| axis.grid.iter().position(|g| *g == at[row]).unwrap_or(0))
                .collect();
            let histogram = match histograms {
                None => Vec::new(),
                Some(h) => h
                    .value(row)
                    .as_any()
                    .downcast_ref::<UInt64Array>()
                    .map(|c| c.values().to_vec())
                    .ok_or_else(|| input(&path, "column `phi_histogram` is not a list of counts"))?,
            };
            points.push(Point {
                index: index.value(row),
                key: keys[row].clone(),
                coords,
                class: classes[row].clone(),
                curvature: curvature[row],
                curvature_se: curvature_se[row],
                histogram,
                filled: source.as_ref().map(|s| s[row].clone()).filter(|s| s != crate::prune::cells::FROM_MONTE_CARLO),
                confident: confident.filter(|c| c.is_valid(row)).map(|c| c.value(row)),
            });
        }
        let bins = points[0].histogram.len();
        let edges = meta
            .get("ipva.histogram")
            .and_then(|h| serde_json::from_str::<serde_json::Value>(h).ok())
            .and_then(|h| serde_json::from_value::<Vec<f64>>(h["edges"].clone()).ok())
            .filter(|e| e.len() == bins + 1)
            .unwrap_or_else(|| {
                let w = 2.0 * std::f64::consts::PI / bins.max(1) as f64;
                (0..=bins).map(|i| -std::f64::consts::PI + i as f64 * w).collect()
            });
        // The caps of the computed points (a pruned sweep's filled cells have none).
        let caps: Option<Vec<u64>> = table::column::<UInt64Array>(&batch, "realizations_cap")
            .ok()
            .map(|c| (0..c.len()).filter(|&i| c.is_valid(i)).map(|i| c.value(i)).collect());
        let cap = caps.as_ref().map(|c| c.iter().copied().max().unwrap_or(0));
        let first_cap = caps.as_ref().and_then(|c| c.iter().copied().min()).unwrap_or(0);
        let realizations =
            cap.unwrap_or_else(|| table::column::<UInt64Array>(&batch, "realizations").map_or(0, |c| c.value(0)));
        Ok(Sweep {
            dir: dir.to_path_buf(),
            name: meta.get("ipva.sweep").cloned().unwrap_or_default(),
            model: meta.get("ipva.model").cloned().unwrap_or_default(),
            realizations,
            first_cap,
            sequential: cap.is_some(),
            axes,
            points,
            edges,
            batch,
        })
    }

    /// Whether any point's curvature has a standard error (Monte Carlo); a detector's has none.
    pub fn has_curvature_se(&self) -> bool {
        self.points.iter().any(|p| p.curvature_se.is_finite())
    }

    /// Whether any point carries the detector's `confident` verdict (an averaged-dynamics sweep).
    pub fn has_confidence(&self) -> bool {
        self.points.iter().any(|p| p.confident.is_some())
    }

    /// A text column of the points, if present.
    pub fn text_column(&self, name: &str) -> Option<Vec<String>> {
        texts(&self.batch, name, &self.dir).ok()
    }

    /// A count column (UInt64) of the points, if present; 0 where null (a cell a pruned
    /// sweep did not compute).
    pub fn counts(&self, name: &str) -> Option<Vec<u64>> {
        let c = table::column::<UInt64Array>(&self.batch, name).ok()?;
        Some((0..c.len()).map(|i| if c.is_null(i) { 0 } else { c.value(i) }).collect())
    }

    /// A boolean column of the points, if present; false where null.
    pub fn flags(&self, name: &str) -> Option<Vec<bool>> {
        let c = table::column::<BooleanArray>(&self.batch, name).ok()?;
        Some((0..c.len()).map(|i| c.is_valid(i) && c.value(i)).collect())
    }

    /// A float column of the points, if present.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        floats(&self.batch, name, &self.dir).ok()
    }

    /// A fixed parameter worth naming in a subtitle: `η = 0.97` when every point shares it.
    pub fn fixed(&self, column: &str) -> Option<String> {
        let values = self.column(column)?;
        let first = *values.first()?;
        (values.iter().all(|v| v.to_bits() == first.to_bits()) && !self.axes.iter().any(|a| a.column == column))
            .then(|| format!("{} = {}", style::symbol(column), style::number(first)))
    }

    /// `sweep · model · η = 0.97 · N realizations per point`, for subtitles.
    pub fn subtitle(&self) -> String {
        let mut parts = vec![format!("sweep {}", self.name), self.model.clone()];
        parts.extend(self.fixed("eta"));
        if self.realizations > 0 && self.sequential {
            parts.push(format!("sequential, {}", self.caps()));
        } else if self.realizations > 0 {
            parts.push(format!("{} realizations per point", self.realizations));
        }
        parts.join(" · ")
    }

    /// A sequential sweep's caps: `at most N realizations per point`, or where a staged sweep
    /// revisited cells at larger caps `at most N–M realizations per point`.
    pub fn caps(&self) -> String {
        if self.first_cap > 0 && self.first_cap < self.realizations {
            format!("at most {}–{} realizations per point", self.first_cap, self.realizations)
        } else {
            format!("at most {} realizations per point", self.realizations)
        }
    }

    /// `d = 0.02, ξₑ = 0.04`: where point `p` sits on the grid.
    pub fn describe(&self, p: &Point) -> String {
        if self.axes.is_empty() {
            return format!("point {}", p.key);
        }
        let parts: Vec<String> = self.axes.iter().zip(&p.coords).map(|(a, &i)| a.describe(i)).collect();
        parts.join(", ")
    }

    /// The points named by `given` (keys or unique key prefixes), in the order given.
    pub fn select_points(&self, given: &[String]) -> Result<Vec<usize>, PlotError> {
        let mut chosen = Vec::new();
        for g in given.iter().map(|g| g.trim()).filter(|g| !g.is_empty()) {
            let wanted = g.to_ascii_lowercase();
            let matches: Vec<usize> =
                (0..self.points.len()).filter(|&i| self.points[i].key.starts_with(&wanted)).collect();
            let examples = || {
                let keys: Vec<&str> = self.points.iter().take(4).map(|p| p.key.as_str()).collect();
                format!("keys of {} look like {} (column `key` of points.parquet)", self.name, keys.join(", "))
            };
            match matches.as_slice() {
                [] => {
                    return Err(PlotError::Points {
                        given: g.to_string(),
                        message: format!("no point has this key; {}", examples()),
                    });
                }
                [i] => {
                    if !chosen.contains(i) {
                        chosen.push(*i)
                    }
                }
                many => {
                    return Err(PlotError::Points {
                        given: g.to_string(),
                        message: format!("{} points have keys starting so; give more digits", many.len()),
                    });
                }
            }
        }
        Ok(chosen)
    }

    /// The normalized performance metrics, read from `surfaces.parquet` where the merge wrote
    /// it (2-D sweeps), else from the `<m>_norm` columns of the points.
    pub fn quantities(&self) -> Result<Vec<Quantity>, PlotError> {
        let path = crate::results::ResultsDir::new(&self.dir).surfaces();
        if self.axes.len() == 2 && path.exists() {
            let (batch, _) = read(&path)?;
            let names = texts(&batch, "quantity", &path)?;
            let rows = table::column::<UInt64Array>(&batch, "point_index").map_err(|e| input(&path, e.to_string()))?;
            let (value, se) = (floats(&batch, "value", &path)?, floats(&batch, "se", &path)?);
            let slot: HashMap<u64, usize> = self.points.iter().enumerate().map(|(i, p)| (p.index, i)).collect();
            let mut out: Vec<Quantity> = Vec::new();
            for r in 0..batch.num_rows() {
                let Some(&i) = slot.get(&rows.value(r)) else {
                    return Err(input(&path, format!("point_index {} is not in points.parquet", rows.value(r))));
                };
                if !out.iter().any(|q| q.name == names[r]) {
                    let n = self.points.len();
                    out.push(Quantity { name: names[r].clone(), value: vec![f64::NAN; n], se: vec![f64::NAN; n] });
                }
                let q = out.iter_mut().find(|q| q.name == names[r]).expect("just added");
                q.value[i] = value[r];
                q.se[i] = se[r];
            }
            return Ok(out);
        }
        let schema = self.batch.schema();
        Ok(maps::surface_quantities(&schema)
            .into_iter()
            .filter_map(|name| {
                let value = self.column(&format!("{name}_norm"))?;
                let se = self.column(&format!("{name}_norm_se")).unwrap_or_else(|| vec![f64::NAN; value.len()]);
                Some(Quantity { name, value, se })
            })
            .collect())
    }

    /// `boundary` per point from `bifurcation_map.parquet` (2-D sweeps).
    pub fn boundary(&self) -> Result<Vec<bool>, PlotError> {
        let path = crate::results::ResultsDir::new(&self.dir).map();
        if !path.exists() {
            return Err(input(&path, "not found; it is written by the merge of a 2-D sweep: ipva merge DIR"));
        }
        let (batch, _) = read(&path)?;
        let rows = table::column::<UInt64Array>(&batch, "point_index").map_err(|e| input(&path, e.to_string()))?;
        let flags = table::column::<BooleanArray>(&batch, "boundary").map_err(|e| input(&path, e.to_string()))?;
        let slot: HashMap<u64, usize> = self.points.iter().enumerate().map(|(i, p)| (p.index, i)).collect();
        let mut boundary = vec![false; self.points.len()];
        for r in 0..batch.num_rows() {
            if let Some(&i) = slot.get(&rows.value(r)) {
                boundary[i] = flags.value(r);
            }
        }
        Ok(boundary)
    }

    /// The WPI class of each point (`wpi_map.parquet` of `ipva wpi SPEC`; `None` where the
    /// detector failed or the β filter dropped it); `None` when the detector was not run.
    pub fn wpi_classes(&self) -> Result<Option<Vec<Option<String>>>, PlotError> {
        let path = crate::results::ResultsDir::new(&self.dir).wpi_map();
        if !path.exists() {
            return Ok(None);
        }
        let (batch, _) = read(&path)?;
        let rows = table::column::<UInt64Array>(&batch, "point_index").map_err(|e| input(&path, e.to_string()))?;
        let class = table::column::<StringArray>(&batch, "wpi_class").map_err(|e| input(&path, e.to_string()))?;
        let slot: HashMap<u64, usize> = self.points.iter().enumerate().map(|(i, p)| (p.index, i)).collect();
        let mut out = vec![None; self.points.len()];
        for r in 0..batch.num_rows() {
            if let Some(&i) = slot.get(&rows.value(r))
                && !class.is_null(r)
            {
                out[i] = Some(class.value(r).to_string());
            }
        }
        Ok(Some(out))
    }

    /// The moment method's limit-point curves (`limit_curves.parquet`, eq. 2.17) as polylines
    /// of (first-axis value, second-axis value); `None` when the sweep traced none.
    pub fn limit_curves(&self) -> Result<Option<Vec<Polyline>>, PlotError> {
        let path = crate::results::ResultsDir::new(&self.dir).limit_curves();
        if !path.exists() {
            return Ok(None);
        }
        let (batch, _) = read(&path)?;
        let curve = table::column::<crate::arrow::array::UInt32Array>(&batch, "curve")
            .map_err(|e| input(&path, e.to_string()))?;
        let (x, y) = (floats(&batch, "x", &path)?, floats(&batch, "y", &path)?);
        let mut out: Vec<Polyline> = Vec::new();
        for r in 0..batch.num_rows() {
            let id = curve.value(r) as usize;
            if out.len() <= id {
                out.resize(id + 1, Vec::new());
            }
            out[id].push((x[r], y[r]));
        }
        Ok(Some(out))
    }

    /// The spectra of `spectra.parquet`, grouped by (quantity, key) in file order; `None`
    /// when the sweep has none.
    pub fn spectra(&self) -> Result<Option<Vec<StoredSpectrum>>, PlotError> {
        let path = crate::results::ResultsDir::new(&self.dir).spectra();
        if !path.exists() {
            return Ok(None);
        }
        let (batch, _) = read(&path)?;
        let keys = texts(&batch, "key", &path)?;
        let quantities = texts(&batch, "quantity", &path)?;
        let omega = floats(&batch, "omega_over_omega0", &path)?;
        let psd = floats(&batch, "psd", &path)?;
        let psd_linear = floats(&batch, "psd_linear", &path).unwrap_or_else(|_| vec![f64::NAN; batch.num_rows()]);
        let mut out: Vec<StoredSpectrum> = Vec::new();
        let mut slot: HashMap<(String, String), usize> = HashMap::new();
        for r in 0..batch.num_rows() {
            let id = (quantities[r].clone(), keys[r].clone());
            let i = *slot.entry(id).or_insert_with(|| {
                out.push(StoredSpectrum {
                    key: keys[r].clone(),
                    quantity: quantities[r].clone(),
                    omega: Vec::new(),
                    psd: Vec::new(),
                    psd_linear: Vec::new(),
                });
                out.len() - 1
            });
            out[i].omega.push(omega[r]);
            out[i].psd.push(psd[r]);
            out[i].psd_linear.push(psd_linear[r]);
        }
        Ok(Some(out))
    }

    /// A default choice of a few points that span the PDF classes: along a 1-D sweep, up to
    /// six evenly spaced points; otherwise the most clearly classed point of each class
    /// present, filled up to four with points spread over the grid.
    pub fn default_points(&self) -> Vec<usize> {
        let n = self.points.len();
        if n <= 6 {
            return (0..n).collect();
        }
        let spread = |k: usize| -> Vec<usize> { (0..k).map(|i| i * (n - 1) / (k - 1).max(1)).collect() };
        if self.axes.len() == 1 {
            return spread(6);
        }
        let mut chosen = Vec::new();
        for class in ["monomodal", "bimodal", "rotation-flat", "undetermined"] {
            let clearest = (0..n).filter(|&i| self.points[i].class == class).max_by(|&a, &b| {
                let z = |p: &Point| (p.curvature / p.curvature_se).abs();
                let (za, zb) = (z(&self.points[a]), z(&self.points[b]));
                za.partial_cmp(&zb).unwrap_or(std::cmp::Ordering::Equal)
            });
            chosen.extend(clearest);
        }
        for i in spread(5) {
            if chosen.len() >= 4 {
                break;
            }
            if !chosen.contains(&i) {
                chosen.push(i);
            }
        }
        chosen.sort_by_key(|&i| self.points[i].index);
        chosen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_enclose_the_grid() {
        let axis = PlotAxis { column: "d".into(), fraction_of: None, scale: Scale::Linear, grid: vec![1.0, 2.0, 4.0] };
        assert_eq!(axis.edges(), vec![0.5, 1.5, 3.0, 5.0]);
    }
}
