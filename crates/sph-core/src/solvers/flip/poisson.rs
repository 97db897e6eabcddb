//! The pressure Poisson equation of a MAC grid, solved to a tolerance by
//! conjugate gradients preconditioned with an aggregation multigrid V-cycle.
//!
//! The matrix is the 5-point Laplacian over fluid cells, scaled by the cell
//! area: air neighbours are Dirichlet (pressure 0), tank walls Neumann. Coarse
//! levels are the exact Galerkin products for 2x2 aggregation, so the free
//! surface and the walls need no special rules below the finest level. The
//! V-cycle uses damped Jacobi before and after the coarse correction, which
//! keeps the preconditioner symmetric and positive definite, as CG needs.
//!
//! Every level is stored with a border of empty cells, so the stencil loops
//! run branch-free over whole rows (and vectorise): an empty cell has zero
//! diagonal and zero couplings, so it neither changes nor is changed.
//! Every pass is a gather over rows; dot products are summed per row (in
//! eight running sums, added in a fixed order) and then in row order, so the
//! result is the same bit for bit for any number of threads.
//!
//! The levels hold the grid's rows up to its highest fluid cell only: the
//! air above has pressure 0 and nothing to solve (a tank two-thirds full
//! saves a third of the work), and the result is the same bit for bit.
//!
//! The matrix ([`Poisson`]) and what a solve works in ([`Workspace`]) are
//! apart: a solve only reads the matrix, so two solves on one matrix run side
//! by side, each in its own workspace, and a team's members read their rows
//! of it where it lies. A setup writes every inner cell of the matrix, and a
//! solve every inner cell of a work vector before it reads it; so when the
//! row count changes (the water's top moved) the arrays keep their rows, and
//! only the padded rows on the grid's border are zeroed again (`refit`).
//!
//! A large solve runs on a team of threads ([`Workspace::set_team`],
//! `team.rs`): each member owns a strip of rows of the finest levels, with
//! halo rows copied from its neighbours, and the members meet at a spinning
//! barrier between passes (a fork-join per pass cost more than it saved:
//! 0.89 ms against 0.57 ms a CG iteration at 50,000 cells on two cores).
//! The coarse levels run on member 0 while the others wait.

use super::team::{self, read, write};
use rayon::prelude::*;
use std::ops::Range;
use std::sync::{Mutex, RwLock};
use wide::{CmpGt, f32x8};

/// Jacobi damping of the smoother (the GPU's multigrid shares it).
pub const OMEGA: f32 = 0.8;
/// Smoothing sweeps before and after each coarse correction.
pub const SWEEPS: usize = 2;
/// Jacobi sweeps on the coarsest level (a few cells): near an exact solve.
pub const COARSEST_SWEEPS: usize = 40;
/// A finest level with fewer cells than this is solved on one thread (at
/// 20,000 cells, a team of two gained less than two solves side by side).
const TEAM_CELLS: usize = 16_384;
/// A level with fewer cells than this is set up on one thread.
const PARALLEL_SETUP_CELLS: usize = 8192;

/// Most members of a team solve ([`Workspace::set_team`]).
const MAX_TEAM: usize = 8;
/// Fewest rows a member of a team owns on each level it shares.
const MIN_STRIP_ROWS: usize = 8;
/// Levels below level 0 with fewer cells than this run on member 0 alone
/// (a sweep of theirs takes about as long as a meeting at the barrier).
const SPLIT_CELLS: usize = 2048;

/// One level's matrix: a symmetric 5-point stencil on `nx` x `ny` cells
/// stored with a one-cell border (row stride `w = nx + 2`).
#[derive(Debug, Default)]
struct Matrix {
    nx: usize,
    ny: usize,
    w: usize,
    diag: Vec<f32>,
    /// 1 / diagonal, 0 outside the fluid.
    inv_diag: Vec<f32>,
    /// Coupling of cell c with c + 1 (the matrix entry is `-cx[c]`).
    cx: Vec<f32>,
    /// Coupling of cell c with c + w.
    cy: Vec<f32>,
}

impl Matrix {
    /// Sizes the matrix for `nx` x `ny` cells, unless it has that shape
    /// already. A new row stride zeroes every array; a new row count of the
    /// same stride keeps the rows below and zeroes the top border row, since
    /// a setup writes every inner cell and nothing else.
    fn shape(&mut self, nx: usize, ny: usize) {
        let (old_w, old_ny) = (self.w, self.ny);
        if (old_w, old_ny, self.nx) == (nx + 2, ny, nx) {
            return;
        }
        (self.nx, self.ny, self.w) = (nx, ny, nx + 2);
        for v in [
            &mut self.diag,
            &mut self.inv_diag,
            &mut self.cx,
            &mut self.cy,
        ] {
            refit(v, old_w, (nx + 2, ny), (true, true));
        }
    }

    fn cells(&self) -> usize {
        self.nx * self.ny
    }

    /// Inner rows `lo..hi` (counted from 0) with the padded row on each side,
    /// as a level of their own.
    fn rows(&self, lo: usize, hi: usize) -> Rows<'_> {
        let span = lo * self.w..(hi + 2) * self.w;
        Rows {
            nx: self.nx,
            ny: hi - lo,
            w: self.w,
            diag: &self.diag[span.clone()],
            inv_diag: &self.inv_diag[span.clone()],
            cx: &self.cx[span.clone()],
            cy: &self.cy[span],
        }
    }

    /// Every row.
    fn all(&self) -> Rows<'_> {
        self.rows(0, self.ny)
    }

    /// Runs `f(j, row)` for every inner row `j` (from 0), `row` being its
    /// padded row of each array, on rayon's threads when the level is large.
    fn fill_rows(&mut self, f: impl Fn(usize, RowOut) + Sync) {
        let (w, ny, small) = (self.w, self.ny, self.cells() < PARALLEL_SETUP_CELLS);
        let rows = w..(ny + 1) * w;
        let (diag, inv_diag) = (
            &mut self.diag[rows.clone()],
            &mut self.inv_diag[rows.clone()],
        );
        let (cx, cy) = (&mut self.cx[rows.clone()], &mut self.cy[rows]);
        let each = |(j, ((diag, inv_diag), (cx, cy)))| f(j, (diag, inv_diag, cx, cy));
        if small {
            diag.chunks_mut(w)
                .zip(inv_diag.chunks_mut(w))
                .zip(cx.chunks_mut(w).zip(cy.chunks_mut(w)))
                .enumerate()
                .for_each(each);
        } else {
            diag.par_chunks_mut(w)
                .zip(inv_diag.par_chunks_mut(w))
                .zip(cx.par_chunks_mut(w).zip(cy.par_chunks_mut(w)))
                .enumerate()
                .for_each(each);
        }
    }
}

/// One padded row of a matrix being set up: diagonal, 1 / diagonal, cx, cy.
type RowOut<'a> = (&'a mut [f32], &'a mut [f32], &'a mut [f32], &'a mut [f32]);

