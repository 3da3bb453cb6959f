//! The points of a plan: the key of every grid point (the plan's hash covers them all), and
//! the points a command resolves in full — each point's parameters, and its step checked
//! against its fastest linear mode.
//!
//! A SLURM task of a 10^6-point sweep needs its shard's points only: on a plain grid (every
//! axis a model parameter, no derived axis) the keys come from the fixed values' point with
//! the swept parameters written in, without resolving each point, and only the task's points
//! are resolved. Whatever resolves, a step is checked once per distinct set of the
//! parameters the drift depends on (a noise-intensity axis changes no linear mode).

use std::collections::HashSet;
use std::ops::Range;

use super::{Source, SpecError};
use crate::ensemble::EnsembleSettings;
use crate::grid::{self, Axis};
use crate::hash::{FNV_SEPARATOR, Fnv, splitmix64};
use crate::model::point::{PHYSICAL_KEYS, key_of};
use crate::model::{ModelKind, PointConfig, Value};

/// One grid point of the plan.
#[derive(Debug, Clone)]
pub struct PlannedPoint {
    /// Position in the grid (row-major, first axis slowest).
    pub index: usize,
    /// The stable point key (hash of the resolved values).
    pub key: u64,
    pub coords: Vec<usize>,
    /// Swept values by axis column.
    pub swept: Vec<(String, Value)>,
    pub config: PointConfig,
}

/// A grid of a spec, and where in the spec its errors point.
pub(super) struct Grid<'a> {
    pub src: &'a Source,
    pub kind: ModelKind,
    pub fixed: &'a [(String, Value)],
    pub axes: &'a [Axis],
    pub settings: &'a EnsembleSettings,
    /// Where the value of a key is written (`true`: the key itself is unknown).
    pub locate: &'a dyn Fn(&str, bool) -> Range<usize>,
    /// Where axis `a`'s values are written.
    pub axis_span: &'a dyn Fn(usize) -> Range<usize>,
}

/// The keys of every point in grid order, and the points resolved in full.
pub(super) struct Points {
    pub keys: Vec<u64>,
    pub points: Vec<PlannedPoint>,
}

impl Grid<'_> {
    fn lengths(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.values.len()).collect()
    }

    /// The key of every point, and the points `keep` resolved and their steps checked; with
    /// `check_all` every point is checked (kept or not), so that a bad value or step anywhere
    /// in the grid is refused before any work is submitted. On a plain grid a point is
    /// resolved only when it is kept or its drift parameters are new.
    pub fn resolve(&self, keep: Range<usize>, check_all: bool) -> Result<Points, SpecError> {
        let lengths = self.lengths();
        let total: usize = lengths.iter().product();
        let plain = PlainGrid::new(self.kind, self.fixed, self.axes);
        let mut keys = match &plain {
            Some(p) => p.keys(&lengths),
            None => Vec::with_capacity(total),
        };
        let mut points = Vec::with_capacity(keep.len());
        let mut steps = StepCheck::new(self.kind);
        let walk = if plain.is_some() && !check_all { keep.clone() } else { 0..total };
        let mut coords = coords_of(walk.start, &lengths);
        for index in walk {
            if let Some(p) = &plain
                && !keep.contains(&index)
                && steps.passed(&p.values(&coords))
            {
                advance(&mut coords, &lengths);
                continue;
            }
            let at = |coords: &[usize]| describe(self.axes, coords);
            let point = grid::resolve(self.kind, self.fixed, self.axes, &coords).map_err(|e| {
                self.src.error((self.locate)(&e.key, e.unknown_key), &e.key, format!("{}{}", e.message, at(&coords)))
            })?;
            let kept = keep.contains(&index);
            if check_all || kept {
                steps.check(&point.config, self.settings).map_err(|e| {
                    let key = e.key();
                    // Only the step's stability depends on the point; the rest hold for all.
                    let at = if key == "dt" { at(&coords) } else { String::new() };
                    self.src.error_at_key("ensemble", key, format!("{e}{at}"))
                })?;
            }
            let key = point.config.key();
            match plain {
                None => keys.push(key),
                Some(_) => debug_assert_eq!(keys[index], key, "plain-grid key of point {index}"),
            }
            if kept {
                points.push(PlannedPoint {
                    index,
                    key,
                    coords: coords.clone(),
                    swept: point.swept,
                    config: point.config,
                });
            }
            advance(&mut coords, &lengths);
        }
        if let Some((other, index)) = first_repeat(&keys) {
            let (a_coords, b_coords) = (coords_of(other, &lengths), coords_of(index, &lengths));
            // The axis on which the two points differ holds the repeated value.
            let a = (0..self.axes.len()).find(|&a| a_coords[a] != b_coords[a]).unwrap_or(0);
            return Err(self.src.error(
                (self.axis_span)(a),
                &self.axes.get(a).map_or(String::new(), |a| a.key.clone()),
                format!(
                    "grid points {other}{} and {index}{} are the same point (key {:016x}); allowed: distinct axis values",
                    describe(self.axes, &a_coords),
                    describe(self.axes, &b_coords),
                    keys[index]
                ),
            ));
        }
        Ok(Points { keys, points })
    }
}

