//! The options of a SLURM submission: the spec's `[slurm]` section, then the flags, each
//! checked with an error that names the key or flag and what is allowed.

use serde::{Deserialize, Serialize};
use toml::Spanned;

use super::{SlurmError, option_error};
use crate::spec::{SlurmSpec, Source, SpecError};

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
    /// Shards one array task runs, one after the other (`--shards-per-task`); 1 if unset.
    #[serde(default)]
    pub shards_per_task: Option<u64>,
    /// The jobs' name (`--job-name`); by default [`super::ScriptInputs::job_name`].
    #[serde(default)]
    pub job_name: Option<String>,
    #[serde(default)]
    pub extra: Vec<String>,
    #[serde(default)]
    pub modules: Vec<String>,
    #[serde(default)]
    pub setup: Vec<String>,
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
    /// Check every option given as a flag; errors name the flag and what is allowed.
    pub fn validate(&self) -> Result<(), SlurmError> {
        let check = |key: &str, value: Option<&String>, f: &dyn Fn(&str) -> Result<(), String>| {
            value.map_or(Ok(()), |v| f(v).map_err(|allowed| option_error(key, v, &allowed)))
        };
        check("--partition", self.partition.as_ref(), &|v| check_word(v, ","))?;
        check("--account", self.account.as_ref(), &|v| check_word(v, ""))?;
        check("--time", self.time.as_ref(), &check_time)?;
        check("--mem", self.mem.as_ref(), &check_mem)?;
        check("--job-name", self.job_name.as_ref(), &check_job_name)?;
        for (key, value) in [
            ("--cpus-per-task", self.cpus_per_task),
            ("--max-concurrent", self.max_concurrent),
            ("--shards-per-task", self.shards_per_task),
        ] {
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
            shards_per_task: number(&s.shards_per_task, "shards_per_task")?,
            job_name: text(&s.job_name, "job_name", &check_job_name)?,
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
        assert!(check_extra("#SBATCH --signal=B:USR1@60").is_err());
        assert!(check_extra("#SBATCH --open-mode=truncate").is_err());
    }

    #[test]
    fn job_names_fit_squeue() {
        assert!(check_job_name("ch5-full").is_ok());
        assert!(check_job_name("ch5-full-scale").is_err() && check_job_name("a b").is_err());
    }
}
