//! SLURM: the batch scripts of a sweep and their submission with `sbatch`.
//!
//! One sweep becomes one or more **array jobs** and a **merge job**:
//!
//! - array task `T` runs shards `T·K .. T·K+K−1` in turn (`--shards-per-task K`, default 1):
//!   `ipva run DIR/spec.toml --out DIR --shard FIRST-LAST/N --threads $SLURM_CPUS_PER_TASK`
//!   with the absolute path of the `ipva` that submitted it. Tasks beyond the cluster's
//!   `MaxArraySize` go to further array jobs, each given its task offset ([`layout`]);
//! - a **merge job** with `--dependency=afterok:<every array id>` (and `--kill-on-invalid-dep=yes`,
//!   so a failed task cancels it instead of leaving it pending forever) running `ipva merge DIR`.
//!
//! Everything lives in `DIR/slurm/`: `array.sbatch`, `merge.sbatch`, `options.json` (the resolved
//! options of the last accepted submission, reused by `--resume`), `jobs.tsv` (every submission:
//! kind, job id, shards, offset), `command.txt` (the command lines) and `logs/`
//! (`task_%A_%a.out` per task, `merge_%j.out`). The templates are `slurm/array.sbatch` and
//! `slurm/merge.sbatch` in the repository.
//!
//! The task state comes from `squeue` (pending, running) and, for tasks that ended, `sacct` or,
//! where accounting is off, `scontrol show job` ([`state`]). Nothing here parses clap.

pub mod jobs;
pub mod layout;
pub mod script;
pub mod state;

use std::path::{Path, PathBuf};
use std::process::Command;

pub use crate::sweep_spec::SlurmOptions;
pub use jobs::{ClusterConfig, JobKind, JobRecord, latest_merge, latest_tasks, record, records, sbatch, scancel};
pub use layout::{ArrayPart, Layout};
pub use script::{ScriptInputs, Scripts, Then, record_command, recorded_commands};
pub use state::{TaskState, job_states, merge_log, task_log};

pub const ARRAY_SCRIPT: &str = "array.sbatch";
pub const MERGE_SCRIPT: &str = "merge.sbatch";
pub const OPTIONS_FILE: &str = "options.json";
pub const JOBS_FILE: &str = "jobs.tsv";
pub const LOGS_DIR: &str = "logs";
/// The command lines of the submissions, for `summary.md`.
pub const COMMAND_FILE: &str = "command.txt";

/// Why a SLURM submission could not be made. Every message names the option or file.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    #[error("{key} {value:?}: {allowed}")]
    Option { key: String, value: String, allowed: String },
    #[error(
        "`{0}` was not found on PATH: submitting needs the SLURM client commands (sbatch, squeue); run on a SLURM login node, load the site's slurm module, or use --dry-run to only write the scripts"
    )]
    Missing(&'static str),
    #[error("{what} {}: {source}", path.display())]
    Io { what: &'static str, path: PathBuf, source: std::io::Error },
    #[error("`{command}` failed ({status}): {stderr}")]
    Command { command: String, status: String, stderr: String },
    #[error("`{command}` printed {output:?}, not a job id")]
    JobId { command: String, output: String },
    #[error("{}: {message}", path.display())]
    Record { path: PathBuf, message: String },
}

pub(crate) fn option_error(key: &str, value: &str, allowed: &str) -> SlurmError {
    SlurmError::Option { key: key.into(), value: value.into(), allowed: allowed.into() }
}

/// A word for a shell line: as it is when it is safe, else in single quotes.
pub fn shell_quote(word: &str) -> String {
    let safe = !word.is_empty() && word.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c));
    if safe { word.to_string() } else { format!("'{}'", word.replace('\'', r"'\''")) }
}

/// Shard indices as SLURM's array syntax: `0-3,5,7-8`.
pub fn array_ranges(indices: &[usize]) -> String {
    let mut sorted = indices.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let start = sorted[i];
        while i + 1 < sorted.len() && sorted[i + 1] == sorted[i] + 1 {
            i += 1;
        }
        parts.push(if sorted[i] == start { start.to_string() } else { format!("{start}-{}", sorted[i]) });
        i += 1;
    }
    parts.join(",")
}

/// The command that resubmits what is missing of the sweep in `out_dir`.
pub fn resume_command(out_dir: &Path) -> String {
    format!("ipva slurm submit --resume {}", shell_quote(&out_dir.display().to_string()))
}

/// The options stored by an earlier submission into `out_dir`, if any.
pub fn stored_options(out_dir: &Path) -> Result<Option<SlurmOptions>, SlurmError> {
    let path = crate::results::ResultsDir::new(out_dir).slurm().join(OPTIONS_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| SlurmError::Record { path, message: format!("{e}; remove it to submit afresh") }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(SlurmError::Io { what: "reading", path, source }),
    }
}

/// Whether `program` is an executable on PATH.
pub fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(program).is_file()))
}

pub(crate) fn run(program: &str, args: &[String]) -> Result<String, SlurmError> {
    let command = format!("{program} {}", args.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" "));
    let out = Command::new(program).args(args).output().map_err(|e| SlurmError::Command {
        command: command.clone(),
        status: "could not start".into(),
        stderr: e.to_string(),
    })?;
    if !out.status.success() {
        return Err(SlurmError::Command {
            command,
            status: out.status.to_string(),
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Parse `0-3,5` back into indices.
pub fn parse_ranges(text: &str) -> Vec<usize> {
    let mut out = Vec::new();
    for part in text.split('%').next().unwrap_or("").split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    out.extend(a..=b);
                }
            }
            None => out.extend(part.parse::<usize>().ok()),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_round_trip() {
        assert_eq!(array_ranges(&[0, 1, 2, 3, 5, 7, 8]), "0-3,5,7-8");
        assert_eq!(parse_ranges("0-3,5,7-8"), vec![0, 1, 2, 3, 5, 7, 8]);
        assert_eq!(parse_ranges("2-3%1"), vec![2, 3]);
        assert_eq!(array_ranges(&[4]), "4");
    }

    #[test]
    fn quoting() {
        assert_eq!(shell_quote("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(shell_quote("/a b/it's"), r"'/a b/it'\''s'");
    }
}
