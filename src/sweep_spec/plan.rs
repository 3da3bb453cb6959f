//! The resolved plan of a sweep: every grid point's key, the shards, the seed, the ensemble
//! settings and the output paths, and the points resolved in full ([`Scope`]). `ipva plan`,
//! `ipva slurm submit` and a whole run check the whole spec — every point is resolved and its
//! step checked against its fastest mode — so a bad spec fails before any Monte Carlo work
//! starts; a task of a submitted sweep resolves its own shards' points only.

use std::ops::Range;
use std::path::{Path, PathBuf};

use super::points::{Grid, PlannedPoint, describe};
use super::{AxisSpec, Source, SpecError, SweepSpec, bounds};
use crate::ensemble::EnsembleSettings;
use crate::grid::Axis;
use crate::hash::Fnv;
use crate::model::{ModelKind, Value};
use crate::shard::{self, ShardId};

/// The largest grid a spec may expand to: far beyond any Monte Carlo budget, but small
/// enough that expanding it cannot exhaust memory.
pub const MAX_POINTS: usize = 10_000_000;

/// The most steps one realization may take (`t_end / dt`): a day of one core's time for a
/// single realization at the kernel's speed, far beyond any study in the seed, and small
/// enough that a step count never saturates.
pub const MAX_STEPS: f64 = 1e9;

/// Which points a plan resolves in full (parameters, step checked, kept in `points`); the
/// keys of every point are computed whatever the scope.
#[derive(Debug, Clone, Copy)]
pub enum Scope<'a> {
    /// Every point, checked and kept.
    Whole,
    /// Every point checked, none kept: all a submission needs to refuse a bad spec.
    Checked,
    /// The points of these shards (contiguous), checked and kept; the others are only keyed
    /// (on a plain grid without resolving them), so a step too large elsewhere in the grid is
    /// not this plan's to find: `ipva plan` and `ipva slurm submit` check every point.
    Shards(&'a [ShardId]),
}

/// A sweep ready to run.
#[derive(Debug, Clone)]
pub struct Plan {
    pub source: Source,
    pub name: String,
    pub kind: ModelKind,
    pub seed: u64,
    pub settings: EnsembleSettings,
    pub fixed: Vec<(String, Value)>,
    pub axes: Vec<Axis>,
    /// The key of every point, in plan order.
    pub keys: Vec<u64>,
    /// The points resolved in full: those of `resolved`, a range of plan positions (all of
    /// them, unless the plan was resolved for some shards only, [`Scope::Shards`]).
    pub points: Vec<PlannedPoint>,
    pub resolved: Range<usize>,
    /// Point index ranges of the shards, in order.
    pub shards: Vec<Range<usize>>,
    /// Hash of everything that determines the results and their layout (not comments, not
    /// the output directory, not the chunk size).
    pub hash: u64,
    /// Hash of everything that changes a value (the `hash` without the shard layout and the
    /// stage): the `spec_hash` column, the same for every stage of a pruned sweep.
    pub spec_hash: u64,
    pub out_dir: PathBuf,
    /// `[method]`: how points are evaluated, and the limit-point curves to trace.
    pub method: super::Method,
    /// `[prune]`: Monte Carlo on a coarse lattice refined near class changes, or where the
    /// averaged detector is not sure.
    pub prune: Option<super::prune::Prune>,
    /// For one stage of a staged sweep (`coarse`, `refine`, `screen`, `monte-carlo`, ...): its
    /// name, which names its shard directory; `None` for the whole sweep.
    pub stage: Option<String>,
    /// `[wpi]`: settings for `ipva wpi SPEC` (not part of the hash: they change no Monte Carlo
    /// result; `wpi_map.parquet` records them).
    pub wpi: crate::detect::wpi::WpiSettings,
    /// Defaults for `ipva slurm submit` from the `[slurm]` section (not part of the hash).
    pub slurm: super::SlurmOptions,
    /// `[ensemble] max_non_finite`: the largest fraction of a point's realizations that may go
    /// non-finite (they are excluded) before the point fails. Not part of the hash: it
    /// changes no value, only whether a point is accepted.
    pub max_non_finite: f64,
}

impl Plan {
    /// Read, parse and resolve a spec file.
    pub fn from_file(path: &Path) -> Result<Plan, super::ReadError> {
        Plan::from_file_in(path, Scope::Whole)
    }