/// Sizes `v`, a padded array of row stride `old_w`, for `ny` inner rows of
/// stride `w`: all zeros when the stride changed; otherwise the rows it had
/// are kept, those added are zeros, and the `edges` (the bottom padded row,
/// the top one) are zeroed. Those are the only cells that must be zero: the
/// columns of the border are never written, and every inner cell is written
/// before it is read.
fn refit(v: &mut Vec<f32>, old_w: usize, (w, ny): (usize, usize), (bottom, top): (bool, bool)) {
    let len = (ny + 2) * w;
    if old_w != w {
        v.clear();
    }
    v.resize(len, 0.0);
    if bottom {
        v[..w].fill(0.0);
    }
    if top {
        v[len - w..].fill(0.0);
    }
}

/// Row `j` of the finest level's matrix (see [`Poisson::setup`]): its
/// diagonal, 1 / diagonal and couplings, from the fluid flags and the faces'
/// coefficients, every inner cell written (zero off the fluid). The columns
/// between the side walls go through one loop of selects, which vectorises;
/// the two at the walls through the same rule with their walls.
fn setup_row(
    j: usize,
    (nx, ny): (usize, usize),
    (fluid, cu, cv): (&[bool], &[f32], &[f32]),
    (diag_row, inv_row, cx_row, cy_row): RowOut,
) {
    let here = &fluid[j * nx..][..nx];
    // The row above's flags (none above the top row: the open air, and
    // `here` stands in, masked).
    let (up, has_up) = if j + 1 < ny {
        (&fluid[(j + 1) * nx..][..nx], true)
    } else {
        (here, false)
    };
    let faces = &cu[j * (nx + 1)..][..nx + 1];
    let (below, above) = (&cv[j * nx..][..nx], &cv[(j + 1) * nx..][..nx]);
    let floor = j == 0;
    // Cell i, given whether a wall is on its left and on its right. Each
    // face to a neighbour inside the grid adds to the diagonal, and so does
    // the open top; a wall (the other borders) adds nothing (adding 0 leaves
    // the sum's bits: the coefficients are positive). A cell closed on every
    // side (a solid around it) is coupled to nothing; it keeps a unit row.
    let cell = |i: usize, wall_left: bool, wall_right: bool, right_fluid: bool| {
        let left = if wall_left { 0.0 } else { faces[i] };
        let right = if wall_right { 0.0 } else { faces[i + 1] };
        let under = if floor { 0.0 } else { below[i] };
        let diag = above[i] + left + right + under;
        let diag = if diag > 0.0 { diag } else { 1.0 };
        let on = here[i];
        (
            if on { diag } else { 0.0 },
            if on { 1.0 / diag } else { 0.0 },
            if on && right_fluid { faces[i + 1] } else { 0.0 },
            if on && has_up && up[i] { above[i] } else { 0.0 },
        )
    };
    let out = (
        &mut diag_row[1..=nx],
        &mut inv_row[1..=nx],
        &mut cx_row[1..=nx],
        &mut cy_row[1..=nx],
    );
    if nx > 2 {
        // The same rule between the walls, eight cells at a time (the same
        // operations in each lane, so the same bits as one at a time).
        let m = nx - 2;
        let (d, inv) = (&mut out.0[1..][..m], &mut out.1[1..][..m]);
        let (cx, cy) = (&mut out.2[1..][..m], &mut out.3[1..][..m]);
        let (on, next, over) = (&here[1..][..m], &here[2..][..m], &up[1..][..m]);
        let (left, right) = (&faces[1..][..m], &faces[2..][..m]);
        let (under, top) = (&below[1..][..m], &above[1..][..m]);
        let eight = |v: &[f32], k: usize| f32x8::new(v[k..k + 8].try_into().expect("eight"));
        let flags = |v: &[bool], k: usize| {
            let f: [f32; 8] = std::array::from_fn(|l| f32::from(u8::from(v[k + l])));
            f32x8::new(f).simd_gt(f32x8::ZERO)
        };
        let (zero, one) = (f32x8::ZERO, f32x8::ONE);
        let up_mask = if has_up {
            one.simd_gt(zero)
        } else {
            zero.simd_gt(zero)
        };
        let mut k = 0;
        while k + 8 <= m {
            let u = if floor { zero } else { eight(under, k) };
            let (t, r) = (eight(top, k), eight(right, k));
            let diag = t + eight(left, k) + r + u;
            let diag = diag.simd_gt(zero).blend(diag, one);
            let here = flags(on, k);
            let put = |out: &mut [f32], mask: f32x8, v: f32x8| {
                out[k..k + 8].copy_from_slice(&mask.blend(v, zero).to_array());
            };
            put(d, here, diag);
            put(inv, here, one / diag);
            put(cx, here & flags(next, k), r);
            put(cy, here & up_mask & flags(over, k), t);
            k += 8;
        }
        // The last few between the walls, one at a time by the same rule.
        for i in k..m {
            (d[i], inv[i], cx[i], cy[i]) = cell(i + 1, false, false, next[i]);
        }
    }
    for i in [0, nx - 1] {
        let right_fluid = i + 1 < nx && here[i + 1];
        let (d, inv, cx, cy) = cell(i, i == 0, i + 1 == nx, right_fluid);
        (out.0[i], out.1[i], out.2[i], out.3[i]) = (d, inv, cx, cy);
    }
}

/// Rows of one level's matrix, borrowed: `ny` inner rows between two padded
/// rows (a whole level, or a team member's strip between its halo rows).
#[derive(Clone, Copy)]
struct Rows<'a> {
    nx: usize,
    ny: usize,
    w: usize,
    diag: &'a [f32],
    inv_diag: &'a [f32],
    cx: &'a [f32],
    cy: &'a [f32],
}

impl Rows<'_> {
    /// `out[i] = f(i, (A x)_i)` along inner row `j`; every slice is cut to
    /// the row's length first, so the loop has no bounds checks and
    /// vectorises.
    #[inline(always)]
    fn row(&self, x: &[f32], j: usize, out: &mut [f32], f: impl Fn(usize, f32) -> f32) {
        let (w, n) = (self.w, self.nx);
        let c = j * w + 1;
        let (xc, xl, xr) = (&x[c..c + n], &x[c - 1..c - 1 + n], &x[c + 1..c + 1 + n]);
        let (xd, xu) = (&x[c - w..c - w + n], &x[c + w..c + w + n]);
        let (d, cxc, cxl) = (
            &self.diag[c..c + n],
            &self.cx[c..c + n],
            &self.cx[c - 1..c - 1 + n],
        );
        let (cyc, cyd) = (&self.cy[c..c + n], &self.cy[c - w..c - w + n]);
        let out = &mut out[..n];
        for i in 0..n {
            let ax =
                d[i] * xc[i] - cxc[i] * xr[i] - cxl[i] * xl[i] - cyc[i] * xu[i] - cyd[i] * xd[i];
            out[i] = f(i, ax);
        }
    }

    /// Runs `f(j, row)` for every inner row `j`, `row` being the row's
    /// inner cells of `out`.
    fn for_rows(&self, out: &mut [f32], f: impl Fn(usize, &mut [f32])) {
        let (w, ny) = (self.w, self.ny);
        for (k, o) in out[w..(ny + 1) * w].chunks_mut(w).enumerate() {
            f(1 + k, &mut o[1..w - 1]);
        }
    }
}

/// The work vectors of one level, or of a strip of it, over its padded rows.
#[derive(Debug, Default)]
struct Work {
    /// The row stride the vectors were sized for.
    w: usize,
    x: Vec<f32>,
    b: Vec<f32>,
    tmp: Vec<f32>,
}

