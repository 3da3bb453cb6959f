//! How the boundary strategy's cost grows with the target grid's resolution, on the exact
//! model's plane (`langevin-circle`, κ₁ × κ₂, whose class boundary is the window-fit
//! curvature's zero, `linear::circle::window_fit_boundary`), against uniform sequential maps of
//! the same plane: realizations spent at 17², 33², 65² and 129² cells, the crossings located
//! to half a cell, and every filled or determined cell against its exact class.
//!
//! A measurement (docs/boundary-adaptive.md, "Cost growth"), run by hand; it asserts nothing
//! but that every class either strategy gives is the exact one:
//!
//!     cargo test --release --test boundary_cost -- --ignored --nocapture
//!
//! (`IPVA_COST_GROWTH_SIZES=129` for one row; `IPVA_COST_GROWTH_OUT=DIR` writes the table as
//! `DIR/boundary-cost-growth.csv` and the plot as `DIR/boundary-cost-growth.png`, as in docs/.)

mod common;

use common::*;

/// The plane at `n` × `n` cells (κ₁ from 1 to 5, κ₂ from −3 to 1), sequential ensembles to
/// `cap` realizations (first looks at 64); `prune` empty for the uniform map. The first lattice
/// keeps the physical spacing of 17² at stride 4 (every 0.25 × 4 = 1 in κ).
fn spec(name: &str, n: usize, cap: u64, prune: &str) -> String {
    format!(
        r#"name = "{name}"
model = "langevin-circle"
seed = 11
shards = 4

[[axis]]
key = "kappa_1"
linear = {{ start = 1.0, stop = 5.0, num = {n} }}

[[axis]]
key = "kappa_2"
linear = {{ start = -3.0, stop = 1.0, num = {n} }}

[ensemble]
realizations = {cap}
adaptive = {{ first = 64, z = 3.0 }}
t_end = 100.0
burn_in = 10.0
dt = 0.02
{prune}"#
    )
}

fn boundary_prune(n: usize) -> String {
    format!("\n[prune]\nmethod = \"boundary\"\nstride = {}\nband = 0.5\naudit = 0.05\n", (n - 1) / 4)
}

/// Cells farther than this from the exact boundary (in cells along κ₂) are "off the boundary".
const FAR: f64 = 3.0;

/// What one map cost and how it came out.
#[derive(Debug)]
struct Outcome {
    realizations: u64,
    computed: usize,
    filled: usize,
    band: usize,
    unresolved: usize,
    /// Cells (filled, or determined by Monte Carlo) whose class is not the exact one.
    wrong: usize,
    /// Crossings narrower than the band, and all crossings (boundary maps only).
    narrow: Option<(usize, usize)>,
    /// Realizations of the final Monte Carlo rows farther than [`FAR`] cells from the boundary.
    far: u64,
}

fn run_map(dir: &std::path::Path, name: &str, n: usize, cap: u64, prune: &str) -> Outcome {
    write(dir, &format!("{name}.toml"), &spec(name, n, cap, prune));
    let log = stderr(&run_ok(dir, &["run", &format!("{name}.toml")]));
    let t = read(&dir.join(format!("results/{name}/points.parquet")));
    let class = texts(&t, "pdf_class");
    let source = if t.column_by_name("class_source").is_some() {
        texts(&t, "class_source")
    } else {
        vec!["monte-carlo".to_string(); class.len()]
    };
    let (exact, distance) = circle_plane_exact(n);
    let used = ipva::arrow::array::AsArray::as_primitive::<ipva::arrow::datatypes::UInt64Type>(
        t.column_by_name("realizations").unwrap(),
    )
    .values()
    .to_vec();
    let far = (0..class.len()).filter(|&k| source[k] == "monte-carlo" && distance[k] > FAR).map(|k| used[k]).sum();
    let count = |what: &str| source.iter().filter(|s| *s == what).count();
    let wrong = (0..class.len())
        .filter(|&k| matches!(source[k].as_str(), "boundary" | "boundary-surface" | "monte-carlo"))
        .filter(|&k| class[k] != "undetermined" && class[k] != exact[k])
        .count();
    // The boundary strategy's closing line: "boundary: A of B crossings located to less than
    // 0.5 cells; R realizations spent (budget …)".
    let summary = log.lines().find_map(|l| l.split("boundary: ").nth(1).filter(|s| s.contains("crossings located")));
    let number_before = |s: &str, what: &str| -> u64 {
        let head = &s[..s.find(what).unwrap_or_else(|| panic!("`{what}` in {s}"))];
        head.split_whitespace().last().unwrap().parse().unwrap()
    };
    let (realizations, narrow) = match summary {
        Some(s) => {
            let total = number_before(s, " crossings located") as usize;
            let of = s.split(" of ").next().unwrap().parse().unwrap();
            (number_before(s, " realizations spent"), Some((of, total)))
        }
        None => (used.iter().sum(), None),
    };
    Outcome {
        realizations,
        computed: count("monte-carlo"),
        filled: count("boundary") + count("boundary-surface"),
        band: count("boundary-band"),
        unresolved: count("unresolved"),
        wrong,
        narrow,
        far,
    }
}

