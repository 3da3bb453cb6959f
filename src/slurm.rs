//! SLURM: the batch scripts of a sweep and their submission with `sbatch`.
//!
//! One sweep becomes two jobs:
//!
//! - an **array job**, one task per shard (`--array=0-(N-1)%K`), each running
//!   `ipva run DIR/spec.toml --out DIR --shard $SLURM_ARRAY_TASK_ID/N --threads $SLURM_CPUS_PER_TASK`
//!   with the absolute path of the `ipva` that submitted it;
//! - a **merge job** with `--dependency=afterok:<array id>` (and `--kill-on-invalid-dep=yes`, so a
//!   failed task cancels it instead of leaving it pending forever) running `ipva merge DIR`.
//!
//! Everything lives in `DIR/slurm/`: `array.sbatch`, `merge.sbatch`, `options.json` (the resolved
//! options, reused by `--resume`), `jobs.tsv` (every submission: kind, job id, shards) and
//! `logs/` (`ipva-<name>_%A_%a.out` per task, `ipva-<name>-merge_%j.out`). The templates are
//! `slurm/array.sbatch` and `slurm/merge.sbatch` in the repository.
//!
//! The task state comes from `squeue` (pending, running) and, for tasks that ended, `sacct` or,
//! where accounting is off, `scontrol show job`. Nothing here parses clap.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::spec::{SlurmSpec, Source, SpecError};

/// The sub-directory of a results directory that holds the scripts, records and logs.
pub const SLURM_DIR: &str = "slurm";
pub const ARRAY_SCRIPT: &str = "array.sbatch";
pub const MERGE_SCRIPT: &str = "merge.sbatch";
pub const OPTIONS_FILE: &str = "options.json";
pub const JOBS_FILE: &str = "jobs.tsv";
pub const LOGS_DIR: &str = "logs";

const ARRAY_TEMPLATE: &str = include_str!("../slurm/array.sbatch");
const MERGE_TEMPLATE: &str = include_str!("../slurm/merge.sbatch");

/// Resources and environment of the jobs: the spec's `[slurm]` section, then the flags.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    pub partition: Option<String>,
    pub time: Option<String>,
    pub cpus_per_task: Option<u64>,
    pub mem: Option<String>,
    pub max_concurrent: Option<u64>,
    pub account: Option<String>,
    #[serde(default)]
    pub extra: Vec<String>,
    #[serde(default)]
    pub modules: Vec<String>,
    #[serde(default)]
    pub setup: Vec<String>,
}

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

fn option_error(key: &str, value: &str, allowed: &str) -> SlurmError {
    SlurmError::Option { key: key.into(), value: value.into(), allowed: allowed.into() }
}

/// `--time`: minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS (SLURM's forms).
pub fn check_time(value: &str) -> Result<(), String> {
    let digits = |s: &str| !s.is_empty() && s.len() <= 6 && s.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match value.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, value),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    let ok = days.is_none_or(digits) && parts.iter().all(|p| digits(p)) && (1..=3).contains(&parts.len());
    if ok { Ok(()) } else { Err("allowed: MINUTES, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS, e.g. 2:00:00".into()) }
}

/// `--mem`: a whole number with an optional unit K, M, G or T (SLURM's default unit is M).
pub fn check_mem(value: &str) -> Result<(), String> {
    let number = value.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    let ok = !number.is_empty() && value.len() - number.len() <= 1 && number.bytes().all(|b| b.is_ascii_digit());
    if ok { Ok(()) } else { Err("allowed: a whole number with an optional unit K, M, G or T, e.g. 4G".into()) }
}

/// Names passed to SLURM or the shell unquoted: partitions, accounts, modules.
fn check_word(value: &str, extra_chars: &str) -> Result<(), String> {
    let ok = !value.is_empty()
        && value.chars().all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c) || extra_chars.contains(c));
    if ok { Ok(()) } else { Err(format!("allowed: letters, digits and any of _ . -{extra_chars}")) }
}

