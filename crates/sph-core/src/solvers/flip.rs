//! FLIP (fluid-implicit-particle): particles carry velocity and colour; each
//! substep moves their velocities to a MAC grid, makes the grid velocity
//! divergence-free by solving the pressure Poisson equation to a tolerance
//! (`poisson.rs`), and moves the change back to the particles.
//!
//! The time step follows the flow: a substep moves no particle more than
//! `flip.cfl` cells, so a tank at rest takes one substep a frame. Two passes
//! keep the particles evenly spread, which a grid alone does not see:
//! drift compensation, a second solve on the same matrix, moves particles
//! (positions only, no energy) out of cells holding more than at rest and into
//! underfull cells inside the water; separation pushes apart particles closer
//! than their spacing. A coupling's forces (the springs) are sub-cycled for
//! its particles inside each substep ([`passes::SubCycle`]).
//!
//! Every pass is a gather that writes only its own slot (a grid row, a
//! particle), so the result is the same bit for bit for any number of threads.

use glam::Vec2;
use rayon::prelude::*;
use std::ops::Range;
use std::time::Instant;

use super::poisson::{Poisson, SolveReport, Workspace};
use crate::counters::Counters;
use crate::grid::Grid;
use crate::lanes::{self, LANES, Lanes};
use crate::method::{Control, Coupling, FrameReport, Method};
use crate::params::Params;
use crate::particles::Particles;
use crate::passes::{self, Surface};
use crate::solid::Solid;
use crate::windows::{Candidates, Group, Visit, for_each_group, for_each_window};
use wide::{CmpGt, CmpLe, CmpLt, f32x4};

/// Most excess density (as a fraction of rest) drift compensation answers at
/// once, so a body spawned into water spreads out over a few substeps.
const MAX_EXCESS: f32 = 0.5;

/// Underfull cells inside the water contract only below this fraction
/// under their rest count.
const CONTRACT_DEAD_BAND: f32 = 0.03;

/// Coefficient of a face a moving solid closes, against 1 for an open one,
/// in the pressure matrix only (the face itself keeps the solid's velocity),
/// where the water behind it has no way to the air. Such a pocket (between
/// arm and body, between legs on the floor) would make a pressure problem
/// with no air, singular and, as the shadow squeezes it, without a solution;
/// the weak tie to zero pressure keeps it solvable. Water open to the air
/// gets closed faces (0): a tie there would let the hydrostatic pressure
/// push a current into the shadow (0.5 mm/s at 25 cm depth, which carried a
/// jelly body 8 mm towards a still block in 10 s).
const SOLID_LEAK: f32 = 1e-3;

/// Largest phase [rad] a coupling's fastest mode may turn through in one
/// substep. A coupling's forces are sub-cycled ([`passes::SubCycle`]), but
/// they meet the pressure solve once a substep, and that meeting feeds
/// energy into a jelly body pressed against water when the substep is long
/// against its springs' period. At 60 Hz links (bound 4 ω₀ with eight links
/// a particle) a neutral body beside the water rose 12 cm and the pool
/// stirred at 5 cm/s with one substep a frame (25 rad); with two (12.6 rad)
/// it crept; with three (8.4 rad), and at every link frequency from 20 to
/// 240 Hz under this bound, it stayed at rest for 20 s.
const COUPLED_PHASE: f32 = 8.5;

/// What the tuning panel offers of FLIP.
pub const CONTROLS: &[Control] = &[
    Control {
        key: "sph.flip.flip_ratio",
        label: "FLIP ratio (less: more viscous)",
        range: (0.0, 1.0),
        value: |p| &mut p.flip.flip_ratio,
    },
    Control {
        key: "sph.flip.cfl",
        label: "cells a substep (less: finer, slower)",
        range: (0.5, 5.0),
        value: |p| &mut p.flip.cfl,
    },
];

/// Faces or cells one task of a pass over the whole grid takes.
const FACE_CHUNK: usize = 8192;

/// The rows one task of the transfer to the grid takes. Its cost is in
/// the particles, which may all lie in a few rows (water spread over the
/// floor): rayon cuts a range into about twice as many pieces as threads
/// and cuts further only pieces not yet begun, so without a cap one task
/// could hold all the water while the other threads sat idle.
const P2G_ROWS: usize = 4;

/// Copies the face velocities `vel` into `old` and adds `dv` to those of
/// faces with particle weight, in one parallel pass.
fn keep_and_accelerate(vel: &mut [f32], old: &mut Vec<f32>, weight: &[f32], dv: f32) {
    old.resize(vel.len(), 0.0);
    vel.par_chunks_mut(FACE_CHUNK)
        .zip(old.par_chunks_mut(FACE_CHUNK))
        .zip(weight.par_chunks(FACE_CHUNK))
        .for_each(|((vel, old), weight)| {
            for ((v, o), w) in vel.iter_mut().zip(old).zip(weight) {
                *o = *v;
                if *w > 0.0 {
                    *v += dv;
                }
            }
        });
}

/// The FLIP solver's scratch: the particle grid, the MAC grid and the
/// pressure of the last substep (the next solve's first guess).
#[derive(Debug, Default)]
pub struct Flip {
    /// Particles sorted into pressure cells.
    pub grid: Grid,
    surface: Surface,
    poisson: Poisson,
    /// What the pressure solve works in, and the drift solve, which runs on
    /// the same matrix beside it.
    pressure_work: Workspace,
    drift_work: Workspace,
    nx: usize,
    ny: usize,
    dx: f32,
    sx: Vec<f32>,
    sy: Vec<f32>,
    svx: Vec<f32>,
    svy: Vec<f32>,
    /// Density over rest density of each sorted particle (its material).
    srho: Vec<f32>,
    /// Each face's 1 / (density over rest), from the particles around it.
    cu: Vec<f32>,
    cv: Vec<f32>,
    /// x velocity on vertical faces, (nx + 1) x ny, and its P2G weight.
    u: Vec<f32>,
    wu: Vec<f32>,
    u_old: Vec<f32>,
    /// y velocity on horizontal faces, nx x (ny + 1), and its P2G weight.
    v: Vec<f32>,
    wv: Vec<f32>,
    v_old: Vec<f32>,
    /// Particle weight gathered at each cell centre (a particle count).
    fill: Vec<f32>,
    fluid: Vec<bool>,
    /// Cells whose centre lies inside a moving solid (this substep).
    solid_cell: Vec<bool>,
    /// Cells with a way to the air, and the flood's stack that finds them
    /// ([`Self::tie_pockets`]).
    open: Vec<bool>,
    flood: Vec<u32>,
    rhs: Vec<f32>,
    drift_rhs: Vec<f32>,
    /// Pressure times dt / ρ₀ [m²/s] per cell.
    phi: Vec<f32>,
    /// Potential of the drift displacement [m²] per cell, and the
    /// displacement on the faces [m].
    psi: Vec<f32>,
    du: Vec<f32>,
    dv: Vec<f32>,
    /// Each u face's velocity, its velocity before the projection and its
    /// drift, side by side (and v's): the transfer back samples all three at
    /// once, one load a corner. The transfer to the grid sums a face's
    /// velocity, weight and density in them first.
    u3: Vec<[f32; 4]>,
    v3: Vec<[f32; 4]>,
    /// Largest face speed after the last projection [m/s].
    grid_speed: f32,
    new_pos: Vec<Vec2>,
    new_vel: Vec<Vec2>,
    shift: Vec<Vec2>,
    /// The coupling's particles, sub-cycled after the transfer.
    coupled: passes::SubCycle,
}

