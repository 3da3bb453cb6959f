//! `ipva plot` and the plots `ipva run` draws after its merge: the real binary on a tiny 2-D
//! quarter-car sweep and a 1-D sdof sweep; the PNGs decode, have the expected size and are not
//! blank; the SVGs hold their axis labels; a synthetic `spectra.parquet` gives PSD plots; bad
//! input gets a clear error and a plotting failure never costs the merged Parquet.

mod common;

use std::collections::HashSet;
use std::path::Path;

use common::*;
use ipva::io::table::{self, Table};

/// Decode a PNG: (width, height, distinct colours, share of non-white pixels).
fn inspect_png(path: &Path) -> (u32, u32, usize, f64) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let pixels: Vec<[u8; 3]> = buf[..info.buffer_size()].chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let colours: HashSet<[u8; 3]> = pixels.iter().copied().collect();
    let inked = pixels.iter().filter(|p| **p != [255, 255, 255]).count() as f64 / pixels.len() as f64;
    (info.width, info.height, colours.len(), inked)
}

fn assert_picture(path: &Path) {
    let (w, h, colours, inked) = inspect_png(path);
    assert_eq!((w, h), ipva::plot::SIZE, "{}", path.display());
    assert!(colours > 50, "{}: only {colours} colours", path.display());
    assert!(inked > 0.01, "{}: only {:.1} % of pixels drawn", path.display(), 100.0 * inked);
}

fn lines(out: &std::process::Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stdout).lines().map(String::from).collect()
}

