//! Sweep specs: the TOML file a researcher writes ([`SweepSpec`], which mirrors the file and
//! only checks its shape) and the resolved [`Plan`] the runner uses (grid points with keys,
//! shards, seeds, paths).
//!
//! Every error names the file, the line and column, the key, and what is allowed, and is
//! raised before any Monte Carlo work starts. `sweeps/README.md` documents every key.

mod axes;
mod bounds;
mod method;
mod plan;
mod points;
pub mod prune;
mod slurm;

pub use method::{Evaluation, LimitCurves, Method, MethodSpec};

pub use plan::{Plan, Scope};
pub use points::PlannedPoint;
pub use slurm::{OptionError, SlurmOptions};

use std::collections::BTreeMap;
use std::ops::Range;

use serde::Deserialize;
use toml::Spanned;

/// The TOML file, as written. Unknown keys are refused.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Sweep name: the default output directory is `results/<name>/`.
    pub name: Spanned<String>,
    /// Model: sdof, sdof-harvester or quarter-car.
    pub model: Spanned<String>,
    /// Seed of every random stream in the sweep.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Free text, kept with the results.
    #[serde(default)]
    pub description: Option<String>,
    /// Values shared by every point: model parameters and the physical keys.
    #[serde(default)]
    pub fixed: BTreeMap<String, Spanned<ValueSpec>>,
    /// Swept keys, in order: the first axis varies slowest.
    #[serde(default)]
    pub axis: Vec<Spanned<AxisSpec>>,
    /// Per-point reference values that a derived axis can be a fraction of.
    #[serde(default)]
    pub reference: BTreeMap<String, Spanned<ReferenceSpec>>,
    #[serde(default)]
    pub ensemble: crate::ensemble::options::EnsembleOptions,
    /// `[method]`: Monte Carlo (default) or the moment method, and limit-point curves.
    #[serde(default)]
    pub method: Option<Spanned<MethodSpec>>,
    /// `[prune]`: a coarse Monte Carlo pass refined near class changes.
    #[serde(default)]
    pub prune: Option<Spanned<prune::PruneSpec>>,
    /// `[wpi]`: settings of the WPI detector for `ipva wpi SPEC` (the seed's by default).
    #[serde(default)]
    pub wpi: crate::detect::wpi::WpiOptions,
    /// Number of shards (contiguous runs of points); exclusive with `points_per_shard`.
    #[serde(default)]
    pub shards: Option<Spanned<u64>>,
    #[serde(default)]
    pub points_per_shard: Option<Spanned<u64>>,
    /// Output directory; default `results/<name>` relative to the current directory. A
    /// relative path inside the working directory (no `..`, not absolute); `--out` takes any.
    #[serde(default)]
    pub output: Option<Spanned<String>>,
    /// `[slurm]`: defaults for `ipva slurm submit` (resources only: never part of the results).
    #[serde(default)]
    pub slurm: Option<SlurmOptions>,
}

fn default_seed() -> u64 {
    1
}

/// A fixed value or an axis value: a number, or a name (`table`, `road_class`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ValueSpec {
    Number(f64),
    Text(String),
}

impl ValueSpec {
    pub fn to_value(&self) -> crate::model::Value {
        match self {
            ValueSpec::Number(x) => crate::model::Value::Number(*x),
            ValueSpec::Text(s) => crate::model::Value::Text(s.clone()),
        }
    }
}

/// One `[[axis]]` table: a key and exactly one of `values`, `linear`, `log`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    pub key: Spanned<String>,
    #[serde(default)]
    pub values: Option<Spanned<Vec<ValueSpec>>>,
    #[serde(default)]
    pub linear: Option<Spanned<RangeSpec>>,
    #[serde(default)]
    pub log: Option<Spanned<RangeSpec>>,
    /// Sweep `key` as a fraction of a per-point value: `xi_e_max` (the generator's, from the
    /// physical table) or the name of a `[reference.NAME]` table.
    #[serde(default)]
    pub fraction_of: Option<Spanned<String>>,
}

/// `num` values from `start` to `stop`, both included.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    pub start: f64,
    pub stop: f64,
    pub num: u64,
}

/// A per-point reference value, piecewise linear in one resolved parameter `by`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    pub by: String,
    pub at: Vec<f64>,
    pub values: Vec<f64>,
}