impl Method for Flip {
    fn step_frame(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        frame_dt: f32,
        coupling: &mut dyn Coupling,
        solid: Option<&Solid>,
        counters: &mut Counters,
    ) -> FrameReport {
        passes::walls_and_guard(particles, params, counters);
        self.fit_grid(params);
        let omega = coupling.max_angular_frequency(params.particle_mass());
        let report = self.plan_frame(particles, params, frame_dt, omega);
        for k in 0..report.substeps {
            let last = k + 1 == report.substeps;
            self.substep(
                particles,
                params,
                report.dt,
                last,
                (coupling, solid),
                counters,
            );
        }
        report
    }

    fn cell_order(&self) -> Option<&[u32]> {
        Some(self.grid.order())
    }

    /// The next sort starts from the last order ([`Grid::build_cells_from_last_order`]),
    /// which follows the particles to their new indices.
    fn reordered(&mut self, remap: &[u32]) {
        self.grid.follow(remap);
    }
}

impl Flip {
    /// Square cells of about `flip.cell_size` spacings that tile the tank's
    /// width exactly; the top row may reach above the lid.
    fn fit_grid(&mut self, params: &Params) {
        let target = params.flip.cell_size * params.particle_spacing;
        let nx = ((params.tank.width / target).round() as usize).max(1);
        let dx = params.tank.width / nx as f32;
        let ny = ((params.tank.height / dx - 1e-3).ceil() as usize).max(1);
        if (nx, ny, dx) != (self.nx, self.ny, self.dx) {
            self.nx = nx;
            self.ny = ny;
            self.dx = dx;
            self.phi.clear();
            self.phi.resize(nx * ny, 0.0);
            self.psi.clear();
            self.psi.resize(nx * ny, 0.0);
        }
    }

    /// Substeps for a frame: no particle moves more than `flip.cfl` cells,
    /// counting what gravity adds over the frame, and a coupling whose
    /// fastest mode is `omega` [rad/s] turns at most [`COUPLED_PHASE`] in a
    /// substep.
    pub fn plan_frame(
        &self,
        particles: &Particles,
        params: &Params,
        frame_dt: f32,
        omega: f32,
    ) -> FrameReport {
        // The grid's speed of the last substep, where there is one: a few
        // particles of a splash outrun the flow, and moving them more than a
        // cell a substep does no harm, while the flow itself must not.
        let flow = if self.u.len() == (self.nx + 1) * self.ny && self.grid_speed > 0.0 {
            self.grid_speed.min(passes::max_speed(particles, params))
        } else {
            passes::max_speed(particles, params)
        };
        let v = flow + params.gravity.length() * frame_dt;
        let mut limit = if v > 0.0 {
            params.flip.cfl * self.dx / v
        } else {
            frame_dt
        };
        if omega > 0.0 {
            limit = limit.min(COUPLED_PHASE / omega);
        }
        passes::plan_substeps(frame_dt, limit, params.time_stepping.max_substeps)
    }

    /// One substep of `dt` seconds on the grid [`Self::fit_grid`] fitted, its
    /// stages timed; drift compensation and
    /// separation run in the `last` substep of a frame only (spreading
    /// particles is not a matter of the time step, and once a frame keeps
    /// them spread). A `solid` closes the faces it covers, with its own
    /// velocity on them, and pushes out the particles inside it.
    fn substep(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        dt: f32,
        last: bool,
        (coupling, solid): (&mut dyn Coupling, Option<&Solid>),
        counters: &mut Counters,
    ) {
        if counters.count_substep(particles.len()) == 0 {
            return;
        }
        let t = Instant::now();
        self.sort(particles, params);
        let t = counters.lap("grid", t);
        self.particles_to_grid();
        self.body_forces(params, dt);
        match solid {
            Some(solid) => self.close_solid_faces(solid),
            None => self.solid_cell.clear(),
        }
        let t = counters.lap("p2g", t);
        self.project(params, dt, last, counters);
        let t = counters.lap("pressure", t);
        self.grid_to_particles(particles, params, dt);
        let t = counters.lap("g2p", t);
        coupling.prepare(particles);
        if !coupling.coupled().is_empty() {
            // The coupled particles' move over again, under the coupling's
            // forces: from where the transfer started them (it moved every
            // particle by its new velocity over dt, after the drift shift),
            // with that velocity.
            let (coupling, sub) = (&*coupling, &mut self.coupled);
            sub.gather(coupling, particles);
            for (x, v) in sub.pos.iter_mut().zip(&sub.vel) {
                *x -= *v * dt;
            }
            sub.run(coupling, params.particle_mass(), dt);
            sub.scatter(coupling, particles);
        }
        let t = counters.lap("springs", t);
        if last {
            self.separate(particles, params);
        }
        let t = counters.lap("separation", t);
        passes::walls_and_guard(particles, params, counters);
        if let Some(solid) = solid {
            counters.touched += passes::push_out_of_solid(particles, solid, params);
        }
        counters.lap("walls", t);
    }

    /// Counting sort into pressure cells; positions, velocities and density
    /// ratios copied into cell order in one pass.
    fn sort(&mut self, particles: &Particles, params: &Params) {
        self.grid
            .build_cells_from_last_order(&particles.pos, self.nx, self.ny, self.dx);
        let n = particles.len();
        for v in [&mut self.sx, &mut self.sy, &mut self.svx, &mut self.svy] {
            v.resize(n, 0.0);
        }
        self.srho.resize(n, 1.0);
        let order = self.grid.order();
        let (pos, vel, kind) = (&particles.pos, &particles.vel, &particles.kind);
        self.sx
            .par_iter_mut()
            .zip(self.sy.par_iter_mut())
            .zip(self.svx.par_iter_mut().zip(self.svy.par_iter_mut()))
            .zip(self.srho.par_iter_mut())
            .enumerate()
            .with_min_len(4096)
            .for_each(|(k, (((x, y), (vx, vy)), rho))| {
                let i = order[k] as usize;
                *x = pos[i].x;
                *y = pos[i].y;
                *vx = vel[i].x;
                *vy = vel[i].y;
                *rho = params.material(kind[i]).density_ratio;
            });
    }