impl Work {
    /// Sizes the vectors for `a`'s rows (see [`refit`]) and zeroes the
    /// padded rows that lie on the grid's border: `edges` (the bottom, the
    /// top). Every other padded row is a halo row, filled before it is read.
    fn fit(&mut self, a: Rows, edges: (bool, bool)) {
        for v in [&mut self.x, &mut self.b, &mut self.tmp] {
            refit(v, self.w, (a.w, a.ny), edges);
        }
        self.w = a.w;
    }

    /// `sweeps` damped Jacobi sweeps on `x` against `b`; from zero when
    /// `from_zero` (the first sweep is then ω D⁻¹ b).
    fn smooth(&mut self, a: Rows, sweeps: usize, from_zero: bool) {
        let mut left = sweeps;
        if from_zero {
            self.sweep_from_zero(a);
            left -= 1;
        }
        for _ in 0..left {
            self.sweep(a);
        }
    }

    /// The first sweep from zero: x = ω D⁻¹ b.
    fn sweep_from_zero(&mut self, a: Rows) {
        let (b, inv, w) = (&self.b, a.inv_diag, a.w);
        a.for_rows(&mut self.x, |j, out| {
            let c = j * w + 1;
            let (b, inv) = (&b[c..c + out.len()], &inv[c..c + out.len()]);
            for i in 0..out.len() {
                out[i] = OMEGA * b[i] * inv[i];
            }
        });
    }

    /// One damped Jacobi sweep on x (through tmp, which keeps the old x).
    fn sweep(&mut self, a: Rows) {
        let (b, inv, w) = (&self.b, a.inv_diag, a.w);
        let xr = &self.x;
        a.for_rows(&mut self.tmp, |j, out| {
            let c = j * w + 1;
            let n = out.len();
            let (b, inv, xc) = (&b[c..c + n], &inv[c..c + n], &xr[c..c + n]);
            a.row(xr, j, out, |i, ax| xc[i] + OMEGA * (b[i] - ax) * inv[i]);
        });
        std::mem::swap(&mut self.x, &mut self.tmp);
    }

    /// tmp = b - A x.
    fn residual(&mut self, a: Rows) {
        let (b, x, w) = (&self.b, &self.x, a.w);
        a.for_rows(&mut self.tmp, |j, out| {
            let c = j * w + 1;
            let b = &b[c..c + out.len()];
            a.row(x, j, out, |i, ax| b[i] - ax);
        });
    }
}

