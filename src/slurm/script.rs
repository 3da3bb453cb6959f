//! The array and merge scripts of a sweep, made from the templates `slurm/array.sbatch` and
//! `slurm/merge.sbatch` (compiled in), and the records written beside them.

use std::path::{Path, PathBuf};

use super::layout::Layout;
use super::{
    ARRAY_SCRIPT, COMMAND_FILE, LOGS_DIR, MERGE_SCRIPT, OPTIONS_FILE, SlurmError, SlurmOptions, array_ranges,
    resume_command, shell_quote,
};

const ARRAY_TEMPLATE: &str = include_str!("../../slurm/array.sbatch");
const MERGE_TEMPLATE: &str = include_str!("../../slurm/merge.sbatch");

/// Seconds before its time limit that a task gets SIGTERM (`--signal=B:TERM@60`): the batch
/// shell is `ipva` itself (`exec`), which stops within a few thousand steps and leaves its
/// `.stopped` marker, well before SLURM's KILL.
pub const SIGNAL_GRACE_SECONDS: u64 = 60;

/// Everything the two scripts are made from.
#[derive(Debug, Clone)]
pub struct ScriptInputs {
    pub name: String,
    /// The spec hash, which tells apart two sweeps whose names begin alike in a job name.
    pub hash: u64,
    pub shards: usize,
    pub points: usize,
    /// Absolute results directory.
    pub out_dir: PathBuf,
    /// Absolute path of the `ipva` executable that the tasks run.
    pub ipva: PathBuf,
    pub options: SlurmOptions,
    /// The cluster's `MaxArraySize`.
    pub max_array_size: usize,
    /// The stage of a pruned sweep these scripts run (its shards), if any.
    pub stage: Option<String>,
    /// What the job after the array does: merge, or submit the next stage.
    pub then: Then,
}

/// The job that follows an array job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Then {
    /// `ipva merge DIR`: the last (or only) stage is done.
    Merge,
    /// `ipva slurm submit --resume DIR`: a stage of a pruned sweep is done, and the next
    /// stage's points follow from its results, so its array is submitted from here.
    NextStage,
}

impl Then {
    /// The start of the job's log name under `DIR/slurm/logs/`: `merge_<job>.out`, or
    /// `next_<job>.out` for the job that plans and submits the next stage.
    pub fn log_prefix(self) -> &'static str {
        match self {
            Then::Merge => "merge",
            Then::NextStage => "next",
        }
    }

    /// What the job is called in `ipva slurm submit`'s and `ipva status`'s lines.
    pub fn job_name(self) -> &'static str {
        match self {
            Then::Merge => "merge job",
            Then::NextStage => "stage job",
        }
    }

    /// What the job is and does, in its log's first line.
    pub fn job_words(self) -> &'static str {
        match self {
            Then::Merge => "merge job",
            Then::NextStage => "stage job (plans and submits the next stage, or merges after the last)",
        }
    }
}

/// The array and merge scripts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scripts {
    pub array: String,
    pub merge: String,
}

impl ScriptInputs {
    pub fn slurm_dir(&self) -> PathBuf {
        crate::results::ResultsDir::new(&self.out_dir).slurm()
    }

    pub fn layout(&self) -> Layout {
        Layout::new(self.shards, self.options.per_task(), self.max_array_size)
    }

    /// The array job's name, at most 8 characters so that `squeue`'s default width shows it
    /// whole: `--job-name`, else the sweep's name when it is that short, else its first 5
    /// characters and 2 hex digits of the spec hash (`ch5-full-scale` → `ch5-f-3a`).
    pub fn job_name(&self) -> String {
        if let Some(name) = &self.options.job_name {
            return name.clone();
        }
        let clean: String =
            self.name.chars().map(|c| if c.is_ascii_alphanumeric() || "_.-".contains(c) { c } else { '_' }).collect();
        if clean.len() <= 8 {
            return clean;
        }
        format!("{}-{:02x}", &clean[..5], self.hash & 0xff)
    }

    /// The merge job's name: `m.` (`n.` where it submits the next stage) and the first 6
    /// characters of the array job's name.
    pub fn merge_job_name(&self) -> String {
        let name = self.job_name();
        let prefix = if self.then == Then::NextStage { "n." } else { "m." };
        format!("{prefix}{}", &name[..name.len().min(6)])
    }

