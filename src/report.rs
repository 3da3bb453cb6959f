//! `summary.md` of a merged sweep (`ipva report DIR`): provenance, the headline numbers with
//! their standard errors (the best harvested power, normalized power, ride comfort and road
//! handling against the optimal linear benchmark), where the PDF class changes and where the
//! curvature crosses zero with its 95 % interval (the P-bifurcation, fig. 2.2, 3.4, 3.7a; from
//! `boundaries.parquet`) and a table of every point of a 1-D sweep.
//!
//! Everything is read back from the Parquet the sweep wrote, so the summary can only say what
//! the files hold.

use std::fmt::Write as _;
use std::path::Path;

use crate::arrow::array::Array as _;

use crate::io::table;
use crate::plot::data::Sweep;
use crate::plot::style;

/// Why no summary could be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// Reading the points failed.
    #[error("{}", crate::io::error_chain(.0.as_ref()))]
    Io(crate::io::Cause),
}

/// A lower layer's error as [`ReportError::Io`].
fn io(e: impl Into<crate::io::Cause>) -> ReportError {
    ReportError::Io(e.into())
}

/// A headline quantity: its column, what it means, and whether more is better.
struct Headline {
    column: &'static str,
    meaning: &'static str,
    larger_is_better: bool,
}

const HEADLINES: [Headline; 7] = [
    Headline { column: "power_harvested_watts", meaning: "harvested power [W]", larger_is_better: true },
    Headline { column: "power_harvested_norm", meaning: "harvested power / optimal linear", larger_is_better: true },
    Headline {
        column: "power_electrical_norm",
        meaning: "power into the electrical domain / optimal linear",
        larger_is_better: true,
    },
    Headline { column: "efficiency", meaning: "generator efficiency (eq. 3.29)", larger_is_better: true },
    Headline {
        column: "sprung_acceleration_rms_norm",
        meaning: "RMS sprung acceleration / optimal linear (ride comfort)",
        larger_is_better: false,
    },
    Headline {
        column: "road_handling_index_norm",
        meaning: "road-handling index / optimal linear",
        larger_is_better: false,
    },
    Headline {
        column: "theta_dot_ms_norm", meaning: "⟨θ'²⟩ / locked linear (ch. 2, 4)", larger_is_better: false
    },
];

fn fmt_se(value: f64, se: f64) -> String {
    if !value.is_finite() {
        return "–".into();
    }
    if !se.is_finite() || se == 0.0 {
        return style::number(value);
    }
    // Two significant digits of the SE decide the digits of the value.
    let digits = (-(se.abs().log10().floor()) + 1.0).clamp(0.0, 12.0) as usize;
    format!("{value:.digits$} ± {se:.digits$}")
}