/// Coarse level of `fine` by 2x2 aggregation: the Galerkin product PᵀAP for
/// piecewise-constant prolongation P. Children beyond an odd edge fall on
/// the border, whose zeros make them count for nothing.
fn coarsen(fine: &Matrix, coarse: &mut Matrix) {
    coarse.shape(fine.nx.div_ceil(2), fine.ny.div_ceil(2));
    let (cnx, cny) = (coarse.nx, coarse.ny);
    let fw = fine.w;
    coarse.fill_rows(|cj, (diag_row, inv_row, cx_row, cy_row)| {
        // The two fine rows under coarse row cj, from their first inner
        // cell: each coarse cell's children are a pair in each. Every slice
        // is cut to the loop's length first, so the loop vectorises.
        fn rows(v: &[f32], fw: usize, cj: usize, n: usize) -> (&[f32], &[f32]) {
            let (lo, hi) = ((2 * cj + 1) * fw + 1, (2 * cj + 2) * fw + 1);
            (&v[lo..][..n], &v[hi..][..n])
        }
        let n = 2 * cnx;
        let (d0, d1) = rows(&fine.diag, fw, cj, n);
        let (x0, x1) = rows(&fine.cx, fw, cj, n);
        let (y0, y1) = rows(&fine.cy, fw, cj, n);
        let (diag_row, inv_row) = (&mut diag_row[1..=cnx], &mut inv_row[1..=cnx]);
        let (cx_row, cy_row) = (&mut cx_row[1..=cnx], &mut cy_row[1..=cnx]);
        for c in 0..cnx {
            let (a, b) = (2 * c, 2 * c + 1);
            let diag = d0[a] + d0[b] + d1[a] + d1[b];
            // Links inside the aggregate cancel on both ends.
            let diag = diag - 2.0 * (x0[a] + x1[a] + y0[a] + y0[b]);
            // Rounding must not leave a tiny positive diagonal on an empty cell.
            let diag = if diag > 1e-6 { diag } else { 0.0 };
            diag_row[c] = diag;
            inv_row[c] = if diag > 0.0 { 1.0 / diag } else { 0.0 };
            cx_row[c] = x0[b] + x1[b];
            cy_row[c] = y1[a] + y1[b];
        }
        // A coupling to a cell past the edge must stay zero: the right
        // column's cx and the top row's cy reach the border.
        if let Some(last) = cx_row.last_mut() {
            *last = 0.0;
        }
        if cj + 1 == cny {
            cy_row.fill(0.0);
        }
    });
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveReport {
    /// CG iterations taken.
    pub iterations: u32,
    /// Whether the residual met the tolerance.
    pub converged: bool,
    /// Largest residual left [the right-hand side's units].
    pub residual: f32,
}

/// The matrix of the pressure Poisson equation of a MAC grid, and its coarse
/// levels; [`Self::solve`] solves it in a [`Workspace`].
#[derive(Debug, Default)]
pub struct Poisson {
    /// Level 0 over the grid's rows up to its highest fluid cell, then
    /// each coarser level.
    levels: Vec<Matrix>,
}

impl Poisson {
    /// Builds the matrix for an `nx` x `ny` grid whose fluid cells are
    /// `fluid[c]` (row-major, unpadded); every other cell is air (pressure
    /// 0), and so is the row above the grid (water must be free to fall from
    /// the lid, which the particles' wall pass closes); the other borders are
    /// walls. `cu` ((nx + 1) x ny) and `cv` (nx x (ny + 1)) are the faces'
    /// coefficients, 1 / density over the rest density.
    pub fn setup(&mut self, nx: usize, ny: usize, fluid: &[bool], cu: &[f32], cv: &[f32]) {
        if self.levels.is_empty() {
            self.levels.push(Matrix::default());
        }
        // The rows above the highest fluid cell are air, whose pressure is
        // 0: the levels hold only the rows up to it. Their coarse levels are
        // the whole grid's without its empty rows, and there are as many as
        // the whole grid's, so the result is the same bit for bit.
        let rows = fluid
            .chunks(nx.max(1))
            .rposition(|row| row.contains(&true))
            .map_or(1, |j| j + 1);
        let l0 = &mut self.levels[0];
        l0.shape(nx, rows);
        l0.fill_rows(|j, row| setup_row(j, (nx, ny), (fluid, cu, cv), row));
        let (mut whole_nx, mut whole_ny) = (nx, ny);
        let mut depth = 1;
        while (whole_nx > 4 || whole_ny > 4) && depth < 16 {
            if self.levels.len() <= depth {
                self.levels.push(Matrix::default());
            }
            let (fine, coarse) = self.levels.split_at_mut(depth);
            coarsen(&fine[depth - 1], &mut coarse[0]);
            (whole_nx, whole_ny) = (whole_nx.div_ceil(2), whole_ny.div_ceil(2));
            depth += 1;
        }
        self.levels.truncate(depth);
    }

    /// Members for a solve allowed `team` threads on the matrix set up: one
    /// unless level 0 is large enough to share.
    fn members(&self, team: usize) -> usize {
        let Some(l0) = self.levels.first() else {
            return 1;
        };
        if team <= 1 || self.levels.len() < 2 || l0.cells() < TEAM_CELLS {
            return 1;
        }
        team.min(MAX_TEAM).min(l0.ny / MIN_STRIP_ROWS).max(1)
    }

    /// Levels a team of `members` shares: level 0 and the next ones while
    /// they are large enough; at least the coarsest stays with member 0.
    fn split_levels(&self, members: usize) -> usize {
        let mut split = 1;
        while split + 1 < self.levels.len() {
            let l = &self.levels[split];
            if l.cells() < SPLIT_CELLS || l.ny / members < MIN_STRIP_ROWS {
                break;
            }
            split += 1;
        }
        split
    }

    /// Solves A x = b (both row-major, unpadded) in `work` from the guess in
    /// `x` (warm start) until no cell's residual exceeds `tolerance` or
    /// `max_iterations` are spent. Cells outside the fluid get x = 0.
    ///
    /// On a team, member 0 runs on this thread and each other on a thread of
    /// its own, each on its strips; member 0 also runs the coarse levels.
    pub fn solve(
        &self,
        work: &mut Workspace,
        b: &[f32],
        x: &mut [f32],
        tolerance: f32,
        max_iterations: u32,
    ) -> SolveReport {
        let limits = (tolerance, max_iterations);
        let members = self.members(work.team);
        let split = self.split_levels(members);
        work.fit(&self.levels, members, split);
        let levels = &self.levels[..];
        let nx = levels[0].nx;
        let mut coarse = Some(&mut work.coarse[..]);
        let (mut rest, air) = x.split_at_mut(levels[0].ny * nx);
        air.fill(0.0);
        let mut parts = Vec::with_capacity(members);
        for strip in work.strips.iter_mut() {
            let rows = strip.rows[0].1 - strip.rows[0].0;
            let (mine, others) = std::mem::take(&mut rest).split_at_mut(rows * nx);
            rest = others;
            parts.push((strip, coarse.take(), mine));
        }
        let report = Mutex::new(SolveReport::default());
        let ex = &work.exchange;
        team::run(&ex.barrier, parts, &|id, (strip, coarse, xs)| {
            let mut member = Member { id, ex, phase: 0 };
            let r = strip.solve(&mut member, levels, coarse, b, xs, limits);
            if id == 0 {
                *report.lock().unwrap_or_else(|e| e.into_inner()) = r;
            }
        });
        report.into_inner().unwrap_or_else(|e| e.into_inner())
    }
}

/// What one solve works in: each member's strip and the coarse levels' work
/// vectors. It keeps them from solve to solve, cut afresh only when the grid's
/// shape or the team changes; two workspaces solve on one matrix at once.
#[derive(Debug, Default)]
pub struct Workspace {
    /// Threads a solve may use ([`Self::set_team`]).
    team: usize,
    /// The finest levels cut into one strip per member of the team (one
    /// strip for a solve on one thread).
    strips: Vec<Strip>,
    /// Work vectors of the levels the strips do not share (member 0's).
    coarse: Vec<Work>,
    exchange: Exchange,
}

impl Workspace {
    /// Lets the solves that follow use up to `threads` threads as a team
    /// (1, the default: the calling thread alone). A team shares level 0 by
    /// rows and meets at a spinning barrier between passes; its result is the
    /// same bit for bit as one thread's.
    pub fn set_team(&mut self, threads: usize) {
        self.team = threads;
    }

    /// Cuts the first `split` levels into `members` strips of whole rows
    /// unless they are cut so already, and fits the coarse levels' vectors.
    /// Level 0 is cut at multiples of 2^split rows, so that on every shared
    /// level a strip starts at an even row and each coarse row's two fine
    /// rows lie in one strip.
    fn fit(&mut self, levels: &[Matrix], members: usize, split: usize) {
        self.exchange.make(members);
        self.coarse.resize_with(levels.len() - split, Work::default);
        for (w, m) in self.coarse.iter_mut().zip(&levels[split..]) {
            w.fit(m.all(), (true, true));
        }
        let ny0 = levels[0].ny;
        let align = 1 << split;
        let cut = |s: usize| {
            if s == members {
                ny0
            } else {
                s * ny0 / members / align * align
            }
        };
        self.strips.resize_with(members, Strip::default);
        self.exchange.firsts.clear();
        for (s, strip) in self.strips.iter_mut().enumerate() {
            strip.rows.clear();
            strip.work.resize_with(split, Work::default);
            for (l, (work, whole)) in strip.work.iter_mut().zip(levels).enumerate() {
                let lo = cut(s) >> l;
                let hi = if s + 1 == members {
                    whole.ny
                } else {
                    cut(s + 1) >> l
                };
                strip.rows.push((lo, hi));
                work.fit(whole.rows(lo, hi), (lo == 0, hi == whole.ny));
            }
            self.exchange.firsts.push(strip.rows[split - 1].0);
            let (lo, hi) = strip.rows[0];
            let a0 = levels[0].rows(lo, hi);
            for v in [
                &mut strip.x,
                &mut strip.r,
                &mut strip.z,
                &mut strip.p,
                &mut strip.q,
            ] {
                refit(v, strip.w, (a0.w, a0.ny), (lo == 0, hi == levels[0].ny));
            }
            strip.w = a0.w;
        }
    }
}

/// One V-cycle from zero on `levels[l..]` (in `work[l..]`), against
/// `work[l].b`.
fn v_cycle(levels: &[Matrix], work: &mut [Work], l: usize) {
    let a = levels[l].all();
    if l + 1 == levels.len() {
        work[l].smooth(a, COARSEST_SWEEPS, true);
        return;
    }
    work[l].smooth(a, SWEEPS, true);
    work[l].residual(a);
    let (fine, coarse) = work.split_at_mut(l + 1);
    restrict_into(a, &fine[l], levels[l + 1].all(), &mut coarse[0]);
    v_cycle(levels, work, l + 1);
    let (fine, coarse) = work.split_at_mut(l + 1);
    prolong(a, &mut fine[l], 0, &coarse[0].x, levels[l + 1].w);
    work[l].smooth(a, SWEEPS, false);
}

/// The residual `tmp` of the rows `a` summed over each 2x2 aggregate of
/// coarse row `cj` (counted within `a`, whose first row must be even), into
/// `out`, one sum per coarse column. Children beyond an odd edge lie on the
/// border (zeros).
fn restrict_row(a: Rows, tmp: &[f32], cj: usize, out: &mut [f32]) {
    let (fw, n) = (a.w, 2 * out.len());
    let below = &tmp[(2 * cj + 1) * fw + 1..][..n];
    let above = &tmp[(2 * cj + 2) * fw + 1..][..n];
    for ((s, b), t) in out
        .iter_mut()
        .zip(below.chunks_exact(2))
        .zip(above.chunks_exact(2))
    {
        *s = b[0] + b[1] + t[0] + t[1];
    }
}

/// Zero where the coarse rows `ca` hold no fluid: `b` is inner row `cj`'s
/// cells of a vector over them.
fn keep_fluid(ca: Rows, cj: usize, b: &mut [f32]) {
    let inv = &ca.inv_diag[(cj + 1) * ca.w + 1..][..b.len()];
    for (b, &d) in b.iter_mut().zip(inv) {
        *b = if d > 0.0 { *b } else { 0.0 };
    }
}

/// [`restrict_row`] from rows `fa` (worked in `fine`) into the right-hand
/// side of the coarse rows `ca` (worked in `coarse`), zero off the coarse
/// fluid.
fn restrict_into(fa: Rows, fine: &Work, ca: Rows, coarse: &mut Work) {
    let (cw, cnx) = (ca.w, ca.nx);
    for cj in 0..fa.ny.div_ceil(2) {
        let b = &mut coarse.b[(cj + 1) * cw + 1..][..cnx];
        restrict_row(fa, &fine.tmp, cj, b);
        keep_fluid(ca, cj, b);
    }
}

/// Adds the coarse correction `cx` (a padded level of row stride `cw`) to
/// `f.x` over the rows `a`, each cell its parent's value; `a`'s rows start
/// at fine row `first` of the whole level. The old x is left in `f.tmp`.
fn prolong(a: Rows, f: &mut Work, first: usize, cx: &[f32], cw: usize) {
    {
        let (xf, inv, fw) = (&f.x, a.inv_diag, a.w);
        a.for_rows(&mut f.tmp, |j, out| {
            let (k0, n) = (j * fw + 1, out.len());
            let (xf, inv) = (&xf[k0..k0 + n], &inv[k0..k0 + n]);
            let parents = &cx[((first + j - 1) / 2 + 1) * cw + 1..][..n.div_ceil(2)];
            let add = |x: f32, d: f32, p: f32| x + if d > 0.0 { p } else { 0.0 };
            // Two children a parent, in pairs (which vectorises), then an odd
            // last cell.
            for (((o, x), d), &p) in out
                .chunks_exact_mut(2)
                .zip(xf.chunks_exact(2))
                .zip(inv.chunks_exact(2))
                .zip(parents)
            {
                o[0] = add(x[0], d[0], p);
                o[1] = add(x[1], d[1], p);
            }
            if n % 2 == 1 {
                out[n - 1] = add(xf[n - 1], inv[n - 1], parents[n / 2]);
            }
        });
    }
    std::mem::swap(&mut f.x, &mut f.tmp);
}

/// The rows of each shared level that one member of a team owns, rows
/// `rows[l].0..rows[l].1` of level `l` (inner rows, counted from 0), read
/// from the whole level's matrix between a halo row below and one above.
/// The halo rows of its work vectors hold copies of the neighbouring strips'
/// edge rows (the border's zeros at the grid's edges). The work vectors of
/// CG are over level 0's rows.
#[derive(Debug, Default)]
struct Strip {
    rows: Vec<(usize, usize)>,
    work: Vec<Work>,
    /// Level 0's row stride, which CG's vectors were sized for.
    w: usize,
    x: Vec<f32>,
    r: Vec<f32>,
    z: Vec<f32>,
    p: Vec<f32>,
    q: Vec<f32>,
    row_sums: Vec<f64>,
}

/// What the members of a team share: their barrier and mailboxes. Each
/// member writes its own mailboxes and reads the others' after the barrier;
/// those used in every phase come in two, by the phase's parity, so that a
/// member may fill the next while a slower one still reads the last.
#[derive(Debug, Default)]
struct Exchange {
    barrier: team::Barrier,
    /// Each member's first row of the last shared level.
    firsts: Vec<usize>,
    /// Each member's lowest and highest inner row of the vector exchanged.
    edges: Vec<[RwLock<Vec<f32>>; 2]>,
    /// Each member's row sums of a dot product.
    sums: Vec<[RwLock<Vec<f64>>; 2]>,
    /// Each member's largest magnitude.
    maxes: Vec<[RwLock<f32>; 2]>,
    /// Each member's residual summed over the aggregates of its rows.
    restricted: Vec<RwLock<Vec<f32>>>,
    /// Level 1's correction, for every member to prolong.
    correction: RwLock<Vec<f32>>,
}

impl Exchange {
    /// Mailboxes and a barrier for `members`.
    fn make(&mut self, members: usize) {
        if self.edges.len() == members {
            return;
        }
        fn each<T: Default>(members: usize) -> Vec<T> {
            (0..members).map(|_| T::default()).collect()
        }
        *self = Exchange {
            barrier: team::Barrier::new(members),
            firsts: Vec::new(),
            edges: each(members),
            sums: each(members),
            maxes: each(members),
            restricted: each(members),
            correction: RwLock::default(),
        };
    }
}

/// One member's side of a team solve.
struct Member<'a> {
    id: usize,
    ex: &'a Exchange,
    /// Phases gone through, for the mailboxes' parity.
    phase: usize,
}