    /// Particle velocities to the faces (bilinear weights, normalised), and
    /// the particle weight at each cell centre. Each task gathers a band of
    /// [`P2G_ROWS`] rows.
    fn particles_to_grid(&mut self) {
        let (nx, ny) = (self.nx, self.ny);
        let inv = 1.0 / self.dx;
        self.u.resize((nx + 1) * ny, 0.0);
        self.wu.resize((nx + 1) * ny, 0.0);
        self.v.resize(nx * (ny + 1), 0.0);
        self.wv.resize(nx * (ny + 1), 0.0);
        self.fill.resize(nx * ny, 0.0);
        self.cu.resize((nx + 1) * ny, 1.0);
        self.cv.resize(nx * (ny + 1), 1.0);
        self.fluid.resize(nx * ny, false);
        let start = self.grid.cell_start();
        let (sx, sy, svx, svy, srho) = (&self.sx, &self.sy, &self.svx, &self.svy, &self.srho);
        let rows = P2G_ROWS;
        // u faces (x = i dx, y = (j + ½) dx) and cell centres share the
        // vertical weights; a row of cells is fluid where it holds a
        // particle. A task takes a band of rows and each particle that
        // reaches it once, adding to both rows of its stencil that lie in the
        // band: each face still sums its particles in sorted order.
        // A face's three sums (velocity, weight, density) side by side, one
        // vector added for all three (the same operations as three sums).
        self.u3.resize((nx + 1) * ny, [0.0; 4]);
        self.v3.resize(nx * (ny + 1), [0.0; 4]);
        let u_faces = rows * (nx + 1);
        self.u
            .par_chunks_mut(u_faces)
            .zip(self.wu.par_chunks_mut(u_faces))
            .zip(
                self.fill
                    .par_chunks_mut(rows * nx)
                    .zip(self.cu.par_chunks_mut(u_faces))
                    .zip(self.fluid.par_chunks_mut(rows * nx)),
            )
            .zip(self.u3.par_chunks_mut(u_faces))
            .enumerate()
            .with_max_len(1)
            .for_each(|(band, (((u, wu), ((fill, cu), fluid)), sums))| {
                let r0 = band * rows;
                let starts = &start[r0 * nx..=r0 * nx + fluid.len()];
                for (f, s) in fluid.iter_mut().zip(starts.windows(2)) {
                    *f = s[1] > s[0];
                }
                sums.fill([0.0; 4]);
                fill.fill(0.0);
                let (r0, r1) = (r0 as isize, (r0 + fluid.len() / nx) as isize);
                for k in row_span(start, nx, ny, r0 - 1, r1) {
                    let fy = sy[k] * inv - 0.5;
                    let j0 = fy.floor();
                    let ty = fy - j0;
                    let j0 = j0 as isize;
                    let (i0, tx) = split(sx[k] * inv, nx - 1);
                    let fx = sx[k] * inv - 0.5;
                    let c0 = fx.floor();
                    let tc = fx - c0;
                    let c0 = c0 as isize;
                    let carried = f32x4::from([svx[k], 1.0, srho[k], 0.0]);
                    for (j, wy) in [(j0, 1.0 - ty), (j0 + 1, ty)] {
                        if j < r0 || j >= r1 {
                            continue;
                        }
                        let at = (j - r0) as usize;
                        let (face, cell) = (at * (nx + 1) + i0, at * nx);
                        add_weighted(&mut sums[face], (1.0 - tx) * wy, carried);
                        add_weighted(&mut sums[face + 1], tx * wy, carried);
                        // The weight a wall row or column would get folds
                        // back onto the border, so cells at walls count as
                        // full.
                        let wf = if (j == 0 && j0 == -1) || (j == ny as isize - 1 && j0 == j) {
                            1.0
                        } else {
                            wy
                        };
                        for (c, w) in [(c0, 1.0 - tc), (c0 + 1, tc)] {
                            let c = c.clamp(0, nx as isize - 1) as usize;
                            fill[cell + c] += w * wf;
                        }
                    }
                }
                normalise(sums, u, cu, wu);
            });
        // v faces (x = (i + ½) dx, y = j dx), ny + 1 rows, in bands as above.
        self.v
            .par_chunks_mut(rows * nx)
            .zip(
                self.wv
                    .par_chunks_mut(rows * nx)
                    .zip(self.cv.par_chunks_mut(rows * nx)),
            )
            .zip(self.v3.par_chunks_mut(rows * nx))
            .enumerate()
            .with_max_len(1)
            .for_each(|(band, ((v, (wv, cv)), sums))| {
                sums.fill([0.0; 4]);
                let r0 = (band * rows) as isize;
                let r1 = r0 + (v.len() / nx) as isize;
                for k in row_span(start, nx, ny, r0 - 1, r1 - 1) {
                    let (j0, ty) = split(sy[k] * inv, ny - 1);
                    let j0 = j0 as isize;
                    let fx = sx[k] * inv - 0.5;
                    let i0 = fx.floor();
                    let tx = fx - i0;
                    let i0 = i0 as isize;
                    let carried = f32x4::from([svy[k], 1.0, srho[k], 0.0]);
                    for (j, wy) in [(j0, 1.0 - ty), (j0 + 1, ty)] {
                        if j < r0 || j >= r1 {
                            continue;
                        }
                        let row = (j - r0) as usize * nx;
                        for (i, w) in [(i0, 1.0 - tx), (i0 + 1, tx)] {
                            if (0..nx as isize).contains(&i) {
                                add_weighted(&mut sums[row + i as usize], w * wy, carried);
                            }
                        }
                    }
                }
                normalise(sums, v, cv, wv);
            });
    }

    /// Keeps the transferred velocities for the FLIP update, adds gravity,
    /// and closes the side walls and the floor (the lid is left to the
    /// particles' wall pass, see [`Poisson::setup`]).
    fn body_forces(&mut self, params: &Params, dt: f32) {
        let (nx, ny) = (self.nx, self.ny);
        let g = params.gravity * dt;
        keep_and_accelerate(&mut self.u, &mut self.u_old, &self.wu, g.x);
        keep_and_accelerate(&mut self.v, &mut self.v_old, &self.wv, g.y);
        for j in 0..ny {
            self.u[j * (nx + 1)] = 0.0;
            self.u[j * (nx + 1) + nx] = 0.0;
        }
        self.v[..nx].fill(0.0);
    }

