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
//! Every pass is a gather over rows; dot products are summed per row and then
//! in row order, so the result is the same bit for bit for any number of
//! threads.

use rayon::prelude::*;

/// Jacobi damping of the smoother.
const OMEGA: f32 = 0.8;
/// Smoothing sweeps before and after each coarse correction.
const SWEEPS: usize = 2;
/// Jacobi sweeps on the coarsest level (a few cells): near an exact solve.
const COARSEST_SWEEPS: usize = 40;
/// Levels with fewer cells than this run on one thread.
// Fork-join costs more than it saves on two cores for these levels (measured:
// 0.89 ms against 0.57 ms a CG iteration at 50,000 cells), so every level
// runs on one thread for now.
const PARALLEL: bool = false;
/// With [`PARALLEL`], levels of at least this many cells are split by rows.
const PAR_CELLS: usize = 16_384;
/// Parallel passes split a level into about this many tasks: enough to
/// balance two to eight cores, few enough that forking costs little.
const TASKS: usize = 8;

/// One level: a symmetric 5-point stencil on `nx` x `ny` cells stored with a
/// one-cell border (row stride `w = nx + 2`), and its work vectors.
#[derive(Debug, Default)]
struct Level {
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
    x: Vec<f32>,
    b: Vec<f32>,
    tmp: Vec<f32>,
}

/// The five-point stencil of one level, borrowed for row kernels.
#[derive(Clone, Copy)]
struct Stencil<'a> {
    diag: &'a [f32],
    cx: &'a [f32],
    cy: &'a [f32],
    w: usize,
    nx: usize,
}

impl Stencil<'_> {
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
}

impl Level {
    fn resize(&mut self, nx: usize, ny: usize) {
        self.nx = nx;
        self.ny = ny;
        self.w = nx + 2;
        let n = (nx + 2) * (ny + 2);
        for v in [
            &mut self.diag,
            &mut self.inv_diag,
            &mut self.cx,
            &mut self.cy,
            &mut self.x,
            &mut self.b,
            &mut self.tmp,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
    }

    fn cells(&self) -> usize {
        self.nx * self.ny
    }

    fn stencil(&self) -> Stencil<'_> {
        Stencil {
            diag: &self.diag,
            cx: &self.cx,
            cy: &self.cy,
            w: self.w,
            nx: self.nx,
        }
    }

    /// Runs `f(j, row)` for every inner row `j`, `row` being the row's
    /// inner cells of `out`; rows in parallel on large levels.
    fn for_rows(&self, out: &mut [f32], f: impl Fn(usize, &mut [f32]) + Sync) {
        let (w, ny) = (self.w, self.ny);
        let inner = &mut out[w..(ny + 1) * w];
        if PARALLEL && self.cells() >= PAR_CELLS {
            let rows = ny.div_ceil(TASKS).max(1);
            inner
                .par_chunks_mut(rows * w)
                .enumerate()
                .for_each(|(t, chunk)| {
                    for (k, o) in chunk.chunks_mut(w).enumerate() {
                        f(1 + t * rows + k, &mut o[1..w - 1]);
                    }
                });
        } else {
            for (k, o) in inner.chunks_mut(w).enumerate() {
                f(1 + k, &mut o[1..w - 1]);
            }
        }
    }

    /// `sweeps` damped Jacobi sweeps on `x` against `b`; from zero when
    /// `from_zero` (the first sweep is then ω D⁻¹ b).
    fn smooth(&mut self, sweeps: usize, from_zero: bool) {
        let mut x = std::mem::take(&mut self.x);
        let mut tmp = std::mem::take(&mut self.tmp);
        let mut left = sweeps;
        let w = self.w;
        if from_zero {
            let (b, inv) = (&self.b, &self.inv_diag);
            self.for_rows(&mut x, |j, out| {
                let c = j * w + 1;
                let (b, inv) = (&b[c..c + out.len()], &inv[c..c + out.len()]);
                for i in 0..out.len() {
                    out[i] = OMEGA * b[i] * inv[i];
                }
            });
            left -= 1;
        }
        for _ in 0..left {
            {
                let (b, inv, st) = (&self.b, &self.inv_diag, self.stencil());
                let xr = &x;
                self.for_rows(&mut tmp, |j, out| {
                    let c = j * w + 1;
                    let n = out.len();
                    let (b, inv, xc) = (&b[c..c + n], &inv[c..c + n], &xr[c..c + n]);
                    st.row(xr, j, out, |i, ax| xc[i] + OMEGA * (b[i] - ax) * inv[i]);
                });
            }
            std::mem::swap(&mut x, &mut tmp);
        }
        self.x = x;
        self.tmp = tmp;
    }

