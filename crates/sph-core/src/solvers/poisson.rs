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
//! A large solve runs on a team of threads ([`Poisson::set_team`],
//! `team.rs`): each member owns a strip of rows of the finest levels, with
//! halo rows copied from its neighbours, and the members meet at a spinning
//! barrier between passes (a fork-join per pass cost more than it saved:
//! 0.89 ms against 0.57 ms a CG iteration at 50,000 cells on two cores).
//! The coarse levels run on member 0 while the others wait.

use super::team::{self, read, write};
use rayon::prelude::*;
use std::sync::{Mutex, RwLock};

/// Jacobi damping of the smoother.
const OMEGA: f32 = 0.8;
/// Smoothing sweeps before and after each coarse correction.
const SWEEPS: usize = 2;
/// Jacobi sweeps on the coarsest level (a few cells): near an exact solve.
const COARSEST_SWEEPS: usize = 40;
/// A finest level with fewer cells than this is solved on one thread (at
/// 20,000 cells, a team of two gained less than two solves side by side).
const TEAM_CELLS: usize = 16_384;

/// Most members of a team solve ([`Poisson::set_team`]).
const MAX_TEAM: usize = 8;
/// Fewest rows a member of a team owns on each level it shares.
const MIN_STRIP_ROWS: usize = 8;
/// Levels below level 0 with fewer cells than this run on member 0 alone
/// (a sweep of theirs takes about as long as a meeting at the barrier).
const SPLIT_CELLS: usize = 2048;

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

/// Values one task of [`Level::resize_in_parallel`] zeroes.
const ZERO_CHUNK: usize = 16_384;