impl super::Plan {
    /// The grid position of point `index` (row-major, first axis slowest).
    pub fn coords(&self, index: usize) -> Vec<usize> {
        coords_of(index, &self.lengths())
    }

    /// Point `index` resolved in full, as the plan resolves its kept points (the same
    /// parameters to the bit), for a command that needs a few points of a plan it resolved
    /// none of: a merge's limit curves, `ipva plan`'s calibration. Its step is not checked
    /// here: the command's plan was (`Scope::Checked`) or the run that wrote the results was.
    pub fn point(&self, index: usize) -> Result<PlannedPoint, SpecError> {
        let coords = self.coords(index);
        let point = grid::resolve(self.kind, &self.fixed, &self.axes, &coords)
            .map_err(|e| self.source.error_at_top(&e.key, format!("{}{}", e.message, describe(&self.axes, &coords))))?;
        let key = self.keys[index];
        debug_assert_eq!(point.config.key(), key, "resolved key of point {index}");
        Ok(PlannedPoint { index, key, coords, swept: point.swept, config: point.config })
    }
}

/// ` (at grid point d = 0.1, xi_e = 0.05)`: the swept values at `coords`.
pub(super) fn describe(axes: &[Axis], coords: &[usize]) -> String {
    if axes.is_empty() {
        return String::new();
    }
    let parts: Vec<String> =
        axes.iter().zip(coords).map(|(a, &c)| format!("{} = {}", a.column(), a.values[c])).collect();
    format!(" (at grid point {})", parts.join(", "))
}

/// The grid position of point `index` (row-major, first axis slowest).
fn coords_of(mut index: usize, lengths: &[usize]) -> Vec<usize> {
    let mut coords = vec![0; lengths.len()];
    for (c, &len) in coords.iter_mut().zip(lengths).rev() {
        *c = index % len.max(1);
        index /= len.max(1);
    }
    coords
}

/// The next grid position in row-major order (the last axis fastest).
fn advance(coords: &mut [usize], lengths: &[usize]) {
    for (c, &len) in coords.iter_mut().zip(lengths).rev() {
        *c += 1;
        if *c < len {
            return;
        }
        *c = 0;
    }
}

/// The first point (in grid order) whose key an earlier point has, with that earlier point.
fn first_repeat(keys: &[u64]) -> Option<(usize, usize)> {
    let mut order: Vec<(u64, usize)> = keys.iter().copied().zip(0..).collect();
    order.sort_unstable();
    order.windows(2).filter(|w| w[0].0 == w[1].0).map(|w| (w[0].1, w[1].1)).min_by_key(|&(_, later)| later)
}

/// A grid whose every axis sets one model parameter directly (no derived axis, no physical
/// key), each of its values accepted: a point's resolved parameters are then the fixed
/// values' point with the swept ones written in, since `PointConfig::resolve` sets explicit
/// parameters after everything the table derives, and the physical assignments (what else the
/// key hashes) are the fixed ones.
struct PlainGrid {
    kind: ModelKind,
    names: Vec<&'static str>,
    base: Vec<f64>,
    /// Per axis: the position of its parameter, and its values.
    swept: Vec<(usize, Vec<f64>)>,
    physical: Vec<(String, String)>,
}