    /// Read, parse and resolve a spec file, resolving the points of `scope` in full.
    pub fn from_file_in(path: &Path, scope: Scope) -> Result<Plan, super::ReadError> {
        let (source, spec) = SweepSpec::read(path)?;
        Ok(Plan::resolve_in(source, spec, scope)?)
    }

    /// Resolve a spec from its text (as stored in a results directory).
    pub fn from_text(file: &str, text: &str) -> Result<Plan, SpecError> {
        Plan::from_text_in(file, text, Scope::Whole)
    }

    /// Resolve a spec from its text, resolving the points of `scope` in full.
    pub fn from_text_in(file: &str, text: &str, scope: Scope) -> Result<Plan, SpecError> {
        let source = Source { file: file.to_string(), text: text.to_string() };
        let spec = source.parse()?;
        Plan::resolve_in(source, spec, scope)
    }

    pub fn resolve(source: Source, spec: SweepSpec) -> Result<Plan, SpecError> {
        Plan::resolve_in(source, spec, Scope::Whole)
    }

    pub fn resolve_in(source: Source, spec: SweepSpec, scope: Scope) -> Result<Plan, SpecError> {
        let src = &source;
        let name = spec.name.get_ref().clone();
        if name.is_empty()
            || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            || name.starts_with('.')
        {
            return Err(src.error(
                spec.name.span(),
                "name",
                format!("{name:?}: allowed: letters, digits, '-', '_', '.' (it names the output directory)"),
            ));
        }
        let kind = ModelKind::from_name(spec.model.get_ref()).ok_or_else(|| {
            src.error(
                spec.model.span(),
                "model",
                format!("unknown model {:?}; allowed: {}", spec.model.get_ref(), ModelKind::names()),
            )
        })?;
        let at_key = |e: crate::ensemble::EnsembleError| {
            let key = e.key();
            src.error_at_key("ensemble", key, e.to_string())
        };
        let settings = spec.ensemble.settings().map_err(at_key)?;
        crate::ensemble::point::validate_adaptive(kind, &settings).map_err(at_key)?;
        bounds::check_steps(src, &spec.ensemble, &settings)?;
        let max_non_finite = spec.ensemble.max_non_finite().map_err(at_key)?;
        let fixed: Vec<(String, Value)> = spec.fixed.iter().map(|(k, v)| (k.clone(), v.get_ref().to_value())).collect();
        let axes = super::axes::resolve(src, &spec)?;
        let method = super::method::resolve(src, spec.method.as_ref(), kind, &axes)?;
        let wpi = super::method::resolve_wpi(src, &spec.wpi)?;
        let lengths: Vec<usize> = axes.iter().map(|a| a.values.len()).collect();
        let prune = super::prune::resolve(src, spec.prune.as_ref(), &lengths, &settings, kind)?;
        if let (Some(p), Some(at)) = (&prune, &spec.prune)
            && method.evaluation != super::Evaluation::MonteCarlo
        {
            return Err(src.error(
                at.span(),
                "prune",
                format!(
                    "[prune] method = {:?} spends Monte Carlo where it is needed; [method] kind = {:?} runs no Monte Carlo; allowed: [prune] with kind = \"monte-carlo\" (the default)",
                    p.method(),
                    method.name()
                ),
            ));
        }

        let locate = |key: &str, unknown_key: bool| -> Range<usize> {
            if let Some(a) = spec.axis.iter().find(|a| a.get_ref().key.get_ref() == key) {
                let a = a.get_ref();
                return match unknown_key {
                    true => a.key.span(),
                    false => values_span(a),
                };
            }
            if let Some(v) = spec.fixed.get(key) {
                return v.span();
            }
            // A parameter derived from the physical table (or a speed) fails: point there.
            ["V", "table"].iter().find_map(|k| spec.fixed.get(*k).map(|v| v.span())).unwrap_or(0..0)
        };
        let lengths: Vec<usize> = axes.iter().map(|a| a.values.len()).collect();
        let total = lengths.iter().try_fold(1u128, |acc, &n| acc.checked_mul(n as u128));
        if total.is_none_or(|t| t > MAX_POINTS as u128) {
            let total = total.map_or_else(|| "more than 10^38".to_string(), |t| t.to_string());
            return Err(src.error(
                spec.axis.first().map_or(0..0, |a| a.span()),
                "axis",
                format!("the axes give {total} points; allowed: at most {MAX_POINTS} per sweep (split it into several specs)"),
            ));
        }
        let count = lengths.iter().product();
        // Computed before the points, so that a shard's points can be chosen; refused after
        // them, as a bad point is the more telling error.
        let shards = shard_ranges(src, &spec, &settings, count);
        let (keep, check_all) = match (scope, &shards) {
            (Scope::Whole, _) => (0..count, true),
            (Scope::Checked, _) => (0..0, true),
            (Scope::Shards(ids), Ok(shards)) => (covered(ids, shards), false),
            (Scope::Shards(_), Err(_)) => (0..0, false),
        };
        let axis_span = |a: usize| spec.axis.get(a).map_or(0..0, |s| values_span(s.get_ref()));
        let grid =
            Grid { src, kind, fixed: &fixed, axes: &axes, settings: &settings, locate: &locate, axis_span: &axis_span };
        let resolved = grid.resolve(keep.clone(), check_all)?;
        let shards = shards?;
        let out_dir = match &spec.output {
            None => Path::new("results").join(&name),
            Some(output) => bounds::output_dir(src, output)?,
        };
        let slurm = spec.slurm.clone().unwrap_or_default();
        slurm
            .validate()
            .map_err(|e| src.error_at_key("slurm", e.key, format!("{:?} in [slurm]: {}", e.value, e.allowed)))?;
        let mut plan = Plan {
            source,
            name,
            kind,
            seed: spec.seed,
            settings,
            fixed,
            axes,
            keys: resolved.keys,
            points: resolved.points,
            resolved: keep,
            shards,
            hash: 0,
            spec_hash: 0,
            out_dir,
            method,
            prune,
            stage: None,
            wpi,
            slurm,
            max_non_finite,
        };
        plan.hash = plan.compute_hash();
        plan.spec_hash = plan.values_hash();
        Ok(plan)
    }

