//! Power spectral densities against ω/ω₀ on log axes (fig. 3.5, 4.10, 4.11): the Monte Carlo
//! PSD of the IPVA (solid) and the exact PSD of its linear benchmark (dashed), one figure per
//! quantity, read from the sweep's `spectra.parquet` (long format: `key`, `quantity`,
//! `omega_over_omega0`, `psd`, `psd_linear`).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::{StoredSpectrum, Sweep};
use super::style::{self, Frame, Swatch};
use super::{DrawResult, Figure, PlotError};

/// At most this many points per figure.
const MAX_CURVES: usize = 6;

/// The spectra of one quantity at some points.
pub struct PsdFigure<'a> {
    sweep: &'a Sweep,
    quantity: String,
    spectra: Vec<StoredSpectrum>,
}

pub fn figures<'a>(sweep: &'a Sweep, selected: &[usize]) -> Result<Vec<PsdFigure<'a>>, PlotError> {
    let Some(all) = sweep.spectra()? else {
        return Err(PlotError::NotApplicable(format!(
            "no spectra in this sweep ({} not found)",
            crate::results::ResultsDir::new(&sweep.dir).spectra().display()
        )));
    };
    if all.is_empty() {
        return Err(PlotError::NotApplicable("no spectra in this sweep (spectra.parquet is empty)".into()));
    }
    let explicit = !selected.is_empty();
    let wanted: Vec<&str> = if explicit { selected.to_vec() } else { sweep.default_points() }
        .into_iter()
        .map(|k| sweep.points[k].key.as_str())
        .collect();
    let mut quantities: Vec<&str> = Vec::new();
    for s in &all {
        if !quantities.contains(&s.quantity.as_str()) {
            quantities.push(&s.quantity);
        }
    }
    let mut figures = Vec::new();
    for quantity in quantities {
        let of: Vec<&StoredSpectrum> = all.iter().filter(|s| s.quantity == quantity).collect();
        let mut chosen: Vec<StoredSpectrum> =
            wanted.iter().filter_map(|k| of.iter().find(|s| s.key == *k)).map(|s| (*s).clone()).collect();
        if !explicit {
            // The default points first, then any other point with spectra.
            for s in &of {
                if chosen.len() < MAX_CURVES && !chosen.iter().any(|c| c.key == s.key) {
                    chosen.push((*s).clone());
                }
            }
        }
        chosen.truncate(MAX_CURVES);
        if !chosen.is_empty() {
            figures.push(PsdFigure { sweep, quantity: quantity.to_string(), spectra: chosen });
        }
    }
    if figures.is_empty() {
        return Err(PlotError::NotApplicable("none of the chosen points has spectra".into()));
    }
    Ok(figures)
}

/// (log10 ω/ω₀, log10 PSD) of the plotted samples.
type Line = Vec<(f64, f64)>;

fn words(quantity: &str) -> String {
    match quantity {
        "generator_velocity" => "the generator velocity θ′ − φ′".into(),
        "sprung_acceleration" => "the sprung-mass acceleration".into(),
        "theta_dot" => "the ball-screw velocity θ′".into(),
        "phi_dot" => "the pendulum velocity φ′".into(),
        other => other.replace('_', " "),
    }
}

impl Figure for PsdFigure<'_> {
    fn stem(&self) -> String {
        format!("psd_{}", self.quantity)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let sweep = self.sweep;
        let title = format!("Power spectral density of {}", words(&self.quantity));
        let area = style::titled(root, &title, &sweep.subtitle())?;
        let logs = |xs: &[f64], ys: &[f64]| -> Line {
            xs.iter()
                .zip(ys)
                .filter(|(x, y)| **x > 0.0 && **y > 0.0 && x.is_finite() && y.is_finite())
                .map(|(x, y)| (x.log10(), y.log10()))
                .collect()
        };
        let lines: Vec<(Line, Line)> =
            self.spectra.iter().map(|s| (logs(&s.omega, &s.psd), logs(&s.omega, &s.psd_linear))).collect();
        let all = lines.iter().flat_map(|(a, b)| a.iter().chain(b));
        let (x0, x1, y0, y1) = all
            .fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |r, p| {
                (r.0.min(p.0), r.1.max(p.0), r.2.min(p.1), r.3.max(p.1))
            });
        let (y0, y1) = style::padded(y0, y1, 0.04);
        let mut entries: Vec<(Swatch, String)> = self
            .spectra
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let name = sweep.points.iter().find(|p| p.key == s.key).map_or(s.key.clone(), |p| sweep.describe(p));
                (Swatch::Line { color: style::series(i), dashed: false, marker: false, width: 3 }, name)
            })
            .collect();
        entries
            .push((Swatch::Line { color: BLACK, dashed: false, marker: false, width: 3 }, "IPVA (Monte Carlo)".into()));
        entries.push((
            Swatch::Line { color: BLACK, dashed: true, marker: false, width: 2 },
            "linear benchmark (exact)".into(),
        ));
        let (w, h) = area.dim_in_pixel();
        let (plot, legend) = area.split_vertically(h - style::legend_height(&entries, w));
        let x = Frame::log(x0, x1, "frequency ω/ω₀ [–]");
        let y = Frame::log(y0, y1, "one-sided PSD");
        let mut chart = style::chart(&plot, &x, &y, true)?;
        for (i, (nonlinear, linear)) in lines.iter().enumerate() {
            let color = style::series(i);
            chart.draw_series(LineSeries::new(nonlinear.iter().copied(), color.stroke_width(3)))?;
            if linear.len() > 1 {
                chart.draw_series(DashedLineSeries::new(linear.iter().copied(), 10, 6, color.stroke_width(2)))?;
            }
        }
        style::legend(&legend, &entries)
    }
}
