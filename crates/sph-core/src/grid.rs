//! Uniform grid of cell size r_e, rebuilt every substep by a counting sort.
//!
//! After [`Grid::build`], `order[k]` is the particle at sorted position `k`;
//! particles of one cell are contiguous, cells are laid out row by row, so the
//! neighbours of any particle lie in three contiguous ranges of sorted
//! positions (one per row of the 3x3 block around its cell).

use glam::Vec2;
use rayon::prelude::*;
use std::ops::Range;
use wide::{CmpEq, f32x8, i32x8};

/// Cell index of every particle and the sorted order. The fields are
/// private: the next sort relies on what the last one left (which starts
/// it filled, its order), so they are read through methods, and only
/// [`Grid::follow`] edits them from outside.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    /// Cell edge length [m] (the support radius).
    cell_size: f32,
    /// Cells along x.
    nx: usize,
    /// Cells along y.
    ny: usize,
    /// `cell_start[c]..cell_start[c + 1]` are the sorted positions of cell `c`.
    cell_start: Vec<u32>,
    /// Particle index at each sorted position.
    order: Vec<u32>,
    /// Cell of each particle, by particle index.
    cell_of: Vec<u32>,
    /// Cell of each sorted position.
    sorted_cell: Vec<u32>,
    /// Sorted position of each particle (the inverse of `order`); left
    /// empty by [`Grid::build_cells_xy`].
    rank: Vec<u32>,
    /// [`Grid::build_cells_from_last_order`]'s input: the last build's
    /// order, and the cell of each particle in it.
    last_order: Vec<u32>,
    last_order_cells: Vec<u32>,
    /// What the parallel sort keeps between builds.
    scratch: SortScratch,
}

/// Positions one task of the cell computation takes.
const CELL_CHUNK: usize = 4096;

/// The fewest particles whose ranks one task writes.
const RANK_SHARE: usize = 16_384;

/// One input position in this many gives its cell to the sample that cuts
/// an input out of cell order between the sort's tasks.
const SAMPLE: usize = 64;

/// Input positions whose lowest and highest cell the sort notes, so that each
/// of its tasks reads only the blocks that hold particles of its cells.
const BLOCK: usize = 2048;

/// The sort's tasks and their scratch: task `t` sorts the particles of cells
/// `splits[t]..splits[t + 1]`, which fill sorted positions `offsets[t]..`
/// `offsets[t + 1]`.
#[derive(Clone, Debug, Default)]
struct SortScratch {
    /// Lowest and highest cell of each block of [`BLOCK`] input positions.
    blocks: Vec<(u32, u32)>,
    /// The cells of every [`SAMPLE`]-th input position, sorted, when the
    /// input is not nearly in cell order.
    samples: Vec<u32>,
    splits: Vec<u32>,
    offsets: Vec<u32>,
    /// Each cell's next free sorted position while placing.
    cursor: Vec<u32>,
    /// The last sort's cells, occupied cells and particles: outside those
    /// cells its starts were 0 below and the count above.
    filled: (usize, Range<usize>, usize),
}

impl Grid {
    /// Cell edge length [m].
    pub fn cell_size(&self) -> f32 {
        self.cell_size
    }

    /// Cells along x.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Cells along y.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// `cell_start()[c]..cell_start()[c + 1]` are the sorted positions of
    /// cell `c`.
    pub fn cell_start(&self) -> &[u32] {
        &self.cell_start
    }

    /// Particle index at each sorted position.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Cell of each particle, by particle index.
    pub fn cell_of(&self) -> &[u32] {
        &self.cell_of
    }

    /// Cell of each sorted position.
    pub fn sorted_cell(&self) -> &[u32] {
        &self.sorted_cell
    }

    /// Sorted position of each particle (the inverse of [`Self::order`]);
    /// empty after [`Grid::build_cells_xy`].
    pub fn rank(&self) -> &[u32] {
        &self.rank
    }