/// The markdown summary of the merged sweep in `dir`.
pub fn summary(dir: &Path) -> Result<String, ReportError> {
    let sweep = Sweep::read(dir)?;
    let (batch, meta) = table::read(&crate::results::ResultsDir::new(dir).points()).map_err(io)?;
    let get = |k: &str| meta.get(k).cloned().unwrap_or_else(|| "?".into());
    let stored = crate::results::stored::StoredSweep::read(&meta, |_| None).ok();
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(w, "# {} — summary\n", sweep.name);
    if let Some(d) = stored.and_then(|s| s.description) {
        let _ = writeln!(w, "{d}\n");
    }
    let _ = writeln!(w, "| | |\n|---|---|");
    let _ = writeln!(w, "| model | {} |", sweep.model);
    let _ = writeln!(w, "| points | {} |", sweep.points.len());
    let method =
        sweep.text_column("method").and_then(|m| m.into_iter().find(|m| !m.is_empty())).unwrap_or("monte-carlo".into());
    let _ = writeln!(w, "| method | {method} |");
    if method == "monte-carlo" {
        // From the first computed cell (a pruned sweep's filled cells carry no settings).
        let setting = |c: &str| {
            sweep.column(c).and_then(|v| v.into_iter().find(|x| x.is_finite())).map_or("?".into(), style::number)
        };
        let scheme =
            sweep.text_column("scheme").and_then(|s| s.into_iter().find(|s| !s.is_empty())).unwrap_or_default();
        let caps = if sweep.sequential {
            format!("sequential, {}", sweep.caps())
        } else {
            format!("{} realizations per point", sweep.realizations)
        };
        let _ = writeln!(
            w,
            "| ensemble | {caps}, {scheme}, dt = {}, t_end = {}, burn-in = {} |",
            setting("dt"),
            setting("t_end"),
            setting("burn_in")
        );
        let boundary = boundary_settings(dir, &sweep);
        sequential(w, &sweep, boundary.is_some());
        match &boundary {
            Some(settings) => boundary_fill(w, &sweep, settings),
            None => pruned(w, &batch, &sweep),
        }
    }
    non_finite(w, &batch, &sweep);
    let _ = writeln!(w, "| spec | `{}` (hash {}) |", get("ipva.spec_file"), get("ipva.spec_hash"));
    let _ = writeln!(w, "| engine | ipva {} at commit {} |", get("ipva.engine_version"), get("ipva.git_commit"));
    // A SLURM run records the submissions that made it; a local one is `ipva run SPEC`.
    let commands = crate::slurm::recorded_commands(dir);
    let command = if commands.is_empty() {
        // A directory not named after its sweep was a run's --out (the default is results/NAME).
        let out = match dir.file_name().is_some_and(|n| n.to_string_lossy() == sweep.name.as_str()) {
            true => String::new(),
            false => format!(" --out {}", dir.display()),
        };
        format!("`ipva run {}{out}`", get("ipva.spec_file"))
    } else {
        commands.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(", then ")
    };
    let _ = writeln!(w, "| command | {command} |\n");

    headlines(w, &sweep);
    bifurcation(w, &sweep)?;
    detectors(w, &sweep, dir)?;
    if sweep.axes.len() == 1 || sweep.points.len() <= 30 {
        point_table(w, &sweep);
    }
    Ok(out)
}

/// A sequential sweep: how many points stopped for which reason, and the realizations spent
/// against a fixed sweep at the cap; for a boundary sweep, whose revisits replace a cell's row
/// (and whose budget its own row compares with), the realizations of the final rows.
fn sequential(w: &mut String, sweep: &Sweep, boundary: bool) {
    let (Some(reasons), Some(used), Some(caps)) =
        (sweep.text_column("stop_reason"), sweep.counts("realizations_used"), sweep.counts("realizations_cap"))
    else {
        return;
    };
    let counts: Vec<String> = crate::ensemble::sequential::StopReason::ALL
        .iter()
        .map(|r| (r.name(), reasons.iter().filter(|s| s.as_str() == r.name()).count()))
        .filter(|(_, n)| *n > 0)
        .map(|(name, n)| format!("{n} {name}"))
        .collect();
    let spent = used.iter().sum::<u64>();
    if boundary {
        let _ = writeln!(
            w,
            "| sequential | stopped: {}; {spent} realizations in the cells' final rows (a revisited cell's earlier rows are not kept) |",
            counts.join(", ")
        );
        return;
    }
    // Against every cell at the cap, also those a pruned sweep did not compute (cap 0 there).
    let cap = caps.iter().copied().max().unwrap_or(0);
    let fixed = cap * caps.len() as u64;
    let _ = writeln!(
        w,
        "| sequential | stopped: {}; {spent} realizations spent, {:.1} % of a fixed sweep at the cap ({fixed}) |",
        counts.join(", "),
        100.0 * spent as f64 / fixed.max(1) as f64
    );
}