    fn compute_hash(&self) -> u64 {
        self.hash_of(b"ipva-plan-1", true)
    }

    /// The hash of what changes a value (see `spec_hash`).
    fn values_hash(&self) -> u64 {
        self.hash_of(b"ipva-values-1", false)
    }

    /// The plan's hash under `prefix`, with the shard layout and the stage where `layout`
    /// (in the order the earlier engines wrote, so that their results keep their hash).
    fn hash_of(&self, prefix: &[u8], layout: bool) -> u64 {
        let mut h = Fnv::new();
        h.write(prefix);
        h.write(self.name.as_bytes());
        h.write(self.kind.name().as_bytes());
        h.write(&self.seed.to_le_bytes());
        self.write_settings(&mut h);
        for axis in &self.axes {
            h.write(axis.column().as_bytes());
        }
        for key in &self.keys {
            h.write(&key.to_le_bytes());
        }
        if layout {
            for s in &self.shards {
                h.write(&(s.start as u64).to_le_bytes());
            }
            h.write(&(self.shards.len() as u64).to_le_bytes());
        }
        if let Some(p) = &self.prune {
            h.write(p.fingerprint().as_bytes());
        }
        if let (true, Some(stage)) = (layout, &self.stage) {
            h.write(stage.as_bytes());
        }
        self.write_method(&mut h);
        h.finish()
    }

    /// A point's run key: its key with everything else that determines its statistics (model,
    /// seed, ensemble settings, method), so that rows of two sweeps share a run key exactly
    /// when they hold the same numbers.
    pub fn run_key(&self, point: &PlannedPoint) -> u64 {
        let mut h = Fnv::new();
        h.write(b"ipva-run-1");
        h.write(&point.key.to_le_bytes());
        h.write(self.kind.name().as_bytes());
        h.write(&self.seed.to_le_bytes());
        self.write_settings(&mut h);
        self.write_method(&mut h);
        h.finish()
    }

    pub fn spec_hash_hex(&self) -> String {
        format!("{:016x}", self.spec_hash)
    }