/// An extra `#SBATCH` line: one line, starting with `#SBATCH `, not setting what ipva sets.
pub fn check_extra(value: &str) -> Result<(), String> {
    if value.contains('\n') || !value.starts_with("#SBATCH ") {
        return Err("allowed: one line starting with \"#SBATCH \", e.g. \"#SBATCH --qos=long\"".into());
    }
    for own in [
        "--array",
        "--output",
        "--error",
        "--dependency",
        "--job-name",
        "--parsable",
        "-a ",
        "-o ",
        "-e ",
        "-J ",
        "-d ",
    ] {
        if value["#SBATCH ".len()..].trim_start().starts_with(own) {
            return Err(format!("{} is set by ipva slurm submit; allowed: any other sbatch option", own.trim()));
        }
    }
    Ok(())
}

fn check_positive(value: u64) -> Result<(), String> {
    if value >= 1 { Ok(()) } else { Err("allowed: a whole number >= 1".into()) }
}

impl SlurmOptions {
    /// Check every option given as a flag; errors name the flag and what is allowed.
    pub fn validate(&self) -> Result<(), SlurmError> {
        let check = |key: &str, value: Option<&String>, f: &dyn Fn(&str) -> Result<(), String>| {
            value.map_or(Ok(()), |v| f(v).map_err(|allowed| option_error(key, v, &allowed)))
        };
        check("--partition", self.partition.as_ref(), &|v| check_word(v, ","))?;
        check("--account", self.account.as_ref(), &|v| check_word(v, ""))?;
        check("--time", self.time.as_ref(), &check_time)?;
        check("--mem", self.mem.as_ref(), &check_mem)?;
        for (key, value) in [("--cpus-per-task", self.cpus_per_task), ("--max-concurrent", self.max_concurrent)] {
            if let Some(v) = value {
                check_positive(v).map_err(|allowed| option_error(key, &v.to_string(), &allowed))?;
            }
        }
        for line in &self.extra {
            check_extra(line).map_err(|allowed| option_error("--extra", line, &allowed))?;
        }
        for m in &self.modules {
            check_word(m, "/+").map_err(|allowed| option_error("modules", m, &allowed))?;
        }
        Ok(())
    }

    /// The `[slurm]` section of a spec, checked, with errors at its `file:line:column`.
    pub fn from_spec(src: &Source, spec: Option<&Spanned<SlurmSpec>>) -> Result<SlurmOptions, SpecError> {
        let Some(spec) = spec else {
            return Ok(SlurmOptions::default());
        };
        let s = spec.get_ref();
        let text = |v: &Option<Spanned<String>>, key: &str, f: &dyn Fn(&str) -> Result<(), String>| {
            v.as_ref()
                .map(|v| {
                    f(v.get_ref()).map_err(|allowed| {
                        src.error(v.span(), key, format!("{:?} in [slurm]: {allowed}", v.get_ref()))
                    })?;
                    Ok(v.get_ref().clone())
                })
                .transpose()
        };
        let number = |v: &Option<Spanned<u64>>, key: &str| {
            v.as_ref()
                .map(|v| {
                    check_positive(*v.get_ref()).map_err(|allowed| {
                        src.error(v.span(), key, format!("{} in [slurm]: {allowed}", v.get_ref()))
                    })?;
                    Ok(*v.get_ref())
                })
                .transpose()
        };
        let lines = |v: &[Spanned<String>], key: &str, f: &dyn Fn(&str) -> Result<(), String>| {
            v.iter()
                .map(|l| {
                    f(l.get_ref()).map_err(|allowed| {
                        src.error(l.span(), key, format!("{:?} in [slurm]: {allowed}", l.get_ref()))
                    })?;
                    Ok(l.get_ref().clone())
                })
                .collect::<Result<Vec<_>, SpecError>>()
        };
        Ok(SlurmOptions {
            partition: text(&s.partition, "partition", &|v| check_word(v, ","))?,
            time: text(&s.time, "time", &check_time)?,
            cpus_per_task: number(&s.cpus_per_task, "cpus_per_task")?,
            mem: text(&s.mem, "mem", &check_mem)?,
            max_concurrent: number(&s.max_concurrent, "max_concurrent")?,
            account: text(&s.account, "account", &|v| check_word(v, ""))?,
            extra: lines(&s.extra, "extra", &check_extra)?,
            modules: lines(&s.modules, "modules", &|v| check_word(v, "/+"))?,
            setup: lines(&s.setup, "setup", &|v| {
                if v.contains('\n') { Err("allowed: one shell line per entry".into()) } else { Ok(()) }
            })?,
        })
    }