/// A refused spec: where, which key, and what is wrong or allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}{}", source_line(.snippet))]
pub struct SpecError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    pub key: String,
    pub message: String,
    snippet: String,
}

fn source_line(snippet: &str) -> String {
    if snippet.is_empty() { String::new() } else { format!("\n    | {snippet}") }
}

/// The longest source line echoed in an error, in characters.
const SNIPPET_CHARS: usize = 160;

/// Text safe to print on a terminal: control characters (escape sequences, NUL, CR) shown as
/// escapes, and at most `max` characters, the rest elided with `…`.
pub(crate) fn printable(text: &str, max: usize) -> String {
    let mut out = String::new();
    for (n, c) in text.chars().enumerate() {
        if n == max {
            out.push_str(" …");
            break;
        }
        match c {
            '\n' => out.push('\n'),
            c if c.is_control() => out.extend(c.escape_default()),
            c => out.push(c),
        }
    }
    out
}

/// At most [`SNIPPET_CHARS`] of a source line, around byte column `column` (1-based).
fn snippet_around(line: &str, column: usize) -> String {
    let chars = line.chars().count();
    if chars <= SNIPPET_CHARS {
        return printable(line, SNIPPET_CHARS);
    }
    let at = line.get(..column.saturating_sub(1).min(line.len())).map_or(0, |s| s.chars().count());
    let start = at.saturating_sub(SNIPPET_CHARS / 2).min(chars - SNIPPET_CHARS);
    let rest: String = line.chars().skip(start).collect();
    let body = printable(&rest, SNIPPET_CHARS);
    if start > 0 { format!("… {body}") } else { body }
}

/// The text of a spec file with its name, for turning byte spans into `file:line:column`.
#[derive(Debug, Clone)]
pub struct Source {
    pub file: String,
    pub text: String,
}

impl Source {
    /// 1-based line and column of a byte offset.
    fn line_column(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = self.text.get(..offset).unwrap_or("");
        let line = before.matches('\n').count() + 1;
        let column = before.rfind('\n').map_or(offset, |i| offset - i - 1) + 1;
        (line, column)
    }

    fn line_text(&self, line: usize) -> &str {
        self.text.lines().nth(line - 1).unwrap_or("").trim_end()
    }

    /// An error at a byte span.
    pub fn error(&self, span: Range<usize>, key: &str, message: impl Into<String>) -> SpecError {
        let (line, column) = self.line_column(span.start);
        let mut message = message.into();
        // Every message names its key; ParamError's already do.
        if !message.contains(&format!("`{key}`")) {
            message = format!("`{key}`: {message}");
        }
        SpecError {
            file: self.file.clone(),
            line,
            column,
            key: key.to_string(),
            message: printable(&message, 4 * SNIPPET_CHARS),
            snippet: snippet_around(self.line_text(line), column),
        }
    }

    /// The span of a dotted key (`ensemble.adaptive.first`), else of the nearest table that
    /// holds it, else the file's start. Errors found after parsing (ranges, rules between keys)
    /// are located by their key this way, so the options types need no spans of their own.
    pub fn key_span(&self, dotted: &str) -> Range<usize> {
        let Ok(root) = toml::de::DeTable::parse(&self.text) else {
            return 0..0;
        };
        let mut table = root.get_ref();
        let mut span = 0..0;
        for part in dotted.split('.') {
            let Some(value) = table.get(part) else { break };
            span = value.span();
            match value.get_ref() {
                toml::de::DeValue::Table(t) => table = t,
                _ => break,
            }
        }
        span
    }

    /// An error at the place of `key` in `[section]` ([`Source::key_span`]; `key` may be dotted,
    /// e.g. `adaptive.first`).
    pub fn error_at_key(&self, section: &str, key: &str, message: impl Into<String>) -> SpecError {
        self.error(self.key_span(&format!("{section}.{key}")), key, message)
    }

    /// An error about a key that is missing or has no span: points at the file's start.
    pub fn error_at_top(&self, key: &str, message: impl Into<String>) -> SpecError {
        self.error(0..0, key, message)
    }

    /// Parse the TOML into a [`SweepSpec`]; syntax, unknown-key and type errors are located.
    pub fn parse(&self) -> Result<SweepSpec, SpecError> {
        toml::from_str::<SweepSpec>(&self.text).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            let (line, column) = self.line_column(span.start);
            let message = e.message().trim();
            // "missing field `name`": the key is the missing one, not whatever the line holds.
            let missing = message.strip_prefix("missing field `").and_then(|m| m.split('`').next());
            let key = match missing {
                Some(k) => k.to_string(),
                None => key_at(self.line_text(line), column),
            };
            self.error(span, &key, hint(&key, message))
        })
    }
}

