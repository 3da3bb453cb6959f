//! `ipva plot DIR [--what map|surfaces|pdf|psd|all] [--format png|svg] [--points KEY,...]`,
//! and the default plots `ipva run` and `ipva merge` draw after a merge.

use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::cli::{PlotArgs, PlotFormat, PlotWhat};
use crate::plot::{self, Format, PlotOptions, What};

pub fn run(args: PlotArgs) -> Result<()> {
    let what = if args.what.contains(&PlotWhat::All) {
        What::ALL.to_vec()
    } else {
        let mut what: Vec<What> = args
            .what
            .iter()
            .map(|w| match w {
                PlotWhat::Map => What::Map,
                PlotWhat::Surfaces => What::Surfaces,
                PlotWhat::Pdf => What::Pdf,
                PlotWhat::Psd => What::Psd,
                PlotWhat::All => unreachable!("handled above"),
            })
            .collect();
        what.dedup();
        what
    };
    let mut formats: Vec<Format> = args
        .format
        .iter()
        .map(|f| match f {
            PlotFormat::Png => Format::Png,
            PlotFormat::Svg => Format::Svg,
        })
        .collect();
    formats.dedup();
    let options = PlotOptions { what, formats, points: args.points };
    // Never a picture of a table that a stopped or refused merge left behind.
    let merge = crate::results::merged::check(&args.dir);
    if let crate::results::merged::Completeness::Incomplete { .. } = merge {
        merge.require(&args.dir)?;
    }
    // The boundaries drawn on the maps, rebuilt from the points (a committed directory without
    // shards has the points but may lack them).
    if crate::results::ResultsDir::new(&args.dir).points().exists() {
        crate::merge::boundaries::write(&args.dir)
            .with_context(|| format!("locating the boundaries of {}", args.dir.display()))?;
    }
    let report = plot::plot_dir(&args.dir, &options)?;
    for path in &report.written {
        println!("{}", path.display());
    }
    for note in &report.skipped {
        eprintln!("[ipva] plot: skipped {note}");
    }
    if !report.failed.is_empty() {
        let errors: Vec<String> = report.failed.iter().map(|e| e.to_string()).collect();
        bail!("{} plot kind(s) failed:\n  {}", errors.len(), errors.join("\n  "));
    }
    if report.written.is_empty() {
        bail!("nothing drawn for {}", args.dir.display());
    }
    Ok(())
}

/// The most points whose pictures a merge draws by itself.
pub const AUTO_PLOT_MAX_POINTS: u64 = 20_000;

/// The default plots (PNG) after a merge. A failure is a warning: the merged Parquet is
/// already written and complete, and `ipva plot DIR` can draw again.
pub fn after_merge(dir: &Path) {
    // The pictures read the whole points table; past this size a merge (e.g. a SLURM merge
    // job sized for the streamed merge) leaves them to `ipva plot`.
    let points = crate::results::ResultsDir::new(dir).points();
    if let Ok((rows, _)) = crate::io::stream::footer(&points)
        && rows > AUTO_PLOT_MAX_POINTS
    {
        println!(
            "plots not drawn after the merge for {rows} points (more than {AUTO_PLOT_MAX_POINTS}); draw them with: ipva plot {}",
            dir.display()
        );
        return;
    }
    match plot::plot_dir(dir, &PlotOptions::default()) {
        Ok(report) => {
            for path in &report.written {
                println!("{}", path.display());
            }
            for e in &report.failed {
                eprintln!(
                    "warning: plot not drawn: {e}; the merged Parquet is complete; retry: ipva plot {}",
                    dir.display()
                );
            }
        }
        Err(e) => {
            eprintln!(
                "warning: plots not drawn: {e}; the merged Parquet is complete; retry: ipva plot {}",
                dir.display()
            )
        }
    }
}
