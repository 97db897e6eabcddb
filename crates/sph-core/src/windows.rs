//! The neighbour loops' walks. FLIP's particle separation takes a cell's
//! candidates a whole vector ([`Lanes`]) at a time: the candidates are a
//! cell's three runs of sorted positions
//! ([`crate::grid::Grid::neighbour_ranges`]), read in place from columns
//! padded by [`LANES`] values, in cell order ([`for_each_window`]), for
//! groups of up to four particles of one cell ([`for_each_group`]), which
//! share each vector loaded. WCSPH's density and force loops take a row
//! group's particles as a vector's lanes and their candidates one at a time
//! ([`for_each_row_group`]).

use std::ops::Range;
use wide::CmpLt;

use crate::grid::Grid;
use crate::lanes::{self, LANES, Lanes};

/// A coordinate [m] farther from any particle than any radius a loop asks
/// about, whose square stays finite: the lanes of a vector that lie past the
/// end of the candidates are put there, so those lanes need no mask.
const FAR: f32 = 1.0e6;

/// Where a vector of candidates comes from.
pub(crate) trait Candidates: Copy {
    /// The candidates' values of `col` (a padded column in cell order).
    fn load(&self, col: &[f32]) -> Lanes;
}

/// The candidates `j..j + LANES`, all from one run.
#[derive(Clone, Copy)]
struct InRun(usize);

impl Candidates for InRun {
    #[inline(always)]
    fn load(&self, col: &[f32]) -> Lanes {
        lanes::load(col, self.0)
    }
}

/// The last candidates of one run and the first of the next in one vector:
/// the lanes of `low` from `a + lane`, the others from `b + lane`.
#[derive(Clone, Copy)]
struct Joined {
    a: usize,
    b: usize,
    low: Lanes,
}

impl Candidates for Joined {
    #[inline(always)]
    fn load(&self, col: &[f32]) -> Lanes {
        self.low
            .blend(lanes::load(col, self.a), lanes::load(col, self.b))
    }
}

/// A neighbour loop's body, called for each vector of candidates.
pub(crate) trait Visit {
    /// One vector of candidates: `at` says where they are, `xj` is their x.
    fn visit<C: Candidates>(&mut self, at: C, xj: Lanes);
}

/// Calls `v` for each vector of candidates in `runs` (a cell's
/// [`crate::grid::Grid::neighbour_ranges`]), with their x from `x`, in cell
/// order: the
/// vectors one after another and their real lanes in turn hold the
/// candidates in the order of a plain loop over `runs`. The
/// lanes past the end of the candidates are moved [`FAR`] away, so they are
/// no one's neighbour. The last, partial vector of a run is filled with the
/// first candidates of the next: a run holds about twelve particles, so three
/// runs take five vectors instead of six.
#[inline(always)]
pub(crate) fn for_each_window(x: &[f32], runs: &[Range<usize>; 3], v: &mut impl Visit) {
    let lane = lanes::lane_index();
    let far = Lanes::splat(FAR);
    let below = |limit: usize| lane.simd_lt(Lanes::splat(limit as f32));
    // The vector from `j` with only its first `left` lanes real.
    let partial = |j: usize, left: usize| below(left).blend(lanes::load(x, j), far);
    // A run's last candidates, fewer than a vector, not yet visited.
    let mut tail: Option<(usize, usize)> = None;
    for run in runs.iter().cloned() {
        let (mut j, end) = (run.start, run.end);
        if j == end {
            continue;
        }
        if let Some((a, m)) = tail.take() {
            if j >= m {
                // Lane k >= m takes position j + k - m.
                let b = j - m;
                let at = Joined {
                    a,
                    b,
                    low: below(m),
                };
                let mut xj = at.load(x);
                if end - b < LANES {
                    xj = below(end - b).blend(xj, far);
                }
                v.visit(at, xj);
                j = (b + LANES).min(end);
            } else {
                v.visit(InRun(a), partial(a, m));
            }
        }
        while end - j >= LANES {
            v.visit(InRun(j), lanes::load(x, j));
            j += LANES;
        }
        if j < end {
            tail = Some((j, end - j));
        }
    }
    if let Some((a, m)) = tail {
        v.visit(InRun(a), partial(a, m));
    }
}

