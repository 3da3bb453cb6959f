//! `ipva merge DIR`: all shards of a results directory into points.parquet and, for 2-D
//! sweeps, the bifurcation map and the surfaces; then the default plots (a plotting failure
//! only warns).

use anyhow::Result;

use crate::cli::DirArgs;

pub fn run(args: DirArgs) -> Result<()> {
    let merged = crate::prune::merge(&args.dir)?;
    println!("{} rows -> {}", merged.rows, merged.points.display());
    for path in &merged.outputs {
        println!("{}", path.display());
    }
    super::plot::after_merge(&args.dir);
    Ok(())
}
