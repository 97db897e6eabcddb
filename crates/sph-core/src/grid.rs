//! Uniform grid of cell size r_e, rebuilt every substep by a counting sort.
//!
//! After [`Grid::build`], `order[k]` is the particle at sorted position `k`;
//! particles of one cell are contiguous, cells are laid out row by row, so the
//! neighbours of any particle lie in three contiguous ranges of sorted
//! positions (one per row of the 3x3 block around its cell).

use glam::Vec2;
use rayon::prelude::*;
use std::ops::Range;

/// Cell index of every particle and the sorted order.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    /// Cell edge length [m] (the support radius).
    pub cell_size: f32,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// `cell_start[c]..cell_start[c + 1]` are the sorted positions of cell `c`.
    pub cell_start: Vec<u32>,
    /// Particle index at each sorted position.
    pub order: Vec<u32>,
    /// Cell of each particle, by particle index.
    pub cell_of: Vec<u32>,
    /// Cell of each sorted position.
    pub sorted_cell: Vec<u32>,
    /// Sorted position of each particle (the inverse of `order`).
    pub rank: Vec<u32>,
}

impl Grid {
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
        let (nx, ny) = self.set_shape(nx, ny, cell_size);
        let inv = 1.0 / cell_size;
        self.cell_of.resize(pos.len(), 0);
        self.cell_of
            .par_iter_mut()
            .zip(pos.par_iter())
            .with_min_len(4096)
            .for_each(|(c, p)| *c = cell_index(p.x, p.y, inv, nx, ny));
        self.sort_into_cells();
    }

    /// [`Self::build_cells`] for positions held as two columns, `x[i]` and
    /// `y[i]` (a solver that keeps its particles in cell order sorts them
    /// again each substep: nearly in order already, the scatter below then
    /// writes almost sequentially).
    pub fn build_cells_xy(&mut self, x: &[f32], y: &[f32], nx: usize, ny: usize, cell_size: f32) {
        let (nx, ny) = self.set_shape(nx, ny, cell_size);
        let inv = 1.0 / cell_size;
        self.cell_of.resize(x.len(), 0);
        self.cell_of
            .par_iter_mut()
            .zip(x.par_iter().zip(y.par_iter()))
            .with_min_len(4096)
            .for_each(|(c, (x, y))| *c = cell_index(*x, *y, inv, nx, ny));
        self.sort_into_cells();
    }

    fn set_shape(&mut self, nx: usize, ny: usize, cell_size: f32) -> (usize, usize) {
        let (nx, ny) = (nx.max(1), ny.max(1));
        self.cell_size = cell_size;
        self.nx = nx;
        self.ny = ny;
        (nx, ny)
    }

    /// The counting sort of `cell_of`.
    fn sort_into_cells(&mut self) {
        let (nx, ny) = (self.nx, self.ny);
        let cells = nx * ny;
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        // Particles of one cell often follow each other (always, in a solver
        // that keeps them in cell order): count and place them run by run.
        let n = self.cell_of.len();
        let runs = || {
            let cell_of = &self.cell_of;
            let mut i = 0;
            std::iter::from_fn(move || {
                let c = *cell_of.get(i)?;
                let start = i;
                while i < cell_of.len() && cell_of[i] == c {
                    i += 1;
                }
                Some((c as usize, start..i))
            })
        };
        for (c, run) in runs() {
            self.cell_start[c + 1] += run.len() as u32;
        }
        // The running sum stays in a register (an in-place `s[c + 1] += s[c]`
        // waits on its own store every cell).
        let mut sum = 0;
        for s in &mut self.cell_start {
            sum += *s;
            *s = sum;
        }
        // Stable scatter: within a cell particles keep their index order, so the
        // sorted order depends only on the positions.
        self.order.resize(n, 0);
        self.sorted_cell.resize(n, 0);
        self.rank.resize(n, 0);
        let mut cursor = std::mem::take(&mut self.cell_start);
        for (c, run) in runs() {
            let k = cursor[c] as usize;
            let len = run.len();
            for (o, i) in run.enumerate() {
                self.order[k + o] = i as u32;
                self.rank[i] = (k + o) as u32;
            }
            self.sorted_cell[k..k + len].fill(c as u32);
            cursor[c] += len as u32;
        }
        // The cursors now hold each cell's end, i.e. the next cell's start.
        cursor.rotate_right(1);
        cursor[0] = 0;
        self.cell_start = cursor;
    }

    /// Column and row of cell `c`.
    pub fn cell_xy(&self, c: u32) -> (usize, usize) {
        let c = c as usize;
        (c % self.nx, c / self.nx)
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
        let (nx, ny) = (self.nx, self.ny);
        let x0 = cx.saturating_sub(1);
        let x1 = (cx + 1).min(nx - 1);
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

/// The cell of a point; `as usize` saturates, so negative and NaN
/// coordinates land in the first column or row, and points beyond the far
/// edges in the last.
#[inline]
fn cell_index(x: f32, y: f32, inv: f32, nx: usize, ny: usize) -> u32 {
    let cx = ((x * inv) as usize).min(nx - 1);
    let cy = ((y * inv) as usize).min(ny - 1);
    (cy * nx + cx) as u32
}