    /// The particles were put in another order (`remap[old]` is the new
    /// index): the last order follows them, so that the next
    /// [`Grid::build_cells_from_last_order`] starts from it.
    pub fn follow(&mut self, remap: &[u32]) {
        for i in &mut self.order {
            *i = remap[*i as usize];
        }
    }

    /// Sorts `pos` into cells of size `cell_size` covering `[0, width] x [0, height]`.
    /// Positions outside are clamped into the border cells.
    pub fn build(&mut self, pos: &[Vec2], width: f32, height: f32, cell_size: f32) {
        let nx = ((width / cell_size).ceil() as usize).max(1);
        let ny = ((height / cell_size).ceil() as usize).max(1);
        self.build_cells(pos, nx, ny, cell_size);
    }

    /// Sorts `pos` into `nx` x `ny` cells of size `cell_size` from the origin.
    /// Positions outside are clamped into the border cells.
    pub fn build_cells(&mut self, pos: &[Vec2], nx: usize, ny: usize, cell_size: f32) {
        self.cells_by_index(pos, nx, ny, cell_size);
        self.sort_into_cells(false);
        self.ranks();
    }

    /// [`Self::build_cells`], except that within a cell the particles keep
    /// the order of the last build where it sorted as many particles (and
    /// their index order otherwise). A solver whose particles stay in index
    /// order while it sorts them again every substep (FLIP) then gives the
    /// sort an input nearly in cell order, however long its water has been
    /// stirred: positions that keep their cell follow each other in runs,
    /// as they do for a solver that keeps its particles in cell order.
    /// The result is the same for any number of threads; it depends on the
    /// positions and on the last build's order.
    pub fn build_cells_from_last_order(
        &mut self,
        pos: &[Vec2],
        nx: usize,
        ny: usize,
        cell_size: f32,
    ) {
        self.cells_by_index(pos, nx, ny, cell_size);
        let n = pos.len();
        let from_last = self.order.len() == n;
        if from_last {
            std::mem::swap(&mut self.order, &mut self.last_order);
            self.last_order_cells.resize(n, 0);
            let (cell_of, last) = (&self.cell_of, &self.last_order);
            self.last_order_cells
                .par_iter_mut()
                .zip(last.par_iter())
                .with_min_len(CELL_CHUNK)
                .for_each(|(c, &i)| *c = cell_of[i as usize]);
        }
        self.sort_into_cells(from_last);
        self.ranks();
    }

    /// Each particle's cell, by index, into `cell_of`.
    fn cells_by_index(&mut self, pos: &[Vec2], nx: usize, ny: usize, cell_size: f32) {
        let (nx, ny) = self.set_shape(nx, ny, cell_size);
        let inv = 1.0 / cell_size;
        self.cell_of.resize(pos.len(), 0);
        self.cell_of
            .par_chunks_mut(CELL_CHUNK)
            .zip(pos.par_chunks(CELL_CHUNK))
            .for_each(|(c, p)| cells_of(|i| (p[i].x, p[i].y), c, inv, nx, ny));
    }

    /// `rank`, the inverse of `order`.
    fn ranks(&mut self) {
        let n = self.order.len();
        self.rank.resize(n, 0);
        // The inverse of `order`, one range of particles per thread: each
        // reads all of `order` and writes the ranks of its own particles
        // only (reading is cheap next to the scattered writes). Without a
        // branch: a particle of another range is written to the range's last
        // slot, which gets its own rank at the end. (A branch, taken for
        // half of a shuffled order on two threads, cost 216 against 47 us a
        // task at 50,000 particles.)
        let order = &self.order;
        let share = n.div_ceil(rayon::current_num_threads()).max(RANK_SHARE);
        self.rank
            .par_chunks_mut(share)
            .enumerate()
            .for_each(|(t, rank)| {
                let (first, last) = (t * share, rank.len() - 1);
                let mut last_rank = rank[last];
                for (k, &i) in order.iter().enumerate() {
                    let at = (i as usize).wrapping_sub(first);
                    rank[at.min(last)] = k as u32;
                    last_rank = if at == last { k as u32 } else { last_rank };
                }
                rank[last] = last_rank;
            });
    }

