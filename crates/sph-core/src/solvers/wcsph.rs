//! The paper's weakly compressible SPH: density, pressure, forces, extra
//! forces, integration, walls (eqs. 2-8, section 2.5), in substeps whose length
//! the speed of sound sets.
//!
//! Every pass is a gather over particles that reads neighbours and writes only
//! its own slot, so the result is the same bit for bit for any number of
//! threads. The neighbour loops run over particles copied into cell order,
//! eight candidates at a time, so that the compiler vectorises them.

use glam::Vec2;
use rayon::prelude::*;
use std::time::Instant;

use crate::counters::Counters;
use crate::grid::Grid;
use crate::kernels::Kernels;
use crate::params::{Params, PressureForm};
use crate::particles::Particles;
use crate::passes::{self, Surface};
use crate::solid::Solid;
use crate::solver::{Coupling, FrameReport, Method};
use crate::walls::WallTable;

/// Lanes of the vectorised neighbour loops.
const LANES: usize = 8;

/// WCSPH scratch: the grid and the particles copied into cell order. World
/// state lives in [`Particles`] and is passed in.
#[derive(Debug, Default)]
pub struct Wcsph {
    /// The neighbour grid of the last substep.
    pub grid: Grid,
    sx: Vec<f32>,
    sy: Vec<f32>,
    svx: Vec<f32>,
    svy: Vec<f32>,
    srho: Vec<f32>,
    sp: Vec<f32>,
    sinv_rho: Vec<f32>,
    sacc: Vec<Vec2>,
    acc: Vec<Vec2>,
    walls: WallTable,
    surface: Surface,
}

impl Method for Wcsph {
    fn step_frame(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        frame_dt: f32,
        coupling: &mut dyn Coupling,
        solid: Option<&Solid>,
        counters: &mut Counters,
    ) -> FrameReport {
        let mass = params.particle_mass();
        // State edited between frames (spawns, user forces) is checked too.
        passes::walls_and_guard(particles, params, counters);
        let report = self.plan_frame(
            particles,
            params,
            frame_dt,
            coupling.max_angular_frequency(mass),
        );
        for _ in 0..report.substeps {
            self.substep(
                particles,
                params,
                mass,
                report.dt,
                (coupling, solid),
                counters,
            );
        }
        report
    }
}

impl Wcsph {
    /// Chooses the number of substeps for a frame: a CFL limit on sound and
    /// particle speed, a viscous limit and the extra forces' frequency.
    pub fn plan_frame(
        &self,
        particles: &Particles,
        params: &Params,
        frame_dt: f32,
        omega: f32,
    ) -> FrameReport {
        let h = params.support_radius;
        let v_max = passes::max_speed(particles, params);
        let mut dt = params.wcsph.cfl * h / (params.sound_speed() + v_max);
        if params.viscosity > 0.0 {
            let nu = params.viscosity / params.rest_density;
            dt = dt.min(0.125 * h * h / nu);
        }
        if omega > 0.0 {
            // Semi-implicit Euler is stable for ω dt < 2; keep a margin of 2.
            dt = dt.min(1.0 / omega);
        }
        passes::plan_substeps(frame_dt, dt, params.time_stepping.max_substeps)
    }

    /// One substep of length `dt`: the stages below, in order, timed, with
    /// `coupling`'s forces and, last, the push out of the solid.
    pub fn substep(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        mass: f32,
        dt: f32,
        (coupling, solid): (&mut dyn Coupling, Option<&Solid>),
        counters: &mut Counters,
    ) {
        if counters.count_substep(particles.len()) == 0 {
            return;
        }
        let t = Instant::now();
        self.neighbour_stage(particles, params);
        let t = counters.lap("grid", t);
        self.density_stage(particles, params, mass);
        let t = counters.lap("density", t);
        self.force_stage(params, mass);
        let t = counters.lap("forces", t);
        coupling.add_accelerations(particles, mass, &mut self.acc);
        let t = counters.lap("springs", t);
        self.integrate_stage(particles, params, dt);
        let t = counters.lap("integrate", t);
        passes::walls_and_guard(particles, params, counters);
        if let Some(solid) = solid {
            counters.touched += passes::push_out_of_solid(particles, solid, params);
        }
        counters.lap("walls", t);
    }