    /// tmp = b - A x.
    fn residual(&mut self) {
        let mut tmp = std::mem::take(&mut self.tmp);
        {
            let (b, x, st, w) = (&self.b, &self.x, self.stencil(), self.w);
            self.for_rows(&mut tmp, |j, out| {
                let c = j * w + 1;
                let b = &b[c..c + out.len()];
                st.row(x, j, out, |i, ax| b[i] - ax);
            });
        }
        self.tmp = tmp;
    }
}

/// Coarse level of `fine` by 2x2 aggregation: the Galerkin product PᵀAP for
/// piecewise-constant prolongation P. Children beyond an odd edge fall on
/// the border, whose zeros make them count for nothing.
fn coarsen(fine: &Level, coarse: &mut Level) {
    coarse.resize(fine.nx.div_ceil(2), fine.ny.div_ceil(2));
    let (fw, cw) = (fine.w, coarse.w);
    for cj in 0..coarse.ny {
        for ci in 0..coarse.nx {
            let c = (cj + 1) * cw + ci + 1;
            // Padded index of the lower-left child.
            let f = (2 * cj + 1) * fw + 2 * ci + 1;
            let kids = [f, f + 1, f + fw, f + fw + 1];
            let mut diag: f32 = kids.iter().map(|&k| fine.diag[k]).sum();
            // Links inside the aggregate cancel on both ends.
            diag -= 2.0 * (fine.cx[f] + fine.cx[f + fw] + fine.cy[f] + fine.cy[f + 1]);
            // Rounding must not leave a tiny positive diagonal on an empty cell.
            let diag = if diag > 1e-6 { diag } else { 0.0 };
            coarse.diag[c] = diag;
            coarse.inv_diag[c] = if diag > 0.0 { 1.0 / diag } else { 0.0 };
            coarse.cx[c] = fine.cx[f + 1] + fine.cx[f + fw + 1];
            coarse.cy[c] = fine.cy[f + fw] + fine.cy[f + fw + 1];
        }
    }
    // A coupling to a cell past the edge must stay zero: the right column's
    // cx and the top row's cy reach the border.
    for cj in 1..=coarse.ny {
        coarse.cx[cj * cw + coarse.nx] = 0.0;
    }
    for ci in 1..=coarse.nx {
        coarse.cy[coarse.ny * cw + ci] = 0.0;
    }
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

/// Multigrid-preconditioned CG for the pressure of a MAC grid.
#[derive(Debug, Default)]
pub struct Poisson {
    levels: Vec<Level>,
    x: Vec<f32>,
    r: Vec<f32>,
    z: Vec<f32>,
    p: Vec<f32>,
    q: Vec<f32>,
    row_sums: Vec<f64>,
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
            self.levels.push(Level::default());
        }
        let l0 = &mut self.levels[0];
        l0.resize(nx, ny);
        let w = l0.w;
        for j in 0..ny {
            for i in 0..nx {
                let f = j * nx + i;
                if !fluid[f] {
                    continue;
                }
                let c = (j + 1) * w + i + 1;
                let (left, right) = (cu[j * (nx + 1) + i], cu[j * (nx + 1) + i + 1]);
                let (below, above) = (cv[j * nx + i], cv[(j + 1) * nx + i]);
                // Each face to a neighbour inside the grid adds to the
                // diagonal, and so does the open top; a wall (the other
                // borders) adds nothing.
                let mut diag = above;
                if i > 0 {
                    diag += left;
                }
                if i + 1 < nx {
                    diag += right;
                }
                if j > 0 {
                    diag += below;
                }
                // A cell closed on every side (a solid around it) is
                // coupled to nothing; it keeps a unit row.
                let diag = if diag > 0.0 { diag } else { 1.0 };
                l0.diag[c] = diag;
                l0.inv_diag[c] = 1.0 / diag;
                if i + 1 < nx && fluid[f + 1] {
                    l0.cx[c] = right;
                }
                if j + 1 < ny && fluid[f + nx] {
                    l0.cy[c] = above;
                }
            }
        }
        let mut depth = 1;
        while {
            let last = &self.levels[depth - 1];
            (last.nx > 4 || last.ny > 4) && depth < 16
        } {
            if self.levels.len() <= depth {
                self.levels.push(Level::default());
            }
            let (fine, coarse) = self.levels.split_at_mut(depth);
            coarsen(&fine[depth - 1], &mut coarse[0]);
            depth += 1;
        }
        self.levels.truncate(depth);
        let n = (nx + 2) * (ny + 2);
        for v in [
            &mut self.x,
            &mut self.r,
            &mut self.z,
            &mut self.p,
            &mut self.q,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
    }

    /// Makes this solver's matrix the one `other` was [`Self::setup`] with,
    /// with fresh work vectors, so that a second right-hand side can be
    /// solved on the same matrix at the same time (on another thread).
    pub fn copy_matrix_from(&mut self, other: &Poisson) {
        self.levels.resize_with(other.levels.len(), Level::default);
        for (mine, theirs) in self.levels.iter_mut().zip(&other.levels) {
            mine.resize(theirs.nx, theirs.ny);
            mine.diag.copy_from_slice(&theirs.diag);
            mine.inv_diag.copy_from_slice(&theirs.inv_diag);
            mine.cx.copy_from_slice(&theirs.cx);
            mine.cy.copy_from_slice(&theirs.cy);
        }
        for (mine, theirs) in [
            (&mut self.x, &other.x),
            (&mut self.r, &other.r),
            (&mut self.z, &other.z),
            (&mut self.p, &other.p),
            (&mut self.q, &other.q),
        ] {
            mine.clear();
            mine.resize(theirs.len(), 0.0);
        }
    }

    /// Solves A x = b (both row-major, unpadded) from the guess in `x` (warm
    /// start) until no cell's residual exceeds `tolerance` or
    /// `max_iterations` are spent. Cells outside the fluid get x = 0.
    pub fn solve(
        &mut self,
        b: &[f32],
        x: &mut [f32],
        tolerance: f32,
        max_iterations: u32,
    ) -> SolveReport {
        let (nx, w) = (self.levels[0].nx, self.levels[0].w);
        // Guess and right-hand side into the padded layout, zero off the fluid.
        {
            let l0 = &mut self.levels[0];
            for (j, (xs, bs)) in x.chunks(nx).zip(b.chunks(nx)).enumerate() {
                let row = (j + 1) * w + 1;
                for i in 0..nx {
                    let on = (l0.inv_diag[row + i] > 0.0) as u32 as f32;
                    self.x[row + i] = xs[i] * on;
                    l0.tmp[row + i] = bs[i] * on;
                }
            }
        }
        let report = self.cg(tolerance, max_iterations);
        for (j, xs) in x.chunks_mut(nx).enumerate() {
            let row = (j + 1) * w + 1;
            xs.copy_from_slice(&self.x[row..row + nx]);
        }
        report
    }

    fn cg(&mut self, tolerance: f32, max_iterations: u32) -> SolveReport {
        let w = self.levels[0].w;
        {
            let l0 = &self.levels[0];
            let (b, xr, st) = (&l0.tmp, &self.x, l0.stencil());
            l0.for_rows(&mut self.r, |j, out| {
                let c = j * w + 1;
                let b = &b[c..c + out.len()];
                st.row(xr, j, out, |i, ax| b[i] - ax);
            });
        }
        let par = PARALLEL && self.levels[0].cells() >= PAR_CELLS;
        let mut residual = max_abs(&self.r, par);
        if residual <= tolerance {
            return SolveReport {
                iterations: 0,
                converged: true,
                residual,
            };
        }
        self.precondition();
        self.p.copy_from_slice(&self.z);
        let mut rz = dot(&mut self.row_sums, w, &self.r, &self.z, par);
        for k in 1..=max_iterations {
            {
                let l0 = &self.levels[0];
                let (p, st) = (&self.p, l0.stencil());
                l0.for_rows(&mut self.q, |j, out| st.row(p, j, out, |_, ax| ax));
            }
            let pq = dot(&mut self.row_sums, w, &self.p, &self.q, par);
            if pq <= 0.0 || !pq.is_finite() {
                return SolveReport {
                    iterations: k,
                    converged: false,
                    residual,
                };
            }
            let alpha = (rz / pq) as f32;
            axpy(&mut self.x, alpha, &self.p, par);
            axpy(&mut self.r, -alpha, &self.q, par);
            residual = max_abs(&self.r, par);
            if residual <= tolerance {
                return SolveReport {
                    iterations: k,
                    converged: true,
                    residual,
                };
            }
            self.precondition();
            let rz_new = dot(&mut self.row_sums, w, &self.r, &self.z, par);
            let beta = (rz_new / rz) as f32;
            rz = rz_new;
            let z = &self.z;
            let update = |(p, z): (&mut f32, &f32)| *p = z + beta * *p;
            if par {
                self.p
                    .par_iter_mut()
                    .zip(z.par_iter())
                    .with_min_len(z.len() / TASKS + 1)
                    .for_each(update);
            } else {
                self.p.iter_mut().zip(z).for_each(update);
            }
        }
        SolveReport {
            iterations: max_iterations,
            converged: false,
            residual,
        }
    }

    /// z = M⁻¹ r: one V-cycle from zero.
    fn precondition(&mut self) {
        self.levels[0].b.copy_from_slice(&self.r);
        self.v_cycle(0);
        self.z.copy_from_slice(&self.levels[0].x);
    }

    fn v_cycle(&mut self, l: usize) {
        if l + 1 == self.levels.len() {
            self.levels[l].smooth(COARSEST_SWEEPS, true);
            return;
        }
        self.levels[l].smooth(SWEEPS, true);
        self.levels[l].residual();
        {
            // The residual summed over each aggregate.
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&fine[l], &mut coarse[0]);
            let (fw, cw) = (f.w, c.w);
            for cj in 0..c.ny {
                for ci in 0..c.nx {
                    let k = (cj + 1) * cw + ci + 1;
                    let o = (2 * cj + 1) * fw + 2 * ci + 1;
                    let s = f.tmp[o] + f.tmp[o + 1] + f.tmp[o + fw] + f.tmp[o + fw + 1];
                    c.b[k] = if c.inv_diag[k] > 0.0 { s } else { 0.0 };
                }
            }
        }
        self.v_cycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&mut fine[l], &coarse[0]);
            let mut x = std::mem::take(&mut f.tmp);
            {
                let (xf, inv, cx, fw, cw) = (&f.x, &f.inv_diag, &c.x, f.w, c.w);
                f.for_rows(&mut x, |j, out| {
                    let k0 = j * fw + 1;
                    let parents = &cx[((j - 1) / 2 + 1) * cw + 1..];
                    for (i, o) in out.iter_mut().enumerate() {
                        let k = k0 + i;
                        *o = xf[k] + if inv[k] > 0.0 { parents[i / 2] } else { 0.0 };
                    }
                });
            }
            f.tmp = std::mem::replace(&mut f.x, x);
        }
        self.levels[l].smooth(SWEEPS, false);
    }
}