    fn write_method(&self, h: &mut Fnv) {
        // Left out for Monte Carlo, the default, so that earlier results keep their hash.
        if self.method != super::Method::MONTE_CARLO {
            h.write(self.method.fingerprint().as_bytes());
        }
        // The models' drift, sin/cos and the integrators run fused multiply-adds, whose bits
        // differ from the same formulas without them. Marked in the hash of every method that
        // runs that arithmetic, so that a shard or checkpoint computed without them is never
        // mixed into a sweep (it is foreign, and named), and run keys stay equal only for equal
        // numbers. The averaged and WPI detectors have their own arithmetic.
        if matches!(self.method.evaluation, super::Evaluation::MonteCarlo | super::Evaluation::Moments { .. }) {
            h.write(b"arithmetic-fma");
        }
        // Monte Carlo metrics are the controlled estimates (`ensemble::controls`): other
        // values and SEs than the same spec gave before, so earlier shards are foreign.
        if self.method.evaluation == super::Evaluation::MonteCarlo {
            h.write(b"martingale-controls");
        }
        // The detector's settings change its values (they are not hashed otherwise, since a
        // Monte Carlo sweep's results do not depend on them).
        if self.method.evaluation == super::Evaluation::Wpi {
            h.write(format!("{:?}", self.wpi).as_bytes());
        }
    }

    /// Every ensemble setting that changes a value, spelled out (Debug output is not a
    /// stable format); the chunk size changes speed only, so it is left out.
    fn write_settings(&self, h: &mut Fnv) {
        let s = &self.settings;
        h.write(&s.realizations.to_le_bytes());
        for x in [s.t_end, s.burn_in, s.dt, s.curvature_window] {
            h.write(&x.to_bits().to_le_bytes());
        }
        h.write(s.scheme.name().as_bytes());
        h.write(&(s.histogram_bins as u64).to_le_bytes());
        // Lanes and instruction set change speed only; these change values.
        h.write(s.noise.name().as_bytes());
        h.write(&s.sample_interval.to_bits().to_le_bytes());
        if let Some(sp) = &s.spectrum {
            h.write(&(sp.segment as u64).to_le_bytes());
            h.write(&sp.interval.to_bits().to_le_bytes());
            h.write(&sp.overlap.to_bits().to_le_bytes());
        }
        // Only where not the default, so that earlier results keep their hash.
        if s.curvature_kernel != crate::ensemble::pdf::KernelShape::Indicator {
            h.write(b"curvature-kernel");
            h.write(s.curvature_kernel.name().as_bytes());
        }
        if s.common_noise != crate::ensemble::stream::CommonNoise::Off {
            h.write(b"common-noise");
            h.write(s.common_noise.name().as_bytes());
        }
        // Only where given, so that fixed sweeps keep their hash.
        if let Some(a) = &s.adaptive {
            h.write(b"adaptive");
            h.write(&a.first.to_le_bytes());
            h.write(&a.z.map_or(u64::MAX, f64::to_bits).to_le_bytes());
            if let Some(m) = &a.metric {
                h.write(m.name.as_bytes());
                h.write(&m.rel_se.to_bits().to_le_bytes());
            }
            // Only where given, so that earlier sequential sweeps keep their hash.
            if let Some(f) = a.futility {
                h.write(b"futility");
                h.write(&f.to_bits().to_le_bytes());
            }
        }
    }

    pub fn hash_hex(&self) -> String {
        format!("{:016x}", self.hash)
    }

    pub fn shard_ids(&self) -> Vec<ShardId> {
        let count = self.shards.len();
        (0..count).map(|index| ShardId { index, count }).collect()
    }

    /// The number of points of the plan.
    pub fn point_count(&self) -> usize {
        self.keys.len()
    }

    /// The number of points of one shard.
    pub fn shard_len(&self, id: ShardId) -> usize {
        self.shards[id.index].len()
    }