    /// The file names of the array script and of the script after it under `DIR/slurm/`:
    /// `array.sbatch` and `merge.sbatch`, or per stage `array-<stage>.sbatch` and
    /// `next-<stage>.sbatch` (or `merge.sbatch` after the last stage).
    pub fn script_names(&self) -> (String, String) {
        let after = match (&self.stage, self.then) {
            (Some(stage), Then::NextStage) => format!("next-{stage}.sbatch"),
            _ => MERGE_SCRIPT.to_string(),
        };
        match &self.stage {
            Some(stage) => (format!("array-{stage}.sbatch"), after),
            None => (ARRAY_SCRIPT.to_string(), after),
        }
    }

    /// The `--array` value of these task ids, at most K at once.
    pub fn array_spec(&self, indices: &[usize]) -> String {
        let ranges = array_ranges(indices);
        match self.options.max_concurrent {
            Some(k) => format!("{ranges}%{k}"),
            None => ranges,
        }
    }

    fn resources(&self, cpus: u64) -> Vec<String> {
        let o = &self.options;
        let mut lines = vec![format!("#SBATCH --cpus-per-task={cpus}"), "#SBATCH --open-mode=append".to_string()];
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
        let first = self.layout().arrays(&all).into_iter().next().map(|p| p.indices).unwrap_or_default();
        let mut array_lines = vec![
            format!("#SBATCH --job-name={}", self.job_name()),
            format!("#SBATCH --array={}", self.array_spec(&first)),
            format!("#SBATCH --output={}/task_%A_%a.out", logs.display()),
            format!("#SBATCH --signal=B:TERM@{SIGNAL_GRACE_SECONDS}"),
        ];
        array_lines.extend(self.resources(self.options.cpus()));
        let mut merge_lines = vec![
            format!("#SBATCH --job-name={}", self.merge_job_name()),
            format!("#SBATCH --output={}/{}_%j.out", logs.display(), self.then.log_prefix()),
        ];
        merge_lines.extend(self.resources(1));
        let spec = crate::results::ResultsDir::new(&self.out_dir).spec_copy();
        let fill = |template: &str, sbatch: &[String]| {
            template
                .replace("{{name}}", &self.name)
                .replace("{{shards}}", &self.shards.to_string())
                .replace("{{last}}", &self.shards.saturating_sub(1).to_string())
                .replace("{{per_task}}", &self.options.per_task().to_string())
                .replace("{{points}}", &self.points.to_string())
                .replace("{{sbatch}}", &sbatch.join("\n"))
                .replace("{{setup}}", &self.setup())
                .replace("{{ipva}}", &shell_quote(&self.ipva.display().to_string()))
                .replace("{{spec}}", &shell_quote(&spec.display().to_string()))
                .replace("{{out}}", &shell_quote(&self.out_dir.display().to_string()))
                .replace("{{cpus}}", &self.options.cpus().to_string())
                .replace("{{resume}}", &resume_command(&self.out_dir))
                .replace("{{stage_words}}", &self.stage.as_ref().map(|s| format!(", stage {s}")).unwrap_or_default())
                .replace("{{stage_arg}}", &self.stage.as_ref().map(|s| format!(" --stage {s}")).unwrap_or_default())
                .replace("{{job_words}}", self.then.job_words())
                .replace(
                    "{{then_words}}",
                    match self.then {
                        Then::Merge => "the merge job",
                        Then::NextStage => "the job that submits the next stage",
                    },
                )
                .replace(
                    "{{then}}",
                    match self.then {
                        Then::Merge => "merge",
                        Then::NextStage => "slurm submit --resume",
                    },
                )
        };
        Scripts { array: fill(ARRAY_TEMPLATE, &array_lines), merge: fill(MERGE_TEMPLATE, &merge_lines) }
    }

    /// Write the scripts and the logs directory under `DIR/slurm/`. The options are written
    /// only once a submission went through ([`ScriptInputs::write_options`]), so that a refused
    /// one is not reused by `--resume`.
    pub fn write(&self, scripts: &Scripts) -> Result<(), SlurmError> {
        let dir = self.slurm_dir();
        let logs = dir.join(LOGS_DIR);
        std::fs::create_dir_all(&logs).map_err(|source| SlurmError::Io { what: "creating", path: logs, source })?;
        let (array, after) = self.script_names();
        for (name, text) in [(array, &scripts.array), (after, &scripts.merge)] {
            write_file(&dir.join(name), text)?;
        }
        Ok(())
    }