/// Σ a·b in f64, summed per row of `w` cells and then in row order.
fn dot(row_sums: &mut Vec<f64>, w: usize, a: &[f32], b: &[f32], par: bool) -> f64 {
    let rows = a.len().div_ceil(w);
    row_sums.clear();
    row_sums.resize(rows, 0.0);
    let row = |(j, s): (usize, &mut f64)| {
        let (lo, hi) = (j * w, ((j + 1) * w).min(a.len()));
        *s = a[lo..hi]
            .iter()
            .zip(&b[lo..hi])
            .map(|(x, y)| *x as f64 * *y as f64)
            .sum();
    };
    if par {
        row_sums
            .par_iter_mut()
            .enumerate()
            .with_min_len(rows / TASKS + 1)
            .for_each(row);
    } else {
        row_sums.iter_mut().enumerate().for_each(row);
    }
    // Rows in order: the same bits whatever the threads did.
    row_sums.iter().sum()
}

fn max_abs(v: &[f32], par: bool) -> f32 {
    if par {
        v.par_iter()
            .with_min_len(v.len() / TASKS + 1)
            .map(|x| x.abs())
            .reduce(|| 0.0, f32::max)
    } else {
        v.iter().fold(0.0, |m, x| m.max(x.abs()))
    }
}

/// y += a x.
fn axpy(y: &mut [f32], a: f32, x: &[f32], par: bool) {
    if par {
        let len = y.len() / TASKS + 1;
        y.par_iter_mut()
            .zip(x.par_iter())
            .with_min_len(len)
            .for_each(|(y, x)| *y += a * x);
    } else {
        y.iter_mut().zip(x).for_each(|(y, x)| *y += a * x);
    }
}
