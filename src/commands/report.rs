//! `ipva report DIR`: `summary.md` for a merged sweep, or for every merged sweep directly
//! under DIR (e.g. `ipva report results`), after `boundaries.parquet` is rebuilt from the
//! points (so a committed directory without shards gets it too).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::cli::DirArgs;

fn write_one(dir: &Path) -> Result<PathBuf> {
    // Never a summary of a table that a stopped or refused merge left behind.
    crate::results::merged::check(dir).require(dir)?;
    crate::merge::boundaries::write(dir).with_context(|| format!("locating the boundaries of {}", dir.display()))?;
    let text = crate::report::summary(dir).with_context(|| format!("summarizing {}", dir.display()))?;
    let path = crate::results::ResultsDir::new(dir).summary();
    crate::io::atomic::write_if_changed(&path, text.as_bytes())?;
    Ok(path)
}

pub fn run(args: DirArgs) -> Result<()> {
    let dir = &args.dir;
    let results = crate::results::ResultsDir::new(dir);
    if results.points().exists() || results.merge_record().exists() {
        let path = write_one(dir)?;
        print!("{}", std::fs::read_to_string(&path)?);
        eprintln!("wrote {}", path.display());
        return Ok(());
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let results = crate::results::ResultsDir::new(p);
            results.points().exists() || results.merge_record().exists()
        })
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        bail!(
            "{}: no {} there or in its subdirectories; merge a sweep first (ipva run SPEC, or ipva merge DIR)",
            dir.display(),
            crate::results::POINTS_FILE
        );
    }
    let mut refused = Vec::new();
    for d in dirs {
        match write_one(&d) {
            Ok(path) => eprintln!("wrote {}", path.display()),
            Err(e) => refused.push(format!("{e:#}")),
        }
    }
    if !refused.is_empty() {
        bail!("{} director(ies) not summarized:\n  {}", refused.len(), refused.join("\n  "));
    }
    Ok(())
}