    /// Makes the cells whose centre lies inside `solid` walls that move: no
    /// fluid there, and each face next to one closed, with the solid's
    /// velocity across it; the faces of pockets of water the solid shuts
    /// off from the air are all but closed instead ([`SOLID_LEAK`]).
    fn close_solid_faces(&mut self, solid: &Solid) {
        let (nx, ny, dx) = (self.nx, self.ny, self.dx);
        self.solid_cell.clear();
        self.solid_cell.extend((0..nx * ny).map(|c| {
            let centre = Vec2::new((c % nx) as f32 + 0.5, (c / nx) as f32 + 0.5) * dx;
            solid.distance(centre).is_some_and(|d| d < 0.0)
        }));
        let inside = &self.solid_cell;
        for (f, is_fluid) in self.fluid.iter_mut().enumerate() {
            *is_fluid &= !inside[f];
        }
        for j in 0..ny {
            for i in 1..nx {
                if inside[j * nx + i - 1] || inside[j * nx + i] {
                    let face = Vec2::new(i as f32, j as f32 + 0.5) * dx;
                    self.u[j * (nx + 1) + i] = solid.velocity(face).x;
                    self.cu[j * (nx + 1) + i] = 0.0;
                }
            }
        }
        for j in 1..=ny {
            for i in 0..nx {
                let above = j < ny && inside[j * nx + i];
                if above || inside[(j - 1) * nx + i] {
                    let face = Vec2::new(i as f32 + 0.5, j as f32) * dx;
                    self.v[j * nx + i] = solid.velocity(face).y;
                    self.cv[j * nx + i] = 0.0;
                }
            }
        }
        self.tie_pockets();
    }

    /// Finds the fluid cells with no way to the air through open faces
    /// (flooding from the air cells and the open top), and gives the faces
    /// between such a pocket and the solid [`SOLID_LEAK`].
    fn tie_pockets(&mut self) {
        let (nx, ny) = (self.nx, self.ny);
        let (fluid, solid) = (&self.fluid, &self.solid_cell);
        let open = &mut self.open;
        open.clear();
        open.resize(nx * ny, false);
        let stack = &mut self.flood;
        stack.clear();
        for c in 0..nx * ny {
            let air = !fluid[c] && !solid[c];
            let top = c / nx == ny - 1 && fluid[c] && self.cv[ny * nx + c % nx] > 0.0;
            if air || top {
                open[c] = true;
                stack.push(c as u32);
            }
        }
        // Neighbours of cell c through faces whose coefficient is not 0.
        let (cu, cv) = (&self.cu, &self.cv);
        while let Some(c) = stack.pop() {
            let c = c as usize;
            let (i, j) = (c % nx, c / nx);
            let steps = [
                (i > 0).then(|| (c - 1, cu[j * (nx + 1) + i])),
                (i + 1 < nx).then(|| (c + 1, cu[j * (nx + 1) + i + 1])),
                (j > 0).then(|| (c - nx, cv[j * nx + i])),
                (j + 1 < ny).then(|| (c + nx, cv[(j + 1) * nx + i])),
            ];
            for (n, coefficient) in steps.into_iter().flatten() {
                if coefficient > 0.0 && fluid[n] && !open[n] {
                    open[n] = true;
                    stack.push(n as u32);
                }
            }
        }
        for j in 0..ny {
            for i in 0..nx {
                let c = j * nx + i;
                if !fluid[c] || open[c] {
                    continue;
                }
                if i > 0 && solid[c - 1] {
                    self.cu[j * (nx + 1) + i] = SOLID_LEAK;
                }
                if i + 1 < nx && solid[c + 1] {
                    self.cu[j * (nx + 1) + i + 1] = SOLID_LEAK;
                }
                if j > 0 && solid[c - nx] {
                    self.cv[j * nx + i] = SOLID_LEAK;
                }
                if j + 1 < ny && solid[c + nx] {
                    self.cv[(j + 1) * nx + i] = SOLID_LEAK;
                }
            }
        }
    }

    /// The pressure projection: solve for the pressure that makes every
    /// fluid cell's outflow zero and subtract its gradient from the face
    /// velocities; then, in the `last` substep of a frame, the drift solve
    /// (position only; evening out the particles is not a matter of the time
    /// step, so once a frame does, as for separation).
    fn project(&mut self, params: &Params, dt: f32, last: bool, counters: &mut Counters) {
        let (nx, ny, dx) = (self.nx, self.ny, self.dx);
        self.rhs.resize(nx * ny, 0.0);
        {
            let (u, v, fluid) = (&self.u, &self.v, &self.fluid);
            self.rhs
                .par_chunks_mut(nx)
                .enumerate()
                .for_each(|(j, row)| {
                    for (i, b) in row.iter_mut().enumerate() {
                        let c = j * nx + i;
                        *b = if fluid[c] {
                            let outflow = u[j * (nx + 1) + i + 1] - u[j * (nx + 1) + i]
                                + v[(j + 1) * nx + i]
                                - v[j * nx + i];
                            -dx * outflow
                        } else {
                            0.0
                        };
                    }
                });
        }
        self.poisson.setup(nx, ny, &self.fluid, &self.cu, &self.cv);
        self.no_drift();
        let drift = last && self.drift_rhs(params);
        let pressure_limits = (
            params.flip.pressure_tolerance * dx * dx / dt,
            params.flip.max_iterations,
        );
        let drift_limits = (
            params.flip.pressure_tolerance * dx * dx,
            params.flip.max_iterations,
        );
        let faces = Faces {
            cu: &self.cu,
            cv: &self.cv,
            fluid: &self.fluid,
            solid: &self.solid_cell,
            nx,
            ny,
            dx,
        };
        // The two solves share the matrix and nothing else. With both to do
        // they run side by side, one thread each; a single solve runs on a
        // team of every thread (see `Workspace::set_team`).
        let (poisson, rhs, phi) = (&self.poisson, &self.rhs, &mut self.phi);
        let (u, v) = (&mut self.u, &mut self.v);
        let (pressure_work, drift_work) = (&mut self.pressure_work, &mut self.drift_work);
        let (drift_rhs, psi) = (&self.drift_rhs, &mut self.psi);
        let (du, dv) = (&mut self.du, &mut self.dv);
        // (Side by side beat the two solves one after the other, each on a
        // team, by 1.6x at 50,000 particles settled, and by 12% in the dam
        // break's flow once they shared the matrix.)
        let (pressure, drifted) = if drift {
            pressure_work.set_team(1);
            rayon::join(
                || faces.project(poisson, pressure_work, rhs, phi, (u, v), pressure_limits),
                || {
                    let faces_out = (&mut du[..], &mut dv[..]);
                    Some(faces.project(
                        poisson,
                        drift_work,
                        drift_rhs,
                        psi,
                        faces_out,
                        drift_limits,
                    ))
                },
            )
        } else {
            pressure_work.set_team(rayon::current_num_threads());
            (
                faces.project(poisson, pressure_work, rhs, phi, (u, v), pressure_limits),
                None,
            )
        };
        let ((pressure, (u_max, v_max)), drifted) = (pressure, drifted.map(|d| d.0));
        for report in std::iter::once(pressure).chain(drifted) {
            counters.pressure_iterations += report.iterations as u64;
            counters.pressure_unconverged += !report.converged as u64;
        }
        self.grid_speed = u_max.hypot(v_max);
    }