/// Row `j` of the finest level's matrix (see [`Poisson::setup`]): its
/// diagonal, 1 / diagonal and couplings, from the fluid flags and the faces'
/// coefficients; the row slices are the padded level's row `j + 1`.
fn setup_row(
    j: usize,
    (nx, ny): (usize, usize),
    (fluid, cu, cv): (&[bool], &[f32], &[f32]),
    (diag_row, inv_row, cx_row, cy_row): (&mut [f32], &mut [f32], &mut [f32], &mut [f32]),
) {
    for i in 0..nx {
        let f = j * nx + i;
        if !fluid[f] {
            continue;
        }
        let c = i + 1;
        let (left, right) = (cu[j * (nx + 1) + i], cu[j * (nx + 1) + i + 1]);
        let (below, above) = (cv[j * nx + i], cv[(j + 1) * nx + i]);
        // Each face to a neighbour inside the grid adds to the diagonal, and
        // so does the open top; a wall (the other borders) adds nothing.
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
        // A cell closed on every side (a solid around it) is coupled to
        // nothing; it keeps a unit row.
        let diag = if diag > 0.0 { diag } else { 1.0 };
        diag_row[c] = diag;
        inv_row[c] = 1.0 / diag;
        if i + 1 < nx && fluid[f + 1] {
            cx_row[c] = right;
        }
        if j + 1 < ny && fluid[f + nx] {
            cy_row[c] = above;
        }
    }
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
    /// Sizes the level for `nx` x `ny` cells, every array zeroed.
    fn resize(&mut self, nx: usize, ny: usize) {
        let n = self.set_shape(nx, ny);
        for v in self.arrays() {
            v.clear();
            v.resize(n, 0.0);
        }
    }

    /// [`Self::resize`] with the zeroing spread over rayon's threads (the
    /// finest level's arrays, megabytes in a large tank).
    fn resize_in_parallel(&mut self, nx: usize, ny: usize) {
        let n = self.set_shape(nx, ny);
        for v in self.arrays() {
            v.resize(n, 0.0);
            v.par_chunks_mut(ZERO_CHUNK).for_each(|c| c.fill(0.0));
        }
    }

    /// Sets the size; returns the padded level's length.
    fn set_shape(&mut self, nx: usize, ny: usize) -> usize {
        self.nx = nx;
        self.ny = ny;
        self.w = nx + 2;
        (nx + 2) * (ny + 2)
    }

    /// Every array of the level, matrix and work alike.
    fn arrays(&mut self) -> [&mut Vec<f32>; 7] {
        [
            &mut self.diag,
            &mut self.inv_diag,
            &mut self.cx,
            &mut self.cy,
            &mut self.x,
            &mut self.b,
            &mut self.tmp,
        ]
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
    /// inner cells of `out`.
    fn for_rows(&self, out: &mut [f32], f: impl Fn(usize, &mut [f32])) {
        let (w, ny) = (self.w, self.ny);
        for (k, o) in out[w..(ny + 1) * w].chunks_mut(w).enumerate() {
            f(1 + k, &mut o[1..w - 1]);
        }
    }

    /// `sweeps` damped Jacobi sweeps on `x` against `b`; from zero when
    /// `from_zero` (the first sweep is then ω D⁻¹ b).
    fn smooth(&mut self, sweeps: usize, from_zero: bool) {
        let mut left = sweeps;
        if from_zero {
            self.sweep_from_zero();
            left -= 1;
        }
        for _ in 0..left {
            self.sweep();
        }
    }

    /// The first sweep from zero: x = ω D⁻¹ b.
    fn sweep_from_zero(&mut self) {
        let mut x = std::mem::take(&mut self.x);
        let (b, inv, w) = (&self.b, &self.inv_diag, self.w);
        self.for_rows(&mut x, |j, out| {
            let c = j * w + 1;
            let (b, inv) = (&b[c..c + out.len()], &inv[c..c + out.len()]);
            for i in 0..out.len() {
                out[i] = OMEGA * b[i] * inv[i];
            }
        });
        self.x = x;
    }

    /// One damped Jacobi sweep on x (through tmp, which keeps the old x).
    fn sweep(&mut self) {
        let mut tmp = std::mem::take(&mut self.tmp);
        {
            let (b, inv, st, w) = (&self.b, &self.inv_diag, self.stencil(), self.w);
            let xr = &self.x;
            self.for_rows(&mut tmp, |j, out| {
                let c = j * w + 1;
                let n = out.len();
                let (b, inv, xc) = (&b[c..c + n], &inv[c..c + n], &xr[c..c + n]);
                st.row(xr, j, out, |i, ax| xc[i] + OMEGA * (b[i] - ax) * inv[i]);
            });
        }
        self.tmp = std::mem::replace(&mut self.x, tmp);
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
    /// Threads a solve may use ([`Self::set_team`]).
    team: usize,
    /// The finest levels cut into one strip per member of the team (one
    /// strip for a solve on one thread), and what the members share; the
    /// strips hold a copy of the matrix set up `strips_of`.
    strips: Vec<Strip>,
    exchange: Exchange,
    /// Counts matrix setups, so that strips know when they are stale.
    matrix: u64,
    strips_of: u64,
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
        l0.resize_in_parallel(nx, ny);
        let w = l0.w;
        // Row j of the grid is row j + 1 of the padded level: one task a
        // row.
        let rows = w..(ny + 1) * w;
        let Level {
            diag,
            inv_diag,
            cx,
            cy,
            ..
        } = l0;
        let (diag, inv_diag) = (&mut diag[rows.clone()], &mut inv_diag[rows.clone()]);
        let (cx, cy) = (&mut cx[rows.clone()], &mut cy[rows]);
        diag.par_chunks_mut(w)
            .zip(inv_diag.par_chunks_mut(w))
            .zip(cx.par_chunks_mut(w).zip(cy.par_chunks_mut(w)))
            .enumerate()
            .for_each(|(j, ((diag, inv_diag), (cx, cy)))| {
                setup_row(j, (nx, ny), (fluid, cu, cv), (diag, inv_diag, cx, cy));
            });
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
        self.matrix += 1;
    }

    /// Makes this solver's matrix the one `other` was [`Self::setup`] with,
    /// so that a second right-hand side can be
    /// solved on the same matrix at the same time (on another thread).
    pub fn copy_matrix_from(&mut self, other: &Poisson) {
        self.matrix += 1;
        self.levels.resize_with(other.levels.len(), Level::default);
        for (mine, theirs) in self.levels.iter_mut().zip(&other.levels) {
            mine.resize(theirs.nx, theirs.ny);
            mine.diag.copy_from_slice(&theirs.diag);
            mine.inv_diag.copy_from_slice(&theirs.inv_diag);
            mine.cx.copy_from_slice(&theirs.cx);
            mine.cy.copy_from_slice(&theirs.cy);
        }
    }

    /// Lets the solves that follow use up to `threads` threads as a team
    /// (1, the default: the calling thread alone). A team shares level 0 by
    /// rows and meets at a spinning barrier between passes; its result is the
    /// same bit for bit as one thread's.
    pub fn set_team(&mut self, threads: usize) {
        self.team = threads;
    }

    /// Members for a solve on the matrix set up: one unless a team is allowed
    /// and level 0 is large enough to share.
    fn members(&self) -> usize {
        let Some(l0) = self.levels.first() else {
            return 1;
        };
        if self.team <= 1 || self.levels.len() < 2 || l0.cells() < TEAM_CELLS {
            return 1;
        }
        self.team.min(MAX_TEAM).min(l0.ny / MIN_STRIP_ROWS).max(1)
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

    /// Cuts the shared levels into `members` strips of whole rows, with a
    /// copy of the matrix over each strip's rows and its two halo rows.
    /// Level 0 is cut at multiples of 2^split rows, so that on every shared
    /// level a strip starts at an even row and each coarse row's two fine
    /// rows lie in one strip.
    fn cut_strips(&mut self, members: usize) {
        self.exchange.make(members);
        if self.strips.len() == members && self.strips_of == self.matrix {
            return;
        }
        let split = self.split_levels(members);
        let ny0 = self.levels[0].ny;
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
            strip.firsts.clear();
            strip.levels.resize_with(split, Level::default);
            for (l, (mine, whole)) in strip.levels.iter_mut().zip(&self.levels).enumerate() {
                let lo = cut(s) >> l;
                let hi = if s + 1 == members {
                    whole.ny
                } else {
                    cut(s + 1) >> l
                };
                strip.firsts.push(lo);
                mine.resize(whole.nx, hi - lo);
                // Padded rows lo (the halo below) to hi + 1 (the halo above).
                let rows = lo * whole.w..(hi + 2) * whole.w;
                mine.diag.copy_from_slice(&whole.diag[rows.clone()]);
                mine.inv_diag.copy_from_slice(&whole.inv_diag[rows.clone()]);
                mine.cx.copy_from_slice(&whole.cx[rows.clone()]);
                mine.cy.copy_from_slice(&whole.cy[rows]);
            }
            self.exchange.firsts.push(strip.firsts[split - 1]);
            let n = strip.levels[0].diag.len();
            for v in [
                &mut strip.x,
                &mut strip.r,
                &mut strip.z,
                &mut strip.p,
                &mut strip.q,
            ] {
                v.clear();
                v.resize(n, 0.0);
            }
        }
        self.strips_of = self.matrix;
    }

    /// Solves A x = b (both row-major, unpadded) from the guess in `x` (warm
    /// start) until no cell's residual exceeds `tolerance` or
    /// `max_iterations` are spent. Cells outside the fluid get x = 0.
    ///
    /// On a team, member 0 runs on this thread and each other on a thread of
    /// its own, each on its strips; member 0 also runs the coarse levels.
    pub fn solve(
        &mut self,
        b: &[f32],
        x: &mut [f32],
        tolerance: f32,
        max_iterations: u32,
    ) -> SolveReport {
        let limits = (tolerance, max_iterations);
        let members = self.members();
        self.cut_strips(members);
        let nx = self.levels[0].nx;
        let split = self.strips[0].levels.len();
        let mut coarse = Some(&mut self.levels[split..]);
        let mut rest = x;
        let mut parts = Vec::with_capacity(members);
        for strip in self.strips.iter_mut() {
            let (mine, others) = std::mem::take(&mut rest).split_at_mut(strip.levels[0].ny * nx);
            rest = others;
            parts.push((strip, coarse.take(), mine));
        }
        let report = Mutex::new(SolveReport::default());
        let ex = &self.exchange;
        team::run(&ex.barrier, parts, &|id, (strip, coarse, xs)| {
            let mut member = Member { id, ex, phase: 0 };
            let r = strip.solve(&mut member, coarse, b, xs, limits);
            if id == 0 {
                *report.lock().unwrap_or_else(|e| e.into_inner()) = r;
            }
        });
        report.into_inner().unwrap_or_else(|e| e.into_inner())
    }
}

/// One V-cycle from zero on `levels[l..]`, against `levels[l].b`.
fn v_cycle(levels: &mut [Level], l: usize) {
    if l + 1 == levels.len() {
        levels[l].smooth(COARSEST_SWEEPS, true);
        return;
    }
    levels[l].smooth(SWEEPS, true);
    levels[l].residual();
    restrict_into(levels, l);
    v_cycle(levels, l + 1);
    let (fine, coarse) = levels.split_at_mut(l + 1);
    prolong(&mut fine[l], 0, &coarse[0].x, coarse[0].w);
    fine[l].smooth(SWEEPS, false);
}

/// The residual in `f.tmp` summed over each 2x2 aggregate: `put(cj, ci, sum)`
/// for the coarse rows over `f`'s rows (its first row must be even) and the
/// `cnx` coarse columns. Children beyond an odd edge lie on the border
/// (zeros).
fn restrict(f: &Level, cnx: usize, mut put: impl FnMut(usize, usize, f32)) {
    let fw = f.w;
    for cj in 0..f.ny.div_ceil(2) {
        for ci in 0..cnx {
            let o = (2 * cj + 1) * fw + 2 * ci + 1;
            put(
                cj,
                ci,
                f.tmp[o] + f.tmp[o + 1] + f.tmp[o + fw] + f.tmp[o + fw + 1],
            );
        }
    }
}

/// [`restrict`] from `levels[l]` into `levels[l + 1]`'s right-hand side, zero
/// off the coarse fluid.
fn restrict_into(levels: &mut [Level], l: usize) {
    let (fine, coarse) = levels.split_at_mut(l + 1);
    let c = &mut coarse[0];
    let cw = c.w;
    restrict(&fine[l], c.nx, |cj, ci, s| {
        let k = (cj + 1) * cw + ci + 1;
        c.b[k] = if c.inv_diag[k] > 0.0 { s } else { 0.0 };
    });
}

/// Adds the coarse correction `cx` (a padded level of row stride `cw`) to
/// `f.x`, each cell its parent's value; `f`'s rows start at fine row
/// `first` of the whole level. The old x is left in `f.tmp`.
fn prolong(f: &mut Level, first: usize, cx: &[f32], cw: usize) {
    let mut x = std::mem::take(&mut f.tmp);
    {
        let (xf, inv, fw) = (&f.x, &f.inv_diag, f.w);
        f.for_rows(&mut x, |j, out| {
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
    f.tmp = std::mem::replace(&mut f.x, x);
}

/// The rows of each shared level that one member of a team owns, rows
/// `firsts[l]..firsts[l] + levels[l].ny` of level `l` (inner rows, counted
/// from 0), each as a padded level of its own: between a halo row below and
/// one above, which hold copies of the neighbouring strips' edge rows (the
/// border's zeros at the grid's edges), with the matrix's couplings into
/// them. The work vectors of CG are over level 0's rows.
#[derive(Debug, Default)]
struct Strip {
    firsts: Vec<usize>,
    levels: Vec<Level>,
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
    /// This member's side of [`Poisson::solve`]: its rows of `b` and of the
    /// guess and result `xs` (which holds only its rows); member 0 brings
    /// the `coarse` levels.
    fn solve(
        &mut self,
        m: &mut Member,
        coarse: Option<&mut [Level]>,
        b: &[f32],
        xs: &mut [f32],
        limits: (f32, u32),
    ) -> SolveReport {
        let l0 = &mut self.levels[0];
        let (nx, ny, w) = (l0.nx, l0.ny, l0.w);
        for jl in 0..ny {
            let row = (jl + 1) * w + 1;
            let bs = &b[(self.firsts[0] + jl) * nx..][..nx];
            for i in 0..nx {
                let on = (l0.inv_diag[row + i] > 0.0) as u32 as f32;
                self.x[row + i] = xs[jl * nx + i] * on;
                l0.tmp[row + i] = bs[i] * on;
            }
        }
        let report = self.cg(m, coarse, limits);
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
        mut coarse: Option<&mut [Level]>,
        (tolerance, max_iterations): (f32, u32),
    ) -> SolveReport {
        let (ny, w) = (self.levels[0].ny, self.levels[0].w);
        m.swap_edges(&mut self.x, w, ny);
        {
            let l = &self.levels[0];
            let (b, xr, st) = (&l.tmp, &self.x, l.stencil());
            l.for_rows(&mut self.r, |j, out| {
                let c = j * w + 1;
                let b = &b[c..c + out.len()];
                st.row(xr, j, out, |i, ax| b[i] - ax);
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
        self.precondition(m, coarse.as_deref_mut());
        self.p.copy_from_slice(&self.z);
        let mut rz = m.total(inner_dots(&mut self.row_sums, w, ny, &self.r, &self.z));
        for k in 1..=max_iterations {
            m.swap_edges(&mut self.p, w, ny);
            {
                let l = &self.levels[0];
                let (p, st) = (&self.p, l.stencil());
                l.for_rows(&mut self.q, |j, out| st.row(p, j, out, |_, ax| ax));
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
            axpy(&mut self.x, alpha, &self.p);
            axpy(&mut self.r, -alpha, &self.q);
            residual = m.max(inner_max_abs(&self.r, w, ny));
            if residual <= tolerance {
                return SolveReport {
                    iterations: k,
                    converged: true,
                    residual,
                };
            }
            self.precondition(m, coarse.as_deref_mut());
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
    fn precondition(&mut self, m: &mut Member, coarse: Option<&mut [Level]>) {
        self.levels[0].b.copy_from_slice(&self.r);
        self.v_cycle(m, coarse, 0);
        self.z.copy_from_slice(&self.levels[0].x);
    }

    /// [`v_cycle`] from shared level `l` on.
    fn v_cycle(&mut self, m: &mut Member, coarse: Option<&mut [Level]>, l: usize) {
        if coarse.as_ref().is_some_and(|c| c.is_empty()) && l + 1 == self.levels.len() {
            // A grid of a few cells: its one level is the coarsest (and the
            // team has one member).
            self.levels[l].smooth(COARSEST_SWEEPS, true);
            return;
        }
        smooth_in_team(&mut self.levels[l], m, SWEEPS, true);
        {
            let f = &mut self.levels[l];
            m.swap_edges(&mut f.x, f.w, f.ny);
            f.residual();
        }
        if l + 1 < self.levels.len() {
            restrict_into(&mut self.levels, l);
            self.v_cycle(m, coarse, l + 1);
            // Strips start at even rows: the coarse strip's rows are the
            // parents of the fine strip's.
            let (fine, rest) = self.levels.split_at_mut(l + 1);
            prolong(&mut fine[l], 0, &rest[0].x, rest[0].w);
        } else {
            let f = &self.levels[l];
            let cnx = f.nx.div_ceil(2);
            {
                let mut out = write(&m.ex.restricted[m.id]);
                out.clear();
                restrict(f, cnx, |_, _, s| out.push(s));
            }
            m.ex.barrier.wait();
            if let Some(coarse) = coarse {
                let c = &mut coarse[0];
                let cw = c.w;
                for (slot, &lo) in m.ex.restricted.iter().zip(&m.ex.firsts) {
                    for (k, &s) in read(slot).iter().enumerate() {
                        let (cj, ci) = (lo / 2 + k / cnx, k % cnx);
                        let kk = (cj + 1) * cw + ci + 1;
                        c.b[kk] = if c.inv_diag[kk] > 0.0 { s } else { 0.0 };
                    }
                }
                v_cycle(coarse, 0);
                let mut out = write(&m.ex.correction);
                out.clear();
                out.extend_from_slice(&coarse[0].x);
            }
            m.ex.barrier.wait();
            let first = self.firsts[l];
            prolong(&mut self.levels[l], first, &read(&m.ex.correction), cnx + 2);
        }
        smooth_in_team(&mut self.levels[l], m, SWEEPS, false);
    }
}

/// [`Level::smooth`] on a strip: the halo rows of x are refreshed from the
/// neighbours before each sweep that reads them.
fn smooth_in_team(f: &mut Level, m: &mut Member, sweeps: usize, from_zero: bool) {
    let mut left = sweeps;
    if from_zero {
        f.sweep_from_zero();
        left -= 1;
    }
    for _ in 0..left {
        m.swap_edges(&mut f.x, f.w, f.ny);
        f.sweep();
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

/// y += a x.
fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
    y.iter_mut().zip(x).for_each(|(y, x)| *y += a * x);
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

    #[test]
    fn a_team_solves_to_the_same_bits_as_one_thread() {
        // Teams that share two levels (180 x 120) and three (330 x 210).
        for ((nx, ny), teams, split) in [((180, 120), &[2, 3, 7][..], 2), ((330, 210), &[2, 3], 3)]
        {
            let (fluid, cu, cv, rhs) = problem(nx, ny);
            let solve = |team: usize, guess: f32| {
                let mut poisson = Poisson::default();
                poisson.setup(nx, ny, &fluid, &cu, &cv);
                poisson.set_team(team);
                let mut x = vec![guess; nx * ny];
                // Twice: the second solve reuses the strips and mailboxes.
                let first = poisson.solve(&rhs, &mut x, 1e-4, 200);
                x.iter_mut().for_each(|v| *v *= 0.5);
                let second = poisson.solve(&rhs, &mut x, 1e-6, 200);
                let members = poisson.members();
                (members, poisson.split_levels(members), (first, second), x)
            };
            for guess in [0.0, 0.3] {
                let (members, _, (first, second), alone) = solve(1, guess);
                assert_eq!(members, 1);
                assert!(first.converged && second.converged, "{first:?} {second:?}");
                assert!(first.iterations >= 3, "the solve iterates: {first:?}");
                for &team in teams {
                    let (members, shared, reports, x) = solve(team, guess);
                    assert_eq!(members, team, "{nx}x{ny} is large enough for {team}");
                    assert_eq!(shared, split, "{nx}x{ny}, team of {team}: levels shared");
                    assert_eq!(reports, (first, second), "{nx}x{ny}, team of {team}");
                    let same = x
                        .iter()
                        .zip(&alone)
                        .all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(
                        same,
                        "{nx}x{ny}, team of {team}: not one thread's potential"
                    );
                }
            }
        }
    }
}