    /// The grid index and key of each point of one shard (resolved or not): what its rows and
    /// checkpoints are named by. A stage's points are resolved and carry their grid index; a
    /// point left unresolved is one of a whole grid's, whose plan position is its grid index.
    pub fn shard_keys(&self, id: ShardId) -> impl Iterator<Item = (usize, u64)> + '_ {
        self.shards[id.index].clone().map(|i| {
            let index = match self.resolved.contains(&i) {
                true => self.points[i - self.resolved.start].index,
                false => i,
            };
            (index, self.keys[i])
        })
    }

    /// The points of one shard. Panics for a shard the plan did not resolve
    /// ([`Scope::Shards`]): which shards a command resolves is the command's choice.
    pub fn shard_points(&self, id: ShardId) -> &[PlannedPoint] {
        let range = &self.shards[id.index];
        assert!(
            self.resolved.start <= range.start && range.end <= self.resolved.end,
            "shard {id} of {} was not resolved (points {:?} are)",
            self.name,
            self.resolved
        );
        &self.points[range.start - self.resolved.start..range.end - self.resolved.start]
    }

    /// Whether every point is resolved (`points[i]` is the plan's point `i`).
    pub fn is_whole(&self) -> bool {
        self.resolved == (0..self.keys.len())
    }

    /// One stage of a pruned sweep: the points `indices` (keys and grid positions unchanged,
    /// so their results are those of the whole sweep), in at most as many shards as the
    /// sweep has (none for no points), balanced by count; its own hash and shard directory.
    pub fn stage(&self, stage: &str, indices: &[usize]) -> Plan {
        assert!(self.is_whole(), "a stage of {} chosen from a plan of some shards only", self.name);
        let points: Vec<PlannedPoint> = indices.iter().map(|&k| self.points[k].clone()).collect();
        let keys = points.iter().map(|p| p.key).collect();
        // No points, no shards (a refine stage with nothing to refine).
        let n = points.len();
        let count = self.shards.len().min(n);
        let shards = (0..count).map(|i| i * n / count..(i + 1) * n / count).collect();
        let stage = Some(stage.to_string());
        let mut plan = Plan { points, keys, resolved: 0..n, shards, stage, ..self.clone() };
        plan.hash = plan.compute_hash();
        plan
    }

    /// This plan with its points in the shards `shards` (contiguous, covering every point), e.g.
    /// whole WPI continuation lines; its hash follows the layout.
    pub fn with_shards(self, shards: Vec<Range<usize>>) -> Plan {
        let mut plan = Plan { shards, ..self };
        plan.hash = plan.compute_hash();
        plan
    }

    /// A stage of a staged sweep evaluated by another `[method]` than the sweep's own (the
    /// screen stage runs the averaged detector on a Monte Carlo sweep's grid).
    pub fn stage_evaluated_by(&self, stage: &str, indices: &[usize], method: super::Method) -> Plan {
        let mut plan = Plan { method, ..self.stage(stage, indices) };
        plan.hash = plan.compute_hash();
        plan
    }

    /// This plan with other ensemble settings (a stage that runs more realizations than the
    /// sweep's own); its hash and its rows' run keys follow the settings.
    pub fn with_settings(self, settings: EnsembleSettings) -> Plan {
        let mut plan = Plan { settings, ..self };
        plan.hash = plan.compute_hash();
        plan
    }

    /// The grid lengths of the axes.
    pub fn lengths(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.values.len()).collect()
    }

    /// The swept values of a point, e.g. ` (d = 0.1, xi_e = 0.05)`.
    pub fn describe(&self, point: &PlannedPoint) -> String {
        describe(&self.axes, &point.coords)
    }
}

/// The plan positions of the shards `ids` (contiguous), if they are shards of this layout;
/// else none (the command refuses such ids).
fn covered(ids: &[ShardId], shards: &[Range<usize>]) -> Range<usize> {
    let fits = |id: &ShardId| id.count == shards.len() && id.index < shards.len();
    match (ids.first(), ids.last()) {
        (Some(a), Some(b)) if ids.iter().all(fits) => shards[a.index].start..shards[b.index].end,
        _ => 0..0,
    }
}

/// Where an axis's values are given (`values`, `linear` or `log`), else its key.
pub(super) fn values_span(a: &AxisSpec) -> Range<usize> {
    let spans =
        [a.values.as_ref().map(|v| v.span()), a.linear.as_ref().map(|v| v.span()), a.log.as_ref().map(|v| v.span())];
    spans.into_iter().flatten().next().unwrap_or_else(|| a.key.span())
}