impl Member<'_> {
    fn next_phase(&mut self) -> usize {
        self.phase += 1;
        self.phase % 2
    }

    fn members(&self) -> usize {
        self.ex.edges.len()
    }

    /// Publishes the strip's edge rows of `v` (row stride `w`, `ny` inner
    /// rows) and, after the barrier, fills its halo rows with the neighbours'.
    fn swap_edges(&mut self, v: &mut [f32], w: usize, ny: usize) {
        let p = self.next_phase();
        {
            let mut out = write(&self.ex.edges[self.id][p]);
            out.clear();
            out.extend_from_slice(&v[w..2 * w]);
            out.extend_from_slice(&v[ny * w..(ny + 1) * w]);
        }
        self.ex.barrier.wait();
        if self.id > 0 {
            let below = read(&self.ex.edges[self.id - 1][p]);
            v[..w].copy_from_slice(&below[w..]);
        }
        if self.id + 1 < self.members() {
            let above = read(&self.ex.edges[self.id + 1][p]);
            v[(ny + 1) * w..].copy_from_slice(&above[..w]);
        }
    }

    /// Every member's row sums added in row order, as one thread adds them.
    fn total(&mut self, sums: &[f64]) -> f64 {
        let p = self.next_phase();
        {
            let mut out = write(&self.ex.sums[self.id][p]);
            out.clear();
            out.extend_from_slice(sums);
        }
        self.ex.barrier.wait();
        let mut total = 0.0;
        for slot in &self.ex.sums {
            for s in read(&slot[p]).iter() {
                total += s;
            }
        }
        total
    }

    /// The largest of every member's `local`.
    fn max(&mut self, local: f32) -> f32 {
        let p = self.next_phase();
        *write(&self.ex.maxes[self.id][p]) = local;
        self.ex.barrier.wait();
        self.ex
            .maxes
            .iter()
            .fold(0.0, |m, slot| m.max(*read(&slot[p])))
    }
}