    /// [`Self::build_cells`] for positions held as two columns, `x[i]` and
    /// `y[i]` (a solver that keeps its particles in cell order sorts them
    /// again each substep: nearly in order already, the scatter below then
    /// writes almost sequentially). It leaves `rank` empty.
    pub fn build_cells_xy(&mut self, x: &[f32], y: &[f32], nx: usize, ny: usize, cell_size: f32) {
        let (nx, ny) = self.set_shape(nx, ny, cell_size);
        let inv = 1.0 / cell_size;
        self.cell_of.resize(x.len(), 0);
        self.cell_of
            .par_chunks_mut(CELL_CHUNK)
            .zip(x.par_chunks(CELL_CHUNK).zip(y.par_chunks(CELL_CHUNK)))
            .for_each(|(c, (x, y))| cells_of(|i| (x[i], y[i]), c, inv, nx, ny));
        self.sort_into_cells(false);
        self.rank.clear();
    }

    fn set_shape(&mut self, nx: usize, ny: usize, cell_size: f32) -> (usize, usize) {
        let (nx, ny) = (nx.max(1), ny.max(1));
        self.cell_size = cell_size;
        self.nx = nx;
        self.ny = ny;
        (nx, ny)
    }

    /// The counting sort of `cell_of` into `order`, `sorted_cell` and
    /// `cell_start`, stable (within a cell particles keep their index order,
    /// so the sorted order depends only on the positions), on as many tasks
    /// as rayon has threads, each for its own range of cells: the result is
    /// the same for any number of tasks. With `from_last`, the input is
    /// `last_order` and its cells instead of the indices and `cell_of`, and
    /// the order within a cell is `last_order`'s.
    fn sort_into_cells(&mut self, from_last: bool) {
        let cells = self.nx * self.ny;
        let n = self.cell_of.len();
        let sc = &mut self.scratch;
        // The input's cells, and the particle at each input position.
        let (cell_of, labels) = if from_last {
            (&self.last_order_cells[..], Some(&self.last_order[..]))
        } else {
            (&self.cell_of[..], None)
        };
        let input = SortInput {
            cell_of,
            labels,
            by_index: &self.cell_of,
        };
        let occupied = sc.note_blocks(cell_of);
        sc.cut(cell_of, occupied.clone());
        self.cell_start.resize(cells + 1, 0);
        let occupied = occupied.start as usize..occupied.end as usize;
        sc.fill_unoccupied(&mut self.cell_start, occupied.clone(), n);
        sc.count(cell_of, &mut self.cell_start[occupied.clone()]);
        self.order.resize(n, 0);
        self.sorted_cell.resize(n, 0);
        sc.cursor.resize(cells, 0);
        sc.place(
            input,
            &mut self.cell_start[occupied],
            &mut self.order,
            &mut self.sorted_cell,
        );
    }

    /// Column and row of cell `c`.
    #[inline]
    pub fn cell_xy(&self, c: u32) -> (usize, usize) {
        // In 32 bits: the division is several times faster than in 64.
        let nx = self.nx as u32;
        ((c % nx) as usize, (c / nx) as usize)
    }

    /// The up to three ranges of sorted positions that hold every candidate
    /// neighbour of a particle in cell `c`: the 3x3 block around it is three
    /// runs of consecutive cells, one per row, and so three contiguous ranges.
    /// Unused slots (beyond the top or bottom row) are empty.
    #[inline]
    pub fn neighbour_ranges(&self, c: u32) -> [Range<usize>; 3] {
        let (cx, cy) = self.cell_xy(c);
        self.neighbour_ranges_at(cx, cy)
    }

