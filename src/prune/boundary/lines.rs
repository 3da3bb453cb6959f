//! The boundary strategy's geometry: the lattice refinement, the crossings of every line of
//! the grid, and what each round of the locate stages computes.

use std::collections::BTreeMap;

use super::{Boundary, Cells, Computed};
use crate::boundary::{self, Crossing, Field, Pool, Settings, Status};
use crate::ensemble::pdf::PdfClass;

/// The indices of the spacing-`h` lattice along an axis of `n` values: every h-th, and the last.
pub(super) fn lattice(n: usize, h: usize) -> Vec<usize> {
    (0..n).filter(|&i| i.is_multiple_of(h) || i + 1 == n).collect()
}

/// The lattice cell at or below `i` and the one at or above it, along an axis of `n` values.
pub(super) fn enclosing(i: usize, n: usize, h: usize) -> (usize, usize) {
    let lo = i - i % h;
    let hi = if i.is_multiple_of(h) { i } else { (lo + h).min(n - 1) };
    (lo, hi)
}

/// Every cell of the box with corners `lo` and `hi` whose coordinates are on the spacing-`h`
/// lattice (corners included); with h = 1 every cell of the box.
pub(super) fn box_cells(cells: &Cells, lo: &[usize], hi: &[usize], h: usize) -> Vec<usize> {
    let mut out = vec![Vec::new()];
    for a in 0..lo.len() {
        let on: Vec<usize> = lattice(cells.lengths[a], h).into_iter().filter(|i| (lo[a]..=hi[a]).contains(i)).collect();
        out = out.iter().flat_map(|c: &Vec<usize>| on.iter().map(move |&i| [c.as_slice(), &[i]].concat())).collect();
    }
    out.iter().map(|c| cells.flat(c)).collect()
}

/// The box's corner cells.
pub(super) fn corners(cells: &Cells, lo: &[usize], hi: &[usize]) -> Vec<usize> {
    let mut out = vec![Vec::new()];
    for a in 0..lo.len() {
        let ends = if lo[a] == hi[a] { vec![lo[a]] } else { vec![lo[a], hi[a]] };
        out = out.iter().flat_map(|c: &Vec<usize>| ends.iter().map(move |&i| [c.as_slice(), &[i]].concat())).collect();
    }
    out.iter().map(|c| cells.flat(c)).collect()
}

/// The one determined class all of `of` share, where they are all computed.
pub(super) fn common_class(cells: &Cells, of: &[usize]) -> Option<PdfClass> {
    let classes: Option<Vec<PdfClass>> = of.iter().map(|&k| cells.computed[k].map(|c| c.class)).collect();
    let classes = classes?;
    let first = *classes.first()?;
    (first != PdfClass::Undetermined && classes.iter().all(|&c| c == first)).then_some(first)
}

/// Why the class boundary may cross a box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Evidence {
    /// Two different determined classes among the corners: a class change is certain.
    Classes,
    /// Curvature estimates of both signs (or, without estimates, an undetermined corner).
    Signs,
    /// None of these, but the fill leaves cells inside the box unresolved (its corners are
    /// undetermined and the local surface over the box's window misfits or does not decide):
    /// a finer lattice inside it gives the fill decided corners or a window a quadratic fits.
    Unresolved,
}

/// Whether the class boundary may cross the box with these (computed) corners, and why: two
/// different determined classes among them, or curvature estimates of both signs. Corners of
/// one sign that are undetermined only (near zero at their cap, as a whole strip of cells along
/// the boundary is on a fine grid) do not open the box: a smooth curvature that has one sign at
/// the four corners of a small box has no zero inside it, unless the boundary enters and leaves
/// between two corners, and then a neighbouring box sees the sign change.
pub(super) fn may_cross(cells: &Cells, corner: &[usize]) -> Option<Evidence> {
    let computed: Vec<Computed> = corner.iter().filter_map(|&k| cells.computed[k]).collect();
    let determined: Vec<PdfClass> = computed.iter().map(|c| c.class).filter(|&c| c != PdfClass::Undetermined).collect();
    if determined.windows(2).any(|w| w[0] != w[1]) {
        return Some(Evidence::Classes);
    }
    let signs: Vec<bool> = computed.iter().filter(|c| c.curvature.is_finite()).map(|c| c.curvature > 0.0).collect();
    // Without curvature estimates (a model without an angle), the classes alone: a box is
    // closed only by one determined class at every corner.
    let open = signs.windows(2).any(|w| w[0] != w[1])
        || (signs.is_empty() && (determined.len() < computed.len() || computed.is_empty()));
    open.then_some(Evidence::Signs)
}