impl Strip {
    /// Level `l`'s matrix over this strip's rows and its halo rows.
    fn matrix<'a>(&self, levels: &'a [Matrix], l: usize) -> Rows<'a> {
        let (lo, hi) = self.rows[l];
        levels[l].rows(lo, hi)
    }

    /// This member's side of [`Poisson::solve`] on `levels`: its rows of `b`
    /// and of the guess and result `xs` (which holds only its rows); member 0
    /// brings the work vectors of the `coarse` levels.
    fn solve(
        &mut self,
        m: &mut Member,
        levels: &[Matrix],
        coarse: Option<&mut [Work]>,
        b: &[f32],
        xs: &mut [f32],
        limits: (f32, u32),
    ) -> SolveReport {
        let a = self.matrix(levels, 0);
        let (nx, ny, w) = (a.nx, a.ny, a.w);
        let first = self.rows[0].0;
        let l0 = &mut self.work[0];
        for jl in 0..ny {
            let row = (jl + 1) * w + 1;
            let bs = &b[(first + jl) * nx..][..nx];
            for i in 0..nx {
                let on = (a.inv_diag[row + i] > 0.0) as u32 as f32;
                self.x[row + i] = xs[jl * nx + i] * on;
                l0.tmp[row + i] = bs[i] * on;
            }
        }
        let report = self.cg(m, levels, coarse, limits);
        for (jl, out) in xs.chunks_mut(nx).enumerate() {
            let row = (jl + 1) * w + 1;
            out.copy_from_slice(&self.x[row..row + nx]);
        }
        report
    }

    /// Conjugate gradients on this strip, the scalars agreed with the team.
    fn cg(
        &mut self,
        m: &mut Member,
        levels: &[Matrix],
        mut coarse: Option<&mut [Work]>,
        (tolerance, max_iterations): (f32, u32),
    ) -> SolveReport {
        let a = self.matrix(levels, 0);
        let (ny, w) = (a.ny, a.w);
        m.swap_edges(&mut self.x, w, ny);
        {
            let (b, xr) = (&self.work[0].tmp, &self.x);
            a.for_rows(&mut self.r, |j, out| {
                let c = j * w + 1;
                let b = &b[c..c + out.len()];
                a.row(xr, j, out, |i, ax| b[i] - ax);
            });
        }
        let mut residual = m.max(inner_max_abs(&self.r, w, ny));
        if residual <= tolerance {
            return SolveReport {
                iterations: 0,
                converged: true,
                residual,
            };
        }
        self.precondition(m, levels, coarse.as_deref_mut());
        self.p.copy_from_slice(&self.z);
        let mut rz = m.total(inner_dots(&mut self.row_sums, w, ny, &self.r, &self.z));
        for k in 1..=max_iterations {
            m.swap_edges(&mut self.p, w, ny);
            {
                let p = &self.p;
                a.for_rows(&mut self.q, |j, out| a.row(p, j, out, |_, ax| ax));
            }
            let pq = m.total(inner_dots(&mut self.row_sums, w, ny, &self.p, &self.q));
            if pq <= 0.0 || !pq.is_finite() {
                return SolveReport {
                    iterations: k,
                    converged: false,
                    residual,
                };
            }
            let alpha = (rz / pq) as f32;
            let inner = w..(ny + 1) * w;
            residual = m.max(step(
                &mut self.x,
                &mut self.r,
                (&self.p, &self.q),
                alpha,
                inner,
            ));
            if residual <= tolerance {
                return SolveReport {
                    iterations: k,
                    converged: true,
                    residual,
                };
            }
            self.precondition(m, levels, coarse.as_deref_mut());
            let rz_new = m.total(inner_dots(&mut self.row_sums, w, ny, &self.r, &self.z));
            let beta = (rz_new / rz) as f32;
            rz = rz_new;
            self.p
                .iter_mut()
                .zip(&self.z)
                .for_each(|(p, z)| *p = z + beta * *p);
        }
        SolveReport {
            iterations: max_iterations,
            converged: false,
            residual,
        }
    }

    /// z = M⁻¹ r by the team: one V-cycle from zero, the shared levels on
    /// the strips, the others on member 0 while the rest wait.
    fn precondition(&mut self, m: &mut Member, levels: &[Matrix], coarse: Option<&mut [Work]>) {
        // r is level 0's right-hand side for the cycle, which only reads it;
        // the cycle's x becomes z, and z's old buffer the next cycle's x
        // (every buffer's border rows are zero).
        std::mem::swap(&mut self.work[0].b, &mut self.r);
        self.v_cycle(m, levels, coarse, 0);
        std::mem::swap(&mut self.work[0].b, &mut self.r);
        std::mem::swap(&mut self.z, &mut self.work[0].x);
    }

    /// [`v_cycle`] from shared level `l` on.
    fn v_cycle(
        &mut self,
        m: &mut Member,
        levels: &[Matrix],
        coarse: Option<&mut [Work]>,
        l: usize,
    ) {
        let a = self.matrix(levels, l);
        let shared = self.work.len();
        if coarse.as_ref().is_some_and(|c| c.is_empty()) && l + 1 == shared {
            // A grid of a few cells: its one level is the coarsest (and the
            // team has one member).
            self.work[l].smooth(a, COARSEST_SWEEPS, true);
            return;
        }
        smooth_in_team(a, &mut self.work[l], m, SWEEPS, true);
        {
            let f = &mut self.work[l];
            m.swap_edges(&mut f.x, a.w, a.ny);
            f.residual(a);
        }
        if l + 1 < shared {
            let ca = self.matrix(levels, l + 1);
            let (fine, rest) = self.work.split_at_mut(l + 1);
            restrict_into(a, &fine[l], ca, &mut rest[0]);
            self.v_cycle(m, levels, coarse, l + 1);
            // Strips start at even rows: the coarse strip's rows are the
            // parents of the fine strip's.
            let (fine, rest) = self.work.split_at_mut(l + 1);
            prolong(a, &mut fine[l], 0, &rest[0].x, ca.w);
        } else {
            let cnx = a.nx.div_ceil(2);
            {
                let mut out = write(&m.ex.restricted[m.id]);
                out.clear();
                out.resize(a.ny.div_ceil(2) * cnx, 0.0);
                for (cj, row) in out.chunks_exact_mut(cnx.max(1)).enumerate() {
                    restrict_row(a, &self.work[l].tmp, cj, row);
                }
            }
            m.ex.barrier.wait();
            if let Some(coarse) = coarse {
                let (below, c) = (&levels[shared..], &mut coarse[0]);
                let (ca, cw) = (&below[0], below[0].w);
                let whole = ca.all();
                for (slot, &lo) in m.ex.restricted.iter().zip(&m.ex.firsts) {
                    for (r, sums) in read(slot).chunks_exact(cnx.max(1)).enumerate() {
                        let cj = lo / 2 + r;
                        let b = &mut c.b[(cj + 1) * cw + 1..][..cnx];
                        b.copy_from_slice(sums);
                        keep_fluid(whole, cj, b);
                    }
                }
                v_cycle(below, coarse, 0);
                let mut out = write(&m.ex.correction);
                out.clear();
                out.extend_from_slice(&coarse[0].x);
            }
            m.ex.barrier.wait();
            let first = self.rows[l].0;
            prolong(
                a,
                &mut self.work[l],
                first,
                &read(&m.ex.correction),
                cnx + 2,
            );
        }
        smooth_in_team(a, &mut self.work[l], m, SWEEPS, false);
    }
}