    /// Zero displacement (substeps before a frame's last).
    fn no_drift(&mut self) {
        let (nx, ny) = (self.nx, self.ny);
        self.du.clear();
        self.du.resize((nx + 1) * ny, 0.0);
        self.dv.clear();
        self.dv.resize(nx * (ny + 1), 0.0);
    }

    /// Drift compensation: the displacement field, a gradient on the faces,
    /// that moves the particles of each cell toward its rest count; overfull
    /// cells expand, underfull cells contract only inside the water, where
    /// every neighbour is water too (surface cells are partly empty at rest).
    /// It moves positions only, so it adds no energy to the flow.
    /// This fills its right-hand side and says whether there is anything to
    /// solve; [`Self::project`] solves it beside the pressure.
    fn drift_rhs(&mut self, params: &Params) -> bool {
        let (nx, ny, dx) = (self.nx, self.ny, self.dx);
        let kappa = params.flip.drift_compensation;
        if kappa <= 0.0 {
            return false;
        }
        let rest_fill = (dx / params.particle_spacing).powi(2);
        {
            let (fill, fluid) = (&self.fill, &self.fluid);
            // Outward displacement flux [m] times dx, of a cell whose fill is
            // `fill`: contraction answers only what lies beyond a dead band
            // (acting on both sides of rest at once makes neighbouring cells
            // trade particles for ever), and only in a cell `surrounded` by
            // water. Selects, not branches, so that the rows vectorise.
            let scale = dx * dx * kappa;
            let rule = |on: bool, fill: f32, surrounded: bool| {
                let excess = fill / rest_fill - 1.0;
                let excess = if excess >= 0.0 {
                    excess.min(MAX_EXCESS)
                } else if surrounded {
                    (excess + CONTRACT_DEAD_BAND).clamp(-MAX_EXCESS, 0.0)
                } else {
                    0.0
                };
                if on { scale * excess } else { 0.0 }
            };
            self.drift_rhs.resize(nx * ny, 0.0);
            self.drift_rhs
                .par_chunks_mut(nx)
                .enumerate()
                .for_each(|(j, row)| {
                    let (on, fill) = (&fluid[j * nx..][..nx], &fill[j * nx..][..nx]);
                    if j == 0 || j + 1 == ny || nx < 3 {
                        // Every cell of the row touches a wall.
                        for (b, (&on, &fill)) in row.iter_mut().zip(on.iter().zip(fill)) {
                            *b = rule(on, fill, false);
                        }
                        return;
                    }
                    row[0] = rule(on[0], fill[0], false);
                    row[nx - 1] = rule(on[nx - 1], fill[nx - 1], false);
                    // The cells between the walls, every slice cut to the
                    // loop's length first.
                    let m = nx - 2;
                    let (below, above) = (
                        &fluid[(j - 1) * nx + 1..][..m],
                        &fluid[(j + 1) * nx + 1..][..m],
                    );
                    let (left, right) = (&on[..m], &on[2..][..m]);
                    let (out, here, fill) = (&mut row[1..][..m], &on[1..][..m], &fill[1..][..m]);
                    for i in 0..m {
                        let surrounded = left[i] & right[i] & below[i] & above[i];
                        out[i] = rule(here[i], fill[i], surrounded);
                    }
                });
        }
        if self.drift_rhs.iter().all(|b| *b == 0.0) {
            // Every cell within its dead band (a tank at rest): no drift.
            self.psi.fill(0.0);
            return false;
        }
        true
    }

    /// New particle velocities (FLIP change blended with the PIC velocity),
    /// depth damping, and the move; density and pressure of each particle's
    /// cell written for the dumps.
    fn grid_to_particles(&mut self, particles: &mut Particles, params: &Params, dt: f32) {
        let (nx, ny, dx) = (self.nx, self.ny, self.dx);
        let inv = 1.0 / dx;
        let n = particles.len();
        let damping = params.depth_damping;
        if damping.enabled {
            self.surface.measure(&self.grid);
        }
        let alpha = params.flip.flip_ratio;
        self.new_pos.resize(n, Vec2::ZERO);
        self.new_vel.resize(n, Vec2::ZERO);
        interleave(&mut self.u3, [&self.u, &self.u_old, &self.du]);
        interleave(&mut self.v3, [&self.v, &self.v_old, &self.dv]);
        let (u3, v3) = (&self.u3, &self.v3);
        let (sx, sy, svx, svy) = (&self.sx, &self.sy, &self.svx, &self.svy);
        let (grid, surface) = (&self.grid, &self.surface);
        let damper = passes::Damper::new(&damping, dt);
        self.new_pos
            .par_iter_mut()
            .zip(self.new_vel.par_iter_mut())
            .enumerate()
            .with_min_len(2048)
            .for_each(|(k, (x_new, v_new))| {
                let (x, y) = (sx[k], sy[k]);
                let su = Stencil::new(nx + 1, ny, x * inv, y * inv - 0.5, false);
                let sv = Stencil::new(nx, ny + 1, x * inv - 0.5, y * inv, true);
                let [ux, ux_old, ddx, _] = su.sample3(u3, nx + 1);
                let [vy, vy_old, ddy, _] = sv.sample3(v3, nx);
                let (dux, dvy) = (ux - ux_old, vy - vy_old);
                let pic = Vec2::new(ux, vy);
                let flip = Vec2::new(svx[k] + dux, svy[k] + dvy);
                let mut vel = alpha * flip + (1.0 - alpha) * pic;
                if damping.enabled {
                    let depth = surface.depth(grid, grid.sorted_cell()[k], y);
                    vel *= damper.factor(depth);
                }
                *v_new = vel;
                *x_new = Vec2::new(x, y) + vel * dt + Vec2::new(ddx, ddy);
            });
        // Back in particle order, with each particle's density and pressure
        // from its cell, in one pass.
        let rank = self.grid.rank();
        let (new_pos, new_vel) = (&self.new_pos, &self.new_vel);
        let rest_fill = (dx / params.particle_spacing).powi(2);
        let (rho0, to_pressure) = (params.rest_density, params.rest_density / dt);
        let (fill, phi, cell_of) = (&self.fill, &self.phi, self.grid.cell_of());
        particles
            .pos
            .par_iter_mut()
            .zip(particles.vel.par_iter_mut())
            .zip(
                particles
                    .density
                    .par_iter_mut()
                    .zip(particles.pressure.par_iter_mut()),
            )
            .enumerate()
            .with_min_len(4096)
            .for_each(|(i, ((x, v), (rho, p)))| {
                let k = rank[i] as usize;
                *x = new_pos[k];
                *v = new_vel[k];
                let c = cell_of[i] as usize;
                *rho = rho0 * fill[c] / rest_fill;
                *p = phi[c] * to_pressure;
            });
    }