/// The boxes of the spacing-`h` lattice of a grid of `lengths`, as (lower, upper) corner
/// coordinates, in grid order (an axis of one value gives boxes flat along it).
pub(super) fn boxes(lengths: &[usize], h: usize) -> Vec<(Vec<usize>, Vec<usize>)> {
    let spans: Vec<Vec<(usize, usize)>> = lengths
        .iter()
        .map(|&n| {
            let l = lattice(n, h);
            if l.len() == 1 { vec![(l[0], l[0])] } else { l.windows(2).map(|w| (w[0], w[1])).collect() }
        })
        .collect();
    let mut boxes: Vec<(Vec<usize>, Vec<usize>)> = vec![(Vec::new(), Vec::new())];
    for span in &spans {
        boxes = boxes
            .iter()
            .flat_map(|(lo, hi)| {
                span.iter().map(move |&(l, u)| ([lo.as_slice(), &[l]].concat(), [hi.as_slice(), &[u]].concat()))
            })
            .collect();
    }
    boxes
}

/// The refine stage of spacing `h`: the uncomputed spacing-h lattice cells of every box of
/// the spacing-2h lattice whose corners are all computed and which the boundary may cross
/// ([`may_cross`]) or inside which the fill leaves cells `unresolved`, box by box: first the
/// boxes whose corners hold two determined classes (a class change is certain there), then
/// those of both signs, each in grid order, then the unresolved ones, most unresolved cells
/// first (the order a budget that cannot pay for all of them takes them in).
pub(super) fn refine(cells: &Cells, h: usize, unresolved: &[bool]) -> Vec<Vec<usize>> {
    let boxes = boxes(&cells.lengths, 2 * h);
    let mut chosen: Vec<(Evidence, std::cmp::Reverse<usize>, Vec<usize>)> = Vec::new();
    for (lo, hi) in &boxes {
        let corner = corners(cells, lo, hi);
        if corner.iter().any(|&k| cells.computed[k].is_none()) {
            continue;
        }
        let (why, left) = match may_cross(cells, &corner) {
            Some(why) => (why, 0),
            None => match box_cells(cells, lo, hi, 1).into_iter().filter(|&k| unresolved[k]).count() {
                0 => continue,
                n => (Evidence::Unresolved, n),
            },
        };
        let open: Vec<usize> =
            box_cells(cells, lo, hi, h).into_iter().filter(|&k| cells.computed[k].is_none()).collect();
        if !open.is_empty() {
            chosen.push((why, std::cmp::Reverse(left), open));
        }
    }
    // Stable: within each kind (and count), grid order.
    chosen.sort_by_key(|(why, left, _)| (*why, *left));
    chosen.into_iter().map(|(_, _, open)| open).collect()
}

/// A crossing of one grid line, in grid-index units along its axis.
pub(super) struct LineCrossing {
    /// The line's cells by grid index along its axis.
    pub line: Vec<usize>,
    pub crossing: Crossing,
    /// The computed cells (flat indices) its fit used: the local surface's window over the
    /// neighbouring lines, or the line's own four points where the per-line fit stands.
    pub window: Vec<usize>,
}

impl LineCrossing {
    /// The interval's width in cells: the Fieller interval of a located crossing, the
    /// bracket of a bracketed one, unbounded otherwise.
    pub fn width(&self) -> f64 {
        let c = &self.crossing;
        match c.status {
            Status::Located => c.upper - c.lower,
            Status::Bracketed => c.bracket.1 - c.bracket.0,
            _ => f64::INFINITY,
        }
    }