    /// These options with every option that `over` sets replacing ours (extra lines add up).
    pub fn overridden_by(&self, over: &SlurmOptions) -> SlurmOptions {
        let mut extra = self.extra.clone();
        extra.extend(over.extra.iter().filter(|l| !self.extra.contains(l)).cloned());
        SlurmOptions {
            partition: over.partition.clone().or_else(|| self.partition.clone()),
            time: over.time.clone().or_else(|| self.time.clone()),
            cpus_per_task: over.cpus_per_task.or(self.cpus_per_task),
            mem: over.mem.clone().or_else(|| self.mem.clone()),
            max_concurrent: over.max_concurrent.or(self.max_concurrent),
            account: over.account.clone().or_else(|| self.account.clone()),
            extra,
            modules: if over.modules.is_empty() { self.modules.clone() } else { over.modules.clone() },
            setup: if over.setup.is_empty() { self.setup.clone() } else { over.setup.clone() },
        }
    }

    pub fn cpus(&self) -> u64 {
        self.cpus_per_task.unwrap_or(1)
    }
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

/// Everything the two scripts are made from.
#[derive(Debug, Clone)]
pub struct ScriptInputs {
    pub name: String,
    pub shards: usize,
    pub points: usize,
    /// Absolute results directory.
    pub out_dir: PathBuf,
    /// Absolute path of the `ipva` executable that the tasks run.
    pub ipva: PathBuf,
    pub options: SlurmOptions,
}

/// The array and merge scripts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scripts {
    pub array: String,
    pub merge: String,
}

impl ScriptInputs {
    pub fn slurm_dir(&self) -> PathBuf {
        self.out_dir.join(SLURM_DIR)
    }

    pub fn job_name(&self) -> String {
        format!("ipva-{}", self.name)
    }

    /// The `--array` value: every shard, at most K at once.
    pub fn array_spec(&self, indices: &[usize]) -> String {
        let ranges = array_ranges(indices);
        match self.options.max_concurrent {
            Some(k) => format!("{ranges}%{k}"),
            None => ranges,
        }
    }

    fn resources(&self, cpus: u64) -> Vec<String> {
        let o = &self.options;
        let mut lines = vec![format!("#SBATCH --cpus-per-task={cpus}")];
        for (flag, value) in [("partition", &o.partition), ("account", &o.account), ("time", &o.time), ("mem", &o.mem)]
        {
            if let Some(v) = value {
                lines.push(format!("#SBATCH --{flag}={v}"));
            }
        }
        lines.extend(o.extra.iter().cloned());
        lines
    }

    fn setup(&self) -> String {
        let mut lines: Vec<String> = Vec::new();
        if !self.options.modules.is_empty() {
            lines.push(format!("module load {}", self.options.modules.join(" ")));
        }
        lines.extend(self.options.setup.iter().cloned());
        lines.join("\n")
    }

    pub fn render(&self) -> Scripts {
        let logs = self.slurm_dir().join(LOGS_DIR);
        let all: Vec<usize> = (0..self.shards).collect();
        let mut array_lines = vec![
            format!("#SBATCH --job-name={}", self.job_name()),
            format!("#SBATCH --array={}", self.array_spec(&all)),
            format!("#SBATCH --output={}/%x_%A_%a.out", logs.display()),
        ];
        array_lines.extend(self.resources(self.options.cpus()));
        let mut merge_lines = vec![
            format!("#SBATCH --job-name={}-merge", self.job_name()),
            format!("#SBATCH --output={}/%x_%j.out", logs.display()),
        ];
        merge_lines.extend(self.resources(1));
        let spec = self.out_dir.join(crate::sweep::SPEC_COPY);
        let fill = |template: &str, sbatch: &[String]| {
            template
                .replace("{{name}}", &self.name)
                .replace("{{shards}}", &self.shards.to_string())
                .replace("{{points}}", &self.points.to_string())
                .replace("{{sbatch}}", &sbatch.join("\n"))
                .replace("{{setup}}", &self.setup())
                .replace("{{ipva}}", &shell_quote(&self.ipva.display().to_string()))
                .replace("{{spec}}", &shell_quote(&spec.display().to_string()))
                .replace("{{out}}", &shell_quote(&self.out_dir.display().to_string()))
                .replace("{{cpus}}", &self.options.cpus().to_string())
                .replace("{{resume}}", &resume_command(&self.out_dir))
        };
        Scripts { array: fill(ARRAY_TEMPLATE, &array_lines), merge: fill(MERGE_TEMPLATE, &merge_lines) }
    }