    /// [`Self::neighbour_ranges`] of the cell in column `cx`, row `cy` (for
    /// loops that step from cell to cell and so know them without the
    /// division of [`Self::cell_xy`]).
    #[inline(always)]
    pub fn neighbour_ranges_at(&self, cx: usize, cy: usize) -> [Range<usize>; 3] {
        self.neighbour_ranges_of_row(cx..cx + 1, cy)
    }

    /// The three runs of sorted positions that hold every candidate
    /// neighbour of the cells of columns `columns` (not empty) in row `cy`:
    /// the block of cells around them, one row of it per run.
    #[inline(always)]
    pub fn neighbour_ranges_of_row(&self, columns: Range<usize>, cy: usize) -> [Range<usize>; 3] {
        let (nx, ny) = (self.nx, self.ny);
        let x0 = columns.start.saturating_sub(1);
        let x1 = columns.end.min(nx - 1);
        let start = &self.cell_start;
        let run = |y: usize| start[y * nx + x0] as usize..start[y * nx + x1 + 1] as usize;
        [
            if cy > 0 { run(cy - 1) } else { 0..0 },
            run(cy),
            if cy + 1 < ny { run(cy + 1) } else { 0..0 },
        ]
    }

    /// Calls `f(j)` for every particle `j != i` within `radius` of particle
    /// `i`. A readable reference path for tests and for the springs builder;
    /// `radius` must not exceed the cell size.
    pub fn for_each_neighbour(
        &self,
        pos: &[Vec2],
        i: usize,
        radius: f32,
        mut f: impl FnMut(usize),
    ) {
        debug_assert!(
            radius <= self.cell_size * 1.0001,
            "radius {radius} exceeds the cell size"
        );
        let r2 = radius * radius;
        for range in self.neighbour_ranges(self.cell_of[i]) {
            for k in range {
                let j = self.order[k] as usize;
                if j != i && (pos[j] - pos[i]).length_squared() < r2 {
                    f(j);
                }
            }
        }
    }
}

impl SortScratch {
    /// Notes the lowest and highest cell of each block of the input's cells
    /// `cell_of`; returns the occupied cells, from the lowest to the highest
    /// (none without positions).
    fn note_blocks(&mut self, cell_of: &[u32]) -> Range<u32> {
        self.blocks.clear();
        self.blocks.par_extend(cell_of.par_chunks(BLOCK).map(|b| {
            b.iter()
                .fold((u32::MAX, 0), |(lo, hi), &c| (lo.min(c), hi.max(c)))
        }));
        // Only the cells from the lowest occupied to the highest are counted
        // and placed; the starts of those below are 0 and of those above n,
        // a fill (in a tank that is mostly air, most of its cells).
        let (lowest, highest) = self
            .blocks
            .iter()
            .fold((u32::MAX, 0), |(lo, hi), b| (lo.min(b.0), hi.max(b.1)));
        if cell_of.is_empty() {
            0..0
        } else {
            lowest..highest + 1
        }
    }

    /// Cuts the `occupied` cells into `splits`, one range of cells a task, so
    /// that each task gets about as many of the input positions `cell_of`.
    fn cut(&mut self, cell_of: &[u32], occupied: Range<u32>) {
        let n = cell_of.len();
        // Any cut gives the same result. Where the input is nearly in cell
        // order (its blocks' spans add up to little more than the occupied
        // range), it cuts evenly where it is cut evenly; otherwise (FLIP's
        // particle order in a stirred tank) a sorted sample of its cells
        // gives the cut.
        let tasks = rayon::current_num_threads().clamp(1, 16).min(n / BLOCK + 1);
        let ordered = || {
            let spans: u64 = self.blocks.iter().map(|b| u64::from(b.1 - b.0)).sum();
            spans <= 4 * u64::from(occupied.end - occupied.start) + self.blocks.len() as u64
        };
        let unordered = tasks > 1 && !ordered();
        self.samples.clear();
        if unordered {
            self.samples.extend(cell_of.iter().step_by(SAMPLE));
            self.samples.sort_unstable();
        }
        self.splits.clear();
        self.splits.push(occupied.start);
        for t in 1..tasks {
            let at = if self.samples.is_empty() {
                cell_of[t * n / tasks]
            } else {
                self.samples[t * self.samples.len() / tasks]
            };
            self.splits.push(at.max(self.splits[t - 1]));
        }
        self.splits.push(occupied.end);
    }