/// A pruned sweep: how many cells Monte Carlo computed and where the others' classes come
/// from; for a screened one, why each Monte Carlo cell was chosen and the audit.
fn pruned(w: &mut String, batch: &crate::arrow::record_batch::RecordBatch, sweep: &Sweep) {
    use crate::prune::cells::{FILLED, FROM_AVERAGED, FROM_MONTE_CARLO};
    let Some(source) = sweep.text_column("class_source") else { return };
    let count = |what: &str| source.iter().filter(|s| s.as_str() == what).count();
    let computed = count(FROM_MONTE_CARLO);
    let Some(reasons) = sweep.text_column("screen_reason") else {
        let _ = writeln!(
            w,
            "| pruned (mc-refine) | {computed} of {} cells by Monte Carlo; {} filled from the nearest computed cell |",
            source.len(),
            count(FILLED)
        );
        return;
    };
    let why: Vec<String> = crate::prune::screen::ScreenReason::ALL
        .iter()
        .map(|r| format!("{} {}", reasons.iter().filter(|s| s.as_str() == r.name()).count(), r.name()))
        .collect();
    let audit = crate::prune::screen::Audit::of(batch).map(|a| a.describe()).unwrap_or_default();
    let _ = writeln!(
        w,
        "| pruned (screen) | {computed} of {} cells by Monte Carlo ({}); {} from the averaged detector; {audit} |",
        source.len(),
        why.join(", "),
        count(FROM_AVERAGED)
    );
}

/// The `[prune] method = "boundary"` settings of the sweep in `dir`, from its stored spec,
/// when its cells were filled by the boundary strategy.
fn boundary_settings(dir: &Path, sweep: &Sweep) -> Option<crate::prune::boundary::Boundary> {
    use crate::prune::boundary::{BAND, UNRESOLVED, is_filled};
    let source = sweep.text_column("class_source")?;
    if !source.iter().any(|s| is_filled(s) || [BAND, UNRESOLVED].contains(&s.as_str())) {
        return None;
    }
    match crate::results::stored_plan(dir).ok()?.prune? {
        crate::sweep_spec::prune::Prune::Boundary(b) => Some(b),
        _ => None,
    }
}

/// A boundary sweep (docs/boundary-adaptive.md): the cells by Monte Carlo (before the audit,
/// revisited at a larger cap, by the audit), those filled by the boundary (by their
/// neighbours' class, by the local surface), in the band and unresolved, each rule's audit,
/// and the realizations against the budget; all read from the points' `class_source`,
/// `boundary_class`, `boundary_source`, `boundary_audit` and cap columns.
fn boundary_fill(w: &mut String, sweep: &Sweep, settings: &crate::prune::boundary::Boundary) {
    use crate::prune::boundary::{BAND, FILL_RULES, FROM_BOUNDARY, FROM_SURFACE, UNRESOLVED};
    use crate::prune::cells::FROM_MONTE_CARLO;
    let (Some(source), Some(before), Some(caps), Some(used)) = (
        sweep.text_column("class_source"),
        sweep.text_column("boundary_class"),
        sweep.counts("realizations_cap"),
        sweep.counts("realizations_used"),
    ) else {
        return;
    };
    let audited: Vec<bool> = sweep.flags("boundary_audit").unwrap_or_else(|| vec![false; source.len()]);
    // Results written before the local surface have no `boundary_source`: their fill had the
    // neighbours' rule only.
    let rule = sweep.text_column("boundary_source").unwrap_or_else(|| {
        source.iter().zip(&audited).map(|(s, &a)| if a { FROM_BOUNDARY.to_string() } else { s.clone() }).collect()
    });
    let count = |what: &str| source.iter().filter(|s| s.as_str() == what).count();
    let computed = count(FROM_MONTE_CARLO);
    let audits = audited.iter().filter(|&&a| a).count();
    let revisited = caps.iter().filter(|&&c| c > settings.start).count();
    let mut audit = [crate::prune::screen::Audit::default(), crate::prune::screen::Audit::default()];
    for (k, p) in sweep.points.iter().enumerate() {
        if let Some(r) = FILL_RULES.iter().position(|&s| s == rule[k]) {
            audit[r].tally(audited[k].then_some(p.class.as_str()), &before[k]);
        }
    }
    let stages = stage_counts(sweep.text_column("boundary_stage"));
    let _ = writeln!(
        w,
        "| pruned (boundary) | {computed} of {} cells by Monte Carlo{stages}: {} before the audit ({revisited} of them revisited, at caps up to {}; first cap {}), {audits} by the audit; {} filled by the boundary ({} by their neighbours' class, {} by the local surface), {} in the band (inside a crossing's 95 % interval, no class), {} unresolved; neighbours' class {}; local surface {}; a budget of {} realizations over every stage's rows, superseded ones too (the final rows hold {}; the merge's log has the total spent) |",
        source.len(),
        computed - audits,
        caps.iter().copied().max().unwrap_or(0),
        settings.start,
        count(FROM_BOUNDARY) + count(FROM_SURFACE),
        count(FROM_BOUNDARY),
        count(FROM_SURFACE),
        count(BAND),
        count(UNRESOLVED),
        crate::prune::boundary::describe_audit(&audit[0]),
        crate::prune::boundary::describe_audit(&audit[1]),
        settings.budget,
        used.iter().sum::<u64>()
    );
}

