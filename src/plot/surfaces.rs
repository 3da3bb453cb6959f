//! Performance surfaces, each metric normalized by the optimal linear benchmark (eq. 3.33):
//! for a 2-D sweep one heat map per metric with a colour bar centred on 1 and the contour
//! where the metric equals the benchmark (fig. 3.8); for a 1-D sweep the metrics against the
//! axis with error bars, a dashed line at 1 and the class changes marked (fig. 3.4, 5.17–5.19).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::data::{Quantity, Sweep};
use super::map::{cell_edges, cell_frame, cells, class_changes};
use super::style::{self, Frame, Swatch};
use super::{DrawResult, Figure, PlotError};

/// A performance figure.
pub enum SurfaceFigure<'a> {
    Heat { sweep: &'a Sweep, quantity: Quantity },
    Curves { sweep: &'a Sweep, quantities: Vec<Quantity> },
}

pub fn figures(sweep: &Sweep) -> Result<Vec<SurfaceFigure<'_>>, PlotError> {
    let quantities = sweep.quantities()?;
    if quantities.is_empty() {
        return Err(PlotError::NotApplicable("the points have no metrics normalized by a linear benchmark".into()));
    }
    match sweep.axes.len() {
        1 => Ok(vec![SurfaceFigure::Curves { sweep, quantities }]),
        2 => Ok(quantities.into_iter().map(|quantity| SurfaceFigure::Heat { sweep, quantity }).collect()),
        n => Err(PlotError::NotApplicable(format!("performance plots need a 1-D or 2-D sweep; this one has {n} axes"))),
    }
}

impl Figure for SurfaceFigure<'_> {
    fn stem(&self) -> String {
        match self {
            SurfaceFigure::Heat { quantity, .. } => format!("surface_{}", quantity.name),
            SurfaceFigure::Curves { sweep, .. } => format!("performance_vs_{}", sweep.axes[0].column),
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        match self {
            SurfaceFigure::Heat { sweep, quantity } => heat(sweep, quantity, root),
            SurfaceFigure::Curves { sweep, quantities } => curves(sweep, quantities, root),
        }
    }
}

/// Colours that tell above from below 1: blue below, red above, white at 1 when the values
/// straddle it (each side scaled to its extreme); when all values lie on one side, that
/// side's colours span the values, so that the surface's shape still shows.
struct Centred {
    lo: f64,
    hi: f64,
}