/// [`Work::smooth`] on a strip: the halo rows of x are refreshed from the
/// neighbours before each sweep that reads them.
fn smooth_in_team(a: Rows, f: &mut Work, m: &mut Member, sweeps: usize, from_zero: bool) {
    let mut left = sweeps;
    if from_zero {
        f.sweep_from_zero(a);
        left -= 1;
    }
    for _ in 0..left {
        m.swap_edges(&mut f.x, a.w, a.ny);
        f.sweep(a);
    }
}

/// Σ a·b in f64 over each inner row (`ny` rows of stride `w`); the team adds
/// the rows' sums in row order, so the bits do not depend on the cut.
fn inner_dots<'a>(out: &'a mut Vec<f64>, w: usize, ny: usize, a: &[f32], b: &[f32]) -> &'a [f64] {
    out.clear();
    out.extend((1..=ny).map(|j| {
        let (lo, hi) = (j * w, (j + 1) * w);
        row_dot(&a[lo..hi], &b[lo..hi])
    }));
    out
}

/// Σ a·b in f64 along one row, in eight running sums (cell i into sum i mod
/// 8) added in a fixed order at the end: the same bits on every machine and
/// thread, without the one long chain of dependent additions.
fn row_dot(a: &[f32], b: &[f32]) -> f64 {
    let mut sums = [0.0f64; 8];
    let (a8, b8) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (a8.remainder(), b8.remainder());
    for (x, y) in a8.zip(b8) {
        for k in 0..8 {
            sums[k] += x[k] as f64 * y[k] as f64;
        }
    }
    for (k, (x, y)) in ra.iter().zip(rb).enumerate() {
        sums[k] += *x as f64 * *y as f64;
    }
    ((sums[0] + sums[4]) + (sums[2] + sums[6])) + ((sums[1] + sums[5]) + (sums[3] + sums[7]))
}

