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
const PAR_CELLS: usize = 8192;

/// One level: a symmetric 5-point stencil and its work vectors.
#[derive(Debug, Default)]
struct Level {
    nx: usize,
    ny: usize,
    /// Diagonal; 0 marks a cell outside the fluid.
    diag: Vec<f32>,
    /// Coupling of cell c with c + 1 (the matrix entry is `-cx[c]`).
    cx: Vec<f32>,
    /// Coupling of cell c with c + nx.
    cy: Vec<f32>,
    x: Vec<f32>,
    b: Vec<f32>,
    tmp: Vec<f32>,
}

impl Level {
    fn resize(&mut self, nx: usize, ny: usize) {
        self.nx = nx;
        self.ny = ny;
        let n = nx * ny;
        for v in [
            &mut self.diag,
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

    /// (A x)_c for cell c.
    #[inline]
    fn apply_at(&self, x: &[f32], c: usize) -> f32 {
        let d = self.diag[c];
        if d == 0.0 {
            return 0.0;
        }
        let (i, j) = (c % self.nx, c / self.nx);
        let mut y = d * x[c];
        if i + 1 < self.nx {
            y -= self.cx[c] * x[c + 1];
        }
        if i > 0 {
            y -= self.cx[c - 1] * x[c - 1];
        }
        if j + 1 < self.ny {
            y -= self.cy[c] * x[c + self.nx];
        }
        if j > 0 {
            y -= self.cy[c - self.nx] * x[c - self.nx];
        }
        y
    }

    /// Runs `f(c, out)` for every cell, writing `out[c]`; by rows in parallel
    /// on large levels.
    fn for_cells(&self, out: &mut [f32], f: impl Fn(usize) -> f32 + Sync) {
        let nx = self.nx;
        if out.len() >= PAR_CELLS {
            out.par_chunks_mut(nx).enumerate().for_each(|(j, row)| {
                for (i, o) in row.iter_mut().enumerate() {
                    *o = f(j * nx + i);
                }
            });
        } else {
            for (c, o) in out.iter_mut().enumerate() {
                *o = f(c);
            }
        }
    }

    /// Damped Jacobi sweeps on `x` against `b`, starting from zero.
    fn smooth_from_zero(&mut self, sweeps: usize) {
        let mut x = std::mem::take(&mut self.x);
        let mut tmp = std::mem::take(&mut self.tmp);
        {
            let (b, diag) = (&self.b, &self.diag);
            self.for_cells(&mut x, |c| {
                if diag[c] > 0.0 {
                    OMEGA * b[c] / diag[c]
                } else {
                    0.0
                }
            });
        }
        for _ in 1..sweeps {
            {
                let (b, diag) = (&self.b, &self.diag);
                let this = &*self;
                let xr = &x;
                this.for_cells(&mut tmp, |c| {
                    if diag[c] > 0.0 {
                        xr[c] + OMEGA * (b[c] - this.apply_at(xr, c)) / diag[c]
                    } else {
                        0.0
                    }
                });
            }
            std::mem::swap(&mut x, &mut tmp);
        }
        self.x = x;
        self.tmp = tmp;
    }

    /// Damped Jacobi sweeps continuing from the current `x`.
    fn smooth(&mut self, sweeps: usize) {
        let mut x = std::mem::take(&mut self.x);
        let mut tmp = std::mem::take(&mut self.tmp);
        for _ in 0..sweeps {
            {
                let (b, diag) = (&self.b, &self.diag);
                let this = &*self;
                let xr = &x;
                this.for_cells(&mut tmp, |c| {
                    if diag[c] > 0.0 {
                        xr[c] + OMEGA * (b[c] - this.apply_at(xr, c)) / diag[c]
                    } else {
                        0.0
                    }
                });
            }
            std::mem::swap(&mut x, &mut tmp);
        }
        self.x = x;
        self.tmp = tmp;
    }
}

/// Coarse level of `fine` by 2x2 aggregation: the Galerkin product PᵀAP for
/// piecewise-constant prolongation P.
fn coarsen(fine: &Level, coarse: &mut Level) {
    let (fnx, fny) = (fine.nx, fine.ny);
    coarse.resize(fnx.div_ceil(2), fny.div_ceil(2));
    let (cnx, cny) = (coarse.nx, coarse.ny);
    for cj in 0..cny {
        for ci in 0..cnx {
            let c = cj * cnx + ci;
            let mut diag = 0.0;
            for b in 0..2 {
                for a in 0..2 {
                    let (i, j) = (2 * ci + a, 2 * cj + b);
                    if i < fnx && j < fny {
                        let f = j * fnx + i;
                        diag += fine.diag[f];
                        // Links inside the aggregate cancel on both ends.
                        if a == 0 && i + 1 < fnx {
                            diag -= 2.0 * fine.cx[f];
                        }
                        if b == 0 && j + 1 < fny {
                            diag -= 2.0 * fine.cy[f];
                        }
                    }
                }
            }
            // Rounding must not leave a tiny positive diagonal on an empty cell.
            coarse.diag[c] = if diag > 1e-6 { diag } else { 0.0 };
            let (ri, tj) = (2 * ci + 1, 2 * cj + 1);
            let mut cx = 0.0;
            if ri + 1 < fnx {
                for b in 0..2 {
                    let j = 2 * cj + b;
                    if j < fny {
                        cx += fine.cx[j * fnx + ri];
                    }
                }
            }
            coarse.cx[c] = cx;
            let mut cy = 0.0;
            if tj + 1 < fny {
                for a in 0..2 {
                    let i = 2 * ci + a;
                    if i < fnx {
                        cy += fine.cy[tj * fnx + i];
                    }
                }
            }
            coarse.cy[c] = cy;
        }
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
    r: Vec<f32>,
    z: Vec<f32>,
    p: Vec<f32>,
    q: Vec<f32>,
    row_sums: Vec<f64>,
}

impl Poisson {
    /// Builds the matrix for an `nx` x `ny` grid whose fluid cells are
    /// `fluid[c]`; every other cell is air (pressure 0), and so is the row
    /// above the grid (water must be free to fall from the lid, which the
    /// particles' wall pass closes); the other borders are walls.
    pub fn setup(&mut self, nx: usize, ny: usize, fluid: &[bool]) {
        if self.levels.is_empty() {
            self.levels.push(Level::default());
        }
        let l0 = &mut self.levels[0];
        l0.resize(nx, ny);
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                if !fluid[c] {
                    continue;
                }
                // Each neighbour inside the grid adds to the diagonal, and so
                // does the open top; a wall (the other borders) adds nothing.
                let inside = (i > 0) as u32 + (i + 1 < nx) as u32 + (j > 0) as u32 + 1;
                l0.diag[c] = inside as f32;
                if i + 1 < nx && fluid[c + 1] {
                    l0.cx[c] = 1.0;
                }
                if j + 1 < ny && fluid[c + nx] {
                    l0.cy[c] = 1.0;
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
        let n = nx * ny;
        for v in [&mut self.r, &mut self.z, &mut self.p, &mut self.q] {
            v.clear();
            v.resize(n, 0.0);
        }
    }

    /// Solves A x = b from the guess in `x` (warm start) until no cell's
    /// residual exceeds `tolerance` or `max_iterations` are spent. Cells
    /// outside the fluid keep x = 0.
    pub fn solve(
        &mut self,
        b: &[f32],
        x: &mut [f32],
        tolerance: f32,
        max_iterations: u32,
    ) -> SolveReport {
        let l0 = &self.levels[0];
        for (xc, d) in x.iter_mut().zip(&l0.diag) {
            if *d == 0.0 {
                *xc = 0.0;
            }
        }
        {
            let xr = &*x;
            l0.for_cells(&mut self.r, |c| {
                if l0.diag[c] > 0.0 {
                    b[c] - l0.apply_at(xr, c)
                } else {
                    0.0
                }
            });
        }
        let mut residual = max_abs(&self.r);
        if residual <= tolerance {
            return SolveReport {
                iterations: 0,
                converged: true,
                residual,
            };
        }
        self.precondition();
        self.p.copy_from_slice(&self.z);
        let mut rz = dot(&mut self.row_sums, self.levels[0].nx, &self.r, &self.z);
        for k in 1..=max_iterations {
            {
                let l0 = &self.levels[0];
                let p = &self.p;
                l0.for_cells(&mut self.q, |c| l0.apply_at(p, c));
            }
            let pq = dot(&mut self.row_sums, self.levels[0].nx, &self.p, &self.q);
            if pq <= 0.0 || !pq.is_finite() {
                return SolveReport {
                    iterations: k,
                    converged: false,
                    residual,
                };
            }
            let alpha = (rz / pq) as f32;
            axpy(x, alpha, &self.p);
            axpy(&mut self.r, -alpha, &self.q);
            residual = max_abs(&self.r);
            if residual <= tolerance {
                return SolveReport {
                    iterations: k,
                    converged: true,
                    residual,
                };
            }
            self.precondition();
            let rz_new = dot(&mut self.row_sums, self.levels[0].nx, &self.r, &self.z);
            let beta = (rz_new / rz) as f32;
            rz = rz_new;
            let z = &self.z;
            if self.p.len() >= PAR_CELLS {
                self.p
                    .par_iter_mut()
                    .zip(z.par_iter())
                    .with_min_len(4096)
                    .for_each(|(p, z)| *p = z + beta * *p);
            } else {
                self.p
                    .iter_mut()
                    .zip(z)
                    .for_each(|(p, z)| *p = z + beta * *p);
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
            self.levels[l].smooth_from_zero(COARSEST_SWEEPS);
            return;
        }
        self.levels[l].smooth_from_zero(SWEEPS);
        {
            // Residual into tmp, then summed over each aggregate.
            let lv = &mut self.levels[l];
            let mut tmp = std::mem::take(&mut lv.tmp);
            {
                let lv = &*lv;
                lv.for_cells(&mut tmp, |c| {
                    if lv.diag[c] > 0.0 {
                        lv.b[c] - lv.apply_at(&lv.x, c)
                    } else {
                        0.0
                    }
                });
            }
            lv.tmp = tmp;
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&fine[l], &mut coarse[0]);
            for cj in 0..c.ny {
                for ci in 0..c.nx {
                    let mut s = 0.0;
                    for b in 0..2 {
                        for a in 0..2 {
                            let (i, j) = (2 * ci + a, 2 * cj + b);
                            if i < f.nx && j < f.ny {
                                s += f.tmp[j * f.nx + i];
                            }
                        }
                    }
                    let k = cj * c.nx + ci;
                    c.b[k] = if c.diag[k] > 0.0 { s } else { 0.0 };
                }
            }
        }
        self.v_cycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&mut fine[l], &coarse[0]);
            let nx = f.nx;
            let (cx, diag) = (&c.x, &f.diag);
            let cnx = c.nx;
            let add = |j: usize, row: &mut [f32]| {
                for (i, x) in row.iter_mut().enumerate() {
                    if diag[j * nx + i] > 0.0 {
                        *x += cx[(j / 2) * cnx + i / 2];
                    }
                }
            };
            if f.x.len() >= PAR_CELLS {
                f.x.par_chunks_mut(nx)
                    .enumerate()
                    .for_each(|(j, row)| add(j, row));
            } else {
                f.x.chunks_mut(nx).enumerate().for_each(|(j, row)| add(j, row));
            }
        }
        self.levels[l].smooth(SWEEPS);
    }
}

/// Σ a·b in f64, summed per row of `nx` cells and then in row order.
fn dot(row_sums: &mut Vec<f64>, nx: usize, a: &[f32], b: &[f32]) -> f64 {
    let nx = nx.max(1);
    let rows = a.len().div_ceil(nx);
    row_sums.clear();
    row_sums.resize(rows, 0.0);
    let row = |(j, s): (usize, &mut f64)| {
        let (lo, hi) = (j * nx, ((j + 1) * nx).min(a.len()));
        *s = a[lo..hi]
            .iter()
            .zip(&b[lo..hi])
            .map(|(x, y)| *x as f64 * *y as f64)
            .sum();
    };
    if a.len() >= PAR_CELLS {
        row_sums.par_iter_mut().enumerate().for_each(row);
    } else {
        row_sums.iter_mut().enumerate().for_each(row);
    }
    crate::passes::ordered_sum(row_sums)
}

fn max_abs(v: &[f32]) -> f32 {
    if v.len() >= PAR_CELLS {
        v.par_iter().map(|x| x.abs()).reduce(|| 0.0, f32::max)
    } else {
        v.iter().fold(0.0, |m, x| m.max(x.abs()))
    }
}

/// y += a x.
fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
    if y.len() >= PAR_CELLS {
        y.par_iter_mut()
            .zip(x.par_iter())
            .with_min_len(4096)
            .for_each(|(y, x)| *y += a * x);
    } else {
        y.iter_mut().zip(x).for_each(|(y, x)| *y += a * x);
    }
}