/// Particles of one cell taken together by a neighbour loop: neighbouring
/// positions share each vector of candidates they load.
pub(crate) enum Group {
    /// Positions `i..i + 4`.
    Four(usize),
    /// Positions `i` and `i + 1`.
    Two(usize),
    /// Position `i` alone.
    One(usize),
}

/// Calls `f(runs, group)` over the sorted positions `range`, in order, in
/// groups of particles of the same cell, with that cell's candidate runs.
#[inline(always)]
pub(crate) fn for_each_group(
    grid: &Grid,
    range: Range<usize>,
    mut f: impl FnMut(&[Range<usize>; 3], Group),
) {
    let cells = grid.sorted_cell();
    // The cell, its column and row, its runs.
    let mut runs = (u32::MAX, (grid.nx(), 0), [0..0, 0..0, 0..0]);
    let mut i = range.start;
    while i < range.end {
        let cell = cells[i];
        if cell != runs.0 {
            // Most often the next cell of the row (no division needed).
            let (cx, cy) = runs.1;
            let xy = if cell == runs.0.wrapping_add(1) && cx + 1 < grid.nx() {
                (cx + 1, cy)
            } else {
                grid.cell_xy(cell)
            };
            runs = (cell, xy, grid.neighbour_ranges_at(xy.0, xy.1));
        }
        // In cell order, the cell of `i + k` being `i`'s means all between are.
        if i + 3 < range.end && cells[i + 3] == cell {
            f(&runs.2, Group::Four(i));
            i += 4;
        } else if i + 1 < range.end && cells[i + 1] == cell {
            f(&runs.2, Group::Two(i));
            i += 2;
        } else {
            f(&runs.2, Group::One(i));
            i += 1;
        }
    }
}