impl Centred {
    fn new(values: &[f64]) -> Centred {
        let finite = values.iter().copied().filter(|v| v.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if lo > hi { Centred { lo: 1.0, hi: 1.0 } } else { Centred { lo, hi } }
    }

    fn straddles(&self) -> bool {
        self.lo < 1.0 && self.hi > 1.0
    }

    fn t(&self, v: f64) -> f64 {
        let span = |a: f64, b: f64| {
            if self.hi > self.lo { a + (b - a) * (v - self.lo) / (self.hi - self.lo) } else { (a + b) / 2.0 }
        };
        if self.straddles() {
            if v <= 1.0 { 0.5 * (v - self.lo) / (1.0 - self.lo) } else { 0.5 + 0.5 * (v - 1.0) / (self.hi - 1.0) }
        } else if self.hi <= 1.0 {
            if self.lo == 1.0 { 0.5 } else { span(0.05, 0.42) }
        } else {
            span(0.58, 0.95)
        }
    }

    fn color(&self, v: f64) -> RGBColor {
        if v.is_finite() { style::diverging(self.t(v)) } else { style::LIGHT }
    }
}

fn heat<DB: DrawingBackend>(sweep: &Sweep, q: &Quantity, root: &DrawingArea<DB, Shift>) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (title, symbol) = style::metric(&q.name);
    let subtitle = format!("{} · in each cell: value ± 1 standard error", sweep.subtitle());
    let area = style::titled(root, &format!("{title}, normalized by the optimal linear benchmark"), &subtitle)?;
    let scale = Centred::new(&q.value);
    let mut entries = Vec::new();
    if scale.straddles() {
        entries.push((
            Swatch::Line { color: BLACK, dashed: false, marker: false, width: 3 },
            format!("{symbol} = 1: equal to the benchmark"),
        ));
        entries.push((Swatch::Fill(style::diverging(0.85)), "above the optimal linear benchmark (> 1)".into()));
        entries.push((Swatch::Fill(style::diverging(0.15)), "below it (< 1)".into()));
    } else if scale.hi <= 1.0 {
        entries.push((
            Swatch::Fill(style::diverging(0.15)),
            "every cell at or below the optimal linear benchmark (≤ 1)".into(),
        ));
    } else {
        entries
            .push((Swatch::Fill(style::diverging(0.85)), "every cell above the optimal linear benchmark (> 1)".into()));
    }
    let (w, h) = area.dim_in_pixel();
    let (top, legend) = area.split_vertically(h - style::legend_height(&entries, w));
    let (plot, bar) = top.split_horizontally(w - 230);
    let (x, y) = (&sweep.axes[1], &sweep.axes[0]);
    let (xe, ye) = (x.edges(), y.edges());
    let mut chart = style::chart(&plot, &cell_frame(x), &cell_frame(y), false)?;
    let cells = cells(sweep);
    let small = cells.len() <= 10 && cells.first().is_some_and(|r| r.len() <= 10);
    let value = |cell: &Option<usize>| cell.map_or(f64::NAN, |k| q.value[k]);
    for (i, row) in cells.iter().enumerate() {
        for (j, cell) in row.iter().enumerate() {
            let rect = [(xe[j], ye[i]), (xe[j + 1], ye[i + 1])];
            chart.draw_series(std::iter::once(Rectangle::new(rect, scale.color(value(cell)).filled())))?;
        }
    }
    let grid: Vec<Vec<f64>> = cells.iter().map(|row| row.iter().map(value).collect()).collect();
    if small {
        // Labelled cells: the line at 1 runs along the edges between cells above and below it,
        // so that it never crosses their numbers.
        let straddles = |(i, j): (usize, usize), (k, l): (usize, usize)| {
            let (a, b) = (grid[i][j], grid[k][l]);
            a.is_finite() && b.is_finite() && (a - 1.0) * (b - 1.0) < 0.0
        };
        let edges = cell_edges(&cells, &xe, &ye, straddles);
        chart.draw_series(edges.into_iter().map(|e| PathElement::new(e, BLACK.stroke_width(3))))?;
    } else {
        let segments = contour(&x.grid, &y.grid, &grid, 1.0);
        chart.draw_series(segments.into_iter().map(|s| PathElement::new(s.to_vec(), BLACK.stroke_width(3))))?;
    }
    for (i, row) in cells.iter().enumerate() {
        for (j, cell) in row.iter().enumerate().filter(|_| small) {
            let (v, se) = (value(cell), cell.map_or(f64::NAN, |k| q.se[k]));
            let text = if se.is_finite() { format!("{}\n± {}", short(v, 3), short(se, 2)) } else { short(v, 3) };
            let ink = style::text_on(scale.color(v));
            let lines: Vec<&str> = text.lines().collect();
            // The text shrinks to fit its cell (DejaVu Sans averages about 0.56 em a character).
            let (a, b) = (chart.backend_coord(&(xe[j], ye[i])), chart.backend_coord(&(xe[j + 1], ye[i + 1])));
            let (cell_w, cell_h) = ((b.0 - a.0).abs(), (b.1 - a.1).abs());
            let longest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
            let fit_w = f64::from(cell_w - 8) / (longest * 0.56).max(1.0);
            let fit_h = f64::from(cell_h - 4) / (lines.len() as f64 * 1.3);
            let size = (style::SMALL as f64).min(fit_w).min(fit_h).max(11.0) as u32;
            let style = style::font(size).color(&ink);
            let line_height = size as i32 + 6;
            let centre = (x.grid[j], y.grid[i]);
            for (line, text) in lines.iter().enumerate() {
                let dy = ((line as f64 - (lines.len() - 1) as f64 / 2.0) * line_height as f64) as i32;
                let anchored = style.pos(Pos::new(HPos::Center, VPos::Center));
                chart.draw_series(std::iter::once(
                    EmptyElement::at(centre) + Text::new(text.to_string(), (0, dy), anchored),
                ))?;
            }
        }
    }
    colour_bar(&bar, &scale, &symbol)?;
    style::legend(&legend, &entries)
}

/// `significant` significant digits.
fn short(v: f64, significant: i32) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    let digits = if v == 0.0 { 0 } else { (significant - 1 - v.abs().log10().floor() as i32).clamp(0, 6) as usize };
    format!("{v:.digits$}").replace('-', "−")
}

