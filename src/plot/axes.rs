//! Axes: how a value maps to a drawing position (linear, log10, categories, angles), the
//! ticks and their labels (one precision per axis), a chart's two frames, and the chart itself.

use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::prelude::*;

use super::style::{LABEL, LIGHT, TICK, font};

/// A number in at most four significant digits, without trailing zeros (2 decimals of an
/// exponent below 10⁻³ and from 10⁵).
pub fn number(v: f64) -> String {
    let magnitude = v.abs().log10().floor();
    if v.is_finite() && v != 0.0 && !(-3.0..5.0).contains(&magnitude) {
        return format!("{v:.2e}").replace('-', "−");
    }
    significant(v, 4)
}

/// `10⁻⁵`: a power of ten with a superscript exponent.
pub fn power_of_ten(k: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if k < 0 {
        s.push('⁻');
    }
    for c in k.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// How an axis maps values to drawing positions.
#[derive(Debug, Clone, PartialEq)]
pub enum Scale {
    Linear,
    /// Positions are log10 of the values.
    Log,
    /// Named values (road class, table) at positions 0, 1, 2, ...
    Category(Vec<String>),
    /// An angle in rad, labelled in multiples of π/2.
    Angle,
}

impl Scale {
    pub fn position(&self, v: f64) -> f64 {
        match self {
            Scale::Log => v.log10(),
            _ => v,
        }
    }

    pub fn value(&self, p: f64) -> f64 {
        match self {
            Scale::Log => 10f64.powf(p),
            _ => p,
        }
    }

    /// The tick label at position `p`.
    pub fn label(&self, p: f64) -> String {
        match self {
            Scale::Category(names) => {
                let i = p.round();
                if (p - i).abs() < 1e-6 && i >= 0.0 {
                    names.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            }
            Scale::Angle => {
                let k = (p / std::f64::consts::FRAC_PI_2).round() as i64;
                let sign = if k < 0 { "−" } else { "" };
                match (k.abs(), k.abs() % 2) {
                    (0, _) => "0".into(),
                    (1, _) => format!("{sign}π/2"),
                    (2, _) => format!("{sign}π"),
                    (m, 0) => format!("{sign}{}π", m / 2),
                    (m, _) => format!("{sign}{m}π/2"),
                }
            }
            Scale::Log if (p - p.round()).abs() < 1e-9 && p.round().abs() >= 4.0 => power_of_ten(p.round() as i32),
            _ => number(self.value(p)),
        }
    }

    /// Tick positions in [lo, hi]: the grid itself when it is small, else round values.
    pub fn ticks(&self, lo: f64, hi: f64, grid: &[f64]) -> Vec<f64> {
        if matches!(self, Scale::Category(_)) || (1..=7).contains(&grid.len()) {
            return grid.to_vec();
        }
        let ticks = match self {
            Scale::Log => log_ticks(lo, hi).0,
            _ => linear_ticks(lo, hi, 6),
        };
        if ticks.len() >= 2 { ticks } else { grid.iter().copied().step_by(grid.len().div_ceil(6).max(1)).collect() }
    }
}

/// Round ticks in [lo, hi], about `target` of them: steps of 1, 2 or 5 × 10^k.
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Vec::new();
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let base = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * base).find(|s| *s >= raw).unwrap_or(10.0 * base);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).map(|t| if t.abs() < step * 1e-9 { 0.0 } else { t }).collect()
}

/// Ticks for a log10 axis over positions [lo, hi]: (labelled, minor) positions. Decades, and
/// 2 and 5 times them when fewer than three decades show.
pub fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return (Vec::new(), Vec::new());
    }
    let (mut major, mut minor) = (Vec::new(), Vec::new());
    let dense = hi - lo < 2.5;
    for decade in lo.floor() as i64..=hi.ceil() as i64 {
        for m in 1..10 {
            let p = decade as f64 + (m as f64).log10();
            if p < lo - 1e-9 || p > hi + 1e-9 {
                continue;
            }
            if m == 1 || (dense && (m == 2 || m == 5)) { major.push(p) } else { minor.push(p) }
        }
    }
    (major, minor)
}