impl PlainGrid {
    fn new(kind: ModelKind, fixed: &[(String, Value)], axes: &[Axis]) -> Option<PlainGrid> {
        let base = PointConfig::resolve(kind, fixed).ok()?;
        let names: Vec<&'static str> = base.params.iter().map(|(n, _)| n).collect();
        let mut swept = Vec::new();
        for axis in axes {
            if axis.fraction_of.is_some() || PHYSICAL_KEYS.contains(&axis.key.as_str()) {
                return None;
            }
            let position = names.iter().position(|n| *n == axis.key)?;
            let mut values = Vec::with_capacity(axis.values.len());
            for value in &axis.values {
                let Value::Number(x) = *value else { return None };
                base.params.clone().set(&axis.key, x).ok()?;
                values.push(x);
            }
            swept.push((position, values));
        }
        let physical = base.physical_assignments().into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        let grid = PlainGrid { kind, names, base: base.params.iter().map(|(_, v)| v).collect(), swept, physical };
        // The reasoning above, checked where it is cheap: the first point, resolved in full.
        let first = grid::resolve(kind, fixed, axes, &vec![0; axes.len()]).ok()?;
        (grid.key(&vec![0; axes.len()]) == first.config.key()).then_some(grid)
    }

    /// The resolved parameter values of the point at `coords`, in the model's table order.
    fn values(&self, coords: &[usize]) -> Vec<f64> {
        let mut values = self.base.clone();
        for ((position, axis), &c) in self.swept.iter().zip(coords) {
            values[*position] = axis[c];
        }
        values
    }

    fn key(&self, coords: &[usize]) -> u64 {
        let values = self.values(coords);
        let physical: Vec<(&str, String)> = self.physical.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
        key_of(self.kind, self.names.iter().copied().zip(values), &physical)
    }

    /// The key of every point, in grid order: the bytes [`key_of`] hashes are the base
    /// point's with the swept values written in at fixed offsets, so the hash of the bytes
    /// before the first swept value is shared, and the rest is hashed for many points at once.
    fn keys(&self, lengths: &[usize]) -> Vec<u64> {
        let total: usize = lengths.iter().product();
        let separated = |bytes: &mut Vec<u8>, part: &[u8]| {
            bytes.extend_from_slice(part);
            bytes.push(FNV_SEPARATOR);
        };
        let mut template = Vec::new();
        separated(&mut template, self.kind.name().as_bytes());
        let mut offsets = vec![0; self.names.len()];
        for ((name, value), offset) in self.names.iter().zip(&self.base).zip(&mut offsets) {
            separated(&mut template, name.as_bytes());
            *offset = template.len();
            separated(&mut template, &value.to_bits().to_le_bytes());
        }
        for (key, value) in &self.physical {
            separated(&mut template, key.as_bytes());
            separated(&mut template, value.as_bytes());
        }
        let first = self.swept.iter().map(|(p, _)| offsets[*p]).min().unwrap_or(template.len());
        let mut prefix = Fnv::new();
        prefix.write_raw(&template[..first]);
        let tail = &template[first..];
        let len = tail.len();
        // A few thousand points' bytes at a time.
        let per_block = (1 << 16) / len.max(1) + 1;
        let mut keys = Vec::with_capacity(total);
        let mut coords = vec![0; lengths.len()];
        let mut block = Vec::with_capacity(per_block * len);
        let mut done = 0;
        while done < total {
            let n = per_block.min(total - done);
            block.clear();
            for _ in 0..n {
                let at = block.len();
                block.extend_from_slice(tail);
                for ((position, axis), &c) in self.swept.iter().zip(&coords) {
                    let o = at + offsets[*position] - first;
                    block[o..o + 8].copy_from_slice(&axis[c].to_bits().to_le_bytes());
                }
                advance(&mut coords, lengths);
            }
            keys.extend(prefix.continued_over(&block, len).iter().map(|h| splitmix64(h.finish())));
            done += n;
        }
        keys
    }
}

/// The parameters of a model that set only the noise's intensity, never the drift: its
/// linear modes, and so whether a step is stable, do not depend on them.
fn noise_only(kind: ModelKind) -> &'static [&'static str] {
    match kind {
        ModelKind::QuarterCar => &["d"],
        ModelKind::Sdof | ModelKind::SdofHarvester => &["D"],
        // Its drift scales with D (the potential is in units of the temperature).
        ModelKind::LangevinCircle => &[],
    }
}

/// Each point's step checked against its fastest linear mode
/// ([`crate::ensemble::point::validate`]) once per distinct set of the bits of the parameters
/// the drift depends on.
struct StepCheck {
    drift: Vec<bool>,
    passed: HashSet<Vec<u64>>,
}

