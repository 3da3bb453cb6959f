//! `[slurm]`: the resources and environment of a sweep's SLURM jobs, one type for the spec's
//! section (serde) and the flags of `ipva slurm submit` (clap), checked by one validator whose
//! errors name the key; the spec reports it at its `file:line:column`, the CLI as its flag.
//! Never part of the results (not hashed).

use serde::{Deserialize, Serialize};

/// Resources and environment of the jobs: the spec's `[slurm]` section, then the flags.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize, clap::Args)]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    /// SLURM partition (sbatch --partition).
    #[arg(long, value_name = "P")]
    pub partition: Option<String>,
    /// Time limit per task (sbatch --time), e.g. 2:00:00 or 1-00:00:00.
    #[arg(long, value_name = "T")]
    pub time: Option<String>,
    /// CPUs per task (sbatch --cpus-per-task); each task runs that many threads.
    #[arg(long, value_name = "C")]
    pub cpus_per_task: Option<u64>,
    /// Memory per task (sbatch --mem), e.g. 4G.
    #[arg(long, value_name = "M")]
    pub mem: Option<String>,
    /// At most K tasks at once (--array=...%K; per array job).
    #[arg(long, value_name = "K")]
    pub max_concurrent: Option<u64>,
    /// Account to charge (sbatch --account).
    #[arg(long, value_name = "A")]
    pub account: Option<String>,
    /// Each array task runs K shards in turn (fewer tasks: MaxArraySize, MaxJobCount); 1 if unset.
    #[arg(long, value_name = "K")]
    #[serde(default)]
    pub shards_per_task: Option<u64>,
    /// The jobs' name in squeue (at most 8 characters; default from the sweep's name).
    #[arg(long, value_name = "NAME")]
    #[serde(default)]
    pub job_name: Option<String>,
    /// An extra line for both scripts, e.g. "#SBATCH --qos=long" (repeatable).
    #[arg(long, value_name = "#SBATCH ...")]
    #[serde(default)]
    pub extra: Vec<String>,
    /// An environment module to `module load` before running (repeatable).
    #[arg(long = "module", value_name = "MODULE")]
    #[serde(default)]
    pub modules: Vec<String>,
    /// A shell line run before ipva, e.g. "export PATH=..." (repeatable).
    #[arg(long, value_name = "LINE")]
    #[serde(default)]
    pub setup: Vec<String>,
}

/// An option that is not allowed: its key (as the spec writes it), value and what is allowed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OptionError {
    pub key: &'static str,
    pub value: String,
    pub allowed: String,
}

impl OptionError {
    /// The flag of `ipva slurm submit` that sets the key.
    pub fn flag(&self) -> String {
        match self.key {
            "modules" => "--module".to_string(),
            key => format!("--{}", key.replace('_', "-")),
        }
    }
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
    if !ok {
        return Err("allowed: MINUTES, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS, e.g. 2:00:00".into());
    }
    // The leading field may be any size (90 minutes, 48 hours); minutes and seconds after it
    // are below 60, and hours after days below 24.
    let value = |p: &str| p.parse::<u64>().unwrap_or(u64::MAX);
    if let Some(p) = parts.iter().skip(1).find(|p| value(p) > 59) {
        return Err(format!("{p} minutes or seconds: allowed 00 to 59, e.g. 2:30:00"));
    }
    if days.is_some() && value(parts[0]) > 23 {
        return Err(format!("{} hours after the days: allowed 0 to 23, e.g. 1-12:00:00", parts[0]));
    }
    Ok(())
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
        "--signal",
        "--open-mode",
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

/// A job name: a word of at most 8 characters, so that `squeue`'s default `%.8j` shows it whole.
pub fn check_job_name(value: &str) -> Result<(), String> {
    check_word(value, "")?;
    if value.len() > 8 {
        return Err("allowed: at most 8 characters (squeue shows 8 by default)".into());
    }
    Ok(())
}

fn check_positive(value: u64) -> Result<(), String> {
    if value >= 1 { Ok(()) } else { Err("allowed: a whole number >= 1".into()) }
}

impl SlurmOptions {
    /// Check every option; an error names the key, the value and what is allowed.
    pub fn validate(&self) -> Result<(), OptionError> {
        let bad = |key: &'static str, value: &str, allowed: String| OptionError { key, value: value.into(), allowed };
        let text = |key: &'static str, value: &Option<String>, f: &dyn Fn(&str) -> Result<(), String>| {
            value.as_ref().map_or(Ok(()), |v| f(v).map_err(|allowed| bad(key, v, allowed)))
        };
        text("partition", &self.partition, &|v| check_word(v, ","))?;
        text("account", &self.account, &|v| check_word(v, ""))?;
        text("time", &self.time, &check_time)?;
        text("mem", &self.mem, &check_mem)?;
        text("job_name", &self.job_name, &check_job_name)?;
        for (key, value) in [
            ("cpus_per_task", self.cpus_per_task),
            ("max_concurrent", self.max_concurrent),
            ("shards_per_task", self.shards_per_task),
        ] {
            if let Some(v) = value {
                check_positive(v).map_err(|allowed| bad(key, &v.to_string(), allowed))?;
            }
        }
        let lines = |key: &'static str, lines: &[String], f: &dyn Fn(&str) -> Result<(), String>| {
            lines.iter().try_for_each(|l| f(l).map_err(|allowed| bad(key, l, allowed)))
        };
        lines("extra", &self.extra, &check_extra)?;
        lines("modules", &self.modules, &|v| check_word(v, "/+"))?;
        lines("setup", &self.setup, &|v| {
            if v.contains('\n') { Err("allowed: one shell line per entry".into()) } else { Ok(()) }
        })?;
        Ok(())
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
            shards_per_task: over.shards_per_task.or(self.shards_per_task),
            job_name: over.job_name.clone().or_else(|| self.job_name.clone()),
            extra,
            modules: if over.modules.is_empty() { self.modules.clone() } else { over.modules.clone() },
            setup: if over.setup.is_empty() { self.setup.clone() } else { over.setup.clone() },
        }
    }

    pub fn cpus(&self) -> u64 {
        self.cpus_per_task.unwrap_or(1)
    }

    pub fn per_task(&self) -> usize {
        self.shards_per_task.unwrap_or(1) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_and_memory() {
        for ok in ["30", "10:00", "2:00:00", "1-12", "1-12:30", "2-00:00:00"] {
            assert!(check_time(ok).is_ok(), "{ok}");
        }
        for ok in ["90", "90:30", "48:00:00", "1-23:59:59"] {
            assert!(check_time(ok).is_ok(), "{ok}");
        }
        for bad in ["", "2h", "1:2:3:4", "-1", "1-", "a:b", "25:99:99", "10:60", "1-24", "1-12:60"] {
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
        assert!(check_extra("#SBATCH --signal=B:USR1@60").is_err());
        assert!(check_extra("#SBATCH --open-mode=truncate").is_err());
    }

    #[test]
    fn job_names_fit_squeue() {
        assert!(check_job_name("ch5-full").is_ok());
        assert!(check_job_name("ch5-full-scale").is_err() && check_job_name("a b").is_err());
    }
}