    /// Record the options of a submission that SLURM accepted, for `--resume`.
    pub fn write_options(&self) -> Result<(), SlurmError> {
        let options = serde_json::to_string_pretty(&self.options).unwrap_or_default();
        write_file(&self.slurm_dir().join(OPTIONS_FILE), &options)
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), SlurmError> {
    crate::io::atomic::write(path, text.as_bytes()).map_err(|e| SlurmError::Io {
        what: "writing",
        path: path.to_path_buf(),
        source: std::io::Error::other(format!("{e:#}")),
    })
}

/// Append the command line of a submission to `DIR/slurm/command.txt` (for `summary.md`).
pub fn record_command(out_dir: &Path, command: &str) -> Result<(), SlurmError> {
    use std::io::Write;
    let path = crate::results::ResultsDir::new(out_dir).slurm().join(COMMAND_FILE);
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| writeln!(f, "{command}"))
        .map_err(|source| SlurmError::Io { what: "appending to", path, source })
}

/// The submissions recorded in `DIR/slurm/command.txt`, first first; empty if none.
pub fn recorded_commands(out_dir: &Path) -> Vec<String> {
    std::fs::read_to_string(crate::results::ResultsDir::new(out_dir).slurm().join(COMMAND_FILE))
        .map(|t| t.lines().filter(|l| !l.trim().is_empty()).map(String::from).collect())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(name: &str, job_name: Option<&str>) -> ScriptInputs {
        ScriptInputs {
            name: name.into(),
            hash: 0x1234_5678_9abc_def0,
            shards: 3,
            points: 9,
            out_dir: "/r".into(),
            ipva: "/bin/ipva".into(),
            options: SlurmOptions { job_name: job_name.map(String::from), ..Default::default() },
            max_array_size: 1001,
            stage: None,
            then: Then::Merge,
        }
    }

    #[test]
    fn job_names_fit_squeue_and_tell_sweeps_apart() {
        assert_eq!(inputs("smoke", None).job_name(), "smoke");
        assert_eq!(inputs("ch5-full-scale", None).job_name(), "ch5-f-f0");
        assert_eq!(inputs("ch5-full-scale", None).merge_job_name(), "m.ch5-f-");
        assert_eq!(inputs("ch5-full-scale", Some("c5")).job_name(), "c5");
        assert!(inputs("a very long name", None).job_name().len() <= 8);
    }

    #[test]
    fn scripts_carry_signal_append_and_the_task_range() {
        let s = inputs("smoke", None).render();
        assert!(s.array.contains("#SBATCH --signal=B:TERM@60\n") && s.array.contains("#SBATCH --open-mode=append\n"));
        assert!(s.merge.contains("#SBATCH --open-mode=append\n") && !s.merge.contains("--signal"));
        assert!(s.array.contains("#SBATCH --array=0-2\n"), "{}", s.array);
        assert!(s.merge.contains("exec /bin/ipva merge /r"), "{}", s.merge);
    }

    #[test]
    fn a_stage_runs_its_own_shards_and_then_submits_the_next() {
        let staged = ScriptInputs { stage: Some("screen".into()), then: Then::NextStage, ..inputs("map", None) };
        let s = staged.render();
        assert!(s.array.contains("--out /r --stage screen --shard \"$FIRST-$LAST/3\""), "{}", s.array);
        assert!(s.merge.contains("exec /bin/ipva slurm submit --resume /r"), "{}", s.merge);
        assert!(s.merge.contains("/next_%j.out\n") && !s.merge.contains("merge_%j"), "{}", s.merge);
        assert!(s.merge.contains("echo \"[ipva] stage job (plans and submits the next stage"), "{}", s.merge);
        assert_eq!(staged.script_names(), ("array-screen.sbatch".to_string(), "next-screen.sbatch".to_string()));
        assert!(staged.merge_job_name().starts_with("n."));
        let last = ScriptInputs { stage: Some("monte-carlo".into()), then: Then::Merge, ..inputs("map", None) };
        assert_eq!(last.script_names().1, "merge.sbatch");
        assert!(last.render().merge.contains("ipva merge /r"));
    }
}