/// The Monte Carlo cells by the stage of their final row (`boundary_stage`), in the stages'
/// order: " (final rows: coarse 196, refine-4 125, …)"; empty for results written before the
/// column. A cell without Monte Carlo has an empty (null) stage.
fn stage_counts(stage: Option<Vec<String>>) -> String {
    let Some(stage) = stage else { return String::new() };
    let order = |name: &str| -> (u8, i64) {
        let number = |p: &str| name.strip_prefix(p).and_then(|n| n.parse::<i64>().ok());
        if let Some(round) = crate::prune::boundary::audit_round(name) {
            return (3, round as i64);
        }
        match name {
            "coarse" => (0, 0),
            _ if number("refine-").is_some() => (1, -number("refine-").unwrap_or(0)),
            _ if number("locate-").is_some() => (2, number("locate-").unwrap_or(0)),
            _ => (4, 0),
        }
    };
    let mut counts: std::collections::BTreeMap<((u8, i64), String), usize> = std::collections::BTreeMap::new();
    for name in stage.iter().filter(|s| !s.is_empty()) {
        *counts.entry((order(name), name.clone())).or_insert(0) += 1;
    }
    if counts.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = counts.iter().map(|((_, name), n)| format!("{name} {n}")).collect();
    format!(" (final rows: {})", parts.join(", "))
}

/// A row naming the non-finite realizations excluded from the statistics, where there are
/// any: how many, at how many points, and the worst point.
fn non_finite(w: &mut String, batch: &crate::arrow::record_batch::RecordBatch, sweep: &Sweep) {
    let counts = crate::results::NonFinite::of_batch(batch);
    if counts.realizations == 0 {
        return;
    }
    let column =
        |name: &str| table::column::<crate::arrow::array::UInt64Array>(batch, name).map(|c| c.values().to_vec());
    let (Ok(nf), Ok(total)) = (column("non_finite"), column("realizations")) else { return };
    let worst = (0..nf.len()).max_by_key(|&k| nf[k]).unwrap_or(0);
    let at = if worst < sweep.points.len() { format!(" at {}", describe(sweep, worst)) } else { String::new() };
    let _ = writeln!(
        w,
        "| non-finite realizations | {} of {} excluded from the statistics, at {} of {} points (most: {} of {}{at}) |",
        counts.realizations, counts.total, counts.points, counts.of_points, nf[worst], total[worst]
    );
}

fn describe(sweep: &Sweep, k: usize) -> String {
    let p = &sweep.points[k];
    sweep.axes.iter().zip(&p.coords).map(|(a, &c)| a.describe(c)).collect::<Vec<_>>().join(", ")
}

