//! The look shared by every figure: the embedded font, sizes, colours, axis scales and
//! tick labels, the seed's symbols for parameters and metrics, and a legend drawn in its own
//! strip so that it never covers data.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

pub use super::axes::*;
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
/// A boundary sweep's band cells (inside a crossing's 95 % interval, no class): yellow (Tol's
/// "bright" scheme), hatched, apart from the classes' colours.
pub const BAND: RGBColor = RGBColor(204, 187, 68);

/// The PDF classes in legend order: name, colour (Tol's "bright" scheme), and what the class
/// means, with the seed's region of fig. 3.7a.
pub const CLASSES: [(&str, RGBColor, &str); 4] = [
    ("monomodal", RGBColor(68, 119, 170), "∂²p/∂φ² < 0 at φ = 0 (region II)"),
    ("bimodal", RGBColor(238, 102, 119), "∂²p/∂φ² > 0 (region III)"),
    ("rotation-flat", RGBColor(34, 136, 51), "rotates, p flat at 0 (region I)"),
    ("undetermined", RGBColor(187, 187, 187), "|∂²p/∂φ²| within 3 SE of 0"),
];

/// What a class means where the curvature has no standard error (a detector's sweep): the
/// Monte Carlo wording of [`CLASSES`] but for `undetermined`, which there means no class.
pub fn class_meaning(name: &str, with_se: bool) -> &'static str {
    match CLASSES.iter().find(|c| c.0 == name) {
        Some((_, _, meaning)) if with_se || name != "undetermined" => meaning,
        _ => "the detector gave no class at this point",
    }
}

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
        "road_handling_index" => ("Road-handling index", "RHI / RHIₗ"),
        "theta_dot_ms" => ("Ball-screw mean-square velocity", "⟨θ′²⟩ / ⟨θ′ₗ²⟩"),
        "generator_velocity_ms" => ("Generator mean-square velocity", "⟨(θ′ − φ′)²⟩ / linear"),
        "psi_us_dot_ms" => ("Unsprung-mass mean-square velocity", "⟨ψ′ᵤₛ²⟩ / linear"),
        "tire_deflection_rms" => ("RMS tire deflection", "RMS(ψᵤₛ − Ψᵣ) / linear"),
        other => return (other.replace('_', " "), format!("{other} / linear benchmark")),
    };
    (title.to_string(), symbol.to_string())
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy)]
pub enum Swatch {
    /// A filled square.
    Fill(RGBColor),
    /// A faded, hatched square, as on cells the detector is not confident of.
    Hatch(RGBColor),
    /// A line, solid or dashed, optionally with a marker.
    Line { color: RGBColor, dashed: bool, marker: bool, width: u32 },
    /// A ring, as on boundary cells.
    Ring(RGBColor),
    /// A small dot, as on filled cells of a pruned map.
    Dot(RGBColor),
}

/// Where each legend entry goes (its top-left corner) and how many rows the legend takes:
/// entries on a grid of equal columns, so that their swatches and texts line up from row to
/// row; an entry wider than a column spans as many as it needs. The columns are as many as the
/// widest entry that fits in half the strip allows (at most 4).
fn legend_layout(entries: &[(Swatch, String)], width: u32) -> (Vec<(i32, i32)>, u32) {
    let usable = width.saturating_sub(20).max(1);
    let widths: Vec<u32> = entries.iter().map(|(_, label)| legend_entry_width(label)).collect();
    let widest_short = widths.iter().copied().filter(|w| *w <= usable / 2).max();
    let columns = widest_short.map_or(1, |w| (usable / w.max(1)).clamp(1, 4));
    let column = usable / columns;
    let row_height = (SMALL + 12) as i32;
    let (mut at, mut col, mut row) = (Vec::with_capacity(entries.len()), 0u32, 0u32);
    for w in widths {
        let span = w.div_ceil(column).clamp(1, columns);
        if col > 0 && col + span > columns {
            col = 0;
            row += 1;
        }
        at.push((10 + (col * column) as i32, 6 + row as i32 * row_height));
        col += span;
    }
    (at, row + 1)
}