fn colour_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, scale: &Centred, symbol: &str) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (lo, hi) = style::padded(scale.lo, scale.hi, 0.0);
    let mut ticks = style::linear_ticks(lo, hi, 6);
    if scale.straddles() {
        ticks.retain(|t| (t - 1.0).abs() > 0.06 * (hi - lo));
        ticks.push(1.0);
        ticks.sort_by(f64::total_cmp);
    }
    let y = Frame { lo, hi, ticks, minor: Vec::new(), scale: style::Scale::Linear, label: symbol.to_string() };
    let x = Frame {
        lo: 0.0,
        hi: 1.0,
        ticks: Vec::new(),
        minor: Vec::new(),
        scale: style::Scale::Linear,
        label: String::new(),
    };
    // On two lines, broken before its " / ": the strip is narrow, and on one line the title
    // ran past the picture's right edge.
    let font = style::font(style::SMALL);
    let (w, _) = area.dim_in_pixel();
    let lines: Vec<String> = match symbol.split_once(" / ") {
        Some((top, bottom)) => vec![top.to_string(), format!("/ {bottom}")],
        None => vec![symbol.to_string()],
    };
    let line_height = style::SMALL + 6;
    let (head, body) = area.split_vertically(style::TICK + 18 + line_height * lines.len() as u32);
    let anchored = font.pos(Pos::new(HPos::Center, VPos::Top));
    for (k, line) in lines.iter().enumerate() {
        head.draw(&Text::new(line.clone(), (w as i32 / 2, 8 + (k as u32 * line_height) as i32), anchored.clone()))?;
    }
    let mut chart = ChartBuilder::on(&body)
        .margin_top(4)
        .margin_bottom(style::LABEL as i32 + style::TICK as i32 + 26)
        .margin_left(30)
        .margin_right(10)
        .set_label_area_size(LabelAreaPosition::Right, 80)
        .build_cartesian_2d(style::Ticked::new(x), style::Ticked::new(y))?;
    chart.configure_mesh().disable_mesh().disable_x_axis().label_style(style::font(style::TICK)).draw()?;
    let steps = 240;
    chart.draw_series((0..steps).map(|s| {
        let (a, b) = (lo + (hi - lo) * s as f64 / steps as f64, lo + (hi - lo) * (s + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], scale.color((a + b) / 2.0).filled())
    }))?;
    if scale.straddles() {
        chart.draw_series(std::iter::once(PathElement::new(vec![(0.0, 1.0), (1.0, 1.0)], BLACK.stroke_width(3))))?;
    }
    chart.draw_series(std::iter::once(Rectangle::new([(0.0, lo), (1.0, hi)], BLACK.stroke_width(1))))?;
    Ok(())
}

fn curves<DB: DrawingBackend>(sweep: &Sweep, quantities: &[Quantity], root: &DrawingArea<DB, Shift>) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let area = style::titled(root, "Performance, normalized by the optimal linear benchmark", &sweep.subtitle())?;
    let axis = &sweep.axes[0];
    let mut order: Vec<usize> = (0..sweep.points.len()).collect();
    order.sort_by_key(|&k| sweep.points[k].coords[0]);
    let xs = |k: usize| axis.grid[sweep.points[k].coords[0]];
    let se = |q: &Quantity, k: usize| if q.se[k].is_finite() { q.se[k] } else { 0.0 };
    let (mut lo, mut hi) = (1.0f64, 1.0f64);
    for q in quantities {
        for &k in order.iter().filter(|&&k| q.value[k].is_finite()) {
            lo = lo.min(q.value[k] - se(q, k));
            hi = hi.max(q.value[k] + se(q, k));
        }
    }
    let (lo, hi) = style::padded(lo, hi, 0.06);
    let mut entries: Vec<(Swatch, String)> = quantities
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let (title, symbol) = style::metric(&q.name);
            (
                Swatch::Line { color: style::series(i), dashed: false, marker: true, width: 3 },
                format!("{title}, {symbol}"),
            )
        })
        .collect();
    entries.push((
        Swatch::Line { color: BLACK, dashed: true, marker: false, width: 2 },
        "optimal linear benchmark = 1".into(),
    ));
    let changes = class_changes(sweep);
    if !changes.is_empty() {
        entries.push((
            Swatch::Line { color: style::GREY, dashed: false, marker: false, width: 3 },
            "φ-PDF class changes (P-bifurcation)".into(),
        ));
    }
    entries.push((Swatch::Line { color: BLACK, dashed: false, marker: false, width: 1 }, "± 1 standard error".into()));
    let (w, h) = area.dim_in_pixel();
    let (plot, legend) = area.split_vertically(h - style::legend_height(&entries, w));
    let x = cell_frame(axis);
    let y = Frame::linear(lo, hi, "normalized by the linear benchmark [–]");
    let mut chart = style::chart(&plot, &x, &y, true)?;
    chart.draw_series(
        changes.iter().map(|&at| PathElement::new(vec![(at, y.lo), (at, y.hi)], style::GREY.stroke_width(3))),
    )?;
    chart.draw_series(DashedLineSeries::new(vec![(x.lo, 1.0), (x.hi, 1.0)], 12, 8, BLACK.stroke_width(2)))?;
    for (i, q) in quantities.iter().enumerate() {
        let color = style::series(i);
        let shown: Vec<usize> = order.iter().copied().filter(|&k| q.value[k].is_finite()).collect();
        chart.draw_series(LineSeries::new(shown.iter().map(|&k| (xs(k), q.value[k])), color.stroke_width(3)))?;
        chart.draw_series(shown.iter().map(|&k| {
            ErrorBar::new_vertical(
                xs(k),
                q.value[k] - se(q, k),
                q.value[k],
                q.value[k] + se(q, k),
                color.stroke_width(2),
                10,
            )
        }))?;
        chart.draw_series(shown.iter().map(|&k| Circle::new((xs(k), q.value[k]), 6, color.filled())))?;
    }
    style::legend(&legend, &entries)
}