fn headlines(w: &mut String, sweep: &Sweep) {
    let mut rows = Vec::new();
    // ⟨θ'²⟩ is the performance measure of the SDOF absorber alone (ch. 2).
    let harvester = sweep.column("power_harvested").is_some();
    let shown = |h: &&Headline| !(harvester && h.column == "theta_dot_ms_norm");
    for h in HEADLINES.iter().filter(shown) {
        let Some(values) = sweep.column(h.column) else { continue };
        let se = sweep.column(&format!("{}_se", h.column)).unwrap_or_else(|| vec![f64::NAN; values.len()]);
        let better = |a: f64, b: f64| if h.larger_is_better { a > b } else { a < b };
        let Some(best) = (0..values.len())
            .filter(|&k| values[k].is_finite())
            .reduce(|a, b| if better(values[b], values[a]) { b } else { a })
        else {
            continue;
        };
        let mut line = format!(
            "| {} | {} {} | {} | {} |",
            h.meaning,
            if h.larger_is_better { "max" } else { "min" },
            fmt_se(values[best], se[best]),
            describe(sweep, best),
            sweep.points[best].class
        );
        if h.column == "power_harvested_watts" {
            // The watts have the ratio of the nondimensional power to the benchmark.
            let norm = sweep.column("power_harvested_norm");
            if let Some(n) = norm.filter(|n| n[best].is_finite() && n[best] != 0.0) {
                line = format!(
                    "{line}\n| optimal linear benchmark [W] | {} | (exact, eq. 3.33) | |",
                    style::number(values[best] / n[best])
                );
            }
        }
        rows.push(line);
    }
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(w, "## Headline numbers (± one standard error)\n");
    let _ = writeln!(w, "| quantity | best | at | PDF class there |\n|---|---|---|---|");
    for r in rows {
        let _ = writeln!(w, "{r}");
    }
    let _ = writeln!(w);
}

fn bifurcation(w: &mut String, sweep: &Sweep) -> Result<(), ReportError> {
    let mut count: Vec<(String, usize)> = Vec::new();
    for p in &sweep.points {
        match count.iter_mut().find(|(c, _)| *c == p.class) {
            Some(entry) => entry.1 += 1,
            None => count.push((p.class.clone(), 1)),
        }
    }
    let _ = writeln!(w, "## P-bifurcation (class of the marginal PDF of φ at φ = 0)\n");
    let classes: Vec<String> = count.iter().map(|(c, n)| format!("{c}: {n}")).collect();
    let unsure = sweep.points.iter().filter(|p| p.confident == Some(false)).count();
    let confidence = match sweep.has_confidence() {
        true => format!(
            " The detector is not confident of {unsure} of the {} (column `confident`; docs/averaged.md).",
            sweep.points.len()
        ),
        false => String::new(),
    };
    let _ = writeln!(w, "Points by class: {}.{confidence}\n", classes.join(", "));
    let last = sweep.axes.len() - 1;
    let axis = &sweep.axes[last];
    // Along the last axis, at fixed values of the others: where the class changes.
    let mut lines: Vec<String> = Vec::new();
    let mut order: Vec<usize> = (0..sweep.points.len()).collect();
    order.sort_by_key(|&k| sweep.points[k].coords.clone());
    for pair in order.windows(2) {
        let (a, b) = (&sweep.points[pair[0]], &sweep.points[pair[1]]);
        if a.coords[..last] != b.coords[..last] || a.class == b.class {
            continue;
        }
        let at: Vec<String> = sweep.axes[..last].iter().zip(&a.coords[..last]).map(|(ax, &c)| ax.describe(c)).collect();
        let prefix = if at.is_empty() { String::new() } else { format!("at {}: ", at.join(", ")) };
        lines.push(format!(
            "- {prefix}{} → {} between {} and {}",
            a.class,
            b.class,
            axis.describe(a.coords[last]),
            axis.describe(b.coords[last])
        ));
    }
    if lines.is_empty() {
        let _ = writeln!(w, "No class change along {}.\n", axis.label());
    } else if lines.len() <= MAX_LISTED {
        for l in &lines {
            let _ = writeln!(w, "{l}");
        }
        let _ = writeln!(w);
    } else {
        let _ = writeln!(
            w,
            "{} class changes between neighbouring points along {} (`bifurcation_map.parquet` marks the cells).\n",
            lines.len(),
            axis.label()
        );
    }
    boundaries(w, sweep)
}