/// Draw a legend into `area`, entries on aligned columns, wrapping into rows.
pub fn legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &[(Swatch, String)]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (width, _) = area.dim_in_pixel();
    let style = font(SMALL);
    let row_height = SMALL as i32 + 12;
    let (places, _) = legend_layout(entries, width);
    for ((swatch, label), &(x, y)) in entries.iter().zip(&places) {
        let mid = y + row_height / 2 - 3;
        let square = [(x + 4, mid - 9), (x + 34, mid + 9)];
        match *swatch {
            Swatch::Fill(c) => {
                area.draw(&Rectangle::new(square, c.filled()))?;
                area.draw(&Rectangle::new(square, BLACK.stroke_width(1)))?;
            }
            Swatch::Hatch(c) => {
                area.draw(&Rectangle::new(square, faded(c).filled()))?;
                for line in
                    hatch_lines((square[0].0 as f64, square[0].1 as f64), (square[1].0 as f64, square[1].1 as f64))
                {
                    let line: Vec<(i32, i32)> = line.iter().map(|p| (p.0.round() as i32, p.1.round() as i32)).collect();
                    area.draw(&PathElement::new(line, HATCH.stroke_width(1)))?;
                }
                area.draw(&Rectangle::new(square, BLACK.stroke_width(1)))?;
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
    }
    Ok(())
}

/// The width of a legend entry (swatch, gap, text, spacing): one estimate for both the
/// layout and [`legend_height`], so that they wrap alike. DejaVu Sans averages about 0.55 em
/// a character; 0.6 keeps the longest labels inside the picture (the backend's measured
/// width runs short of the drawn one).
fn legend_entry_width(label: &str) -> u32 {
    52 + (label.chars().count() as f64 * SMALL as f64 * 0.6) as u32 + 28
}

/// Height a legend of these entries needs in a strip `width` pixels wide.
pub fn legend_height(entries: &[(Swatch, String)], width: u32) -> u32 {
    legend_layout(entries, width).1 * (SMALL + 12) + 12
}

/// A class colour washed halfway to white: a cell whose class the detector is not confident of.
pub fn faded(c: RGBColor) -> RGBColor {
    let mix = |v: u8| ((v as u16 + 255) / 2) as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// The hatching over a cell the detector is not confident of.
pub const HATCH: RGBColor = RGBColor(60, 60, 60);

/// Diagonal hatch lines across the rectangle from `a` to `b` (any corners, in any coordinates
/// linear in the picture): five lines parallel to its diagonal from (a.x, b.y) to (b.x, a.y).
pub fn hatch_lines(a: (f64, f64), b: (f64, f64)) -> Vec<[(f64, f64); 2]> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    (1..6)
        .map(|k| {
            let s = k as f64 / 3.0;
            if s <= 1.0 {
                [(a.0 + s * dx, a.1), (a.0, a.1 + s * dy)]
            } else {
                [(b.0, a.1 + (s - 1.0) * dy), (a.0 + (s - 1.0) * dx, b.1)]
            }
        })
        .collect()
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
        for m in METRICS {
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

    const METRICS: [&str; 9] = [
        "power_harvested",
        "power_harvested_watts",
        "power_electrical",
        "sprung_acceleration_rms",
        "road_handling_index",
        "theta_dot_ms",
        "generator_velocity_ms",
        "psi_us_dot_ms",
        "tire_deflection_rms",
    ];

    /// A colour bar's label is drawn as plain text: an underscore would show as itself.
    #[test]
    fn metric_symbols_have_no_literal_underscore() {
        for m in METRICS {
            let (title, symbol) = metric(m);
            assert!(!symbol.contains('_') && !title.contains('_'), "{m}: {title} / {symbol}");
        }
    }

    #[test]
    fn legend_columns_line_up_and_wide_entries_span() {
        let entry = |s: &str| (Swatch::Fill(BLACK), s.to_string());
        let entries = [
            entry("monomodal: short"),
            entry("bimodal: a somewhat longer label here"),
            entry("x"),
            entry("rotation-flat: medium text"),
            entry(&"a very long entry ".repeat(6)),
            entry("y"),
        ];
        let (at, rows) = legend_layout(&entries, 1200);
        let columns: Vec<i32> = at.iter().map(|p| p.0).collect();
        // Two columns (the widest short entry fits twice): every entry starts on one of them.
        assert_eq!(columns, vec![10, 600, 10, 600, 10, 10], "{at:?}");
        assert_eq!(rows, 4);
        assert_eq!(legend_height(&entries, 1200), 4 * (SMALL + 12) + 12);
    }

    #[test]
    fn hatch_lines_stay_inside_their_cell() {
        for line in hatch_lines((2.0, 10.0), (4.0, 11.0)) {
            for (x, y) in line {
                assert!((2.0..=4.0).contains(&x) && (10.0..=11.0).contains(&y), "{line:?}");
            }
        }
        assert_eq!(faded(RGBColor(255, 1, 0)), RGBColor(255, 128, 127));
    }

    #[test]
    fn diverging_is_white_in_the_middle_and_clamped() {
        assert_eq!(diverging(0.5), RGBColor(247, 247, 247));
        assert_eq!(diverging(-1.0), RGBColor(5, 48, 97));
        assert_eq!(diverging(f64::NAN), RGBColor(247, 247, 247));
    }
}