/// Calls `f(first, len, runs)` over the sorted positions `range`, in order,
/// in groups `first..first + len` of up to `width` particles of at most two
/// neighbouring cells of a row (the rest of the cell at `first`, then as
/// much of the next cell as fits), with `runs`, the three runs of sorted
/// positions that hold every candidate of any of them (the block of cells
/// around theirs, one row of it per run). For the loops that take a group's
/// particles as a vector's lanes and its candidates one at a time: two
/// cells read four cells a row, where eight positions from anywhere mostly
/// span three cells and read five. (Groups of as many whole cells as fit
/// left more lanes empty and sometimes spanned three: the density stage took
/// 3-6% longer with them, the force stage 1.5-3%.)
#[inline(always)]
pub(crate) fn for_each_row_group(
    grid: &Grid,
    range: Range<usize>,
    width: usize,
    mut f: impl FnMut(usize, usize, &[Range<usize>; 3]),
) {
    let (cells, start, nx) = (grid.sorted_cell(), grid.cell_start(), grid.nx());
    let end_of = |cell: usize| start[cell + 1] as usize;
    let mut i = range.start;
    while i < range.end {
        let first_cell = cells[i] as usize;
        let (cx, cy) = (first_cell % nx, first_cell / nx);
        let limit = (i + width).min(range.end);
        let mut end = end_of(first_cell).min(limit);
        // The next cell of the row too, as much of it as fits, where it has any.
        let two = cx + 1 < nx && end < limit && end_of(first_cell + 1) > end;
        if two {
            end = end_of(first_cell + 1).min(limit);
        }
        let runs = grid.neighbour_ranges_of_row(cx..cx + 1 + usize::from(two), cy);
        f(i, end - i, &runs);
        i = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    /// Row groups take each position of the range once, in order, within
    /// one row of cells, at most `width` at a time and of at most two
    /// neighbouring cells, filled from the second where it has room, and
    /// their runs hold the 3x3 block of every member's cell:
    /// a clustered cloud (some cells far fuller than `width`), ranges that
    /// start and end inside cells.
    #[test]
    fn row_groups_cover_the_range_with_every_members_candidates() {
        let (nx, ny, h) = (7, 5, 0.1);
        let mut uniform = crate::testing::uniform(7);
        let pos: Vec<Vec2> = (0..300)
            .map(|k| {
                let (u, v) = (uniform(), uniform());
                // A third of them in one cell.
                if k % 3 == 0 {
                    Vec2::new(0.31 + 0.05 * u, 0.22 + 0.05 * v)
                } else {
                    Vec2::new(u * nx as f32 * h, v * ny as f32 * h)
                }
            })
            .collect();
        let mut grid = Grid::default();
        grid.build_cells(&pos, nx, ny, h);
        let n = pos.len();
        for (range, width) in [(0..n, 8), (0..n, 16), (3..n - 5, 8), (100..101, 8)] {
            let mut next = range.start;
            for_each_row_group(&grid, range.clone(), width, |first, len, runs| {
                assert_eq!(first, next, "groups in order, none skipped");
                assert!(len >= 1 && len <= width, "group of {len}");
                next = first + len;
                let cells = &grid.sorted_cell()[first..next];
                let row = cells[0] as usize / nx;
                assert!(cells.iter().all(|&c| c as usize / nx == row), "one row");
                let (a, b) = (cells[0], cells[len - 1]);
                assert!(b == a || b == a + 1, "cells {a} to {b}");
                // Short only where the range ends, or at the end of a
                // second cell, or of a first cell the row's next one of
                // which is empty or in another row.
                if len < width && next < range.end {
                    let following = grid.sorted_cell()[next];
                    assert_ne!(following, b, "a cell cut though the group had room");
                    if b == a {
                        assert!(
                            following as usize / nx != row || following > a + 1,
                            "room for cell {}",
                            a + 1
                        );
                    }
                }
                let candidates: Vec<usize> = runs.iter().cloned().flatten().collect();
                for &c in cells {
                    for block in grid.neighbour_ranges(c) {
                        for k in block {
                            assert!(candidates.contains(&k), "cell {c}: candidate {k} missing");
                        }
                    }
                }
            });
            assert_eq!(next, range.end, "the whole range");
        }
    }

    /// The neighbour loops' vectors visit every candidate of a cell's runs
    /// exactly once, with its own x, and only lanes moved [`FAR`] away
    /// besides: runs empty, short, a vector long and longer, joined or not.
    #[test]
    fn windows_visit_each_candidate_once() {
        struct Seen<'a> {
            index: &'a [f32],
            found: Vec<usize>,
            x: &'a [f32],
        }
        impl Visit for Seen<'_> {
            fn visit<C: Candidates>(&mut self, at: C, xj: Lanes) {
                let (k, xs) = (at.load(self.index).to_array(), xj.to_array());
                for (k, x) in k.iter().zip(xs) {
                    if x != FAR {
                        let k = *k as usize;
                        assert_eq!(x, self.x[k], "lane of position {k} has another's x");
                        self.found.push(k);
                    }
                }
            }
        }
        let n = 200;
        let index: Vec<f32> = (0..n + LANES).map(|k| k as f32).collect();
        let x: Vec<f32> = (0..n + LANES).map(|k| 0.001 * k as f32).collect();
        let lengths = [0, 1, 3, LANES - 1, LANES, LANES + 1, 12, 2 * LANES + 3];
        for &a in &lengths {
            for &b in &lengths {
                for &c in &lengths {
                    for start in [0, 1, 40] {
                        let r0 = start..start + a;
                        let r1 = r0.end + 5..r0.end + 5 + b;
                        let r2 = r1.end + 17..r1.end + 17 + c;
                        let runs = [r0, r1, r2];
                        let mut seen = Seen {
                            index: &index,
                            found: Vec::new(),
                            x: &x,
                        };
                        for_each_window(&x, &runs, &mut seen);
                        let want: Vec<usize> = runs.iter().cloned().flatten().collect();
                        let mut got = seen.found;
                        got.sort_unstable();
                        assert_eq!(got, want, "runs {runs:?}");
                    }
                }
            }
        }
    }
}