    /// The grid positions no side can be given: inside the interval, or inside the bracket
    /// where there is no bounded one.
    pub fn covers(&self, i: usize) -> bool {
        let (x, c) = (i as f64, &self.crossing);
        match c.status {
            Status::Located | Status::Bracketed => c.lower <= x && x <= c.upper,
            _ => c.bracket.0 < x && x < c.bracket.1,
        }
    }
}

/// Every crossing of every line along every axis, from the computed cells with a finite
/// curvature and SE, in grid-index units: each line's crossings refitted by the local surface
/// over its neighbouring lines ([`boundary::surface`], [`Pool::default`]) where that locates it.
pub(super) fn all_crossings(cells: &Cells) -> Vec<LineCrossing> {
    let positions: Vec<Vec<f64>> = cells.lengths.iter().map(|&n| (0..n).map(|i| i as f64).collect()).collect();
    let value = |f: fn(&Computed) -> f64| -> Vec<f64> {
        cells.computed.iter().map(|c| c.as_ref().map_or(f64::NAN, f)).collect()
    };
    let curvature = value(|c| c.curvature);
    let variance = value(|c| c.se * c.se);
    let class: Vec<PdfClass> = cells.computed.iter().map(|c| c.map_or(PdfClass::Undetermined, |c| c.class)).collect();
    let realizations = vec![0; cells.computed.len()];
    let field = Field {
        lengths: &cells.lengths,
        positions: &positions,
        curvature: &curvature,
        variance: &variance,
        class: &class,
        realizations: &realizations,
    };
    // The field is consistent by construction: locate_grid's only errors are of lengths.
    let found = boundary::surface::locate_grid(&field, &Settings::default(), Some(Pool::default())).unwrap_or_default();
    found
        .into_iter()
        .map(|g| {
            let mut x = LineCrossing { line: g.line, crossing: g.crossing, window: g.window };
            within_determined(cells, &mut x);
            x
        })
        .collect()
}

/// How far from zero, in SEs, a cell's curvature must be for its sign to bound a crossing's
/// interval: the classes' own significance (a wrong sign has probability 0.13 %).
const DETERMINED_Z: f64 = 3.0;

/// A located crossing's interval cut at the nearest computed cells of its line, on either side
/// of its sign change, whose curvature has that side's sign beyond [`DETERMINED_Z`] SE: the
/// curvature changes sign between them whatever its profile, so the crossing lies there. The
/// Fieller interval is the root of a local line through the four cells around the change, and
/// where its slope is barely resolved it reaches far past the cells that fix the side (on the
/// 100 × 100 class-F map, d-lines whose cells next to the change are 0.4–1.8 SE from zero had
/// intervals 30 cells long reaching past cells 3.4 SE below zero). A side whose first such cell
/// has the other sign (another crossing between) is left as it is.
fn within_determined(cells: &Cells, x: &mut LineCrossing) {
    let c = &mut x.crossing;
    if c.status != Status::Located {
        return;
    }
    let determined = |i: usize, negative: bool| -> Option<bool> {
        let cell = cells.computed[x.line[i]]?;
        (cell.curvature.abs() > DETERMINED_Z * cell.se).then_some((cell.curvature < 0.0) == negative)
    };
    // The side below the change is negative where the curvature rises through zero.
    let below = (0..=c.bracket.0 as usize).rev().find_map(|i| determined(i, c.rising).map(|same| (i, same)));
    let above = (c.bracket.1 as usize..x.line.len()).find_map(|i| determined(i, !c.rising).map(|same| (i, same)));
    let lower = match below {
        Some((i, true)) => c.lower.max(i as f64),
        _ => c.lower,
    };
    let upper = match above {
        Some((i, true)) => c.upper.min(i as f64),
        _ => c.upper,
    };
    // A fit whose root lies past a determined cell disagrees with it: nothing is narrowed.
    if lower <= c.estimate && c.estimate <= upper {
        (c.lower, c.upper) = (lower, upper);
    }
}