    /// How many tasks the last [`Self::cut`] made.
    fn tasks(&self) -> usize {
        self.splits.len() - 1
    }

    /// Sets the starts (`cell_start`, one a cell and one more) of the cells
    /// below `occupied` to 0 and from its end on to `n`, the count of
    /// particles, and notes what it leaves for the next sort.
    fn fill_unoccupied(&mut self, cell_start: &mut [u32], occupied: Range<usize>, n: usize) {
        let cells = cell_start.len() - 1;
        let (first, last) = (occupied.start, occupied.end);
        // Written only where the last sort left something else (the cells
        // it had occupied, or all where it sorted another shape or count).
        let before = match &self.filled {
            (c, was, m) if (*c, *m) == (cells, n) => was.clone(),
            _ => 0..cells + 1,
        };
        if before.start < first {
            cell_start[before.start..first].fill(0);
        }
        if last < before.end {
            cell_start[last..before.end].fill(n as u32);
        }
        self.filled = (cells, occupied, n);
    }

    /// Counts each task's cells of the input `cell_of` into `starts` (of the
    /// occupied cells), as starts within the task, and each task's first
    /// sorted position into `offsets`.
    fn count(&mut self, cell_of: &[u32], starts: &mut [u32]) {
        let tasks = self.tasks();
        self.offsets.clear();
        self.offsets.resize(tasks + 1, 0);
        let (blocks, splits) = (&self.blocks, &self.splits);
        for_each_task(
            0..tasks,
            (starts, &mut self.offsets[1..]),
            &|(starts, totals): (&mut [u32], &mut [u32]), first, mid| {
                let (s0, s1) = starts.split_at_mut((splits[mid] - splits[first]) as usize);
                let (t0, t1) = totals.split_at_mut(mid - first);
                ((s0, t0), (s1, t1))
            },
            &|t, (starts, totals)| {
                totals[0] = count_cells(cell_of, blocks, splits[t]..splits[t + 1], starts);
            },
        );
        for t in 0..tasks {
            self.offsets[t + 1] += self.offsets[t];
        }
    }

    /// Places each task's particles: makes the counted `starts` (of the
    /// occupied cells) sorted positions, and writes the particle into
    /// `order` and its cell into `sorted_cell` at each sorted position.
    fn place(
        &mut self,
        input: SortInput<'_>,
        starts: &mut [u32],
        order: &mut [u32],
        sorted_cell: &mut [u32],
    ) {
        let tasks = self.tasks();
        let (blocks, splits, offsets) = (&self.blocks, &self.splits, &self.offsets);
        for_each_task(
            0..tasks,
            Parts {
                cursor: &mut self.cursor[..starts.len()],
                starts,
                order,
                cells: sorted_cell,
            },
            &|parts: Parts, first, mid| {
                parts.split_at(
                    (splits[mid] - splits[first]) as usize,
                    (offsets[mid] - offsets[first]) as usize,
                )
            },
            &|t, parts| place_cells(input, blocks, splits[t]..splits[t + 1], offsets[t], parts),
        );
    }
}

/// The cell of a point. `as i32` saturates and takes NaN to 0, so negative
/// and NaN coordinates land in the first column or row, and points beyond
/// the far edges in the last.
#[inline]
fn cell_index(x: f32, y: f32, inv: f32, nx: usize, ny: usize) -> u32 {
    let cx = ((x * inv) as i32).clamp(0, nx as i32 - 1);
    let cy = ((y * inv) as i32).clamp(0, ny as i32 - 1);
    (cy * nx as i32 + cx) as u32
}

