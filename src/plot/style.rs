//! The look shared by every figure: the embedded font, sizes, colours, axis scales and
//! tick labels, the seed's symbols for parameters and metrics, and a legend drawn in its own
//! strip so that it never covers data.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::prelude::*;
use plotters::style::FontStyle;

use super::{DrawResult, PlotError};

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/DejaVuSans-LICENSE.txt`).
pub const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Pixel size of every picture.
pub const SIZE: (u32, u32) = (1200, 800);

pub const TITLE: u32 = 30;
pub const LABEL: u32 = 26;
pub const TICK: u32 = 21;
pub const SMALL: u32 = 19;

/// Register the embedded font under the family plotters uses by default.
pub fn register_font() -> Result<(), PlotError> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

pub fn font(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

/// Paul Tol's "vibrant" scheme: distinct for colour-blind readers, legible on white.
pub const SERIES: [RGBColor; 7] = [
    RGBColor(0, 119, 187),
    RGBColor(204, 51, 17),
    RGBColor(0, 153, 136),
    RGBColor(238, 119, 51),
    RGBColor(51, 187, 238),
    RGBColor(238, 51, 119),
    RGBColor(68, 68, 68),
];

pub fn series(i: usize) -> RGBColor {
    SERIES[i % SERIES.len()]
}

pub const GREY: RGBColor = RGBColor(120, 120, 120);
pub const LIGHT: RGBColor = RGBColor(225, 225, 225);
/// Detector curves drawn over a map (the moment method's limit points): dark, to stand out
/// on every class colour.
pub const CURVE: RGBColor = RGBColor(20, 20, 20);
/// The WPI detector's sign changes over a map: orange, apart from the classes' colours.
pub const WPI: RGBColor = RGBColor(238, 119, 51);

/// The PDF classes in legend order: name, colour (Tol's "bright" scheme), and what the class
/// means, with the seed's region of fig. 3.7a.
pub const CLASSES: [(&str, RGBColor, &str); 4] = [
    ("monomodal", RGBColor(68, 119, 170), "∂²p/∂φ² < 0 at φ = 0 (region II)"),
    ("bimodal", RGBColor(238, 102, 119), "∂²p/∂φ² > 0 (region III)"),
    ("rotation-flat", RGBColor(34, 136, 51), "rotates, p flat at 0 (region I)"),
    ("undetermined", RGBColor(187, 187, 187), "|∂²p/∂φ²| within 3 SE of 0"),
];

/// The colour of a PDF class (grey for an unknown name).
pub fn class_color(class: &str) -> RGBColor {
    CLASSES.iter().find(|c| c.0 == class).map_or(CLASSES[3].1, |c| c.1)
}

/// ColorBrewer RdBu, blue (low) through white to red (high).
const DIVERGING: [(u8, u8, u8); 11] = [
    (5, 48, 97),
    (33, 102, 172),
    (67, 147, 195),
    (146, 197, 222),
    (209, 229, 240),
    (247, 247, 247),
    (253, 219, 199),
    (244, 165, 130),
    (214, 96, 77),
    (178, 24, 43),
    (103, 0, 31),
];

/// The diverging colour at `t` in [0, 1] (0.5 is white).
pub fn diverging(t: f64) -> RGBColor {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.5 };
    let x = t * (DIVERGING.len() - 1) as f64;
    let i = (x.floor() as usize).min(DIVERGING.len() - 2);
    let f = x - i as f64;
    let (a, b) = (DIVERGING[i], DIVERGING[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + f * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black or white text, whichever reads on `background`.
pub fn text_on(background: RGBColor) -> RGBColor {
    let RGBColor(r, g, b) = background;
    let luminance = 0.299 * r as f64 + 0.587 * g as f64 + 0.114 * b as f64;
    if luminance < 110.0 { WHITE } else { BLACK }
}

/// A number in at most four significant digits, without trailing zeros.
pub fn number(v: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor();
    let text = if (-3.0..5.0).contains(&magnitude) {
        let decimals = (3.0 - magnitude).max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    };
    let text = if text.contains('.') && !text.contains('e') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    };
    text.replace('-', "−")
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

/// Symbol and words for a parameter column, after the seed's notation.
fn parameter(column: &str) -> Option<(&'static str, &'static str, &'static str)> {
    Some(match column {
        "eta" => ("η", "pendulum length ratio", "–"),
        "mu_r" => ("μᵣ", "pendulum mass ratio", "–"),
        "mu_g" => ("μ_g", "generator inertia ratio", "–"),
        "mu_p" => ("μₚ", "pendulum inertia ratio", "–"),
        "mu_gear" => ("μ_gear", "planet-gear inertia ratio", "–"),
        "alpha" => ("α", "inertance ratio", "–"),
        "xi" => ("ξ", "mechanical damping ratio", "–"),
        "xi_e" => ("ξₑ", "electrical damping ratio", "–"),
        "xi_f" => ("ξ_f", "friction damping ratio", "–"),
        "xi_p" => ("ξₚ", "pivot damping ratio", "–"),
        "u" => ("u", "mass ratio M_us/M_s", "–"),
        "v" => ("v", "frequency ratio ω_t/ω₀", "–"),
        "d" => ("d", "road noise intensity", "–"),
        "v_c" => ("v_c", "road cutoff frequency", "–"),
        "D" => ("D", "noise intensity", "–"),
        "speed_m_s" => ("V", "driving speed", "m/s"),
        "load_resistance_ohm" => ("R_l", "load resistance", "Ω"),
        "road_class" => ("", "road class", ""),
        "physical_table" => ("", "physical table", ""),
        _ => return None,
    })
}

/// The short symbol of a parameter column (`xi_e` → `ξₑ`), for legends.
pub fn symbol(column: &str) -> String {
    match parameter(column) {
        Some(("", words, _)) => words.to_string(),
        Some((s, _, _)) => s.to_string(),
        None => column.to_string(),
    }
}

/// The axis label of a parameter column, `words symbol [unit]`; for a derived axis
/// (`<key>_fraction`) the fraction of its reference.
pub fn axis_label(column: &str, fraction_of: Option<&str>) -> String {
    if let (Some(key), Some(reference)) = (column.strip_suffix("_fraction"), fraction_of) {
        let of = match reference.strip_prefix(key).and_then(|r| r.strip_prefix('_')) {
            Some(rest) => format!("{},{rest}", symbol(key)),
            None => reference.to_string(),
        };
        let words = parameter(key).map_or(key, |p| p.1);
        return format!("{words} {} / {of} [–]", symbol(key));
    }
    match parameter(column) {
        Some(("", words, _)) => words.to_string(),
        Some((s, words, unit)) => format!("{words} {s} [{unit}]"),
        None => column.to_string(),
    }
}

/// Title and normalized symbol of a metric, after the seed (eq. 3.27–3.35, fig. 2.5).
pub fn metric(name: &str) -> (String, String) {
    let (title, symbol) = match name {
        "power_harvested" => ("Harvested power", "Pₙₗ,ₕ / Pₗ,ₕᵒᵖᵗ"),
        "power_harvested_watts" => ("Harvested power", "Pₙₗ,ₕ / Pₗ,ₕᵒᵖᵗ"),
        "power_electrical" => ("Power into the electrical domain", "Pₙₗ / Pₗᵒᵖᵗ"),
        "sprung_acceleration_rms" => ("RMS sprung-mass acceleration", "RMS aₛ / RMS aₛ,ₗ"),
        "road_handling_index" => ("Road-handling index", "γ_RHI / γ_RHI,l"),
        "theta_dot_ms" => ("Ball-screw mean-square velocity", "⟨θ′²⟩ / ⟨θ′ₗ²⟩"),
        "generator_velocity_ms" => ("Generator mean-square velocity", "⟨(θ′ − φ′)²⟩ / linear"),
        "psi_us_dot_ms" => ("Unsprung-mass mean-square velocity", "⟨ψ′_us²⟩ / linear"),
        "tire_deflection_rms" => ("RMS tire deflection", "RMS(ψ_us − Ψ_r) / linear"),
        other => return (other.replace('_', " "), format!("{other} / linear benchmark")),
    };
    (title.to_string(), symbol.to_string())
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

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy)]
pub enum Swatch {
    /// A filled square.
    Fill(RGBColor),
    /// A line, solid or dashed, optionally with a marker.
    Line { color: RGBColor, dashed: bool, marker: bool, width: u32 },
    /// A ring, as on boundary cells.
    Ring(RGBColor),
    /// A small dot, as on filled cells of a pruned map.
    Dot(RGBColor),
}

/// Draw a legend into `area`, entries flowing left to right and wrapping into rows.
pub fn legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[(Swatch, String)]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (width, _) = area.dim_in_pixel();
    let style = font(SMALL);
    let row_height = SMALL as i32 + 12;
    let (mut x, mut y) = (10i32, 6i32);
    for (swatch, label) in entries {
        let entry_width = legend_entry_width(label) as i32;
        if x > 10 && x + entry_width > width as i32 {
            x = 10;
            y += row_height;
        }
        let mid = y + row_height / 2 - 3;
        match *swatch {
            Swatch::Fill(c) => {
                area.draw(&Rectangle::new([(x + 4, mid - 9), (x + 34, mid + 9)], c.filled()))?;
                area.draw(&Rectangle::new([(x + 4, mid - 9), (x + 34, mid + 9)], BLACK.stroke_width(1)))?;
            }
            Swatch::Line { color, dashed, marker, width } => {
                let stroke = color.stroke_width(width);
                if dashed {
                    for s in [0, 14, 28] {
                        area.draw(&PathElement::new(vec![(x + s, mid), (x + s + 8, mid)], stroke))?;
                    }
                } else {
                    area.draw(&PathElement::new(vec![(x, mid), (x + 38, mid)], stroke))?;
                }
                if marker {
                    area.draw(&Circle::new((x + 19, mid), 5, color.filled()))?;
                }
            }
            Swatch::Ring(c) => {
                area.draw(&Circle::new((x + 19, mid), 7, WHITE.filled()))?;
                area.draw(&Circle::new((x + 19, mid), 7, c.stroke_width(3)))?;
            }
            Swatch::Dot(c) => {
                area.draw(&Circle::new((x + 19, mid), 4, c.filled()))?;
            }
        }
        area.draw(&Text::new(label.clone(), (x + 52, mid - SMALL as i32 / 2 - 1), style.clone()))?;
        x += entry_width;
    }
    Ok(())
}

/// The width of a legend entry (swatch, gap, text, spacing): one estimate for both the
/// layout and [`legend_height`], so that they wrap alike. DejaVu Sans averages about 0.55 em
/// a character; 0.6 keeps the longest labels inside the picture (the measured width of the
/// backend ran short of the drawn one, and "(region I)" was cut off at the right edge).
fn legend_entry_width(label: &str) -> u32 {
    52 + (label.chars().count() as f64 * SMALL as f64 * 0.6) as u32 + 28
}

/// Height a legend of these entries needs in a strip `width` pixels wide.
pub fn legend_height(entries: &[(Swatch, String)], width: u32) -> u32 {
    let row_height = SMALL + 12;
    let (mut x, mut rows) = (10u32, 1u32);
    for (_, label) in entries {
        let w = legend_entry_width(label);
        if x > 10 && x + w > width {
            x = 10;
            rows += 1;
        }
        x += w;
    }
    rows * row_height + 12
}

/// Split off a title (and an optional second line) at the top of `root`; returns the rest.
pub fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    subtitle: &str,
) -> Result<DrawingArea<DB, Shift>, Box<dyn std::error::Error + Send + Sync>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let height = TITLE + 14 + if subtitle.is_empty() { 0 } else { SMALL + 8 };
    let (top, rest) = root.split_vertically(height);
    top.draw(&Text::new(title.to_string(), (16, 8), font(TITLE)))?;
    if !subtitle.is_empty() {
        top.draw(&Text::new(subtitle.to_string(), (18, TITLE as i32 + 14), font(SMALL).color(&GREY)))?;
    }
    Ok(rest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_label_character_is_in_the_embedded_font() {
        use ab_glyph::{Font, FontRef};
        let face = FontRef::try_from_slice(FONT).unwrap();
        let mut texts: Vec<String> = [
            "eta",
            "mu_r",
            "mu_g",
            "mu_p",
            "mu_gear",
            "alpha",
            "xi",
            "xi_e",
            "xi_f",
            "xi_p",
            "u",
            "v",
            "d",
            "v_c",
            "D",
            "speed_m_s",
            "load_resistance_ohm",
        ]
        .iter()
        .map(|c| axis_label(c, None))
        .collect();
        for m in ["power_harvested", "sprung_acceleration_rms", "road_handling_index", "theta_dot_ms"] {
            let (a, b) = metric(m);
            texts.extend([a, b]);
        }
        texts.push(axis_label("xi_e_fraction", Some("xi_e_max")));
        texts.push("∂²p/∂φ² < 0 at φ = 0 · −π/2 · ω/ω₀ · p(φ) [1/rad] · ± · ≈ · ×10⁻³".into());
        for text in &texts {
            for c in text.chars() {
                assert_ne!(face.glyph_id(c).0, 0, "{c:?} (in {text:?}) is not in DejaVu Sans");
            }
        }
    }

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

    #[test]
    fn diverging_is_white_in_the_middle_and_clamped() {
        assert_eq!(diverging(0.5), RGBColor(247, 247, 247));
        assert_eq!(diverging(-1.0), RGBColor(5, 48, 97));
        assert_eq!(diverging(f64::NAN), RGBColor(247, 247, 247));
    }
}