fn shard_ranges(
    src: &Source,
    spec: &SweepSpec,
    settings: &EnsembleSettings,
    points: usize,
) -> Result<Vec<Range<usize>>, SpecError> {
    let count = match (&spec.shards, &spec.points_per_shard) {
        (Some(a), Some(_)) => {
            return Err(src.error(a.span(), "shards", "give one of `shards` and `points_per_shard`, not both"));
        }
        (Some(n), None) => {
            let c = *n.get_ref() as usize;
            if c == 0 || c > points {
                return Err(src.error(
                    n.span(),
                    "shards",
                    format!("{c}: allowed: 1 to {points} (the number of grid points)"),
                ));
            }
            c
        }
        (None, Some(k)) => {
            let k = *k.get_ref() as usize;
            if k == 0 {
                return Err(src.error(
                    spec.points_per_shard.as_ref().map_or(0..0, |s| s.span()),
                    "points_per_shard",
                    "0: allowed: at least 1",
                ));
            }
            points.div_ceil(k)
        }
        (None, None) => 1,
    };
    let costs = vec![shard::point_cost(settings); points];
    Ok(shard::partition(&costs, count))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = "name = \"h\"\nmodel = \"quarter-car\"\n[[axis]]\nkey = \"eta\"\nvalues = [0.5, 0.9]\n";

    #[test]
    fn hash_ignores_comments_and_output_but_not_seed_or_shards() {
        let base = Plan::from_text("a.toml", SPEC).unwrap();
        let commented = format!("# a comment\noutput = \"elsewhere\"\n{SPEC}");
        assert_eq!(Plan::from_text("b.toml", &commented).unwrap().hash, base.hash);
        let seeded = format!("seed = 2\n{SPEC}");
        assert_ne!(Plan::from_text("a.toml", &seeded).unwrap().hash, base.hash);
        let sharded = format!("shards = 2\n{SPEC}");
        let sharded = Plan::from_text("a.toml", &sharded).unwrap();
        assert_ne!(sharded.hash, base.hash);
        assert_eq!(sharded.shards, vec![0..1, 1..2]);
        // Same points, same keys, whatever the layout.
        assert_eq!(sharded.points[1].key, base.points[1].key);
    }

    #[test]
    fn spec_hash_and_run_key_follow_the_values_not_the_layout() {
        let base = Plan::from_text("a.toml", SPEC).unwrap();
        let plan = |text: String| Plan::from_text("a.toml", &text).unwrap();
        let sharded = plan(format!("shards = 2\n{SPEC}"));
        assert_eq!(sharded.spec_hash, base.spec_hash);
        assert_eq!(sharded.run_key(&sharded.points[1]), base.run_key(&base.points[1]));
        let stage = base.stage("monte-carlo", &[1]);
        assert_eq!((stage.spec_hash, stage.run_key(&stage.points[0])), (base.spec_hash, base.run_key(&base.points[1])));
        // Another seed, horizon, kernel or noise sharing: same keys, other run keys and spec hash.
        for other in [
            plan(format!("seed = 2\n{SPEC}")),
            plan(format!("{SPEC}[ensemble]\nt_end = 500.0\n")),
            plan(format!("{SPEC}[ensemble]\ncommon_noise = \"sweep\"\n")),
            plan(format!("{SPEC}[ensemble]\ncurvature_kernel = \"biweight\"\n")),
        ] {
            assert_eq!(other.points[0].key, base.points[0].key);
            assert_ne!(other.run_key(&other.points[0]), base.run_key(&base.points[0]));
            assert_ne!(other.spec_hash, base.spec_hash);
        }
        assert_ne!(base.run_key(&base.points[0]), base.run_key(&base.points[1]));
    }

    /// A shard's keys name its points by grid index, in a stage as in a plan that resolved none.
    #[test]
    fn shard_keys_name_points_by_grid_index() {
        let text = format!("shards = 2\n{SPEC}");
        let whole = Plan::from_text("a.toml", &text).unwrap();
        let keyed = Plan::from_text_in("a.toml", &text, Scope::Shards(&[])).unwrap();
        let stage = whole.stage("monte-carlo", &[1]);
        for plan in [&whole, &keyed, &stage] {
            for id in plan.shard_ids() {
                let named: Vec<(usize, u64)> = whole.shard_points(id).iter().map(|p| (p.index, p.key)).collect();
                let named = if plan.stage.is_some() { vec![(1, whole.keys[1])] } else { named };
                assert_eq!(plan.shard_keys(id).collect::<Vec<_>>(), named);
            }
        }
    }

    #[test]
    fn refuses_huge_grids_and_duplicate_points() {
        let huge = "name = \"h\"\nmodel = \"sdof\"\n[[axis]]\nkey = \"eta\"\nlinear = { start = 0.1, stop = 0.9, num = 100000 }\n[[axis]]\nkey = \"xi\"\nlinear = { start = 0.1, stop = 0.9, num = 1000 }\n";
        let err = Plan::from_text("a.toml", huge).unwrap_err().to_string();
        assert!(err.contains("at most 10000000"), "{err}");
        let dup = SPEC.replace("[0.5, 0.9]", "[0.5, 0.5]");
        let err = Plan::from_text("a.toml", &dup).unwrap_err().to_string();
        assert!(err.contains("a.toml:5:") && err.contains("same point"), "{err}");
    }
}