/// Class changes and crossings listed one a line up to this many; beyond, counted.
const MAX_LISTED: usize = 12;

/// Where the curvature crosses zero, from `boundaries.parquet`: each crossing of a 1-D sweep
/// (or of a map with few), else a count per axis with the median half-width.
fn boundaries(w: &mut String, sweep: &Sweep) -> Result<(), ReportError> {
    let Some(found) = crate::plot::boundaries::read(sweep)? else { return Ok(()) };
    let _ = writeln!(
        w,
        "Where the curvature crosses zero (`boundaries.parquet`: a generalized least-squares line through the points around each sign change, 95 % Fieller interval; docs/boundaries.md):\n"
    );
    if found.is_empty() {
        let _ = writeln!(w, "- no sign change of the curvature along any line.\n");
        return Ok(());
    }
    let listed = sweep.axes.len() == 1 || found.len() <= MAX_LISTED;
    for (a, axis) in sweep.axes.iter().enumerate() {
        let along: Vec<_> = found.iter().filter(|b| b.axis == a).collect();
        if along.is_empty() {
            continue;
        }
        if listed {
            for b in &along {
                let at: Vec<String> = sweep
                    .axes
                    .iter()
                    .enumerate()
                    .filter(|(o, _)| *o != a)
                    .map(|(o, ax)| format!("{} = {}", style::symbol(&ax.column), ax.scale.label(b.at[o])))
                    .collect();
                let prefix = if at.is_empty() { String::new() } else { format!("at {}: ", at.join(", ")) };
                let what = if b.located() || b.bracketed() {
                    format!("P-bifurcation at {}", crate::plot::boundaries::describe(axis, b))
                } else {
                    format!("a sign change not located ({})", b.status)
                };
                let _ = writeln!(
                    w,
                    "- {prefix}{what}, {} → {}, from {} points and {} realizations",
                    b.class_below, b.class_above, b.points_used, b.realizations_used
                );
            }
            continue;
        }
        let by_status: Vec<String> = crate::boundary::Status::ALL
            .iter()
            .map(|s| (s.name(), along.iter().filter(|b| b.status == s.name()).count()))
            .filter(|(_, n)| *n > 0)
            .map(|(name, n)| format!("{n} {name}"))
            .collect();
        let mut widths: Vec<f64> = along.iter().filter(|b| b.located()).map(|b| b.half_width_cells).collect();
        widths.sort_by(f64::total_cmp);
        let median = widths.get(widths.len() / 2).map_or("–".into(), |m| format!("{m:.2}"));
        let _ = writeln!(
            w,
            "- along {}: {} crossings ({}); median 95 % half-width of the located ones {median} grid steps",
            axis.label(),
            along.len(),
            by_status.join(", ")
        );
    }
    let _ = writeln!(w);
    Ok(())
}

