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
    /// Per cell, the three candidate ranges as `[start, end]` pairs.
    ranges: Vec<[u32; 6]>,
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
        let (nx, ny) = (nx.max(1), ny.max(1));
        self.cell_size = cell_size;
        self.nx = nx;
        self.ny = ny;
        let inv = 1.0 / cell_size;
        self.cell_of.resize(pos.len(), 0);
        self.cell_of
            .par_iter_mut()
            .zip(pos.par_iter())
            .with_min_len(4096)
            .for_each(|(c, p)| {
                // `as usize` saturates: negative and NaN coordinates land in cell 0.
                let cx = ((p.x * inv) as usize).min(nx - 1);
                let cy = ((p.y * inv) as usize).min(ny - 1);
                *c = (cy * nx + cx) as u32;
            });

        let cells = nx * ny;
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        // Stable scatter: within a cell particles keep their index order, so the
        // sorted order depends only on the positions.
        self.order.resize(pos.len(), 0);
        self.sorted_cell.resize(pos.len(), 0);
        self.rank.resize(pos.len(), 0);
        let mut cursor = std::mem::take(&mut self.cell_start);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let k = cursor[c as usize] as usize;
            self.order[k] = i as u32;
            self.sorted_cell[k] = c;
            self.rank[i] = k as u32;
            cursor[c as usize] += 1;
        }
        // The cursors now hold each cell's end, i.e. the next cell's start.
        cursor.rotate_right(1);
        cursor[0] = 0;
        self.cell_start = cursor;

        // The 3x3 block of a cell is three runs of consecutive cells, and so
        // three contiguous ranges of sorted positions; compute them once per
        // cell rather than once per particle.
        self.ranges.resize(cells, [0; 6]);
        let start = &self.cell_start;
        self.ranges
            .par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(c, r)| {
                let (cx, cy) = (c % nx, c / nx);
                let x0 = cx.saturating_sub(1);
                let x1 = (cx + 1).min(nx - 1);
                for (slot, dy) in [-1isize, 0, 1].into_iter().enumerate() {
                    let y = cy as isize + dy;
                    if (0..ny as isize).contains(&y) {
                        let y = y as usize;
                        r[2 * slot] = start[y * nx + x0];
                        r[2 * slot + 1] = start[y * nx + x1 + 1];
                    } else {
                        r[2 * slot] = 0;
                        r[2 * slot + 1] = 0;
                    }
                }
            });
    }

    /// Column and row of cell `c`.
    pub fn cell_xy(&self, c: u32) -> (usize, usize) {
        let c = c as usize;
        (c % self.nx, c / self.nx)
    }

    /// The up to three ranges of sorted positions that hold every candidate
    /// neighbour of a particle in cell `c`. Unused slots are empty.
    #[inline]
    pub fn neighbour_ranges(&self, c: u32) -> [Range<usize>; 3] {
        let r = &self.ranges[c as usize];
        [
            r[0] as usize..r[1] as usize,
            r[2] as usize..r[3] as usize,
            r[4] as usize..r[5] as usize,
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