/// [`cell_index`] of the points `point(i)` into `out[i]`, eight at a time
/// (the compiler leaves the saturating conversion scalar): `trunc_int`
/// saturates and takes NaN to 0 as `as i32` does, so both give the same cell.
#[inline]
fn cells_of(point: impl Fn(usize) -> (f32, f32), out: &mut [u32], inv: f32, nx: usize, ny: usize) {
    let zero = i32x8::splat(0);
    let (last_x, last_y) = (i32x8::splat(nx as i32 - 1), i32x8::splat(ny as i32 - 1));
    let (inv8, nx8) = (f32x8::splat(inv), i32x8::splat(nx as i32));
    let column = |v: [f32; 8], last| (f32x8::from(v) * inv8).trunc_int().max(zero).min(last);
    let whole = out.len() - out.len() % 8;
    for (k, o) in out[..whole].chunks_exact_mut(8).enumerate() {
        let points: [(f32, f32); 8] = std::array::from_fn(|l| point(8 * k + l));
        let cx = column(points.map(|p| p.0), last_x);
        let cy = column(points.map(|p| p.1), last_y);
        for (o, c) in o.iter_mut().zip((cy * nx8 + cx).to_array()) {
            *o = c as u32;
        }
    }
    for (i, o) in out.iter_mut().enumerate().skip(whole) {
        let (x, y) = point(i);
        *o = cell_index(x, y, inv, nx, ny);
    }
}

/// Calls `f(c, run)` for each run of consecutive input positions whose cell
/// `c` lies in `cells`, in input order, reading only the blocks of [`BLOCK`]
/// positions that can hold such cells. (Particles of one cell often follow
/// each other, always in a solver that keeps them in cell order: runs are
/// counted and placed at once.) The runs' ends are found 64 positions at a
/// time ([`run_starts`]), not by a loop that stops at each: in water that
/// moves fast the runs are short, and each such stop was a mispredicted
/// branch.
#[inline]
fn for_each_run(
    cell_of: &[u32],
    blocks: &[(u32, u32)],
    cells: Range<u32>,
    mut f: impl FnMut(u32, Range<usize>),
) {
    for (b, &(lo, hi)) in blocks.iter().enumerate() {
        if hi < cells.start || lo >= cells.end {
            continue;
        }
        let (begin, end) = (b * BLOCK, ((b + 1) * BLOCK).min(cell_of.len()));
        let mut run = |from: usize, to: usize| {
            let c = cell_of[from];
            if cells.contains(&c) {
                f(c, from..to);
            }
        };
        let mut start = begin;
        let mut word = begin + 1;
        while word < end {
            let word_end = (word + 64).min(end);
            let mut starts = run_starts(cell_of, word..word_end);
            while starts != 0 {
                let next = word + starts.trailing_zeros() as usize;
                run(start, next);
                start = next;
                starts &= starts - 1;
            }
            word = word_end;
        }
        run(start, end);
    }
}

/// Which of the positions `span` (at most 64, the first not 0) begin a new
/// run: bit `k` is set where `cell_of[span.start + k]` differs from the
/// cell before it. Eight comparisons at a time.
#[inline]
fn run_starts(cell_of: &[u32], span: Range<usize>) -> u64 {
    let eight = |at: usize| -> i32x8 {
        let v: [u32; 8] = cell_of[at..at + 8].try_into().expect("eight cells");
        bytemuck::cast(v)
    };
    let (p, end) = (span.start, span.end);
    let mut bits = 0u64;
    let mut q = p;
    while q + 8 <= end {
        let same = eight(q).simd_eq(eight(q - 1)).to_bitmask();
        bits |= u64::from(!same & 0xff) << (q - p);
        q += 8;
    }
    for q in q..end {
        if cell_of[q] != cell_of[q - 1] {
            bits |= 1 << (q - p);
        }
    }
    bits
}

