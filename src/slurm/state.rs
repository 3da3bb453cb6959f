//! What SLURM says of submitted jobs: `squeue` for queued and running tasks, then `sacct`, or
//! `scontrol show job` where accounting is off, for those that ended; and where their logs are.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{LOGS_DIR, on_path, parse_ranges, run};

/// The state SLURM reports for a task or job, e.g. `PENDING`, `RUNNING`, `COMPLETED`, `FAILED`,
/// `CANCELLED`, `TIMEOUT`, with the exit code where known and, for a queued job, why it waits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskState {
    pub state: String,
    pub exit_code: Option<String>,
    /// `squeue`'s reason (`Dependency`, `Resources`, ...) for a job still queued.
    pub reason: Option<String>,
}

impl TaskState {
    pub fn active(&self) -> bool {
        ["PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "REQUEUED", "RESIZING", "SUSPENDED"]
            .iter()
            .any(|s| self.state.starts_with(s))
    }

    /// `PENDING (Dependency)`, `COMPLETED, exit 0:0`.
    pub fn describe(&self) -> String {
        let mut text = self.state.clone();
        if let Some(r) = self.reason.as_ref().filter(|r| !r.is_empty() && r.as_str() != "None") {
            text += &format!(" ({r})");
        }
        if let Some(c) = &self.exit_code {
            text += &format!(", exit {c}");
        }
        text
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
                    states
                        .insert(f[0].to_string(), TaskState { state, exit_code: Some(f[2].to_string()), reason: None });
                }
            }
        } else if let Ok(out) = run("scontrol", &["-o", "show", "job", job].map(String::from)) {
            scontrol_states(&out, &mut states);
        }
        let args = ["-h", "-r", "-o", "%i|%T|%r", "-j", job].map(String::from);
        if let Ok(out) = run("squeue", &args) {
            for line in out.lines() {
                let mut f = line.trim().split('|');
                if let (Some(id), Some(state)) = (f.next(), f.next()) {
                    let reason = f.next().map(str::to_string);
                    states.insert(id.to_string(), TaskState { state: state.to_string(), exit_code: None, reason });
                }
            }
        }
    }
    Some(states)
}

/// The tasks of `scontrol -o show job` lines (one per job or array record).
fn scontrol_states(out: &str, states: &mut BTreeMap<String, TaskState>) {
    for line in out.lines() {
        let field = |name: &str| line.split_whitespace().find_map(|w| w.strip_prefix(name).map(str::to_string));
        let (Some(state), Some(job_id)) = (field("JobState="), field("ArrayJobId=").or(field("JobId="))) else {
            continue;
        };
        let exit_code = field("ExitCode=");
        let reason = field("Reason=");
        match field("ArrayTaskId=") {
            Some(tasks) => {
                for t in parse_ranges(&tasks) {
                    let s = TaskState { state: state.clone(), exit_code: exit_code.clone(), reason: reason.clone() };
                    states.insert(format!("{job_id}_{t}"), s);
                }
            }
            None => {
                states.insert(job_id, TaskState { state, exit_code, reason });
            }
        }
    }
}

/// The log file of one array task: `task_<job>_<index>.out`, or the name of submissions made
/// before it (`ipva-<name>_<job>_<index>.out`) where that is the one that exists.
pub fn task_log(out_dir: &Path, name: &str, job: &str, task: &str) -> PathBuf {
    let logs = crate::results::ResultsDir::new(out_dir).slurm().join(LOGS_DIR);
    let old = logs.join(format!("ipva-{name}_{job}_{task}.out"));
    if old.exists() { old } else { logs.join(format!("task_{job}_{task}.out")) }
}

/// The log file of the job after an array (`then`: the merge, or the stage job that submits
/// the next stage), or the name of submissions made before it where that is the one that exists
/// (`ipva-<name>-merge_<job>.out`, and `merge_<job>.out` for a stage job).
pub fn merge_log(out_dir: &Path, name: &str, job: &str, then: super::Then) -> PathBuf {
    let logs = crate::results::ResultsDir::new(out_dir).slurm().join(LOGS_DIR);
    let current = logs.join(format!("{}_{job}.out", then.log_prefix()));
    [logs.join(format!("ipva-{name}-merge_{job}.out")), logs.join(format!("merge_{job}.out"))]
        .into_iter()
        .find(|old| !current.exists() && old.exists())
        .unwrap_or(current)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scontrol_lines_give_every_task() {
        let out = "JobId=7 ArrayJobId=7 ArrayTaskId=0-2 JobState=PENDING Reason=Resources ExitCode=0:0\nJobId=9 JobState=PENDING Reason=Dependency ExitCode=0:0\n";
        let mut states = BTreeMap::new();
        scontrol_states(out, &mut states);
        assert_eq!(states.len(), 4);
        assert_eq!(states["9"].describe(), "PENDING (Dependency), exit 0:0");
        assert!(states["7_2"].active());
    }
}