    /// Write the scripts, the options and the logs directory under `DIR/slurm/`.
    pub fn write(&self, scripts: &Scripts) -> Result<(), SlurmError> {
        let dir = self.slurm_dir();
        let logs = dir.join(LOGS_DIR);
        std::fs::create_dir_all(&logs).map_err(|source| SlurmError::Io { what: "creating", path: logs, source })?;
        let options = serde_json::to_string_pretty(&self.options).unwrap_or_default();
        for (name, text) in [(ARRAY_SCRIPT, &scripts.array), (MERGE_SCRIPT, &scripts.merge), (OPTIONS_FILE, &options)] {
            let path = dir.join(name);
            crate::io::atomic::write(&path, text.as_bytes()).map_err(|e| SlurmError::Io {
                what: "writing",
                path: path.clone(),
                source: std::io::Error::other(format!("{e:#}")),
            })?;
        }
        Ok(())
    }
}

/// The command that resubmits what is missing of the sweep in `out_dir`.
pub fn resume_command(out_dir: &Path) -> String {
    format!("ipva slurm submit --resume {}", shell_quote(&out_dir.display().to_string()))
}

/// The options stored by an earlier submission into `out_dir`, if any.
pub fn stored_options(out_dir: &Path) -> Result<Option<SlurmOptions>, SlurmError> {
    let path = out_dir.join(SLURM_DIR).join(OPTIONS_FILE);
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

fn run(program: &str, args: &[String]) -> Result<String, SlurmError> {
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

/// `sbatch --parsable ARGS SCRIPT`: the job id.
pub fn sbatch(args: &[String], script: &Path) -> Result<String, SlurmError> {
    let mut all = vec!["--parsable".to_string()];
    all.extend(args.iter().cloned());
    all.push(script.display().to_string());
    let output = run("sbatch", &all)?;
    // `--parsable` prints `jobid` or `jobid;cluster`.
    let id = output.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(SlurmError::JobId { command: format!("sbatch {}", all.join(" ")), output });
    }
    Ok(id)
}

/// `scancel JOB`, ignoring a job that is already gone.
pub fn scancel(job: &str) -> Result<(), SlurmError> {
    run("scancel", &[job.to_string()]).map(|_| ())
}

/// One submission, as recorded in `jobs.tsv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobRecord {
    pub kind: JobKind,
    pub job: String,
    /// The shards of an array job; empty for a merge job.
    pub shards: Vec<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobKind {
    Array,
    Merge,
}

/// Append a submission to `DIR/slurm/jobs.tsv`.
pub fn record(out_dir: &Path, rec: &JobRecord) -> Result<(), SlurmError> {
    use std::io::Write;
    let path = out_dir.join(SLURM_DIR).join(JOBS_FILE);
    let kind = match rec.kind {
        JobKind::Array => "array",
        JobKind::Merge => "merge",
    };
    let since = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let line = format!("{kind}\t{}\t{}\t{since}\n", rec.job, array_ranges(&rec.shards));
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| f.write_all(line.as_bytes()))
        .map_err(|source| SlurmError::Io { what: "appending to", path, source })
}

/// Every recorded submission, oldest first (none if nothing was submitted).
pub fn records(out_dir: &Path) -> Vec<JobRecord> {
    let path = out_dir.join(SLURM_DIR).join(JOBS_FILE);
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    text.lines()
        .filter_map(|line| {
            let mut fields = line.split('\t');
            let kind = match fields.next()? {
                "array" => JobKind::Array,
                "merge" => JobKind::Merge,
                _ => return None,
            };
            let job = fields.next()?.to_string();
            let shards = parse_ranges(fields.next().unwrap_or(""));
            Some(JobRecord { kind, job, shards })
        })
        .collect()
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

/// The SLURM task last submitted for each shard: its `JOB_TASK` name, from `jobs.tsv`.
pub fn latest_tasks(out_dir: &Path) -> BTreeMap<usize, (String, String)> {
    let mut map = BTreeMap::new();
    for rec in records(out_dir).into_iter().filter(|r| r.kind == JobKind::Array) {
        for &s in &rec.shards {
            map.insert(s, (rec.job.clone(), s.to_string()));
        }
    }
    map
}

/// The state SLURM reports for a task or job, e.g. `PENDING`, `RUNNING`, `COMPLETED`, `FAILED`,
/// `CANCELLED`, `TIMEOUT`, with the exit code where known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskState {
    pub state: String,
    pub exit_code: Option<String>,
}