/// One axis of a chart: its range and ticks in drawing positions, how to label them, and
/// the axis title.
#[derive(Debug, Clone)]
pub struct Frame {
    pub lo: f64,
    pub hi: f64,
    pub ticks: Vec<f64>,
    pub minor: Vec<f64>,
    pub scale: Scale,
    pub label: String,
}

impl Frame {
    /// A linear axis over [lo, hi] with round ticks.
    pub fn linear(lo: f64, hi: f64, label: impl Into<String>) -> Frame {
        let (lo, hi) = padded(lo, hi, 0.0);
        Frame { lo, hi, ticks: linear_ticks(lo, hi, 6), minor: Vec::new(), scale: Scale::Linear, label: label.into() }
    }

    /// A log10 axis over positions [lo, hi] with decade ticks.
    pub fn log(lo: f64, hi: f64, label: impl Into<String>) -> Frame {
        let (lo, hi) = padded(lo, hi, 0.0);
        let (ticks, minor) = log_ticks(lo, hi);
        Frame { lo, hi, ticks, minor, scale: Scale::Log, label: label.into() }
    }
}

/// [lo, hi] widened by `pad` of its width on each side; a point or empty range made usable.
pub fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let half = (lo.abs() * 0.1).max(0.5);
        return (lo - half, hi + half);
    }
    let w = hi - lo;
    (lo - pad * w, hi + pad * w)
}

/// A float axis that draws exactly the ticks of its [`Frame`] and labels them by its scale,
/// every numeric tick with the same significant digits ([`shared_labels`]).
#[derive(Debug, Clone)]
pub struct Ticked(Frame, Vec<(f64, String)>);

impl Ticked {
    pub fn new(frame: Frame) -> Ticked {
        let labels = shared_labels(&frame.scale, &frame.ticks);
        Ticked(frame, labels)
    }
}

/// A number in `digits` significant digits, without trailing zeros.
pub fn significant(v: f64, digits: usize) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor();
    let text = if (-3.0..5.0).contains(&magnitude) {
        let decimals = (digits as f64 - 1.0 - magnitude).max(0.0) as usize;
        let t = format!("{v:.decimals$}");
        if t.contains('.') { t.trim_end_matches('0').trim_end_matches('.').to_string() } else { t }
    } else {
        format!("{v:.*e}", digits.saturating_sub(1))
    };
    text.replace('-', "−")
}

/// Tick labels of one axis in one precision: the fewest significant digits (1 to 4) that keep
/// the labels distinct and each within 0.5 % of its value, so that a log grid reads
/// 0.02, 0.0585, 0.171, 0.5 rather than 0.02, 0.05848, 0.171, 0.5. Category, angle and
/// power-of-ten labels are left to the scale.
fn shared_labels(scale: &Scale, ticks: &[f64]) -> Vec<(f64, String)> {
    if !matches!(scale, Scale::Linear | Scale::Log) {
        return Vec::new();
    }
    let own = |p: f64| scale.label(p).chars().any(|c| "⁰¹²³⁴⁵⁶⁷⁸⁹⁻".contains(c));
    let numeric: Vec<f64> = ticks.iter().copied().filter(|&p| !own(p)).collect();
    let close = |v: f64, text: &str| {
        let parsed: f64 = text.replace('−', "-").parse().unwrap_or(f64::NAN);
        v == 0.0 || ((parsed - v) / v).abs() < 0.005
    };
    let labels =
        |digits: usize| -> Vec<String> { numeric.iter().map(|&p| significant(scale.value(p), digits)).collect() };
    let digits = (1..=4)
        .find(|&k| {
            let l = labels(k);
            let distinct = l.iter().collect::<std::collections::BTreeSet<_>>().len() == l.len();
            distinct && numeric.iter().zip(&l).all(|(&p, t)| close(scale.value(p), t))
        })
        .unwrap_or(4);
    numeric.iter().copied().zip(labels(digits)).collect()
}