/// What the sort reads: the input's cells, the particle at each input
/// position (`None`: the position is the particle), and the cell of each
/// particle by index.
#[derive(Clone, Copy)]
struct SortInput<'a> {
    cell_of: &'a [u32],
    labels: Option<&'a [u32]>,
    by_index: &'a [u32],
}

/// Counts the input positions of each of the cells `cells` into `starts`,
/// makes the counts starts from the first of those cells, and returns how
/// many positions they hold (one task of the sort's count).
fn count_cells(
    cell_of: &[u32],
    blocks: &[(u32, u32)],
    cells: Range<u32>,
    starts: &mut [u32],
) -> u32 {
    let lo = cells.start;
    starts.fill(0);
    for_each_run(cell_of, blocks, cells, |c, run| {
        starts[(c - lo) as usize] += run.len() as u32;
    });
    let mut sum = 0;
    for s in starts {
        (*s, sum) = (sum, sum + *s);
    }
    sum
}

/// Places the particles of the cells `cells`, whose sorted positions begin
/// at `first`, into `parts` (one task of the sort's placing).
fn place_cells(
    input: SortInput<'_>,
    blocks: &[(u32, u32)],
    cells: Range<u32>,
    first: u32,
    parts: Parts,
) {
    let lo = cells.start;
    for s in parts.starts.iter_mut() {
        *s += first;
    }
    parts.cursor.copy_from_slice(parts.starts);
    for_each_run(input.cell_of, blocks, cells, |c, run| {
        let next = &mut parts.cursor[(c - lo) as usize];
        let k = (*next - first) as usize;
        let len = run.len();
        let slots = &mut parts.order[k..k + len];
        match input.labels {
            Some(labels) => slots.copy_from_slice(&labels[run]),
            None => {
                for (slot, i) in slots.iter_mut().zip(run) {
                    *slot = i as u32;
                }
            }
        }
        *next += len as u32;
    });
    // Each position's cell, read through the order in one stream (filled
    // run by run, a short run cost a call to `memset`).
    for (cell, &i) in parts.cells.iter_mut().zip(&*parts.order) {
        *cell = input.by_index[i as usize];
    }
}

/// Calls `f(t, share)` for the tasks `tasks` in parallel (by halves, with
/// `rayon::join`), `share` being task `t`'s part of `all`: `split(s, first,
/// mid)` cuts the share `s` of tasks `first..` before task `mid`.
fn for_each_task<S: Send>(
    tasks: Range<usize>,
    all: S,
    split: &(impl Fn(S, usize, usize) -> (S, S) + Sync),
    f: &(impl Fn(usize, S) + Sync),
) {
    if tasks.len() == 1 {
        f(tasks.start, all);
        return;
    }
    let mid = (tasks.start + tasks.end) / 2;
    let (a, b) = split(all, tasks.start, mid);
    rayon::join(
        || for_each_task(tasks.start..mid, a, split, f),
        || for_each_task(mid..tasks.end, b, split, f),
    );
}

/// One task's share of what the sort writes while placing: its cells' starts
/// and cursors, and its sorted positions' particles and cells.
struct Parts<'a> {
    starts: &'a mut [u32],
    cursor: &'a mut [u32],
    order: &'a mut [u32],
    cells: &'a mut [u32],
}

impl Parts<'_> {
    /// Cuts after `cells` cells and `positions` sorted positions.
    fn split_at(self, cells: usize, positions: usize) -> (Self, Self) {
        let (s0, s1) = self.starts.split_at_mut(cells);
        let (c0, c1) = self.cursor.split_at_mut(cells);
        let (o0, o1) = self.order.split_at_mut(positions);
        let (k0, k1) = self.cells.split_at_mut(positions);
        (
            Parts {
                starts: s0,
                cursor: c0,
                order: o0,
                cells: k0,
            },
            Parts {
                starts: s1,
                cursor: c1,
                order: o1,
                cells: k1,
            },
        )
    }
}
