//! Submitting and recording jobs: `sbatch`, `scancel`, the cluster's limits from
//! `scontrol show config`, and `DIR/slurm/jobs.tsv` (every submission: kind, job id, shards,
//! time, and for array jobs the task offset and shards per task).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::layout::{DEFAULT_MAX_ARRAY_SIZE, Layout};
use super::{JOBS_FILE, SlurmError, array_ranges, on_path, parse_ranges, run};

/// `sbatch --parsable ARGS SCRIPT SCRIPT_ARGS`: the job id.
pub fn sbatch(args: &[String], script: &Path, script_args: &[String]) -> Result<String, SlurmError> {
    let mut all = vec!["--parsable".to_string()];
    all.extend(args.iter().cloned());
    all.push(script.display().to_string());
    all.extend(script_args.iter().cloned());
    let output = run("sbatch", &all)?;
    // `--parsable` prints `jobid` or `jobid;cluster`.
    let id = output.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(SlurmError::JobId { command: format!("sbatch {}", all.join(" ")), output });
    }
    Ok(id)
}

/// `scancel JOB`.
pub fn scancel(job: &str) -> Result<(), SlurmError> {
    run("scancel", &[job.to_string()]).map(|_| ())
}

/// What the controller says of its limits and accounting (`scontrol show config`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClusterConfig {
    /// `MaxArraySize`: array indices run from 0 to this minus one.
    pub max_array_size: usize,
    /// `MaxJobCount`: the most jobs (each running array task is one) the controller holds.
    pub max_job_count: Option<usize>,
    /// Whether `sacct` can answer (`AccountingStorageType` is not `accounting_storage/none`).
    pub accounting: bool,
    /// Read from the controller, not assumed.
    pub known: bool,
}

impl ClusterConfig {
    /// SLURM's defaults, for a dry run where no controller answers.
    pub fn assumed() -> ClusterConfig {
        ClusterConfig { max_array_size: DEFAULT_MAX_ARRAY_SIZE, max_job_count: None, accounting: true, known: false }
    }

    /// Parse the `Key = value` lines of `scontrol show config`.
    pub fn parse(text: &str) -> ClusterConfig {
        let field = |key: &str| {
            text.lines().find_map(|l| {
                let (k, v) = l.split_once('=')?;
                (k.trim() == key).then(|| v.trim().to_string())
            })
        };
        let number = |key: &str| field(key).and_then(|v| v.parse::<usize>().ok());
        ClusterConfig {
            max_array_size: number("MaxArraySize").filter(|&n| n >= 1).unwrap_or(DEFAULT_MAX_ARRAY_SIZE),
            max_job_count: number("MaxJobCount"),
            accounting: field("AccountingStorageType").is_none_or(|v| !v.ends_with("/none")),
            known: true,
        }
    }

    /// The controller's configuration, or SLURM's defaults when `scontrol` cannot tell.
    pub fn read() -> ClusterConfig {
        if !on_path("scontrol") {
            return ClusterConfig::assumed();
        }
        run("scontrol", &["show".to_string(), "config".to_string()])
            .map_or_else(|_| ClusterConfig::assumed(), |text| ClusterConfig::parse(&text))
    }
}

/// One submission, as recorded in `jobs.tsv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobRecord {
    pub kind: JobKind,
    pub job: String,
    /// The shards of an array job; empty for a merge job.
    pub shards: Vec<usize>,
    /// Array jobs: the task of array index `i` is `offset + i`.
    pub offset: usize,
    /// Array jobs: shards per task.
    pub per_task: usize,
    /// The stage of a pruned sweep the job belongs to ("" for a plain sweep). A merge job of
    /// a stage that is not the last submits the next stage (`ipva slurm submit --resume`).
    pub stage: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobKind {
    Array,
    Merge,
}

/// The first line of `jobs.tsv`, so that pandas, DuckDB or `column -t` read it by name.
pub const JOBS_HEADER: &str = "kind\tjob\tshards\tsubmitted_unix\toffset\tshards_per_task\tstage\n";

/// Append a submission to `DIR/slurm/jobs.tsv` (after [`JOBS_HEADER`] in a new file).
pub fn record(out_dir: &Path, rec: &JobRecord) -> Result<(), SlurmError> {
    use std::io::Write;
    let path = crate::results::ResultsDir::new(out_dir).slurm().join(JOBS_FILE);
    let kind = match rec.kind {
        JobKind::Array => "array",
        JobKind::Merge => "merge",
    };
    let since = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let mut line = format!(
        "{kind}\t{}\t{}\t{since}\t{}\t{}\t{}\n",
        rec.job,
        array_ranges(&rec.shards),
        rec.offset,
        rec.per_task,
        rec.stage
    );
    if std::fs::metadata(&path).map_or(true, |m| m.len() == 0) {
        line.insert_str(0, JOBS_HEADER);
    }
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| f.write_all(line.as_bytes()))
        .map_err(|source| SlurmError::Io { what: "appending to", path, source })
}