/// What one crossing wider than the band asks for: cells and the level to run them at.
fn request(boundary: &Boundary, cells: &Cells, x: &LineCrossing) -> Vec<(usize, u32)> {
    let c = &x.crossing;
    let level = |k: usize| cells.computed[k].map_or(0, |c| c.level);
    let (b0, b1) = (c.bracket.0 as usize, c.bracket.1 as usize);
    // Bisection: the uncomputed cell of the line inside the interval nearest its centre.
    let centre = if c.status == Status::Located { c.estimate } else { 0.5 * (c.bracket.0 + c.bracket.1) };
    let inside = (0..x.line.len())
        .filter(|&i| cells.computed[x.line[i]].is_none())
        .filter(|&i| match c.status {
            Status::Located => c.lower < i as f64 && (i as f64) < c.upper,
            _ => b0 < i && i < b1,
        })
        .min_by(|&i, &j| (i as f64 - centre).abs().total_cmp(&(j as f64 - centre).abs()).then(i.cmp(&j)));
    if let Some(i) = inside {
        return vec![(x.line[i], level(x.line[b0]).max(level(x.line[b1])))];
    }
    // Else more realizations at the least-sampled cells of the fit's window.
    let least = x.window.iter().map(|&k| level(k)).min().unwrap_or(0);
    if least >= boundary.top() {
        return Vec::new();
    }
    x.window.iter().filter(|&&k| level(k) == least).map(|&k| (k, least + 1)).collect()
}

