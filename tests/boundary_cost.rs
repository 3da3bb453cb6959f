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
//! (`IPVA_COST_GROWTH_SIZES=129` for one row.)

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
    }
}
