//! Marginal PDFs of the pendulum angle φ, wrapped to [−π, π) (fig. 3.3b, 3.7b–d, 5.20): the
//! histogram of each chosen point as a density, overlaid, with the point's class in the legend
//! and in the curve's colour (the map's colour of that class; a second point of one class
//! darker and dashed, a third darker still).

use std::f64::consts::{FRAC_PI_2, PI};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::Sweep;
use super::style::{self, Frame, Scale, Swatch};
use super::{DrawResult, Figure, PlotError};

/// The φ PDFs of some points of a sweep.
pub struct PdfFigure<'a> {
    sweep: &'a Sweep,
    chosen: Vec<usize>,
}

/// The figure for `selected` points, or a default choice spanning the classes.
pub fn figures<'a>(sweep: &'a Sweep, selected: &[usize]) -> Result<Vec<PdfFigure<'a>>, PlotError> {
    if sweep.points.iter().all(|p| p.histogram.is_empty()) {
        return Err(PlotError::NotApplicable("no φ histograms (the sweep was not evaluated by Monte Carlo)".into()));
    }
    let chosen = if selected.is_empty() { sweep.default_points() } else { selected.to_vec() };
    if chosen.is_empty() {
        return Err(PlotError::NotApplicable("no points to draw".into()));
    }
    Ok(vec![PdfFigure { sweep, chosen }])
}

/// How the `i`-th of `classes` is drawn: the map's colour of its class, darker and dashed
/// for each earlier curve of the same class.
pub fn curve_style(classes: &[&str], i: usize) -> (RGBColor, bool) {
    let before = classes[..i].iter().filter(|c| **c == classes[i]).count();
    let RGBColor(r, g, b) = style::class_color(classes[i]);
    let dark = 0.72f64.powi(before as i32);
    let shade = |v: u8| (v as f64 * dark).round() as u8;
    (RGBColor(shade(r), shade(g), shade(b)), before % 2 == 1)
}

/// (φ, p(φ)) at the bin centres.
type Curve = Vec<(f64, f64)>;

/// Bin centres and densities (1/rad) of a histogram with bin `edges`; `None` without samples.
pub fn density(counts: &[u64], edges: &[f64]) -> Option<Curve> {
    let total: u64 = counts.iter().sum();
    if total == 0 || edges.len() != counts.len() + 1 {
        return None;
    }
    Some(
        counts
            .iter()
            .enumerate()
            .map(|(b, &c)| {
                let width = edges[b + 1] - edges[b];
                ((edges[b] + edges[b + 1]) / 2.0, c as f64 / (total as f64 * width))
            })
            .collect(),
    )
}

impl Figure for PdfFigure<'_> {
    fn stem(&self) -> String {
        "phi_pdf".into()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let sweep = self.sweep;
        let area = style::titled(root, "Marginal PDF of the pendulum angle φ, wrapped to [−π, π)", &sweep.subtitle())?;
        let curves: Vec<(usize, Option<Curve>)> =
            self.chosen.iter().map(|&k| (k, density(&sweep.points[k].histogram, &sweep.edges))).collect();
        let top = curves.iter().filter_map(|(_, c)| c.as_ref()).flatten().map(|p| p.1).fold(0.0, f64::max);
        let classes: Vec<&str> = self.chosen.iter().map(|&k| sweep.points[k].class.as_str()).collect();
        let entries: Vec<(Swatch, String)> = curves
            .iter()
            .enumerate()
            .map(|(i, (k, c))| {
                let p = &sweep.points[*k];
                let note = if c.is_some() { "" } else { " (no samples)" };
                let (color, dashed) = curve_style(&classes, i);
                let swatch = Swatch::Line { color, dashed, marker: false, width: 3 };
                (swatch, format!("{} · {}{note}", sweep.describe(p), p.class))
            })
            .collect();
        let (w, h) = area.dim_in_pixel();
        let (plot, legend) = area.split_vertically(h - style::legend_height(&entries, w));
        let x = Frame {
            lo: -PI,
            hi: PI,
            ticks: (-2..=2).map(|k| k as f64 * FRAC_PI_2).collect(),
            minor: Vec::new(),
            scale: Scale::Angle,
            label: "pendulum angle φ [rad]".into(),
        };
        let y = Frame::linear(0.0, if top > 0.0 { top * 1.06 } else { 1.0 }, "p(φ) [1/rad]");
        let mut chart = style::chart(&plot, &x, &y, true)?;
        for (i, (_, curve)) in curves.iter().enumerate() {
            let (color, dashed) = curve_style(&classes, i);
            match curve {
                Some(points) if dashed => {
                    chart.draw_series(DashedLineSeries::new(points.iter().copied(), 12, 7, color.stroke_width(3)))?;
                }
                Some(points) => {
                    chart.draw_series(LineSeries::new(points.iter().copied(), color.stroke_width(3)))?;
                }
                None => {}
            }
        }
        style::legend(&legend, &entries)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The map's colour for each class (bimodal red, monomodal blue), on both figures; a
    /// second curve of one class is told apart, darker and dashed.
    #[test]
    fn curves_take_their_class_colour_from_the_map() {
        let classes = ["bimodal", "monomodal", "bimodal", "rotation-flat"];
        assert_eq!(curve_style(&classes, 0), (style::class_color("bimodal"), false));
        assert_eq!(curve_style(&classes, 1), (style::class_color("monomodal"), false));
        assert_eq!(curve_style(&classes, 3), (style::class_color("rotation-flat"), false));
        let (second, dashed) = curve_style(&classes, 2);
        assert!(dashed && second != style::class_color("bimodal"));
        assert_eq!(style::class_color("bimodal"), style::CLASSES[1].1);
    }

    #[test]
    fn density_integrates_to_one() {
        let edges: Vec<f64> = (0..=4).map(|i| -PI + i as f64 * PI / 2.0).collect();
        let d = density(&[1, 3, 3, 1], &edges).unwrap();
        let integral: f64 = d.iter().map(|p| p.1 * FRAC_PI_2).sum();
        assert!((integral - 1.0).abs() < 1e-12);
        assert!(density(&[0, 0, 0, 0], &edges).is_none());
        assert!(density(&[1, 2], &edges).is_none());
    }
}