    /// Stage 1: sorts the particles into the grid and copies them into cell
    /// order. (The stages are public so benchmarks time what `substep` runs.)
    pub fn neighbour_stage(&mut self, particles: &Particles, params: &Params) {
        self.grid.build(
            &particles.pos,
            params.tank.width,
            params.tank.height,
            params.support_radius,
        );
        self.gather_sorted(particles);
    }

    /// Stage 2: density and pressure, eqs. (2)-(3), written back to `particles`.
    /// Needs [`Self::neighbour_stage`] first.
    pub fn density_stage(&mut self, particles: &mut Particles, params: &Params, mass: f32) {
        let kern = Kernels::new(params.support_radius, params.kernel_norm);
        if params.wcsph.wall_compensation {
            self.walls
                .update(&kern, mass, params.particle_spacing, params.rest_density);
        }
        self.compute_density(params, &kern, mass);
        let (grid, srho, sp) = (&self.grid, &self.srho, &self.sp);
        particles
            .density
            .par_iter_mut()
            .zip(particles.pressure.par_iter_mut())
            .enumerate()
            .for_each(|(i, (rho, p))| {
                let k = grid.rank[i] as usize;
                *rho = srho[k];
                *p = sp[k];
            });
    }

    /// The accelerations of the last force stage (and extra forces), by
    /// particle index [m/s²].
    pub fn accelerations(&self) -> &[Vec2] {
        &self.acc
    }

