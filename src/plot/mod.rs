//! Pictures of a finished sweep, drawn from its merged Parquet files with `plotters`.
//!
//! ## Overview
//!
//! [`data`] reads a results directory (`points.parquet`, and where present
//! `bifurcation_map.parquet`, `surfaces.parquet`, `spectra.parquet`) into a [`data::Sweep`];
//! each plot kind turns it into figures; [`render`] draws a figure into an in-memory PNG or SVG
//! and writes it atomically (temporary name, then rename) under `DIR/plots/`:
//!
//! | kind | module | files | what it shows |
//! |---|---|---|---|
//! | `map` | [`map`] | `bifurcation_map` (2-D), `bifurcation_curvature` (1-D) | the φ-PDF class per cell, class boundaries (fig. 3.7a, 4.6); for 1-D the curvature ∂²p/∂φ² at φ = 0 (fig. 3.3a); both with the located boundaries and their 95 % bands ([`boundaries`]) |
//! | `surfaces` | [`surfaces`] | `surface_<quantity>` (2-D), `performance_vs_<axis>` (1-D) | metrics normalized by the optimal linear benchmark, with the level 1 (fig. 3.4, 3.8, 5.17–5.19) |
//! | `pdf` | [`pdf`] | `phi_pdf` | marginal PDFs of φ for chosen points, with their class (fig. 3.3b, 3.7b–d, 5.20) |
//! | `psd` | [`psd`] | `psd_<quantity>` | PSDs against ω/ω₀, nonlinear and linear benchmark, log axes (fig. 3.5) |
//!
//! Text is set in the embedded DejaVu Sans ([`style`]), so no system font or fontconfig is
//! needed at run time.

pub mod axes;
pub mod boundaries;
pub mod data;
pub mod map;
pub mod pdf;
pub mod psd;
pub mod style;
pub mod surfaces;

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

pub use data::Sweep;
pub use style::SIZE;

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// A results file is missing, unreadable or lacks a column the plot needs.
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
    /// `--points` named a key that is not in the sweep, or is ambiguous.
    #[error("--points {given}: {message}")]
    Points { given: String, message: String },
    /// The plot kind does not apply to this sweep (e.g. no spectra, a 3-D grid).
    #[error("{0}")]
    NotApplicable(String),
    /// plotters failed while drawing.
    #[error("drawing {stem}: {message}")]
    Draw { stem: String, message: String },
    /// The picture could not be encoded or written.
    #[error("writing {path}: {message}")]
    Write { path: PathBuf, message: String },
    /// The embedded font could not be loaded (a broken build).
    #[error("the embedded font could not be loaded")]
    Font,
}

/// A plot kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum What {
    Map,
    Surfaces,
    Pdf,
    Psd,
}

impl What {
    pub const ALL: [What; 4] = [What::Map, What::Surfaces, What::Pdf, What::Psd];

    pub fn name(self) -> &'static str {
        match self {
            What::Map => "map",
            What::Surfaces => "surfaces",
            What::Pdf => "pdf",
            What::Psd => "psd",
        }
    }
}

/// A picture format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Svg,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// What to draw, in which formats, and for which points (PDF and PSD plots).
#[derive(Debug, Clone)]
pub struct PlotOptions {
    pub what: Vec<What>,
    pub formats: Vec<Format>,
    /// Point keys (16 hex digits, or a unique prefix); empty: a default choice.
    pub points: Vec<String>,
}

impl Default for PlotOptions {
    /// Every kind that applies, as PNG: what `ipva run` draws after its merge.
    fn default() -> Self {
        PlotOptions { what: What::ALL.to_vec(), formats: vec![Format::Png], points: Vec::new() }
    }
}

/// What a plot run did: files written, kinds skipped (with the reason), kinds that failed.
#[derive(Debug, Default)]
pub struct PlotReport {
    pub written: Vec<PathBuf>,
    pub skipped: Vec<String>,
    pub failed: Vec<PlotError>,
}