    /// Pushes apart pairs closer than the particle spacing, each by
    /// `flip.separation` of half the overlap. Candidates come from the cells
    /// of this substep's sort, which the move changed by at most `flip.cfl`.
    fn separate(&mut self, particles: &mut Particles, params: &Params) {
        let strength = params.flip.separation;
        if strength <= 0.0 {
            return;
        }
        let n = particles.len();
        let order = self.grid.order();
        let pos = &particles.pos;
        self.sx[..n]
            .par_iter_mut()
            .zip(self.sy[..n].par_iter_mut())
            .enumerate()
            .with_min_len(4096)
            .for_each(|(k, (x, y))| {
                let p = pos[order[k] as usize];
                *x = p.x;
                *y = p.y;
            });
        // A vector's worth past the last particle, so the loop below reads
        // whole vectors (the next sort trims it).
        for col in [&mut self.sx, &mut self.sy] {
            col.truncate(n);
            col.resize(n + LANES, 0.0);
        }
        let rule = Separation::new(params.particle_spacing, strength);
        self.shift.resize(n, Vec2::ZERO);
        let (sx, sy, grid) = (&self.sx, &self.sy, &self.grid);
        // The scalar path takes each particle through the reference, which
        // the vectors match to the bit.
        let scalar = crate::simd::selected() == crate::simd::Path::Scalar;
        self.shift
            .par_chunks_mut(SEPARATION_CHUNK)
            .enumerate()
            .for_each(|(chunk, out)| {
                let k0 = chunk * SEPARATION_CHUNK;
                let range = k0..k0 + out.len();
                // The particles of a cell four, two or one at a time, each
                // vector of candidates loaded once for all of them (inlined
                // into the walk, as WCSPH's loops are).
                for_each_group(
                    grid,
                    range,
                    #[inline(always)]
                    |runs, group| {
                        // A particle handed back goes through the reference,
                        // as every particle does on the scalar path.
                        let mut put = |first: usize, pushes: &[Option<Vec2>]| {
                            for (k, push) in (first..).zip(pushes) {
                                out[k - k0] =
                                    push.unwrap_or_else(|| rule.push_one(sx, sy, k, runs));
                            }
                        };
                        match group {
                            Group::Four(k) if scalar => put(k, &[None; 4]),
                            Group::Two(k) if scalar => put(k, &[None; 2]),
                            Group::One(k) if scalar => put(k, &[None]),
                            Group::Four(k) => put(k, &rule.push_lanes::<4>(sx, sy, k, runs)),
                            Group::Two(k) => put(k, &rule.push_lanes::<2>(sx, sy, k, runs)),
                            Group::One(k) => put(k, &rule.push_lanes::<1>(sx, sy, k, runs)),
                        }
                    },
                );
            });
        let (rank, shift) = (self.grid.rank(), &self.shift);
        particles
            .pos
            .par_iter_mut()
            .enumerate()
            .with_min_len(4096)
            .for_each(|(i, x)| *x += shift[rank[i] as usize]);
    }
}

/// Particles one task of the separation loop takes.
const SEPARATION_CHUNK: usize = 1024;

/// Particle separation's rule: two particles nearer than the spacing `r0`
/// are each pushed apart by half of `strength` times their overlap.
struct Separation {
    r0: f32,
    r0_2: f32,
    half: f32,
}

impl Separation {
    fn new(r0: f32, strength: f32) -> Self {
        Self {
            r0,
            r0_2: r0 * r0,
            half: 0.5 * strength,
        }
    }

    /// The push on sorted position `k` from the candidates `runs`, one
    /// candidate at a time: the reference, and the rule for coincident
    /// particles (parted along x, by sorted order).
    fn push_one(&self, sx: &[f32], sy: &[f32], k: usize, runs: &[Range<usize>; 3]) -> Vec2 {
        let (xi, yi) = (sx[k], sy[k]);
        let (mut px, mut py) = (0.0f32, 0.0f32);
        for j in runs.iter().cloned().flatten() {
            let dx = xi - sx[j];
            let dy = yi - sy[j];
            let r2 = dx * dx + dy * dy;
            if r2 < self.r0_2 && j != k {
                if r2 > 1e-12 * self.r0_2 {
                    let r = r2.sqrt();
                    let f = self.half * (self.r0 - r) / r;
                    px += f * dx;
                    py += f * dy;
                } else {
                    px += if k < j {
                        self.half * self.r0
                    } else {
                        -self.half * self.r0
                    };
                }
            }
        }
        Vec2::new(px, py)
    }

    /// [`Self::push_one`] for the `P` sorted positions from `first` (of one
    /// cell), a whole vector of candidates at a time ([`for_each_window`]),
    /// to the same bits: the same operations on each pair (a square root and
    /// a division, exact in every lane), and each particle's pushes of the
    /// pairs nearer than `r0` added in candidate order. `None` for a particle
    /// that a candidate other than itself coincides with (the caller then
    /// takes `push_one`). `sx` and `sy` are padded by [`LANES`] values.
    fn push_lanes<const P: usize>(
        &self,
        sx: &[f32],
        sy: &[f32],
        first: usize,
        runs: &[Range<usize>; 3],
    ) -> [Option<Vec2>; P] {
        let mut visit = SeparationVisit {
            y: sy,
            xi: std::array::from_fn(|q| Lanes::splat(sx[first + q])),
            yi: std::array::from_fn(|q| Lanes::splat(sy[first + q])),
            r0: Lanes::splat(self.r0),
            r0_2: Lanes::splat(self.r0_2),
            tiny: Lanes::splat(1e-12 * self.r0_2),
            half: Lanes::splat(self.half),
            push: [Vec2::ZERO; P],
            coincident: [0; P],
        };
        for_each_window(sx, runs, &mut visit);
        std::array::from_fn(|q| (visit.coincident[q] == 1).then_some(visit.push[q]))
    }
}

/// [`Separation::push_lanes`]'s loop over one vector of candidates, for `P`
/// particles.
struct SeparationVisit<'a, const P: usize> {
    y: &'a [f32],
    xi: [Lanes; P],
    yi: [Lanes; P],
    r0: Lanes,
    r0_2: Lanes,
    /// Squared distances at or below this are coincident.
    tiny: Lanes,
    half: Lanes,
    push: [Vec2; P],
    /// Candidates at each particle's own place: itself, and any other.
    coincident: [u32; P],
}