/// Largest magnitude over the inner rows.
fn inner_max_abs(v: &[f32], w: usize, ny: usize) -> f32 {
    v[w..(ny + 1) * w].iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// CG's step in one pass: x += α p and r += -α q, and the largest |r| over
/// the cells `inner` (the inner rows; the padded rows around them are
/// stepped too, but not measured).
fn step(
    x: &mut [f32],
    r: &mut [f32],
    (p, q): (&[f32], &[f32]),
    alpha: f32,
    inner: Range<usize>,
) -> f32 {
    let pass = |x: &mut [f32], r: &mut [f32], p: &[f32], q: &[f32]| {
        for ((x, r), (p, q)) in x.iter_mut().zip(r.iter_mut()).zip(p.iter().zip(q)) {
            *x += alpha * p;
            *r += -alpha * q;
        }
    };
    let (lo, hi) = (inner.start, inner.end);
    pass(&mut x[..lo], &mut r[..lo], &p[..lo], &q[..lo]);
    pass(&mut x[hi..], &mut r[hi..], &p[hi..], &q[hi..]);
    // Eight cells at a time, each into its own running maximum (the
    // maximum is exact, so the order does not matter): no chain of
    // dependent comparisons.
    let mut largest = [0.0f32; 8];
    let (x, r, p, q) = (&mut x[lo..hi], &mut r[lo..hi], &p[lo..hi], &q[lo..hi]);
    let mut x8 = x.chunks_exact_mut(8);
    let mut r8 = r.chunks_exact_mut(8);
    for ((x, r), (p, q)) in (&mut x8)
        .zip(&mut r8)
        .zip(p.chunks_exact(8).zip(q.chunks_exact(8)))
    {
        for k in 0..8 {
            x[k] += alpha * p[k];
            r[k] += -alpha * q[k];
            largest[k] = largest[k].max(r[k].abs());
        }
    }
    let tail = hi - lo - x8.into_remainder().len();
    for k in tail..hi - lo {
        x[k] += alpha * p[k];
        r[k] += -alpha * q[k];
        largest[0] = largest[0].max(r[k].abs());
    }
    largest.iter().fold(0.0, |m, &l| m.max(l))
}

#[cfg(test)]
mod tests {
    use super::*;

    type Problem = (Vec<bool>, Vec<f32>, Vec<f32>, Vec<f32>);

    /// A tank of `nx` x `ny` cells: water below a wavy surface at three
    /// quarters of the height, a closed box of air inside it, heavier fluid
    /// (smaller face coefficients) on the left.
    fn problem(nx: usize, ny: usize) -> Problem {
        let fluid: Vec<bool> = (0..nx * ny)
            .map(|c| {
                let (i, j) = (c % nx, c / nx);
                let surface = 0.75 * ny as f32 + 8.0 * (i as f32 * 0.07).sin();
                let hole = (60..80).contains(&i) && (30..45).contains(&j);
                (j as f32) < surface && !hole
            })
            .collect();
        let coefficient = |i: usize| if i < 50 { 0.5 } else { 1.0 };
        let cu: Vec<f32> = (0..(nx + 1) * ny)
            .map(|f| coefficient(f % (nx + 1)))
            .collect();
        let cv: Vec<f32> = (0..nx * (ny + 1)).map(|f| coefficient(f % nx)).collect();
        // A deterministic, rough right-hand side.
        let mut seed = 12345u32;
        let rhs = (0..nx * ny)
            .map(|c| {
                seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                if fluid[c] {
                    (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5
                } else {
                    0.0
                }
            })
            .collect();
        (fluid, cu, cv, rhs)
    }

    /// Solves `problem` from the guess `guess` everywhere on a team of `team`
    /// in `work` on `poisson`, twice (the second reuses the strips and
    /// mailboxes); returns the members, the levels shared, both reports and
    /// the potential.
    fn solve_twice(
        poisson: &mut Poisson,
        work: &mut Workspace,
        (nx, ny): (usize, usize),
        (fluid, cu, cv, rhs): &Problem,
        team: usize,
        guess: f32,
    ) -> (usize, usize, (SolveReport, SolveReport), Vec<f32>) {
        poisson.setup(nx, ny, fluid, cu, cv);
        work.set_team(team);
        let mut x = vec![guess; nx * ny];
        let first = poisson.solve(work, rhs, &mut x, 1e-4, 200);
        x.iter_mut().for_each(|v| *v *= 0.5);
        let second = poisson.solve(work, rhs, &mut x, 1e-6, 200);
        let members = poisson.members(team);
        (members, poisson.split_levels(members), (first, second), x)
    }

    fn same_bits(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
    }

    #[test]
    fn a_team_solves_to_the_same_bits_as_one_thread() {
        // Teams that share one level, two and three. (The water's surface is
        // at about 0.82 of the height, and the levels stop there.)
        let cases = [
            ((180, 120), &[(2, 2), (3, 2), (7, 1)][..]),
            ((330, 210), &[(2, 3), (3, 3)][..]),
        ];
        for ((nx, ny), teams) in cases {
            let p = problem(nx, ny);
            let solve = |team: usize, guess: f32| {
                let (mut poisson, mut work) = (Poisson::default(), Workspace::default());
                solve_twice(&mut poisson, &mut work, (nx, ny), &p, team, guess)
            };
            for guess in [0.0, 0.3] {
                let (members, _, (first, second), alone) = solve(1, guess);
                assert_eq!(members, 1);
                assert!(first.converged && second.converged, "{first:?} {second:?}");
                assert!(first.iterations >= 3, "the solve iterates: {first:?}");
                for &(team, split) in teams {
                    let (members, shared, reports, x) = solve(team, guess);
                    assert_eq!(members, team, "{nx}x{ny} is large enough for {team}");
                    assert_eq!(shared, split, "{nx}x{ny}, team of {team}: levels shared");
                    assert_eq!(reports, (first, second), "{nx}x{ny}, team of {team}");
                    assert!(
                        same_bits(&x, &alone),
                        "{nx}x{ny}, team of {team}: not one thread's potential"
                    );
                }
            }
        }
    }

    /// Largest |b - A x| over the fluid cells, A built cell by cell from the
    /// rule [`Poisson::setup`] states (a reference for the solver's levels),
    /// and the largest sum of the magnitudes of a row's terms (the scale of
    /// f32's rounding in the solver's products).
    fn residual_of(
        (nx, ny): (usize, usize),
        (fluid, cu, cv, rhs): &Problem,
        x: &[f32],
    ) -> (f32, f32) {
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                if !fluid[c] {
                    assert_eq!(x[c], 0.0, "air cell ({i}, {j}) has a potential");
                    continue;
                }
                let faces = [
                    (i > 0, cu[j * (nx + 1) + i], c.wrapping_sub(1)),
                    (i + 1 < nx, cu[j * (nx + 1) + i + 1], c + 1),
                    (j > 0, cv[j * nx + i], c.wrapping_sub(nx)),
                    (true, cv[(j + 1) * nx + i], c + nx),
                ];
                let (mut ax, mut size) = (0.0f64, 0.0f64);
                for (inside, k, n) in faces {
                    if inside {
                        ax += k as f64 * x[c] as f64;
                        size += (k * x[c]).abs() as f64;
                        if n < nx * ny && fluid[n] {
                            ax -= k as f64 * x[n] as f64;
                            size += (k * x[n]).abs() as f64;
                        }
                    }
                }
                worst = worst.max((rhs[c] as f64 - ax).abs());
                scale = scale.max(size);
            }
        }
        (worst as f32, scale as f32)
    }

    #[test]
    fn the_potential_solves_the_grids_equations() {
        // The levels stop at the highest fluid cell: a drop of water alone
        // near the lid, and the water below it, must both be solved. Narrow
        // grids: rows of one and two cells (walls on both sides of one
        // cell), and of a vector's width plus a remainder between the walls.
        let (nx, ny) = (180, 120);
        let plain = problem(nx, ny);
        let mut drop = problem(nx, ny);
        let top = (ny - 3) * nx + 40;
        drop.0[top] = true;
        drop.3[top] = 0.4;
        for (nx, ny) in [(1, 12), (2, 12), (3, 40), (13, 40)] {
            let p = problem(nx, ny);
            let (mut poisson, mut work) = (Poisson::default(), Workspace::default());
            let (_, _, (first, second), x) =
                solve_twice(&mut poisson, &mut work, (nx, ny), &p, 1, 0.0);
            assert!(first.converged && second.converged, "{nx}x{ny}");
            let (worst, scale) = residual_of((nx, ny), &p, &x);
            let bound = 1e-6 + 16.0 * f32::EPSILON * scale;
            assert!(worst < bound, "{nx}x{ny}: residual {worst} > {bound}");
        }
        for team in [1, 2] {
            for p in [&plain, &drop] {
                let (mut poisson, mut work) = (Poisson::default(), Workspace::default());
                let (_, _, (first, second), x) =
                    solve_twice(&mut poisson, &mut work, (nx, ny), p, team, 0.0);
                assert!(first.converged && second.converged);
                // The solver meets its tolerance (1e-6) on CG's residual,
                // updated in f32; the true residual also holds the rounding
                // of the products, a few ulp of the largest row's terms.
                let (worst, scale) = residual_of((nx, ny), p, &x);
                let bound = 1e-6 + 16.0 * f32::EPSILON * scale;
                assert!(worst < bound, "team of {team}: residual {worst} > {bound}");
            }
        }
    }

    #[test]
    fn a_matrix_set_up_again_solves_as_a_fresh_one() {
        // Setting up keeps the arrays of an unchanged shape and writes only
        // inner cells; nothing of the last matrix or solve may leak into the
        // next. The second problem has other fluid cells (a lower surface, no
        // hole), the third another shape.
        let (nx, ny) = (180, 120);
        let a = problem(nx, ny);
        let mut b = problem(nx, ny);
        for (c, f) in b.0.iter_mut().enumerate() {
            *f = (c / nx) < ny / 2;
            if !*f {
                b.3[c] = 0.0;
            }
        }
        let (cnx, cny) = (150, 130);
        let c = problem(cnx, cny);
        for team in [1, 2, 3] {
            let (mut poisson, mut work) = (Poisson::default(), Workspace::default());
            for (shape, p) in [
                ((nx, ny), &a),
                ((nx, ny), &b),
                ((cnx, cny), &c),
                ((nx, ny), &a),
            ] {
                let again = solve_twice(&mut poisson, &mut work, shape, p, team, 0.3);
                let (mut fresh_poisson, mut fresh_work) =
                    (Poisson::default(), Workspace::default());
                let fresh = solve_twice(&mut fresh_poisson, &mut fresh_work, shape, p, team, 0.3);
                assert!(again.2.0.converged && again.2.1.converged, "{:?}", again.2);
                assert_eq!(again.2, fresh.2, "{shape:?}, team of {team}: reports");
                assert!(
                    same_bits(&again.3, &fresh.3),
                    "{shape:?}, team of {team}: the potential differs from a fresh solver's"
                );
            }
        }
    }

    #[test]
    fn two_workspaces_solve_one_matrix_side_by_side() {
        let (nx, ny) = (180, 120);
        let (fluid, cu, cv, rhs) = problem(nx, ny);
        let other: Vec<f32> = rhs.iter().map(|b| 0.5 - b * b).collect();
        let other: Vec<f32> = other
            .iter()
            .zip(&fluid)
            .map(|(b, &f)| if f { *b } else { 0.0 })
            .collect();
        let mut poisson = Poisson::default();
        poisson.setup(nx, ny, &fluid, &cu, &cv);
        let alone = |rhs: &[f32]| {
            let mut work = Workspace::default();
            work.set_team(2);
            let mut x = vec![0.0; nx * ny];
            let report = poisson.solve(&mut work, rhs, &mut x, 1e-5, 200);
            (report, x)
        };
        let (first, second) = (alone(&rhs), alone(&other));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let (mut wa, mut wb) = (Workspace::default(), Workspace::default());
        let (mut xa, mut xb) = (vec![0.0; nx * ny], vec![0.0; nx * ny]);
        let (ra, rb) = pool.install(|| {
            rayon::join(
                || poisson.solve(&mut wa, &rhs, &mut xa, 1e-5, 200),
                || poisson.solve(&mut wb, &other, &mut xb, 1e-5, 200),
            )
        });
        assert!(ra.converged && rb.converged, "{ra:?} {rb:?}");
        assert_eq!((ra, rb), (first.0, second.0));
        assert!(same_bits(&xa, &first.1) && same_bits(&xb, &second.1));
        assert!(!same_bits(&xa, &xb), "the two right-hand sides differ");
    }
}