impl Ranged for Ticked {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let (lo, hi) = (self.0.lo, self.0.hi);
        let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
        // Far outside the range (or not a number) is drawn just beyond the edge.
        let t = if t.is_finite() { t.clamp(-1.0, 2.0) } else { 0.5 };
        limit.0 + ((limit.1 - limit.0) as f64 * t).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() { self.0.minor.clone() } else { self.0.ticks.clone() }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.0.lo..self.0.hi
    }
}

impl ValueFormatter<f64> for Ticked {
    fn format_ext(&self, value: &f64) -> String {
        match self.1.iter().find(|(p, _)| (p - value).abs() <= 1e-12 * p.abs().max(1.0)) {
            Some((_, label)) => label.clone(),
            None => self.0.scale.label(*value),
        }
    }
}

/// Drawing coordinates of every chart.
pub type Coords = Cartesian2d<Ticked, Ticked>;

/// A chart on `area` with the two frames; grid lines at the ticks if `grid`.
pub fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x: &Frame,
    y: &Frame,
    grid: bool,
) -> Result<ChartContext<'a, DB, Coords>, Box<dyn std::error::Error + Send + Sync>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .margin_left(10)
        .margin_right(36)
        .margin_top(12)
        .margin_bottom(8)
        .x_label_area_size(LABEL + TICK + 22)
        .y_label_area_size(LABEL + 6 * TICK / 2 + 40)
        .build_cartesian_2d(Ticked::new(x.clone()), Ticked::new(y.clone()))?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x.label.as_str())
        .y_desc(y.label.as_str())
        .axis_desc_style(font(LABEL))
        .label_style(font(TICK))
        .axis_style(BLACK.stroke_width(1))
        .bold_line_style(LIGHT.stroke_width(1))
        .light_line_style(RGBColor(242, 242, 242).stroke_width(1));
    if !grid {
        mesh.disable_mesh();
    }
    mesh.draw()?;
    Ok(chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_ticks_round() {
        assert_eq!(significant(0.058480, 3), "0.0585");
        assert_eq!(significant(2.5e-5, 2), "2.5e−5");
        let log = [0.02f64, 0.05848, 0.171, 0.5].map(f64::log10);
        let labels: Vec<String> = shared_labels(&Scale::Log, &log).into_iter().map(|(_, l)| l).collect();
        assert_eq!(labels, ["0.02", "0.0585", "0.171", "0.5"]);
        let linear: Vec<String> =
            shared_labels(&Scale::Linear, &[0.0, 0.25, 0.5, 1.0]).into_iter().map(|(_, l)| l).collect();
        assert_eq!(linear, ["0", "0.25", "0.5", "1"]);
        assert_eq!(number(0.043089), "0.04309");
        assert_eq!(number(0.2), "0.2");
        assert_eq!(number(-1.5), "−1.5");
        assert_eq!(number(1234.0), "1234");
        assert_eq!(number(2.5e-5), "2.50e−5");
        assert_eq!(linear_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        let (major, minor) = log_ticks(-2.0, 0.0);
        assert_eq!(major.len(), 7, "{major:?}");
        assert_eq!(minor.len(), 12);
        assert_eq!(Scale::Category(vec!["C".into(), "F".into()]).label(1.0), "F");
        assert_eq!(Scale::Log.label(-5.0), "10⁻⁵");
        assert_eq!(Scale::Log.label(-3.0), "0.001");
        assert_eq!(Scale::Log.label(-1.0), "0.1");
        let pi = std::f64::consts::PI;
        let angles: Vec<String> = [-pi, -pi / 2.0, 0.0, pi / 2.0, pi].iter().map(|p| Scale::Angle.label(*p)).collect();
        assert_eq!(angles, ["−π", "−π/2", "0", "π/2", "π"]);
    }
}