/// The key assigned at byte column `column` (1-based) of a line: the last `key =` before the
/// column, so that `num` inside `linear = { start = 0, stop = 1, num = 2.5 }` is named as
/// itself; else the line's first key, or the table header.
fn key_at(line: &str, column: usize) -> String {
    let before = line.get(..column.saturating_sub(1).min(line.len())).unwrap_or(line);
    if let Some(eq) = before.rfind('=') {
        let name = before[..eq].trim_end();
        let start = name.rfind(|c: char| !(c.is_ascii_alphanumeric() || "_-\"".contains(c))).map_or(0, |i| i + 1);
        let key = name[start..].trim_matches('"');
        if !key.is_empty() {
            return key.to_string();
        }
    }
    let line = line.trim();
    if let Some((key, _)) = line.split_once('=') {
        return key.trim().trim_matches('"').to_string();
    }
    line.trim_matches(|c| c == '[' || c == ']').trim().to_string()
}

/// The smallest value a whole-number key accepts (what `u64` alone would call ">= 0").
fn minimum(key: &str) -> u64 {
    match key {
        "realizations" | "first" => 2,
        "histogram_bins" => 8,
        "psd_segment" => 16,
        "shards" | "points_per_shard" | "num" | "chunk" | "lanes" | "cpus_per_task" | "max_concurrent"
        | "shards_per_task" => 1,
        _ => 0,
    }
}

/// Add what is allowed where serde's message does not say.
fn hint(key: &str, message: &str) -> String {
    let whole = format!("a whole number >= {}", minimum(key));
    let allowed = if message.contains("expected u64") {
        whole.as_str()
    } else if message.contains("expected f64") {
        "a number"
    } else if message.contains("expected a string") {
        "text in quotes"
    } else if message.contains("expected a sequence") {
        "a list [..]"
    } else if message.contains("expected struct") {
        "a table { key = value, .. } of the keys sweeps/README.md lists for it"
    } else if message.starts_with("invalid type") || message.starts_with("data did not match") {
        "a number for model parameters, V and R_l; text in quotes for table and road_class (see sweeps/README.md)"
    } else {
        return message.to_string();
    };
    format!("{message}; allowed: {allowed}")
}

/// A spec file that cannot be read, or is refused.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("reading the sweep spec {path}: {reason}")]
    Unreadable { path: String, reason: std::io::Error },
    #[error(transparent)]
    Refused(#[from] SpecError),
}

impl SweepSpec {
    /// Read and parse a spec file.
    pub fn read(path: &std::path::Path) -> Result<(Source, SweepSpec), ReadError> {
        let text = std::fs::read_to_string(path)
            .map_err(|reason| ReadError::Unreadable { path: path.display().to_string(), reason })?;
        let source = Source { file: path.display().to_string(), text };
        let spec = source.parse()?;
        Ok((source, spec))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(text: &str) -> Source {
        Source { file: "s.toml".into(), text: text.into() }
    }

    #[test]
    fn unknown_key_names_file_line_and_allowed_keys() {
        let err = source("name = \"a\"\nmodel = \"sdof\"\nsede = 3\n").parse().unwrap_err().to_string();
        assert!(err.starts_with("s.toml:3:1: ") && err.contains("`sede`"), "{err}");
        assert!(err.contains("expected one of") && err.contains("seed"), "{err}");
    }

    #[test]
    fn axis_values_and_ranges_parse() {
        let spec = source(
            "name = \"a\"\nmodel = \"quarter-car\"\n[fixed]\ntable = \"table-3.3\"\neta = 0.97\n\
             [[axis]]\nkey = \"d\"\nlog = { start = 0.02, stop = 0.2, num = 4 }\n\
             [[axis]]\nkey = \"xi_e\"\nvalues = [0.02, 1]\n",
        )
        .parse()
        .unwrap();
        assert_eq!(spec.axis.len(), 2);
        assert_eq!(spec.axis[1].get_ref().values.as_ref().unwrap().get_ref()[1], ValueSpec::Number(1.0));
        assert_eq!(*spec.fixed["table"].get_ref(), ValueSpec::Text("table-3.3".into()));
    }
}