/// The table of docs/boundary-adaptive.md ("Cost growth"): both strategies at 17², 33², 65²
/// and 129², cap 1024.
#[test]
#[ignore = "a measurement of several minutes: run by hand with --ignored --nocapture"]
fn cost_growth_measurement() {
    let dir = temp_dir("boundary_cost_growth");
    let cap = 1024;
    println!(
        "| cells | boundary realizations | MC / filled / band / unresolved | crossings < 0.5 cell | wrong | uniform realizations | wrong | boundary / uniform |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    // `IPVA_COST_GROWTH_SIZES=129` runs one row alone.
    let sizes: Vec<usize> = std::env::var("IPVA_COST_GROWTH_SIZES")
        .map(|v| v.split(',').map(|n| n.trim().parse().expect("sizes: odd numbers, comma-separated")).collect())
        .unwrap_or_else(|_| vec![17, 33, 65, 129]);
    let mut rows = Vec::new();
    for n in sizes {
        let b = run_map(&dir, &format!("b{n}"), n, cap, &boundary_prune(n));
        let u = run_map(&dir, &format!("u{n}"), n, cap, "");
        let (narrow, total) = b.narrow.unwrap_or((0, 0));
        println!(
            "| {n}² | {} ({}) | {} / {} / {} / {} | {narrow} of {total} | {} | {} ({}) | {} | {:.3} |",
            b.realizations,
            b.far,
            b.computed,
            b.filled,
            b.band,
            b.unresolved,
            b.wrong,
            u.realizations,
            u.far,
            u.wrong,
            b.realizations as f64 / u.realizations as f64
        );
        assert_eq!(b.wrong + u.wrong, 0, "a class that is not the exact one at {n}²: {b:?} {u:?}");
        rows.push((n, b, u));
    }
    if let Ok(out) = std::env::var("IPVA_COST_GROWTH_OUT") {
        write_cost_growth(std::path::Path::new(&out), &rows);
    }
}

/// The table as CSV and the plot: realizations against cells, both strategies, on log axes,
/// with the slopes of a cost that grows with the boundary's cells (n) and with the area (n²).
fn write_cost_growth(dir: &std::path::Path, rows: &[(usize, Outcome, Outcome)]) {
    let mut csv = String::from(
        "cells_per_side,boundary_realizations,boundary_monte_carlo_cells,boundary_filled,boundary_band,boundary_unresolved,crossings_narrower_than_band,crossings,uniform_realizations,wrong_classes\n",
    );
    for (n, b, u) in rows {
        let (narrow, total) = b.narrow.unwrap_or((0, 0));
        csv.push_str(&format!(
            "{n},{},{},{},{},{},{narrow},{total},{},{}\n",
            b.realizations,
            b.computed,
            b.filled,
            b.band,
            b.unresolved,
            u.realizations,
            b.wrong + u.wrong
        ));
    }
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("boundary-cost-growth.csv"), csv).unwrap();
    let figure = CostFigure {
        cells: rows.iter().map(|r| r.0 as f64).collect(),
        boundary: rows.iter().map(|r| r.1.realizations as f64).collect(),
        uniform: rows.iter().map(|r| r.2.realizations as f64).collect(),
    };
    ipva::plot::style::register_font().unwrap();
    let path = ipva::plot::render(&figure, dir, ipva::plot::Format::Png).unwrap();
    println!("wrote {} and boundary-cost-growth.csv", path.display());
}

struct CostFigure {
    cells: Vec<f64>,
    boundary: Vec<f64>,
    uniform: Vec<f64>,
}

impl ipva::plot::Figure for CostFigure {
    fn stem(&self) -> String {
        "boundary-cost-growth".into()
    }

    fn draw<DB: plotters::prelude::DrawingBackend>(
        &self,
        root: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    ) -> ipva::plot::DrawResult
    where
        DB::ErrorType: 'static,
    {
        use ipva::plot::style::{self, Frame, Swatch};
        use plotters::prelude::*;
        let area = style::titled(
            root,
            "Cost of a class map against its resolution",
            "exact plane (langevin-circle), cap 1,024; boundary strategy without a budget",
        )?;
        let log = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| x.log10()).collect() };
        let (x, boundary, uniform) = (log(&self.cells), log(&self.boundary), log(&self.uniform));
        // The reference slopes through the uniform map's first point: n (the boundary's cells)
        // and n² (the area).
        let along =
            |slope: f64| -> Vec<(f64, f64)> { x.iter().map(|&v| (v, uniform[0] + slope * (v - x[0]))).collect() };
        let lines = [
            (boundary.clone(), style::series(0), false, "boundary strategy"),
            (uniform.clone(), style::series(1), false, "uniform sequential map"),
        ];
        let references = [(along(1.0), "∝ n (the boundary's cells)"), (along(2.0), "∝ n² (the area)")];
        let ys =
            boundary.iter().chain(&uniform).copied().chain(references.iter().flat_map(|r| r.0.iter().map(|p| p.1)));
        let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |r, y| (r.0.min(y), r.1.max(y)));
        let mut entries: Vec<(Swatch, String)> = lines
            .iter()
            .map(|l| (Swatch::Line { color: l.1, dashed: l.2, marker: true, width: 3 }, l.3.to_string()))
            .collect();
        entries.extend(
            references
                .iter()
                .map(|r| (Swatch::Line { color: style::GREY, dashed: true, marker: false, width: 2 }, r.1.to_string())),
        );
        let (w, h) = area.dim_in_pixel();
        let (plot, legend) = area.split_vertically(h - style::legend_height(&entries, w));
        let (x0, x1) = style::padded(x[0], x[x.len() - 1], 0.05);
        let (y0, y1) = style::padded(y0, y1, 0.05);
        let mut chart =
            style::chart(&plot, &Frame::log(x0, x1, "cells per side n"), &Frame::log(y0, y1, "realizations"), true)?;
        for (reference, _) in &references {
            chart.draw_series(DashedLineSeries::new(reference.iter().copied(), 10, 6, style::GREY.stroke_width(2)))?;
        }
        for (ys, color, _, _) in &lines {
            let points: Vec<(f64, f64)> = x.iter().copied().zip(ys.iter().copied()).collect();
            chart.draw_series(LineSeries::new(points.iter().copied(), color.stroke_width(3)))?;
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 6, color.filled())))?;
        }
        style::legend(&legend, &entries)
    }
}