/// The segments of the level set `f = level` of values `f[i][j]` at (`xs[j]`, `ys[i]`),
/// by marching squares with linear interpolation; squares with a missing corner are skipped.
pub fn contour(xs: &[f64], ys: &[f64], f: &[Vec<f64>], level: f64) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    for i in 0..ys.len().saturating_sub(1) {
        for j in 0..xs.len().saturating_sub(1) {
            let corners = [(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j)];
            let v: Vec<f64> = corners.iter().map(|&(a, b)| f[a][b] - level).collect();
            if v.iter().any(|x| !x.is_finite()) {
                continue;
            }
            let at = |c: usize| (xs[corners[c].1], ys[corners[c].0]);
            let mut cross = Vec::new();
            for e in 0..4 {
                let (a, b) = (e, (e + 1) % 4);
                if (v[a] >= 0.0) != (v[b] >= 0.0) {
                    let t = v[a] / (v[a] - v[b]);
                    let (pa, pb) = (at(a), at(b));
                    cross.push((pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1)));
                }
            }
            match cross.len() {
                2 => out.push([cross[0], cross[1]]),
                4 => {
                    // A saddle: the centre's sign decides which corners the level set cuts off.
                    let centre = v.iter().sum::<f64>() / 4.0;
                    if (centre >= 0.0) == (v[0] >= 0.0) {
                        out.push([cross[0], cross[1]]);
                        out.push([cross[2], cross[3]]);
                    } else {
                        out.push([cross[3], cross[0]]);
                        out.push([cross[1], cross[2]]);
                    }
                }
                _ => {}
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contour_crosses_where_the_surface_meets_the_level() {
        // f = x on a 3 x 3 grid: the level 1 is the vertical line x = 1, through both rows.
        let xs = [0.0, 1.5, 3.0];
        let ys = [0.0, 1.0, 2.0];
        let f: Vec<Vec<f64>> = ys.iter().map(|_| xs.to_vec()).collect();
        let segments = contour(&xs, &ys, &f, 1.0);
        assert_eq!(segments.len(), 2);
        for s in &segments {
            for p in s {
                assert!((p.0 - 1.0).abs() < 1e-12, "{segments:?}");
            }
        }
        assert!(contour(&xs, &ys, &f, 5.0).is_empty());
    }

    #[test]
    fn centred_colours_are_white_at_one_and_span_one_sided_values() {
        let c = Centred::new(&[0.4, 0.8, 1.3]);
        assert_eq!(c.t(1.0), 0.5);
        assert_eq!(c.t(0.4), 0.0);
        assert_eq!(c.t(1.3), 1.0);
        let below = Centred::new(&[0.4, 0.5, f64::NAN]);
        assert!(!below.straddles());
        assert!((below.t(0.4) - 0.05).abs() < 1e-12 && (below.t(0.5) - 0.42).abs() < 1e-12);
        let above = Centred::new(&[1.1, 1.4]);
        assert!(above.t(1.1) > 0.5 && above.t(1.4) < 1.0);
        assert_eq!(Centred::new(&[f64::NAN]).t(1.0), 0.5);
    }
}