impl StepCheck {
    fn new(kind: ModelKind) -> StepCheck {
        let names = crate::model::ParamSet::defaults(kind);
        let drift = names.iter().map(|(n, _)| !noise_only(kind).contains(&n)).collect();
        StepCheck { drift, passed: HashSet::new() }
    }

    fn check(
        &mut self,
        config: &PointConfig,
        settings: &EnsembleSettings,
    ) -> Result<(), crate::ensemble::EnsembleError> {
        let values: Vec<f64> = config.params.iter().map(|(_, v)| v).collect();
        if self.passed(&values) {
            return Ok(());
        }
        crate::ensemble::point::validate(config, settings)?;
        self.passed.insert(self.bits(&values));
        Ok(())
    }

    /// Whether a point with these parameter values (in the model's table order) has the drift
    /// parameters of one already checked.
    fn passed(&self, values: &[f64]) -> bool {
        self.passed.contains(&self.bits(values))
    }

    fn bits(&self, values: &[f64]) -> Vec<u64> {
        values.iter().zip(&self.drift).filter(|(_, d)| **d).map(|(v, _)| v.to_bits()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ParamSet, Sde, quarter_car::QuarterCar, sdof::Sdof};

    /// The noise-only parameters leave the drift (and so the linear modes) unchanged to the bit.
    #[test]
    fn noise_only_parameters_do_not_enter_the_drift() {
        fn drifts<const N: usize, M: Sde<N>>(model: &M, states: &[[f64; N]]) -> Vec<u64> {
            let mut bits: Vec<u64> = model.stability_state().iter().map(|x| x.to_bits()).collect();
            for y in states {
                bits.extend(model.deriv(y).drift.iter().map(|x| x.to_bits()));
            }
            bits
        }
        for kind in [ModelKind::QuarterCar, ModelKind::Sdof, ModelKind::SdofHarvester] {
            let name = noise_only(kind)[0];
            let drift = |value: f64| {
                let mut params = ParamSet::defaults(kind);
                params.set(name, value).unwrap();
                params.set("eta", 0.8).unwrap();
                match kind {
                    ModelKind::QuarterCar => {
                        let s = [[0.3, 2.2, -0.05, 0.8, -1.7, 0.4, 0.1], [-1.0, -0.4, 0.2, -0.3, 2.5, -0.9, 1.0]];
                        drifts(&QuarterCar::new(&params), &s)
                    }
                    _ => drifts(&Sdof::new(&params), &[[0.3, 2.2, -0.05, 0.8], [-1.0, -0.4, 0.2, -0.3]]),
                }
            };
            assert_eq!(drift(0.01), drift(0.5), "{kind:?}: {name}");
            assert_eq!(drift(0.01), drift(7.0), "{kind:?}: {name}");
        }
    }

    fn axis(key: &str, values: &[f64]) -> Axis {
        Axis { key: key.into(), values: values.iter().map(|x| Value::Number(*x)).collect(), fraction_of: None }
    }

    /// A plain grid's keys are those of its points resolved one by one.
    #[test]
    fn plain_grid_keys_are_the_resolved_points_keys() {
        let fixed =
            vec![("table".to_string(), Value::Text("table-3.3".into())), ("xi".to_string(), Value::Number(0.03))];
        let axes = [axis("eta", &[0.5, 0.7, 0.9]), axis("d", &[0.02, 0.2]), axis("xi_e", &[0.005, 0.03, 0.055, 0.08])];
        let grid = PlainGrid::new(ModelKind::QuarterCar, &fixed, &axes).expect("a plain grid");
        let keys = grid.keys(&[3, 2, 4]);
        for (index, coords) in grid::product(&[3, 2, 4]).into_iter().enumerate() {
            assert_eq!(coords, coords_of(index, &[3, 2, 4]));
            let point = grid::resolve(ModelKind::QuarterCar, &fixed, &axes, &coords).unwrap();
            assert_eq!(keys[index], point.config.key(), "point {index} {coords:?}");
        }
        // A physical key or a derived axis on an axis: resolved point by point.
        assert!(PlainGrid::new(ModelKind::QuarterCar, &fixed, &[axis("V", &[5.0])]).is_none());
        assert!(PlainGrid::new(ModelKind::QuarterCar, &fixed, &[axis("eta", &[0.5, 1.5])]).is_none());
    }

    #[test]
    fn first_repeat_is_the_earliest_later_copy() {
        assert_eq!(first_repeat(&[5, 1, 2, 3]), None);
        assert_eq!(first_repeat(&[5, 1, 9, 1, 5, 1]), (Some((1, 3))));
        assert_eq!(first_repeat(&[7, 7]), Some((0, 1)));
    }

    const GRID: &str = "name = \"g\"\nmodel = \"quarter-car\"\nshards = 7\n[fixed]\ntable = \"table-3.3\"\n\
        [[axis]]\nkey = \"eta\"\nlinear = { start = 0.5, stop = 0.9, num = 3 }\n\
        [[axis]]\nkey = \"d\"\nlog = { start = 0.02, stop = 0.5, num = 4 }\n\
        [[axis]]\nkey = \"xi_e\"\nlinear = { start = 0.005, stop = 0.08, num = 4 }\n";

    /// A plan of some shards is the whole plan's: hash, spec hash, every key, and the points
    /// of its shards, to the bit; on a plain grid and on one resolved point by point.
    #[test]
    fn a_plan_of_some_shards_is_the_whole_plans() {
        use crate::shard::ShardId;
        use crate::sweep_spec::{Plan, Scope};
        let derived = GRID
            .replace("key = \"xi_e\"\n", "key = \"xi_e\"\nfraction_of = \"xi_e_max\"\n")
            .replace("start = 0.005, stop = 0.08, num = 4", "start = 0.1, stop = 0.4, num = 4");
        for text in [GRID.to_string(), derived] {
            let whole = Plan::from_text("g.toml", &text).unwrap();
            assert_eq!(whole.keys, whole.points.iter().map(|p| p.key).collect::<Vec<_>>());
            let checked = Plan::from_text_in("g.toml", &text, Scope::Checked).unwrap();
            assert!(checked.points.is_empty());
            let ids = [ShardId { index: 2, count: 7 }, ShardId { index: 3, count: 7 }];
            let some = Plan::from_text_in("g.toml", &text, Scope::Shards(&ids)).unwrap();
            for plan in [&checked, &some] {
                assert_eq!((plan.hash, plan.spec_hash, &plan.keys), (whole.hash, whole.spec_hash, &whole.keys));
            }
            // A point resolved on demand is the one the whole plan resolved.
            for b in &whole.points {
                let a = checked.point(b.index).unwrap();
                assert_eq!((a.index, a.key, &a.coords, &a.swept), (b.index, b.key, &b.coords, &b.swept));
                assert_eq!((a.config.params, checked.coords(b.index)), (b.config.params.clone(), b.coords.clone()));
            }
            for id in ids {
                for (a, b) in some.shard_points(id).iter().zip(whole.shard_points(id)) {
                    assert_eq!((a.index, a.key, &a.coords, &a.swept), (b.index, b.key, &b.coords, &b.swept));
                    assert_eq!(a.config.params, b.config.params);
                    assert_eq!(some.run_key(a), whole.run_key(b));
                }
                assert_eq!(some.shard_points(id).len(), whole.shard_len(id));
            }
        }
    }

    /// A step too large at one point: refused by the checks of every point, not by a plan of
    /// shards that do not hold it (whose task never runs it).
    #[test]
    fn a_step_too_large_elsewhere_is_the_submissions_to_refuse() {
        use crate::shard::ShardId;
        use crate::sweep_spec::{Plan, Scope};
        // The tire mode grows with v (tire over suspension frequency): v = 90 is too fast for dt = 0.01.
        let text = GRID.replace(
            "key = \"eta\"\nlinear = { start = 0.5, stop = 0.9, num = 3 }",
            "key = \"v\"\nvalues = [4.4, 5.0, 90.0]",
        ) + "[ensemble]\ndt = 0.01\n";
        for scope in [Scope::Whole, Scope::Checked] {
            let err = Plan::from_text_in("g.toml", &text, scope).unwrap_err().to_string();
            assert!(err.contains("`dt`") && err.contains("v = 90"), "{err}");
        }
        let first = [ShardId { index: 0, count: 7 }];
        assert!(Plan::from_text_in("g.toml", &text, Scope::Shards(&first)).is_ok());
        let last = [ShardId { index: 6, count: 7 }];
        let err = Plan::from_text_in("g.toml", &text, Scope::Shards(&last)).unwrap_err().to_string();
        assert!(err.contains("`dt`") && err.contains("v = 90"), "{err}");
    }
}