#[test]
fn two_dimensional_sweep_gets_map_surfaces_and_pdfs_in_png_and_svg() {
    let dir = temp_dir("plot2d");
    write(&dir, "s.toml", &small_spec("map2d", ""));
    let out = run_ok(&dir, &["run", "s.toml"]);
    let results = dir.join("results/map2d");
    let plots = results.join("plots");
    // `ipva run` drew the default plots (PNG) after its merge.
    let printed = lines(&out);
    for stem in [
        "bifurcation_map",
        "surface_power_harvested",
        "surface_sprung_acceleration_rms",
        "surface_road_handling_index",
        "phi_pdf",
    ] {
        let png = plots.join(format!("{stem}.png"));
        assert!(printed.iter().any(|l| l.ends_with(&format!("{stem}.png"))), "{stem} not printed: {printed:?}");
        assert_picture(&png);
    }
    let out = run_ok(&results, &["plot", ".", "--format", "svg", "--what", "map,surfaces,pdf"]);
    assert_eq!(lines(&out).len(), 5, "{:?}", lines(&out));
    let svg = |stem: &str| std::fs::read_to_string(plots.join(format!("{stem}.svg"))).unwrap();
    let map = svg("bifurcation_map");
    assert!(
        map.contains("<svg") && map.contains("road noise intensity d") && map.contains("electrical damping ratio ξₑ")
    );
    assert!(map.contains("monomodal") && map.contains("class boundary"));
    let power = svg("surface_power_harvested");
    // The colour bar's label, numerator and denominator (the "= 1" contour's legend, which
    // writes them as one, appears only where the surface crosses 1).
    assert!(
        power.contains("<svg")
            && power.contains("Harvested power")
            && power.contains("Pₙₗ,ₕ")
            && power.contains("Pₗ,ₕᵒᵖᵗ")
    );
    let pdf = svg("phi_pdf");
    assert!(pdf.contains("pendulum angle φ [rad]") && pdf.contains("p(φ) [1/rad]"));
    // No temporary file is left behind.
    let names: Vec<String> =
        std::fs::read_dir(&plots).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(names.iter().all(|n| !n.starts_with(".tmp")), "{names:?}");

    // No spectra: `--what psd` says so and fails; `all` skips it with a note.
    let out = run(&results, &["plot", ".", "--what", "psd"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("no spectra in this sweep"), "{}", stderr(&out));

    // Chosen points: by key and by unique prefix; unknown keys are refused by name.
    let points = read(&results.join("points.parquet"));
    let keys =
        points.column_by_name("key").unwrap().as_any().downcast_ref::<ipva::arrow::array::StringArray>().unwrap();
    let chosen = format!("{},{}", keys.value(0), &keys.value(4)[..8]);
    run_ok(&results, &["plot", ".", "--what", "pdf", "--points", &chosen]);
    assert!(std::fs::read_to_string(results.join("plots/phi_pdf.svg")).is_ok());
    let out = run(&results, &["plot", ".", "--what", "pdf", "--points", "ffffffffffff0000"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("--points ffffffffffff0000: no point has this key"), "{}", stderr(&out));

    // Spectra in the long format give one log-log figure per quantity.
    let mut t = Table::default();
    let (mut key, mut quantity, mut omega, mut psd, mut linear) = (vec![], vec![], vec![], vec![], vec![]);
    for k in [keys.value(0), keys.value(8)] {
        for q in ["generator_velocity", "sprung_acceleration"] {
            for i in 0..64 {
                let w = 0.05 * 1.08f64.powi(i);
                key.push(k.to_string());
                quantity.push(q.to_string());
                omega.push(w);
                psd.push(1.0 / ((1.0 - w * w).powi(2) + 0.04 * w * w));
                linear.push(1.0 / ((1.0 - w * w).powi(2) + 0.09 * w * w));
            }
        }
    }
    t.text("key", &key);
    t.text("quantity", &quantity);
    t.f64("omega_over_omega0", "1", omega);
    t.f64("psd", "", psd);
    t.f64("psd_linear", "", linear);
    table::write(&results.join("spectra.parquet"), &t.finish().unwrap(), &Default::default()).unwrap();
    let out = run_ok(&results, &["plot", ".", "--what", "psd", "--format", "png,svg"]);
    assert_eq!(lines(&out).len(), 4, "{:?}", lines(&out));
    assert_picture(&plots.join("psd_generator_velocity.png"));
    let psd = std::fs::read_to_string(plots.join("psd_sprung_acceleration.svg")).unwrap();
    assert!(psd.contains("frequency ω/ω₀") && psd.contains("linear benchmark (exact)"));
}

#[test]
fn one_dimensional_sweep_gets_curvature_and_performance_curves() {
    let dir = temp_dir("plot1d");
    let spec = r#"name = "ch2"
model = "sdof"
[[axis]]
key = "eta"
linear = { start = 0.45, stop = 0.85, num = 5 }
[ensemble]
realizations = 48
t_end = 120.0
burn_in = 20.0
"#;
    write(&dir, "s.toml", spec);
    run_ok(&dir, &["run", "s.toml"]);
    let plots = dir.join("results/ch2/plots");
    for stem in ["bifurcation_curvature", "performance_vs_eta", "phi_pdf"] {
        assert_picture(&plots.join(format!("{stem}.png")));
    }
    run_ok(&dir, &["plot", "results/ch2", "--format", "svg"]);
    let perf = std::fs::read_to_string(plots.join("performance_vs_eta.svg")).unwrap();
    assert!(perf.contains("<svg") && perf.contains("pendulum length ratio η") && perf.contains("⟨θ′²⟩ / ⟨θ′ₗ²⟩"));
    assert!(perf.contains("optimal linear benchmark = 1"));
    let curvature = std::fs::read_to_string(plots.join("bifurcation_curvature.svg")).unwrap();
    assert!(curvature.contains("∂²p/∂φ² at φ = 0 [1/rad³]"));
}

#[test]
fn plotting_failures_are_clear_and_never_cost_the_merged_parquet() {
    let dir = temp_dir("plotbad");
    let out = run(&dir, &["plot", "nowhere"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("points.parquet: not found"), "{}", stderr(&out));

    // A `plots` path that is a file: `ipva merge` still writes the Parquet and only warns.
    write(&dir, "s.toml", &small_spec("blocked", "shards = 2"));
    run_ok(&dir, &["run", "s.toml", "--shard", "0/2"]);
    run_ok(&dir, &["run", "s.toml", "--shard", "1/2"]);
    let results = dir.join("results/blocked");
    std::fs::write(results.join("plots"), "in the way").unwrap();
    let out = run_ok(&dir, &["merge", "results/blocked"]);
    assert!(results.join("points.parquet").exists() && results.join("surfaces.parquet").exists());
    assert!(stderr(&out).contains("warning: plot"), "{}", stderr(&out));
    assert!(stderr(&out).contains("the merged Parquet is complete"), "{}", stderr(&out));
}

/// The ch. 3 class C plane of sweeps/ch3-class-c-eta-xi-averaged.toml on a 4 x 4 grid, by
/// the averaged detector (a second or so).
const AVERAGED_MAP: &str = r#"name = "avg"
model = "quarter-car"
seed = 314
[fixed]
table = "table-3.2"
road_class = "C"
V = 20.0
mu_r = 0.1521
mu_g = 0.0194511
xi = 0.02
alpha = 0.0
mu_gear = 0.0
mu_p = 0.0
xi_f = 0.0
xi_p = 0.0
v_c = 0.0
[[axis]]
key = "eta"
linear = { start = 0.3, stop = 0.95, num = 4 }
[[axis]]
key = "xi_e"
linear = { start = 0.01, stop = 0.15, num = 4 }
[ensemble]
t_end = 600.0
burn_in = 100.0
[method]
kind = "averaged"
"#;

/// An averaged-detector map: the cells the detector is not confident of are faded and
/// hatched on the map and marked in summary.md's points table, which is valid Markdown (as
/// many cells in every row as in its header) and shows the detector's curvature; neither
/// speaks of a standard error, which the detector has none of.
#[test]
fn averaged_map_shows_the_detectors_confidence() {
    let dir = temp_dir("plotavg");
    write(&dir, "avg.toml", AVERAGED_MAP);
    run_ok(&dir, &["run", "avg.toml"]);
    let results = dir.join("results/avg");
    let points = read(&results.join("points.parquet"));
    let confident = points.column_by_name("confident").expect("confident");
    let confident = confident.as_any().downcast_ref::<ipva::arrow::array::BooleanArray>().unwrap();
    let unsure = (0..confident.len()).filter(|&i| !confident.value(i)).count();
    assert!(unsure > 0 && unsure < confident.len(), "the test map has both verdicts: {unsure} of 16 not confident");

    run_ok(&dir, &["report", "results/avg"]);
    let summary = std::fs::read_to_string(results.join("summary.md")).unwrap();
    assert!(!summary.contains("SE"), "{summary}");
    assert!(summary.contains("| command | `ipva run avg.toml` |"), "the default directory: no --out\n{summary}");
    let table: Vec<&str> = summary.split("## Points").nth(1).unwrap().lines().filter(|l| l.starts_with('|')).collect();
    let cells = |l: &str| l.trim().trim_matches('|').split('|').map(|c| c.trim().to_string()).collect::<Vec<_>>();
    let header = cells(table[0]);
    assert_eq!(header[2..5], ["class", "confident", "curvature ∂²p/∂φ²"], "{}", table[0]);
    assert_eq!(table[1].matches("---").count(), header.len(), "delimiter row: {}", table[1]);
    assert_eq!(table.len(), 2 + 16);
    let rows: Vec<Vec<String>> = table[2..].iter().map(|l| cells(l)).collect();
    assert!(rows.iter().all(|r| r.len() == header.len()), "{table:#?}");
    assert_eq!(rows.iter().filter(|r| r[3] == "no").count(), unsure);
    assert_eq!(rows.iter().filter(|r| r[3] == "yes").count(), 16 - unsure);
    let mut shown: Vec<f64> = rows.iter().map(|r| r[4].replace('−', "-").parse().expect("a curvature")).collect();
    let mut stored = floats(&points, "curvature");
    shown.sort_by(f64::total_cmp);
    stored.sort_by(f64::total_cmp);
    for (s, c) in shown.iter().zip(&stored) {
        assert!((s - c).abs() <= 1e-3 * c.abs(), "summary shows {s}, the row holds {c}");
    }

    run_ok(&dir, &["plot", "results/avg", "--format", "svg", "--what", "map"]);
    let map = std::fs::read_to_string(results.join("plots/bifurcation_map.svg")).unwrap();
    assert!(map.contains("not confident") && !map.contains("SE of 0"), "the legend");
    // Five hatch lines over each cell the detector is not confident of, and over the legend's swatch.
    let hatches = map.lines().filter(|l| l.contains("stroke=\"#3C3C3C\"")).count();
    assert_eq!(hatches, 5 * (unsure + 1));
}

/// A 1-D screened sweep (`[prune] method = "screen"`): the cells the averaged detector filled
/// have no Monte Carlo curvature, but the class changes drawn count them, so the curvature
/// plot draws them too, on the zero line, each in its class colour.
#[test]
fn one_dimensional_screened_plot_draws_the_filled_cells() {
    let dir = temp_dir("plotscreen1d");
    let spec = r#"name = "s1"
model = "quarter-car"
seed = 7
[fixed]
eta = 0.97
table = "table-3.3"
d = 0.0305
[[axis]]
key = "xi_e"
linear = { start = 0.02, stop = 0.2, num = 10 }
[ensemble]
realizations = 48
t_end = 150.0
burn_in = 50.0
dt = 0.02
[prune]
method = "screen"
audit = 0.0
band = 1
"#;
    write(&dir, "s.toml", spec);
    run_ok(&dir, &["run", "s.toml"]);
    let points = read(&dir.join("results/s1/points.parquet"));
    let (source, class) = (texts(&points, "class_source"), texts(&points, "pdf_class"));
    let filled: Vec<usize> = (0..source.len()).filter(|&i| source[i] == "averaged").collect();
    assert!(!filled.is_empty() && filled.len() < source.len(), "{source:?}");
    run_ok(&dir, &["plot", "results/s1", "--format", "svg", "--what", "map"]);
    let svg = std::fs::read_to_string(dir.join("results/s1/plots/bifurcation_curvature.svg")).unwrap();
    assert!(svg.contains("class from the averaged detector"), "the legend names the filled cells");
    let markers: Vec<&str> = svg.lines().filter(|l| l.contains("<circle") && l.contains("r=\"9\"")).collect();
    let fills: Vec<&&str> = markers.iter().filter(|l| !l.contains("fill=\"none\"")).collect();
    assert_eq!(fills.len(), filled.len(), "one marker a filled cell: {markers:#?}");
    for i in filled {
        let c = ipva::plot::style::class_color(&class[i]);
        let colour = format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        assert!(fills.iter().any(|l| l.contains(&colour)), "no {} marker ({colour})", class[i]);
    }
}

/// The committed 30 × 30 boundary-strategy map (`[prune] method = "boundary"`), summarized
/// again: its own row with the counts its points' columns give (no Monte Carlo), and the cap
/// range of its computed cells (first cap 1000, revisits at 2000), not one cap.
#[test]
fn a_boundary_sweeps_summary_counts_its_fill_from_the_files() {
    let dir = temp_dir("plot_boundary_summary");
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/ch3-class-f-map-30-boundary");
    let copy = dir.join("b");
    std::fs::create_dir_all(copy.join("plots")).unwrap();
    for entry in std::fs::read_dir(&committed).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, copy.join(path.file_name().unwrap())).unwrap();
        }
    }
    run_ok(&dir, &["report", "b"]);
    let summary = std::fs::read_to_string(copy.join("summary.md")).unwrap();
    let row = summary.lines().find(|l| l.starts_with("| pruned (boundary) |")).unwrap_or_else(|| panic!("{summary}"));
    for part in [
        "345 of 900 cells by Monte Carlo (final rows: coarse 78, refine-2 54, refine-1 121, locate-1 59, locate-2 3, audit 13, audit-2 9, audit-3 6, audit-4 2): 315 before the audit (62 of them revisited",
        "30 by the audit; 554 filled by the boundary (509 by their neighbours' class, 45 by the local surface), 0 in the band",
        "1 unresolved",
        "neighbours' class audit: the boundary's fill agrees with Monte Carlo on 25 of 25",
        "local surface audit: the boundary's fill agrees with Monte Carlo on 5 of 5 audited cells Monte Carlo determined (of 5 audited)",
        "a budget of 343000 realizations",
    ] {
        assert!(row.contains(part), "{part:?} not in {row}");
    }
    assert!(summary.contains("at most 1000–2000 realizations per point"), "{summary}");
    assert!(!summary.contains("mc-refine") && !summary.contains("fixed sweep at the cap"), "{summary}");
}