/// The next locate round: the requests of the lowest level, as many as the budget less
/// `reserve` allows with every cell at that level's cap — the cells asked for by most wide
/// crossings first (a revisit of a cell in several surfaces' windows narrows them all), then
/// those of the widest crossing, then by index; then the `decide` requests of that level (a
/// revisit of an undetermined neighbour of unresolved cells, with how many ask for it: most
/// first); `None` when there is nothing to do or nothing affordable.
pub(super) fn round(
    boundary: &Boundary,
    cells: &Cells,
    crossings: &[LineCrossing],
    reserve: u64,
    decide: &[((usize, u32), usize)],
) -> Option<(Vec<usize>, u32)> {
    // (cell, level) → (wide crossings asking for it, the widest of their intervals).
    let mut asked: BTreeMap<(usize, u32), (usize, f64)> = BTreeMap::new();
    for x in crossings {
        let width = x.width();
        if width < boundary.band {
            continue;
        }
        for key in request(boundary, cells, x) {
            let entry = asked.entry(key).or_insert((0, 0.0));
            *entry = (entry.0 + 1, entry.1.max(width));
        }
    }
    let level = asked.keys().chain(decide.iter().map(|(key, _)| key)).map(|&(_, l)| l).min()?;
    let mut at: Vec<(usize, f64, usize)> =
        asked.iter().filter(|((_, l), _)| *l == level).map(|(&(k, _), &(n, w))| (n, w, k)).collect();
    at.sort_by(|p, q| q.0.cmp(&p.0).then(q.1.total_cmp(&p.1)).then(p.2.cmp(&q.2)));
    let mut deciding: Vec<(usize, usize)> =
        decide.iter().filter(|((_, l), _)| *l == level).map(|&((k, _), n)| (n, k)).collect();
    deciding.sort_by(|p, q| q.0.cmp(&p.0).then(p.1.cmp(&q.1)));
    let cost = boundary.cap_of(level);
    let mut left = boundary.budget.saturating_sub(cells.spent).saturating_sub(reserve);
    let mut chosen = Vec::new();
    for k in at.into_iter().map(|(_, _, k)| k).chain(deciding.into_iter().map(|(_, k)| k)) {
        if left < cost {
            break;
        }
        if chosen.contains(&k) {
            continue;
        }
        left -= cost;
        chosen.push(k);
    }
    chosen.sort_unstable();
    (!chosen.is_empty()).then_some((chosen, level))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(lengths: &[usize], class: impl Fn(&[usize]) -> Option<PdfClass>) -> Cells {
        let steps: Vec<usize> = (0..lengths.len()).map(|a| lengths[a + 1..].iter().product()).collect();
        let mut c = Cells { lengths: lengths.to_vec(), steps, computed: Vec::new(), spent: 0, decided: (0, 0) };
        let n: usize = lengths.iter().product();
        c.computed = (0..n)
            .map(|f| class(&c.coords(f)).map(|class| Computed { curvature: f64::NAN, se: f64::NAN, class, level: 0 }))
            .collect();
        c
    }

    /// A located crossing whose Fieller interval reaches past determined cells is cut at the
    /// nearest one on each side; not where that cell has the other side's sign, and not where
    /// the fit's root lies past it.
    #[test]
    fn a_crossing_interval_ends_at_the_determined_cells_around_it() {
        // One line of 40 cells: determined negative up to 20, near zero from 21 to 29 and at
        // 30 to 33, determined positive from 34; cell 12 is uncomputed.
        let curvature = |i: usize| match i {
            0..=20 => -1.0,
            21..=29 => -0.05,
            30..=33 => 0.05,
            _ => 1.0,
        };
        let mut grid = cells(&[1, 40], |_| None);
        for i in (0..40).filter(|&i| i != 12) {
            grid.computed[i] =
                Some(Computed { curvature: curvature(i), se: 0.1, class: PdfClass::Undetermined, level: 0 });
        }
        let located = |lower: f64, estimate: f64, upper: f64| LineCrossing {
            line: (0..40).collect(),
            crossing: Crossing {
                status: Status::Located,
                estimate,
                lower,
                upper,
                bracket: (29.0, 30.0),
                class_below: PdfClass::Undetermined,
                class_above: PdfClass::Undetermined,
                rising: true,
                sign_changes: 1,
                points_used: 4,
                realizations_used: 0,
                misfit: 1.0,
                method: "test",
            },
            window: vec![28, 29, 30, 31],
        };
        let cut = |mut x: LineCrossing, grid: &Cells| {
            within_determined(grid, &mut x);
            (x.crossing.lower, x.crossing.upper)
        };
        assert_eq!(cut(located(5.0, 29.5, 37.0), &grid), (20.0, 34.0));
        assert_eq!(cut(located(25.0, 29.5, 31.0), &grid), (25.0, 31.0), "inside the cells: unchanged");
        assert_eq!(cut(located(5.0, 35.5, 37.0), &grid), (5.0, 37.0), "a root past a determined cell");
        // Cell 20 of the other sign: the low side is another crossing's, left as it is.
        grid.computed[20] = Some(Computed { curvature: 1.0, se: 0.1, class: PdfClass::Bimodal, level: 0 });
        assert_eq!(cut(located(5.0, 29.5, 37.0), &grid), (5.0, 34.0));
    }

    /// The quadtree refines only the boxes a straight boundary crosses, down to neighbours:
    /// on a 33 × 33 grid with the boundary between columns 13 and 14, stride 8, the refine
    /// stages add the cells of the boxes around column 8–16 only, and after them every pair of
    /// neighbouring cells across the boundary is computed.
    #[test]
    fn refinement_follows_the_boundary_down_to_neighbours() {
        let truth = |c: &[usize]| if c[1] <= 13 { PdfClass::Bimodal } else { PdfClass::Monomodal };
        let on = |c: &[usize]| c.iter().all(|&i| i % 8 == 0 || i == 32);
        let mut grid = cells(&[33, 33], |c| on(c).then(|| truth(c)));
        let coarse = grid.computed.iter().filter(|c| c.is_some()).count();
        assert_eq!(coarse, 25);
        let mut h = 8;
        while h > 1 {
            h /= 2;
            for k in refine(&grid, h, &vec![false; 33 * 33]).concat() {
                let c = grid.coords(k);
                assert!((8..=16).contains(&c[1]), "refined {c:?} far from the boundary at h = {h}");
                grid.computed[k] = Some(Computed { curvature: f64::NAN, se: f64::NAN, class: truth(&c), level: 0 });
            }
        }
        for r in 0..33 {
            assert!(grid.computed[grid.flat(&[r, 13])].is_some() && grid.computed[grid.flat(&[r, 14])].is_some());
        }
        let total = grid.computed.iter().filter(|c| c.is_some()).count();
        // 33 rows × 3 columns at the finest level, the coarser levels' few: far below the area.
        assert!(total < 33 * 33 / 4, "computed {total} of {}", 33 * 33);
    }

    /// A box whose corners are of one class is opened only where the fill leaves cells inside
    /// it unresolved, after the boxes the boundary may cross, the box with most unresolved
    /// cells first; its corners' class alone keeps the others closed.
    #[test]
    fn unresolved_boxes_open_after_the_crossed_ones() {
        let truth = |c: &[usize]| if c[1] <= 5 { PdfClass::Bimodal } else { PdfClass::Monomodal };
        let on = |c: &[usize]| c.iter().all(|&i| i % 8 == 0 || i == 24);
        let grid = cells(&[25, 25], |c| on(c).then(|| truth(c)));
        let mut unresolved = vec![false; 25 * 25];
        // One cell in the box rows 0-8, columns 16-24; three in rows 16-24, columns 8-16.
        unresolved[grid.flat(&[3, 20])] = true;
        for c in [[17, 9], [18, 10], [20, 12]] {
            unresolved[grid.flat(&c)] = true;
        }
        let boxes = refine(&grid, 4, &unresolved);
        let first_column = |b: &Vec<usize>| b.iter().map(|&k| grid.coords(k)[1]).min().unwrap();
        let first_row = |b: &Vec<usize>| b.iter().map(|&k| grid.coords(k)[0]).min().unwrap();
        // The three boxes of columns 0-8 the boundary crosses, then the two unresolved ones.
        assert_eq!(boxes.len(), 5);
        assert!(boxes[..3].iter().all(|b| first_column(b) == 0));
        assert_eq!((first_row(&boxes[3]), first_column(&boxes[3])), (16, 8));
        assert_eq!((first_row(&boxes[4]), first_column(&boxes[4])), (0, 16));
        assert!(boxes.iter().all(|b| b.len() == 5), "each box opens its 5 spacing-4 cells");
    }

    /// Undetermined corners of one sign keep a box closed; a sign change or two determined
    /// classes open it; without curvatures an undetermined corner opens it.
    #[test]
    fn boxes_open_where_the_boundary_may_cross() {
        let at = |curvature: f64, class| Some(Computed { curvature, se: 1.0, class, level: 0 });
        let mut grid = cells(&[2, 2], |_| None);
        let set = |grid: &mut Cells, v: [Option<Computed>; 4]| grid.computed = v.to_vec();
        let (u, b, m) = (PdfClass::Undetermined, PdfClass::Bimodal, PdfClass::Monomodal);
        let corner = [0, 1, 2, 3];
        set(&mut grid, [at(0.1, u), at(0.2, u), at(0.3, b), at(0.05, u)]);
        assert_eq!(may_cross(&grid, &corner), None);
        set(&mut grid, [at(0.1, u), at(-0.2, u), at(0.3, u), at(0.05, u)]);
        assert_eq!(may_cross(&grid, &corner), Some(Evidence::Signs));
        set(&mut grid, [at(f64::NAN, b), at(f64::NAN, m), at(f64::NAN, m), at(f64::NAN, m)]);
        assert_eq!(may_cross(&grid, &corner), Some(Evidence::Classes));
        set(&mut grid, [at(f64::NAN, b), at(f64::NAN, u), at(f64::NAN, b), at(f64::NAN, b)]);
        assert_eq!(may_cross(&grid, &corner), Some(Evidence::Signs));
        set(&mut grid, [at(f64::NAN, b), at(f64::NAN, b), at(f64::NAN, b), at(f64::NAN, b)]);
        assert_eq!(may_cross(&grid, &corner), None);
    }

    #[test]
    fn enclosing_lattice_cells() {
        assert_eq!(enclosing(5, 10, 4), (4, 8));
        assert_eq!(enclosing(9, 10, 4), (8, 9));
        assert_eq!(enclosing(8, 10, 4), (8, 8));
        assert_eq!(lattice(10, 4), vec![0, 4, 8, 9]);
    }
}