    /// Stage 3: pressure, viscosity and gravity, eqs. (4)-(5), into the
    /// acceleration buffer the extra forces add to. Needs the density stage.
    pub fn force_stage(&mut self, params: &Params, mass: f32) {
        let kern = Kernels::new(params.support_radius, params.kernel_norm);
        self.compute_forces(params, &kern, mass);
        let n = self.grid.order.len();
        self.acc.resize(n, Vec2::ZERO);
        let (grid, sacc) = (&self.grid, &self.sacc);
        self.acc
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, a)| *a = sacc[grid.rank[i] as usize]);
    }

    fn gather_sorted(&mut self, particles: &Particles) {
        let n = particles.len();
        let padded = n + LANES;
        for v in [
            &mut self.sx,
            &mut self.sy,
            &mut self.svx,
            &mut self.svy,
            &mut self.srho,
            &mut self.sp,
            &mut self.sinv_rho,
        ] {
            v.resize(padded, 0.0);
        }
        let order = &self.grid.order;
        let (pos, vel) = (&particles.pos, &particles.vel);
        self.sx[..n]
            .par_iter_mut()
            .zip(self.sy[..n].par_iter_mut())
            .zip(
                self.svx[..n]
                    .par_iter_mut()
                    .zip(self.svy[..n].par_iter_mut()),
            )
            .enumerate()
            .with_min_len(2048)
            .for_each(|(k, ((x, y), (vx, vy)))| {
                let i = order[k] as usize;
                *x = pos[i].x;
                *y = pos[i].y;
                *vx = vel[i].x;
                *vy = vel[i].y;
            });
    }

    /// Eqs. (2) and (3) in cell order.
    fn compute_density(&mut self, params: &Params, kern: &Kernels, mass: f32) {
        let n = self.grid.order.len();
        let grid = &self.grid;
        let (sx, sy) = (&self.sx, &self.sy);
        let h2 = kern.h2;
        let scale = mass * kern.poly6_coef;
        let rows = split_rows(&mut self.srho[..n], grid);
        rows.into_par_iter()
            .enumerate()
            .for_each_init(Candidates::default, |cand, (row, out)| {
                let row_start = grid.cell_start[row * grid.nx] as usize;
                for c in row * grid.nx..(row + 1) * grid.nx {
                    let members = grid.cell_start[c] as usize..grid.cell_start[c + 1] as usize;
                    if members.is_empty() {
                        continue;
                    }
                    cand.gather(grid, c as u32, &[sx, sy]);
                    let [cx, cy] = [&cand.cols[0], &cand.cols[1]];
                    for i in members {
                        let (xi, yi) = (sx[i], sy[i]);
                        let mut acc = [0.0f32; LANES];
                        for (xs, ys) in cx.chunks_exact(LANES).zip(cy.chunks_exact(LANES)) {
                            for l in 0..LANES {
                                let dx = xi - xs[l];
                                let dy = yi - ys[l];
                                let w = h2 - (dx * dx + dy * dy);
                                let w = if w > 0.0 { w } else { 0.0 };
                                acc[l] += w * w * w; // eq. (6)
                            }
                        }
                        out[i - row_start] = scale * lane_sum(&acc); // eq. (2)
                    }
                }
            });
        let (k, rho0, clamp) = (
            params.wcsph.pressure_stiffness,
            params.rest_density,
            params.wcsph.clamp_negative_pressure,
        );
        let walls = params.wcsph.wall_compensation.then_some(&self.walls);
        let (w, h) = (params.tank.width, params.tank.height);
        self.sp[..n]
            .par_iter_mut()
            .zip(self.sinv_rho[..n].par_iter_mut())
            .zip(self.srho[..n].par_iter_mut())
            .enumerate()
            .for_each(|(i, ((p, inv), rho))| {
                if let Some(walls) = walls {
                    *rho += walls.density(sx[i], sy[i], w, h);
                }
                let rho = *rho;
                let pressure = k * (rho - rho0); // eq. (3)
                *p = if clamp { pressure.max(0.0) } else { pressure };
                *inv = 1.0 / rho;
            });
    }

    /// Eqs. (4) and (5) plus gravity, as accelerations in cell order.
    fn compute_forces(&mut self, params: &Params, kern: &Kernels, mass: f32) {
        let n = self.grid.order.len();
        self.sacc.resize(n, Vec2::ZERO);
        let grid = &self.grid;
        let (sx, sy, svx, svy, sp, sinv) = (
            &self.sx,
            &self.sy,
            &self.svx,
            &self.svy,
            &self.sp,
            &self.sinv_rho,
        );
        let (h, h2) = (kern.h, kern.h2);
        let r_min = 1e-6 * h;
        // With p_j + sign * p_i this is the symmetric (+1) or difference (-1) form.
        let sign = match params.wcsph.pressure_form {
            PressureForm::Symmetric => 1.0,
            PressureForm::Difference => -1.0,
        };
        // The signs of eq. (7) and of r_ij are folded into the use of r_i - r_j
        // below; the printed 1/2 is dropped (see `PressureForm`).
        let press_scale = mass * kern.spiky_coef;
        let visc_scale = params.viscosity * mass * kern.visc_coef;
        let gravity = params.gravity;
        let walls = params.wcsph.wall_compensation.then_some(&self.walls);
        let (w, th) = (params.tank.width, params.tank.height);
        let rows = split_rows(&mut self.sacc[..n], grid);
        rows.into_par_iter()
            .enumerate()
            .for_each_init(Candidates::default, |cand, (row, out)| {
                let row_start = grid.cell_start[row * grid.nx] as usize;
                for c in row * grid.nx..(row + 1) * grid.nx {
                    let members = grid.cell_start[c] as usize..grid.cell_start[c + 1] as usize;
                    if members.is_empty() {
                        continue;
                    }
                    cand.gather(grid, c as u32, &[sx, sy, svx, svy, sp, sinv]);
                    let [cx, cy, cvx, cvy, cp, cinv] = &cand.cols;
                    for i in members {
                        let (xi, yi, vxi, vyi) = (sx[i], sy[i], svx[i], svy[i]);
                        let pi = sign * sp[i];
                        let mut fpx = [0.0f32; LANES];
                        let mut fpy = [0.0f32; LANES];
                        let mut fvx = [0.0f32; LANES];
                        let mut fvy = [0.0f32; LANES];
                        let chunks = cx
                            .chunks_exact(LANES)
                            .zip(cy.chunks_exact(LANES))
                            .zip(cvx.chunks_exact(LANES).zip(cvy.chunks_exact(LANES)))
                            .zip(cp.chunks_exact(LANES).zip(cinv.chunks_exact(LANES)));
                        for (((xs, ys), (vxs, vys)), (ps, invs)) in chunks {
                            for l in 0..LANES {
                                let dx = xi - xs[l];
                                let dy = yi - ys[l];
                                let r2 = dx * dx + dy * dy;
                                let r = r2.sqrt();
                                let t = if r2 < h2 { h - r } else { 0.0 };
                                let inv_r = 1.0 / r.max(r_min);
                                // eq. (4): m (p_j ± p_i) / ρ_j |∇W| along r_i - r_j.
                                let press = (ps[l] + pi) * invs[l] * t * t * inv_r;
                                fpx[l] += press * dx;
                                fpy[l] += press * dy;
                                // eq. (5): μ m (v_j - v_i) / ρ_j ∇²W.
                                let visc = invs[l] * t;
                                fvx[l] += visc * (vxs[l] - vxi);
                                fvy[l] += visc * (vys[l] - vyi);
                            }
                        }
                        let mut f = Vec2::new(lane_sum(&fpx), lane_sum(&fpy)) * press_scale
                            + Vec2::new(lane_sum(&fvx), lane_sum(&fvy)) * visc_scale;
                        if let Some(walls) = walls {
                            f += Vec2::from(walls.push(xi, yi, w, th, sp[i]));
                        }
                        out[i - row_start] = f * sinv[i] + gravity;
                    }
                }
            });
    }

    /// Stage 5 (after the extra forces): semi-implicit Euler with depth
    /// damping (section 2.5.2) over `dt`. Needs the force stage.
    pub fn integrate_stage(&mut self, particles: &mut Particles, params: &Params, dt: f32) {
        let damping = params.depth_damping;
        if damping.enabled {
            self.surface.measure(&self.grid);
        }
        let grid = &self.grid;
        let surface = &self.surface;
        let acc = &self.acc;
        particles
            .vel
            .par_iter_mut()
            .zip(particles.pos.par_iter_mut())
            .enumerate()
            .with_min_len(2048)
            .for_each(|(i, (v, x))| {
                *v += acc[i] * dt;
                if damping.enabled {
                    let depth = surface.depth(grid, grid.cell_of[i], x.y);
                    *v *= passes::damping_factor(&damping, depth, dt);
                }
                *x += *v * dt;
            });
    }
}