/// Draw the requested plots of the results directory `dir` into `dir/plots/`.
///
/// A kind that does not apply is skipped with a note when several kinds are asked for, and
/// is an error when it is the only one. A kind that fails does not stop the others.
pub fn plot_dir(dir: &Path, options: &PlotOptions) -> Result<PlotReport, PlotError> {
    style::register_font()?;
    let sweep = Sweep::read(dir)?;
    let selected = sweep.select_points(&options.points)?;
    let out = crate::results::ResultsDir::new(dir).plots();
    let mut report = PlotReport::default();
    for &what in &options.what {
        let result = match what {
            What::Map => map::figures(&sweep).and_then(|f| render_all(&f, &out, &options.formats)),
            What::Surfaces => surfaces::figures(&sweep).and_then(|f| render_all(&f, &out, &options.formats)),
            What::Pdf => pdf::figures(&sweep, &selected).and_then(|f| render_all(&f, &out, &options.formats)),
            What::Psd => psd::figures(&sweep, &selected).and_then(|f| render_all(&f, &out, &options.formats)),
        };
        match result {
            Ok(paths) => report.written.extend(paths),
            Err(PlotError::NotApplicable(why)) if options.what.len() > 1 => {
                report.skipped.push(format!("{}: {why}", what.name()))
            }
            Err(e) if options.what.len() > 1 => report.failed.push(e),
            Err(e) => return Err(e),
        }
    }
    Ok(report)
}

/// The result of drawing: plotters' errors are boxed, whatever the backend.
pub type DrawResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// One picture: a file stem that says what it shows, and how to draw it on any backend.
pub trait Figure {
    /// The file name without extension, e.g. `bifurcation_map`.
    fn stem(&self) -> String;

    /// Pixel size of the picture.
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

fn render_all<F: Figure>(figures: &[F], dir: &Path, formats: &[Format]) -> Result<Vec<PathBuf>, PlotError> {
    let mut paths = Vec::new();
    for figure in figures {
        for &format in formats {
            paths.push(render(figure, dir, format)?);
        }
    }
    Ok(paths)
}

/// Draw `figure` and write it to `dir/<stem>.<ext>` atomically (a file there with the same
/// bytes is left as it is).
pub fn render<F: Figure>(figure: &F, dir: &Path, format: Format) -> Result<PathBuf, PlotError> {
    let stem = figure.stem();
    let path = dir.join(format!("{stem}.{}", format.extension()));
    let size = figure.size();
    let draw_error = |message: String| PlotError::Draw { stem: stem.clone(), message };
    // plotters asserts on a few degenerate inputs; a picture must never take the process down.
    let drawn = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Result<Vec<u8>, String> {
        match format {
            Format::Png => {
                let mut buffer = vec![255u8; size.0 as usize * size.1 as usize * 3];
                {
                    let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
                    figure.draw(&root).map_err(|e| e.to_string())?;
                    root.present().map_err(|e| e.to_string())?;
                }
                encode_png(&buffer, size).map_err(|e| format!("encoding PNG: {e}"))
            }
            Format::Svg => {
                let mut text = String::new();
                {
                    let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                    figure.draw(&root).map_err(|e| e.to_string())?;
                    root.present().map_err(|e| e.to_string())?;
                }
                Ok(text.into_bytes())
            }
        }
    }));
    let bytes = match drawn {
        Ok(Ok(bytes)) => bytes,
        Ok(Err(message)) => return Err(draw_error(message)),
        Err(panic) => {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "plotters panicked".into());
            return Err(draw_error(message));
        }
    };
    crate::io::atomic::write_if_changed(&path, &bytes)
        .map_err(|e| PlotError::Write { path: path.clone(), message: format!("{e:#}") })?;
    Ok(path)
}

fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Default);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
    }
    Ok(out)
}