impl TaskState {
    pub fn active(&self) -> bool {
        ["PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "REQUEUED", "RESIZING", "SUSPENDED"]
            .iter()
            .any(|s| self.state.starts_with(s))
    }
}

/// The states of every task of the given jobs, keyed by `JOB_TASK` (or `JOB` for a plain job).
/// Queued and running tasks come from `squeue`; ended ones from `sacct`, or from `scontrol`
/// where accounting is off. Returns `None` when `squeue` is not available.
pub fn job_states(jobs: &[String]) -> Option<BTreeMap<String, TaskState>> {
    if !on_path("squeue") {
        return None;
    }
    let mut states = BTreeMap::new();
    for job in jobs {
        // Ended tasks first, so that squeue's view of active ones overrides.
        if let Ok(out) = run("sacct", &["-n", "-P", "-X", "-o", "JobID,State,ExitCode", "-j", job].map(String::from)) {
            for line in out.lines() {
                let f: Vec<&str> = line.split('|').collect();
                if f.len() >= 3 && !f[0].contains('[') {
                    let state = f[1].split_whitespace().next().unwrap_or("").to_string();
                    states.insert(f[0].to_string(), TaskState { state, exit_code: Some(f[2].to_string()) });
                }
            }
        } else if let Ok(out) = run("scontrol", &["-o", "show", "job", job].map(String::from)) {
            for line in out.lines() {
                let field = |name: &str| line.split_whitespace().find_map(|w| w.strip_prefix(name).map(str::to_string));
                let (Some(state), Some(job_id)) = (field("JobState="), field("ArrayJobId=").or(field("JobId="))) else {
                    continue;
                };
                let exit_code = field("ExitCode=");
                match field("ArrayTaskId=") {
                    Some(tasks) => {
                        for t in parse_ranges(&tasks) {
                            states.insert(
                                format!("{job_id}_{t}"),
                                TaskState { state: state.clone(), exit_code: exit_code.clone() },
                            );
                        }
                    }
                    None => {
                        states.insert(job_id, TaskState { state, exit_code });
                    }
                }
            }
        }
        let args = ["-h", "-r", "-o", "%i|%T", "-j", job].map(String::from);
        if let Ok(out) = run("squeue", &args) {
            for line in out.lines() {
                if let Some((id, state)) = line.trim().split_once('|') {
                    states.insert(id.to_string(), TaskState { state: state.to_string(), exit_code: None });
                }
            }
        }
    }
    Some(states)
}

/// The log file of one array task.
pub fn task_log(out_dir: &Path, name: &str, job: &str, task: &str) -> PathBuf {
    out_dir.join(SLURM_DIR).join(LOGS_DIR).join(format!("ipva-{name}_{job}_{task}.out"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_and_memory() {
        for ok in ["30", "10:00", "2:00:00", "1-12", "1-12:30", "2-00:00:00"] {
            assert!(check_time(ok).is_ok(), "{ok}");
        }
        for bad in ["", "2h", "1:2:3:4", "-1", "1-", "a:b"] {
            assert!(check_time(bad).is_err(), "{bad}");
        }
        assert!(check_mem("4G").is_ok() && check_mem("4000").is_ok());
        assert!(check_mem("4GB").is_err() && check_mem("G").is_err() && check_mem("-1").is_err());
    }

    #[test]
    fn extra_lines_may_not_set_what_ipva_sets() {
        assert!(check_extra("#SBATCH --qos=long").is_ok());
        assert!(check_extra("--qos=long").is_err());
        assert!(check_extra("#SBATCH --array=0-3").is_err());
        assert!(check_extra("#SBATCH --output=x").is_err());
    }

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