/// What the detectors without Monte Carlo say beside it: the WPI map (`ipva wpi SPEC`) and
/// the moment method's limit-point curves, where the directory has them.
fn detectors(w: &mut String, sweep: &Sweep, dir: &Path) -> Result<(), ReportError> {
    let wpi_file = crate::results::ResultsDir::new(dir).wpi_map();
    let curves = sweep.limit_curves()?;
    if !wpi_file.exists() && curves.is_none() {
        return Ok(());
    }
    let _ = writeln!(w, "## Detectors beside Monte Carlo\n");
    if wpi_file.exists() {
        // The counts `ipva wpi` recorded (one definition of agreement: `detect::wpi::grid`).
        let (batch, meta) = table::read(&wpi_file).map_err(io)?;
        let flags = |name: &str| -> Result<Vec<Option<bool>>, ReportError> {
            Ok(match batch.column_by_name(name) {
                None => Vec::new(),
                Some(_) => {
                    let c = table::column::<crate::arrow::array::BooleanArray>(&batch, name).map_err(io)?;
                    (0..c.len()).map(|r| c.is_valid(r).then(|| c.value(r))).collect()
                }
            })
        };
        let count = |v: &[Option<bool>]| v.iter().filter(|f| **f == Some(true)).count();
        let (ok, kept, agrees) = (count(&flags("converged")?), count(&flags("kept")?), flags("agrees")?);
        let (agree, compared) = (count(&agrees), agrees.iter().flatten().count());
        let json: serde_json::Value =
            meta.get("ipva.wpi").and_then(|t| serde_json::from_str(t).ok()).unwrap_or_default();
        let settings =
            format!("bc {}, τ_f {}, β_ub {}", json["bc"].as_str().unwrap_or("?"), json["tau_f"], json["beta_ub"]);
        let _ = writeln!(
            w,
            "- WPI (`wpi_map.parquet`, {settings}): {ok} of {} points converged, {kept} kept by the β filter; the kept sign agrees with the Monte Carlo class at {agree} of {compared} points with a determined class.",
            batch.num_rows()
        );
    }
    if let Some(curves) = &curves {
        let points: usize = curves.iter().map(Vec::len).sum();
        let _ = writeln!(
            w,
            "- Moment method (`limit_curves.parquet`): {} limit-point curve(s) of eq. 2.17, {points} points, drawn on the map.",
            curves.len()
        );
    }
    let _ = writeln!(w);
    Ok(())
}

fn point_table(w: &mut String, sweep: &Sweep) {
    let columns: Vec<&Headline> = HEADLINES
        .iter()
        .filter(|h| !["efficiency", "power_electrical_norm"].contains(&h.column))
        .filter(|h| sweep.column(h.column).is_some())
        .filter(|h| !(h.column == "theta_dot_ms_norm" && sweep.column("power_harvested").is_some()))
        .collect();
    let _ = writeln!(w, "## Points\n");
    let confidence = sweep.has_confidence();
    let mut header: Vec<String> = sweep.axes.iter().map(|a| a.label()).collect();
    header.push("class".into());
    if confidence {
        header.push("confident".into());
    }
    header.push("curvature ∂²p/∂φ²".into());
    header.extend(columns.iter().map(|h| h.column.to_string()));
    let _ = writeln!(w, "| {} |", header.join(" | "));
    let _ = writeln!(w, "|{}", "---|".repeat(header.len()));
    let values: Vec<(Vec<f64>, Vec<f64>)> = columns
        .iter()
        .map(|h| {
            let v = sweep.column(h.column).unwrap_or_default();
            let se = sweep.column(&format!("{}_se", h.column)).unwrap_or_else(|| vec![f64::NAN; v.len()]);
            (v, se)
        })
        .collect();
    let mut order: Vec<usize> = (0..sweep.points.len()).collect();
    order.sort_by_key(|&k| sweep.points[k].coords.clone());
    for k in order {
        let p = &sweep.points[k];
        let mut cells: Vec<String> = sweep.axes.iter().zip(&p.coords).map(|(a, &c)| a.scale.label(a.grid[c])).collect();
        cells.push(p.class.clone());
        if confidence {
            cells.push(match p.confident {
                Some(true) => "yes".into(),
                Some(false) => "no".into(),
                None => "–".into(),
            });
        }
        cells.push(fmt_se(p.curvature, p.curvature_se));
        cells.extend(values.iter().map(|(v, se)| fmt_se(v[k], se[k])));
        let _ = writeln!(w, "| {} |", cells.join(" | "));
    }
    let _ = writeln!(w);
}