impl<const P: usize> Visit for SeparationVisit<'_, P> {
    #[inline(always)]
    fn visit<C: Candidates>(&mut self, at: C, xj: Lanes) {
        let yj = at.load(self.y);
        for q in 0..P {
            let dx = self.xi[q] - xj;
            let dy = self.yi[q] - yj;
            let r2 = dx * dx + dy * dy;
            self.coincident[q] += lanes::lane_mask(r2.simd_le(self.tiny)).count_ones();
            let mut near = lanes::lane_mask(r2.simd_lt(self.r0_2) & r2.simd_gt(self.tiny));
            if near == 0 {
                continue;
            }
            let r = r2.sqrt();
            let f = self.half * (self.r0 - r) / r;
            let (fx, fy) = ((f * dx).to_array(), (f * dy).to_array());
            let push = &mut self.push[q];
            while near != 0 {
                let l = near.trailing_zeros() as usize;
                push.x += fx[l];
                push.y += fy[l];
                near &= near - 1;
            }
        }
    }
}

/// `sum` += `weight` times the `carried` values (velocity, 1 for the
/// weight itself, density ratio): one product and one sum a lane, as three
/// separate sums would take.
#[inline(always)]
fn add_weighted(sum: &mut [f32; 4], weight: f32, carried: f32x4) {
    *sum = (f32x4::from(*sum) + f32x4::splat(weight) * carried).to_array();
}

/// A transfer's sums made averages: each face's velocity sum divided by its
/// weight into `vel`, the weight into `w`, and the coefficient, weight over
/// density sum, into `c` (1 where no particle reached the face).
fn normalise(sums: &[[f32; 4]], vel: &mut [f32], c: &mut [f32], w: &mut [f32]) {
    for (((&[s, weight, density, _], vel), c), w) in sums.iter().zip(vel).zip(c).zip(w) {
        (*vel, *w) = (s, weight);
        if weight > 0.0 {
            *vel /= weight;
            *c = weight / density;
        } else {
            *c = 1.0;
        }
    }
}

/// Sorted positions of the particles of cell rows `first..=last` (clamped to
/// the grid), from the counting sort's cell starts.
fn row_span(
    start: &[u32],
    nx: usize,
    ny: usize,
    first: isize,
    last: isize,
) -> std::ops::Range<usize> {
    let ny = ny as isize;
    let (a, b) = (first.clamp(0, ny), (last + 1).clamp(0, ny));
    start[a as usize * nx] as usize..start[b as usize * nx] as usize
}

/// Drops a non-finite solution (a non-finite velocity reached the solve):
/// this substep gets no correction, the next solve no warm start, and the
/// guard deals with the particles.
fn sanitize(x: &mut [f32]) {
    if !x.iter().all(|p| p.is_finite()) {
        x.fill(0.0);
    }
}

/// The face geometry of a projection: which cells hold fluid and each
/// face's coefficient (1 / density over rest).
struct Faces<'a> {
    cu: &'a [f32],
    cv: &'a [f32],
    fluid: &'a [bool],
    /// Cells inside a moving solid (empty without one): the faces next to
    /// them keep the solid's velocity.
    solid: &'a [bool],
    nx: usize,
    ny: usize,
    dx: f32,
}

impl Faces<'_> {
    /// Solves the matrix `poisson` was set up with, in `work`, for the
    /// potential `x` (warm-started) against `rhs`, to `(tolerance, max_iterations)`, counts
    /// the iterations, and subtracts the potential's gradient from `faces`;
    /// returns the solve's report and the faces' largest speeds after it.
    fn project(
        &self,
        poisson: &Poisson,
        work: &mut Workspace,
        rhs: &[f32],
        x: &mut [f32],
        faces: (&mut [f32], &mut [f32]),
        (tolerance, max_iterations): (f32, u32),
    ) -> (SolveReport, (f32, f32)) {
        let report = poisson.solve(work, rhs, x, tolerance, max_iterations);
        sanitize(x);
        (report, self.subtract_gradient(faces.0, faces.1, x))
    }

    /// Subtracts the gradient of the cell potential `phi` (zero outside the
    /// fluid and in the open air above the grid), over each face's density,
    /// from the faces next to fluid. Side walls and the floor keep their zero.
    /// Returns the largest |u| and |v| after it. One parallel pass over the
    /// rows, u's row j beside v's (v has one row more, the open top).
    fn subtract_gradient(&self, u: &mut [f32], v: &mut [f32], phi: &[f32]) -> (f32, f32) {
        let (nx, ny, fluid, cu, cv) = (self.nx, self.ny, self.fluid, self.cu, self.cv);
        let solid = |c: usize| self.solid.get(c).copied().unwrap_or(false);
        let inv = 1.0 / self.dx;
        let largest = |row: &[f32]| row.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        let u_rows = u
            .par_chunks_mut(nx + 1)
            .map(Some)
            .chain(rayon::iter::once(None));
        v.par_chunks_mut(nx)
            .zip(u_rows)
            .enumerate()
            .map(|(j, (v_row, u_row))| {
                let mut u_max = 0.0;
                if let Some(row) = u_row {
                    for i in 1..nx {
                        let (l, r) = (j * nx + i - 1, j * nx + i);
                        if (fluid[l] || fluid[r]) && !solid(l) && !solid(r) {
                            row[i] -= (phi[r] - phi[l]) * inv * cu[j * (nx + 1) + i];
                        }
                    }
                    u_max = largest(row);
                }
                if j > 0 {
                    for (i, v) in v_row.iter_mut().enumerate() {
                        let b = (j - 1) * nx + i;
                        let (fluid_t, phi_t, solid_t) = if j < ny {
                            (fluid[j * nx + i], phi[j * nx + i], solid(j * nx + i))
                        } else {
                            (false, 0.0, false)
                        };
                        if (fluid[b] || fluid_t) && !solid(b) && !solid_t {
                            *v -= (phi_t - phi[b]) * inv * cv[j * nx + i];
                        }
                    }
                }
                (u_max, largest(v_row))
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)))
    }
}

/// Integer part clamped to `0..=max` and the fraction in 0..=1, for
/// bilinear weights in a direction without out-of-range neighbours.
#[inline]
fn split(f: f32, max: usize) -> (usize, f32) {
    let i = (f.floor().max(0.0) as usize).min(max);
    (i, (f - i as f32).clamp(0.0, 1.0))
}

/// Bilinear sample of a face grid of width `w` and height `h` at grid
/// coordinates (fx, fy), as weights on two columns and two rows. Along the
/// face normal (`normal_is_y`: rows for v faces) the faces span the grid, so
/// the index is clamped; across it, a coordinate beyond the outer face centres
/// takes that face alone.
#[derive(Clone, Copy)]
struct Stencil {
    c0: usize,
    c1: usize,
    tx: f32,
    r0: usize,
    r1: usize,
    ty: f32,
}