/// The candidate neighbours of one cell, copied into contiguous columns
/// padded to a whole number of lanes. Padding sits far outside any support
/// radius with zero pressure and inverse density, so it contributes nothing.
#[derive(Default)]
struct Candidates {
    cols: [Vec<f32>; 6],
}

/// Coordinate given to padding lanes [m]: far, but its square stays finite.
const FAR: f32 = 1.0e18;

impl Candidates {
    fn gather(&mut self, grid: &Grid, cell: u32, sources: &[&Vec<f32>]) {
        let ranges = grid.neighbour_ranges(cell);
        let len: usize = ranges.iter().map(|r| r.len()).sum();
        let padded = len.next_multiple_of(LANES);
        for (col, src) in self.cols.iter_mut().zip(sources) {
            col.clear();
            for r in &ranges {
                col.extend_from_slice(&src[r.clone()]);
            }
        }
        for (k, col) in self.cols.iter_mut().take(sources.len()).enumerate() {
            col.resize(padded, if k < 2 { FAR } else { 0.0 });
        }
    }
}

/// Splits a slice in cell order into one slice per grid row.
fn split_rows<'a, T>(mut rest: &'a mut [T], grid: &Grid) -> Vec<&'a mut [T]> {
    let mut rows = Vec::with_capacity(grid.ny);
    for row in 0..grid.ny {
        let len = (grid.cell_start[(row + 1) * grid.nx] - grid.cell_start[row * grid.nx]) as usize;
        let (head, tail) = rest.split_at_mut(len);
        rows.push(head);
        rest = tail;
    }
    rows
}

/// Sums the lanes in a fixed order, for determinism.
#[inline]
fn lane_sum(a: &[f32; LANES]) -> f32 {
    ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7]))
}