/// Every recorded submission, oldest first (none if nothing was submitted). Records written
/// before offsets existed read as offset 0, one shard per task.
pub fn records(out_dir: &Path) -> Vec<JobRecord> {
    let path: PathBuf = crate::results::ResultsDir::new(out_dir).slurm().join(JOBS_FILE);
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
            let _since = fields.next();
            let offset = fields.next().and_then(|f| f.parse().ok()).unwrap_or(0);
            let per_task = fields.next().and_then(|f| f.parse().ok()).filter(|&k| k >= 1).unwrap_or(1);
            let stage = fields.next().unwrap_or("").to_string();
            Some(JobRecord { kind, job, shards, offset, per_task, stage })
        })
        .collect()
}

/// The SLURM task last submitted for each shard of `stage` ("" for a plain sweep):
/// `(job, array index)`, from `jobs.tsv`.
pub fn latest_tasks(out_dir: &Path, stage: &str) -> BTreeMap<usize, (String, String)> {
    let mut map = BTreeMap::new();
    for rec in records(out_dir).into_iter().filter(|r| r.kind == JobKind::Array && r.stage == stage) {
        let layout = Layout::new(usize::MAX, rec.per_task, usize::MAX);
        for &s in &rec.shards {
            let index = layout.task_of(s).saturating_sub(rec.offset);
            map.insert(s, (rec.job.clone(), index.to_string()));
        }
    }
    map
}

/// The last merge job recorded, if any (for a pruned sweep: of any stage; its `stage` says
/// which stage it follows).
pub fn latest_merge(out_dir: &Path) -> Option<JobRecord> {
    records(out_dir).into_iter().rev().find(|r| r.kind == JobKind::Merge)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cluster_config_from_scontrol() {
        let text = "Configuration data as of 2026-12-16T21:00:00\nAccountingStorageType   = accounting_storage/none\nMaxArraySize            = 8\nMaxJobCount             = 10000\n";
        let c = ClusterConfig::parse(text);
        assert_eq!((c.max_array_size, c.max_job_count, c.accounting), (8, Some(10000), false));
        let c = ClusterConfig::parse("AccountingStorageType = accounting_storage/slurmdbd\n");
        assert_eq!((c.max_array_size, c.accounting), (DEFAULT_MAX_ARRAY_SIZE, true));
    }

    #[test]
    fn records_round_trip_with_offsets() {
        let dir = std::env::temp_dir().join(format!("ipva-jobs-{}", std::process::id()));
        std::fs::create_dir_all(crate::results::ResultsDir::new(&dir).slurm()).unwrap();
        let _ = std::fs::remove_file(crate::results::ResultsDir::new(&dir).slurm().join(JOBS_FILE));
        // An old-style line (no offset, no shards per task), then a second block of 2-shard tasks.
        std::fs::write(crate::results::ResultsDir::new(&dir).slurm().join(JOBS_FILE), "array\t10\t0-3\t0\n").unwrap();
        let rec = JobRecord {
            kind: JobKind::Array,
            job: "11".into(),
            shards: vec![8, 9, 10],
            offset: 4,
            per_task: 2,
            stage: String::new(),
        };
        record(&dir, &rec).unwrap();
        let merge = JobRecord {
            kind: JobKind::Merge,
            job: "12".into(),
            shards: vec![],
            offset: 0,
            per_task: 1,
            stage: String::new(),
        };
        record(&dir, &merge).unwrap();
        // A stage's tasks are apart from the plain sweep's.
        let staged = JobRecord {
            job: "13".into(),
            shards: vec![3],
            offset: 0,
            per_task: 1,
            stage: "screen".into(),
            ..rec.clone()
        };
        record(&dir, &staged).unwrap();
        assert_eq!(latest_tasks(&dir, "screen")[&3], ("13".to_string(), "3".to_string()));
        let recs = records(&dir);
        assert_eq!(recs[1], rec);
        let tasks = latest_tasks(&dir, "");
        assert_eq!(tasks[&3], ("10".to_string(), "3".to_string()));
        assert_eq!(tasks[&9], ("11".to_string(), "0".to_string()));
        assert_eq!(tasks[&10], ("11".to_string(), "1".to_string()));
        assert_eq!(latest_merge(&dir).map(|r| r.job).as_deref(), Some("12"));
        // A new file starts with the header, which reading skips.
        std::fs::remove_file(crate::results::ResultsDir::new(&dir).slurm().join(JOBS_FILE)).unwrap();
        record(&dir, &rec).unwrap();
        let text = std::fs::read_to_string(crate::results::ResultsDir::new(&dir).slurm().join(JOBS_FILE)).unwrap();
        assert!(text.starts_with(JOBS_HEADER), "{text}");
        assert_eq!(records(&dir), vec![rec]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
