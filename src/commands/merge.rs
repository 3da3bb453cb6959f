//! `ipva merge DIR`: all shards of a results directory into points.parquet and, for 2-D
//! sweeps, the bifurcation map and the surfaces; then the default plots (a plotting failure
//! only warns). A staged sweep's stages are merged into one row per grid cell.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use anyhow::Result;

use super::AtEdge;
use crate::cli::DirArgs;
use crate::merge::Merged;
use crate::sweep_spec::Plan;

pub fn run(args: DirArgs) -> Result<()> {
    let plan = merge_plan_of(&args.dir)?;
    let before = Outputs::of(&args.dir);
    let merged = match &plan.prune {
        Some(prune) => crate::prune::merge(&plan, prune, &args.dir).map_err(AtEdge::at_edge)?,
        None => crate::merge::merge_plan(plan, &args.dir)?,
    };
    finish(&merged, &args.dir, &before);
    Ok(())
}

/// The plan a merge of `dir` needs: every point's key, none resolved (a merge checks keys and
/// copies rows), unless the sweep is staged (its stages are chosen from the whole grid).
fn merge_plan_of(dir: &Path) -> Result<Plan> {
    Ok(crate::results::stored_plan_in(dir, crate::sweep_spec::Scope::Shards(&[]))?)
}

/// Say what a merge of `dir` wrote, then draw the default plots, and say which files of the
/// directory were left as they were (an output or picture holding what the merge would write
/// is kept: [`crate::io::table::write`], [`crate::results::merged`], [`crate::plot::render`]).
fn finish(merged: &Merged, dir: &Path, before: &Outputs) {
    println!("{} rows -> {}", merged.rows, merged.points.display());
    for path in &merged.outputs {
        println!("{}", path.display());
    }
    super::plot::after_merge(dir);
    let after = Outputs::of(dir);
    let written: Vec<&PathBuf> = after.0.iter().filter(|f| !before.0.contains(f)).map(|(p, _)| p).collect();
    if written.is_empty() {
        eprintln!("[ipva] {}: unchanged, kept (every output and picture already held these values)", dir.display());
    } else if written.len() < after.0.len() {
        eprintln!(
            "[ipva] {}: {} of {} files written, the others unchanged and kept",
            dir.display(),
            written.len(),
            after.0.len()
        );
    }
}

/// What a merge writes in a results directory (its Parquet tables, `merge.json`, the pictures;
/// not the spec, the shards or `summary.md`), each with what tells a rewritten file from a kept
/// one: inode, size and modification time.
struct Outputs(Vec<(PathBuf, (u64, u64, i64, i64))>);

impl Outputs {
    fn of(dir: &Path) -> Outputs {
        let results = crate::results::ResultsDir::new(dir);
        let record = results.merge_record();
        let mut files = Vec::new();
        for (folder, all) in [(results.root().to_path_buf(), false), (results.plots(), true)] {
            let Ok(entries) = std::fs::read_dir(&folder) else { continue };
            for entry in entries.filter_map(|e| e.ok()) {
                let name = entry.file_name().to_string_lossy().into_owned();
                let merged = all || name.ends_with(".parquet") || entry.path() == record;
                match entry.metadata() {
                    Ok(m) if m.is_file() && merged && !name.starts_with('.') => {
                        files.push((entry.path(), (m.ino(), m.len(), m.mtime(), m.mtime_nsec())))
                    }
                    _ => {}
                }
            }
        }
        files.sort();
        Outputs(files)
    }
}

/// The whole of `plan` run here: a staged sweep stage by stage, a plain one shard by shard;
/// then the merge and the plots.
pub fn run_here(plan: &Plan) -> Result<()> {
    let before = Outputs::of(&plan.out_dir);
    let merged = match &plan.prune {
        Some(prune) => crate::prune::run(plan, prune).map_err(AtEdge::at_edge)?,
        None => {
            crate::execute::run_all_shards(plan).map_err(AtEdge::at_edge)?;
            crate::merge::merge_plan(merge_plan_of(&plan.out_dir)?, &plan.out_dir)?
        }
    };
    finish(&merged, &plan.out_dir, &before);
    Ok(())
}
