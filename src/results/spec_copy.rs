//! The copy of the spec a results directory holds (`spec.toml`): written when a sweep first
//! runs there, read back by `merge`, `status` and `slurm submit --resume` (which need nothing
//! but the directory), and compared with the spec of every later run, so that a second spec
//! cannot silently write into another's results.

use std::path::Path;

use super::{ResultsDir, ResultsError};
use crate::shard::ShardId;
use crate::sweep_spec::{Plan, Scope};

/// The command that (re)runs one shard of the sweep whose results are in `out_dir` (of its
/// stage `stage`, for a staged sweep).
pub fn rerun_command(out_dir: &Path, stage: Option<&str>, id: ShardId) -> String {
    format!(
        "ipva run {} --out {}{} --shard {id}",
        ResultsDir::new(out_dir).spec_copy().display(),
        out_dir.display(),
        stage.map(|s| format!(" --stage {s}")).unwrap_or_default()
    )
}

/// Whether the results directory of `plan`, if it holds a sweep, holds this one (same hash);
/// nothing is created.
pub fn check_same_sweep(plan: &Plan) -> Result<bool, ResultsError> {
    let dir = &plan.out_dir;
    let copy = ResultsDir::new(dir).spec_copy();
    if !copy.exists() {
        return Ok(false);
    }
    // The same text is the same sweep; another text may be too (comments, the output): its
    // hash needs its points' keys only.
    if std::fs::read_to_string(&copy).is_ok_and(|text| text == plan.source.text) {
        return Ok(true);
    }
    let stored = stored_plan_in(dir, Scope::Shards(&[]))?;
    if stored.hash != plan.hash {
        return Err(ResultsError::DifferentSweep {
            dir: dir.display().to_string(),
            stored: stored.hash_hex(),
            copy: copy.display().to_string(),
            file: plan.source.file.clone(),
            hash: plan.hash_hex(),
        });
    }
    Ok(true)
}

/// Create the results directory and store the spec in it, or check that the one stored
/// there is the same sweep (same hash).
pub fn prepare_out_dir(plan: &Plan) -> Result<(), ResultsError> {
    let dir = &plan.out_dir;
    let shards = super::shards_of(plan);
    std::fs::create_dir_all(shards.path())
        .map_err(|e| ResultsError::io("creating the results directory", shards.path(), e))?;
    if check_same_sweep(plan)? {
        return Ok(());
    }
    let copy = ResultsDir::new(dir).spec_copy();
    crate::io::atomic::write(&copy, plan.source.text.as_bytes()).map_err(|e| ResultsError::io("writing", &copy, e))
}

/// The plan stored in a results directory, with its output directory set to it.
pub fn stored_plan(dir: &Path) -> Result<Plan, ResultsError> {
    stored_plan_in(dir, Scope::Whole)
}

/// The plan stored in a results directory with the points of `scope` resolved in full (a
/// staged sweep's all of them, as its stages are chosen from the whole grid).
pub fn stored_plan_in(dir: &Path, scope: Scope) -> Result<Plan, ResultsError> {
    let copy = ResultsDir::new(dir).spec_copy();
    let text = std::fs::read_to_string(&copy).map_err(|e| {
        let (dir, copy) = (dir.display().to_string(), copy.display().to_string());
        match e.kind() {
            std::io::ErrorKind::NotFound => ResultsError::NotResults { dir, copy },
            _ => ResultsError::UnreadableSpec { dir, copy, reason: e.to_string() },
        }
    })?;
    let source = crate::sweep_spec::Source { file: copy.display().to_string(), text };
    let spec = source.parse()?;
    let scope = if spec.prune.is_some() { Scope::Whole } else { scope };
    let mut plan = Plan::resolve_in(source, spec, scope)?;
    plan.out_dir = dir.to_path_buf();
    Ok(plan)
}