impl Stencil {
    #[inline(always)]
    fn new(w: usize, h: usize, fx: f32, fy: f32, normal_is_y: bool) -> Self {
        let (c0, c1, tx, r0, r1, ty);
        if normal_is_y {
            let (j, t) = split(fy, h - 2);
            (r0, r1, ty) = (j, j + 1, t);
            (c0, c1, tx) = across(fx, w);
        } else {
            let (i, t) = split(fx, w - 2);
            (c0, c1, tx) = (i, i + 1, t);
            (r0, r1, ty) = across(fy, h);
        }
        Self {
            c0,
            c1,
            tx,
            r0,
            r1,
            ty,
        }
    }

    /// [`Self::sample`] of three interleaved fields at once ([`interleave`]),
    /// with the same operations on each, so the same bits.
    #[inline(always)]
    fn sample3(&self, f: &[[f32; 4]], w: usize) -> [f32; 4] {
        let (a, b) = (self.r0 * w, self.r1 * w);
        let at = |i: usize| f32x4::from(f[i]);
        let tx = f32x4::splat(self.tx);
        let low = at(a + self.c0) + tx * (at(a + self.c1) - at(a + self.c0));
        let high = at(b + self.c0) + tx * (at(b + self.c1) - at(b + self.c0));
        (low + f32x4::splat(self.ty) * (high - low)).to_array()
    }

    /// One field's bilinear sample: the reference for [`Self::sample3`].
    #[cfg(test)]
    fn sample(&self, f: &[f32], w: usize) -> f32 {
        let (a, b) = (self.r0 * w, self.r1 * w);
        let low = f[a + self.c0] + self.tx * (f[a + self.c1] - f[a + self.c0]);
        let high = f[b + self.c0] + self.tx * (f[b + self.c1] - f[b + self.c0]);
        low + self.ty * (high - low)
    }
}

/// `out[f]` = the three fields' values at `f` side by side (and a fourth
/// lane, 0), in one parallel pass.
fn interleave(out: &mut Vec<[f32; 4]>, [a, b, c]: [&[f32]; 3]) {
    out.resize(a.len(), [0.0; 4]);
    out.par_chunks_mut(FACE_CHUNK)
        .enumerate()
        .for_each(|(chunk, out)| {
            let at = chunk * FACE_CHUNK;
            for (f, o) in out.iter_mut().enumerate() {
                *o = [a[at + f], b[at + f], c[at + f], 0.0];
            }
        });
}

/// The two indices and the weight of the second along a direction of `n`
/// face centres at 0, 1, .., n - 1 (grid coordinates).
#[inline(always)]
fn across(f: f32, n: usize) -> (usize, usize, f32) {
    let i = f.floor();
    let t = f - i;
    let i = i as isize;
    if i < 0 {
        (0, 0, 0.0)
    } else if i as usize >= n - 1 {
        (n - 1, n - 1, 0.0)
    } else {
        (i as usize, i as usize + 1, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::uniform;

    /// Three interleaved fields sampled at once give each field's own sample
    /// to the bit, for stencils inside, on the border of and outside both
    /// face grids.
    #[test]
    fn three_fields_sampled_at_once_are_each_sampled_alone() {
        let (nx, ny) = (7, 5);
        let mut unit = uniform(0x2545_f491);
        for (w, h, normal_is_y) in [(nx + 1, ny, false), (nx, ny + 1, true)] {
            let fields: [Vec<f32>; 3] =
                std::array::from_fn(|_| (0..w * h).map(|_| unit() * 4.0 - 2.0).collect());
            let mut three = Vec::new();
            interleave(&mut three, [&fields[0], &fields[1], &fields[2]]);
            for _ in 0..500 {
                let (fx, fy) = (unit() * (w + 2) as f32 - 1.5, unit() * (h + 2) as f32 - 1.5);
                let s = Stencil::new(w, h, fx, fy, normal_is_y);
                let got = s.sample3(&three, w);
                for (f, field) in fields.iter().enumerate() {
                    let want = s.sample(field, w);
                    assert_eq!(
                        got[f].to_bits(),
                        want.to_bits(),
                        "field {f} at ({fx}, {fy})"
                    );
                }
            }
        }
    }

    /// The vectorised separation pushes as the one-candidate-at-a-time
    /// reference does, to the bit, over runs of every length against a
    /// vector, one particle or four at a time, and hands a particle with a
    /// coincident neighbour back to the reference.
    #[test]
    fn separation_in_vectors_is_the_reference() {
        let (r0, strength) = (0.01f32, 0.3);
        let rule = Separation::new(r0, strength);
        let mut unit = uniform(0x9e37_79b9);
        let n = 120;
        let mut sx: Vec<f32> = (0..n).map(|_| 0.05 + 0.03 * unit()).collect();
        let mut sy: Vec<f32> = (0..n).map(|_| 0.05 + 0.03 * unit()).collect();
        // Two particles at one place.
        (sx[40], sy[40]) = (sx[41], sy[41]);
        for col in [&mut sx, &mut sy] {
            col.resize(n + LANES, 0.0);
        }
        let (mut checked, mut handed_back) = (0, 0);
        for k in 0..n {
            // Three disjoint runs, the first holding the particle itself.
            for (before, after, second, third) in
                [(0, 3, 9, 1), (1, 8, 17, 0), (5, 25, 0, 12), (7, 1, 8, 7)]
            {
                let first = k.saturating_sub(before)..(k + 1 + after).min(n);
                let second = (first.end + 2).min(n)..(first.end + 2 + second).min(n);
                let third = (second.end + 3).min(n)..(second.end + 3 + third).min(n);
                let runs = [first, second, third];
                let mut check = |k: usize, got: Option<Vec2>| {
                    let want = rule.push_one(&sx, &sy, k, &runs);
                    match got {
                        Some(got) => {
                            assert!(
                                got.x.to_bits() == want.x.to_bits()
                                    && got.y.to_bits() == want.y.to_bits(),
                                "particle {k}, runs {runs:?}: {got} against {want}"
                            );
                            checked += 1;
                        }
                        None => {
                            let both = runs.iter().any(|r| r.contains(&40) && r.contains(&41));
                            assert!(
                                (k == 40 || k == 41) && both,
                                "particle {k} handed back without a coincident neighbour"
                            );
                            handed_back += 1;
                        }
                    }
                };
                check(k, rule.push_lanes::<1>(&sx, &sy, k, &runs)[0]);
                // Four particles of one run at once, as a cell's go.
                if runs[0].contains(&(k + 3)) {
                    let four = rule.push_lanes::<4>(&sx, &sy, k, &runs);
                    for (q, got) in four.into_iter().enumerate() {
                        check(k + q, got);
                    }
                }
            }
        }
        assert!(
            checked > 1000 && handed_back > 0,
            "{checked} compared, {handed_back} handed back"
        );
    }
}
