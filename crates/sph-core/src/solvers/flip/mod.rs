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
//! than their spacing. A coupling (the jelly's links) moves its particles
//! again each substep from where the transfer started them
//! ([`passes::CoupledState`]); its stiffness sets no limit on the substep.
//!
//! Every pass is a gather that writes only its own slot (a grid row, a
//! particle), so the result is the same bit for bit for any number of threads.

pub mod poisson;
mod team;

use glam::Vec2;
use rayon::prelude::*;
use std::ops::Range;
use std::time::Instant;

use crate::counters::Counters;
use crate::grid::Grid;
use crate::lanes::{self, Lanes};
use crate::method::{Bounds, Control, Coupling, Frame, FrameReport, Method};
use crate::params::Params;
use crate::particles::Particles;
use crate::passes::{self, CellOrdered, Surface};
use crate::solid::KinematicSolid;
use crate::windows::{Candidates, Group, Visit, for_each_group, for_each_window};
use poisson::{Poisson, SolveReport, Workspace};
use wide::{CmpGt, CmpLe, CmpLt, f32x4};

/// Most excess density (as a fraction of rest) drift compensation answers at
/// once, so a body spawned into water spreads out over a few substeps.
pub const MAX_EXCESS: f32 = 0.5;

/// Underfull cells inside the water contract only below this fraction
/// under their rest count.
pub const CONTRACT_DEAD_BAND: f32 = 0.03;

/// Coefficient of a face a moving solid closes, against 1 for an open one,
/// in the pressure matrix only (the face itself keeps the solid's velocity),
/// where the water behind it has no way to the air. Such a pocket (between
/// arm and body, between legs on the floor) would make a pressure problem
/// with no air, singular and, as the shadow squeezes it, without a solution;
/// the weak tie to zero pressure keeps it solvable. Water open to the air
/// gets closed faces (0): a tie there would let the hydrostatic pressure
/// push a current into the shadow (0.5 mm/s at 25 cm depth, which carried a
/// jelly body 8 mm towards a still block in 10 s).
pub const SOLID_LEAK: f32 = 1e-3;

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

/// The MAC grid's shape: `nx` x `ny` square cells from the floor up, row by
/// row, and where each cell and face lies in its grid's array. Cell (i, j)
/// is centred at ((i + ½) dx, (j + ½) dx); u face (i, j), which carries x
/// velocity, is the left side of cell (i, j), at (i dx, (j + ½) dx); v face
/// (i, j), which carries y velocity, is its bottom, at ((i + ½) dx, j dx).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Shape {
    nx: usize,
    ny: usize,
}

impl Shape {
    /// Cells: nx x ny.
    fn cells(self) -> usize {
        self.nx * self.ny
    }

    /// u faces: (nx + 1) x ny, the side walls included.
    fn u_faces(self) -> usize {
        (self.nx + 1) * self.ny
    }

    /// v faces: nx x (ny + 1), the floor and the open top included.
    fn v_faces(self) -> usize {
        self.nx * (self.ny + 1)
    }

    /// Index of cell (i, j).
    #[inline(always)]
    fn cell(self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// Column and row of the cell at index `c`.
    #[inline(always)]
    fn cell_at(self, c: usize) -> (usize, usize) {
        (c % self.nx, c / self.nx)
    }

    /// Index of u face (i, j).
    #[inline(always)]
    fn u(self, i: usize, j: usize) -> usize {
        j * (self.nx + 1) + i
    }

    /// Index of v face (i, j).
    #[inline(always)]
    fn v(self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }
}

/// The faces of one axis of the MAC grid (u or v, see [`Shape`]), each
/// column indexed as [`Shape::u`] or [`Shape::v`] say.
#[derive(Debug, Default)]
struct Faces {
    /// Velocity across the face [m/s].
    vel: Vec<f32>,
    /// Weight of the particles the transfer to the grid gathered at the
    /// face (0: none reached it).
    weight: Vec<f32>,
    /// Velocity as the transfer to the grid left it, before gravity and the
    /// projection [m/s]: FLIP's change is `vel - old`.
    old: Vec<f32>,
    /// The face's coefficient in the pressure matrix and gradient: 1 /
    /// (density over rest) of the particles around it, 0 where a moving
    /// solid closes it, [`SOLID_LEAK`] between the solid and a pocket.
    coef: Vec<f32>,
    /// Drift compensation's displacement across the face [m] (0 but in a
    /// frame's last substep).
    drift: Vec<f32>,
    /// The transfer to the grid's sums: velocity times weight, weight,
    /// density ratio times weight, and 0, side by side (one vector added
    /// for all three).
    sums: Vec<[f32; 4]>,
    /// `vel`, `old` and `drift` side by side, and 0: the transfer back
    /// samples all three at once, one load a corner.
    samples: Vec<[f32; 4]>,
}

impl Faces {
    /// Sizes what the transfer to the grid writes for `len` faces.
    fn resize(&mut self, len: usize) {
        self.vel.resize(len, 0.0);
        self.weight.resize(len, 0.0);
        self.coef.resize(len, 1.0);
        self.sums.resize(len, [0.0; 4]);
    }

    /// Copies the velocities into `old` and adds `dv` to those of faces
    /// with particle weight, in one parallel pass.
    fn keep_and_accelerate(&mut self, dv: f32) {
        self.old.resize(self.vel.len(), 0.0);
        self.vel
            .par_chunks_mut(FACE_CHUNK)
            .zip(self.old.par_chunks_mut(FACE_CHUNK))
            .zip(self.weight.par_chunks(FACE_CHUNK))
            .for_each(|((vel, old), weight)| {
                for ((v, o), w) in vel.iter_mut().zip(old).zip(weight) {
                    *o = *v;
                    if *w > 0.0 {
                        *v += dv;
                    }
                }
            });
    }

    /// Zero drift on `len` faces (substeps before a frame's last).
    fn no_drift(&mut self, len: usize) {
        self.drift.clear();
        self.drift.resize(len, 0.0);
    }

    /// Fills [`Self::samples`] from the velocities and the drift.
    fn pack_samples(&mut self) {
        interleave(&mut self.samples, [&self.vel, &self.old, &self.drift]);
    }
}

/// The MAC grid's cells (indexed as [`Shape::cell`] says).
#[derive(Debug, Default)]
struct Cells {
    /// Particle weight gathered at each cell centre (a particle count).
    fill: Vec<f32>,
    /// Cells that hold a particle and lie outside a moving solid.
    fluid: Vec<bool>,
    /// Cells whose centre lies inside a moving solid (this substep; empty
    /// without one).
    solid: Vec<bool>,
    /// Cells with a way to the air, and the flood's stack that finds them
    /// ([`Flip::tie_pockets`]).
    open: Vec<bool>,
    flood: Vec<u32>,
    /// The pressure solve's right-hand side: -dx times each fluid cell's
    /// outflow [m²/s].
    rhs: Vec<f32>,
    /// The drift solve's: each cell's outward displacement flux times dx
    /// [m²] ([`Flip::drift_rhs`]).
    drift_rhs: Vec<f32>,
    /// Pressure times dt / ρ₀ [m²/s].
    phi: Vec<f32>,
    /// Potential of the drift displacement [m²].
    psi: Vec<f32>,
}

/// The FLIP solver's scratch: the particle grid, the MAC grid and the
/// pressure of the last substep (the next solve's first guess).
#[derive(Debug, Default)]
pub struct Flip {
    /// Particles sorted into pressure cells.
    pub grid: Grid,
    /// The particles in the grid's order, gathered each substep; the
    /// transfer back writes their new state into it in place.
    sorted: CellOrdered,
    /// Density over rest density of each sorted particle (its material).
    density_ratio: Vec<f32>,
    /// The free surface, for depth damping.
    surface: Surface,
    shape: Shape,
    /// Cell edge [m].
    dx: f32,
    cells: Cells,
    /// x velocity on the cells' sides.
    u: Faces,
    /// y velocity on the cells' tops and bottoms.
    v: Faces,
    /// The pressure matrix, and what the pressure solve works in and the
    /// drift solve, which runs on the same matrix beside it.
    poisson: Poisson,
    pressure_work: Workspace,
    drift_work: Workspace,
    /// Largest face speed after the last projection [m/s].
    grid_speed: f32,
    /// Separation's push on each sorted particle [m].
    shift: Vec<Vec2>,
    /// The coupling's particles, moved again after the transfer.
    coupled: passes::CoupledState,
}
impl Method for Flip {
    fn step_frame(&mut self, frame: Frame<'_>, counters: &mut Counters) -> FrameReport {
        let Frame {
            particles,
            params,
            dt: frame_dt,
            coupling,
            solid,
        } = frame;
        passes::walls_and_guard(particles, params, counters);
        self.fit_grid(params);
        let report = self.plan_frame(particles, params, frame_dt);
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

/// The substeps of a FLIP frame on cells `dx` wide: no particle moves more
/// than `flip.cfl` cells, counting what gravity adds over the frame.
/// `grid_speed` is the largest face speed
/// of the last substep, where there was one (on this grid).
pub fn plan(
    particles: &Particles,
    params: &Params,
    (dx, grid_speed): (f32, Option<f32>),
    frame_dt: f32,
) -> FrameReport {
    let fastest = passes::max_speed(particles, params);
    plan_at(fastest, params, (dx, grid_speed), frame_dt)
}

/// [`plan`] for particles whose largest speed is `fastest` [m/s] (capped
/// at `max_speed` here), where they are not at hand (on a device).
pub fn plan_at(
    fastest: f32,
    params: &Params,
    (dx, grid_speed): (f32, Option<f32>),
    frame_dt: f32,
) -> FrameReport {
    let fastest = fastest.min(params.max_speed);
    // The grid's speed of the last substep, where there is one: a few
    // particles of a splash outrun the flow, and moving them more than a
    // cell a substep does no harm, while the flow itself must not.
    let flow = match grid_speed {
        Some(g) if g > 0.0 => g.min(fastest),
        _ => fastest,
    };
    let v = flow + params.gravity.length() * frame_dt;
    let limit = if v > 0.0 {
        params.flip.cfl * dx / v
    } else {
        frame_dt
    };
    passes::plan_substeps(frame_dt, limit, params.time_stepping.max_substeps)
}

/// The MAC grid of a tank: square cells of about `flip.cell_size` spacings
/// that tile its width exactly, (nx, ny, dx); the top row may reach above
/// the lid.
pub fn grid_for(params: &Params) -> (usize, usize, f32) {
    let target = params.flip.cell_size * params.particle_spacing;
    let nx = ((params.tank.width / target).round() as usize).max(1);
    let dx = params.tank.width / nx as f32;
    let ny = ((params.tank.height / dx - 1e-3).ceil() as usize).max(1);
    (nx, ny, dx)
}

impl Flip {
    /// Fits the MAC grid to the tank ([`grid_for`]).
    fn fit_grid(&mut self, params: &Params) {
        let (nx, ny, dx) = grid_for(params);
        let shape = Shape { nx, ny };
        if (shape, dx) != (self.shape, self.dx) {
            self.shape = shape;
            self.dx = dx;
            for potential in [&mut self.cells.phi, &mut self.cells.psi] {
                potential.clear();
                potential.resize(shape.cells(), 0.0);
            }
        }
    }

    /// Substeps for a frame on this grid ([`plan`]).
    pub fn plan_frame(&self, particles: &Particles, params: &Params, frame_dt: f32) -> FrameReport {
        let grid_speed = (self.u.vel.len() == self.shape.u_faces()).then_some(self.grid_speed);
        plan(particles, params, (self.dx, grid_speed), frame_dt)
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
        (coupling, solid): (&mut dyn Coupling, Option<&KinematicSolid>),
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
            None => self.cells.solid.clear(),
        }
        let t = counters.lap("p2g", t);
        self.project(params, dt, last, counters);
        let t = counters.lap("pressure", t);
        coupling.prepare(particles);
        let coupled = !coupling.coupled().is_empty();
        if coupled {
            // Where the coupled particles start the substep, before the
            // transfer moves them: their move is the coupling's, from here
            // at the velocity the transfer gives them. Drift compensation
            // and separation, which keep water spread, leave them alone:
            // their links keep their spacing, and a shift the links took
            // back in one of their short steps would become a velocity.
            let rank = self.grid.rank();
            self.coupled.gather_sorted(&*coupling, &self.sorted, rank);
        }
        self.grid_to_particles(particles, params, dt);
        let t = counters.lap("g2p", t);
        if last {
            self.separate(particles, params);
        }
        let t = counters.lap("separation", t);
        if coupled {
            let state = &mut self.coupled;
            state.take_velocities(&*coupling, particles);
            let bounds = Bounds {
                solid,
                tank: Vec2::new(params.tank.width, params.tank.height),
            };
            let mass = params.particle_mass();
            coupling.advance(&mut state.pos, &mut state.vel, mass, dt, &bounds);
            state.scatter(coupling, particles);
        }
        let t = counters.lap("springs", t);
        passes::walls_and_guard(particles, params, counters);
        if let Some(solid) = solid {
            counters.touched += passes::push_out_of_solid(particles, solid, params);
        }
        counters.lap("walls", t);
    }

    /// Counting sort into pressure cells, and the particles gathered in
    /// cell order.
    fn sort(&mut self, particles: &Particles, params: &Params) {
        let Shape { nx, ny } = self.shape;
        self.grid
            .build_cells_from_last_order(&particles.pos, nx, ny, self.dx);
        let kind = &particles.kind;
        self.sorted
            .gather_in_with(particles, self.grid.order(), &mut self.density_ratio, |i| {
                params.material(kind[i]).density_ratio
            });
    }

    /// Particle velocities to the faces (bilinear weights, normalised), and
    /// the particle weight at each cell centre.
    fn particles_to_grid(&mut self) {
        let shape = self.shape;
        self.u.resize(shape.u_faces());
        self.v.resize(shape.v_faces());
        self.cells.fill.resize(shape.cells(), 0.0);
        self.cells.fluid.resize(shape.cells(), false);
        self.particles_to_u_faces();
        self.particles_to_v_faces();
    }

    /// The transfer to the u faces (x = i dx, y = (j + ½) dx), whose rows
    /// the cell centres share, so it gathers the cells' fill too; a row of
    /// cells is fluid where it holds a particle. Each task takes a band of
    /// [`P2G_ROWS`] rows and each particle that reaches it once, adding to
    /// both rows of its stencil that lie in the band: each face still sums
    /// its particles in sorted order.
    fn particles_to_u_faces(&mut self) {
        let shape = self.shape;
        let inv = 1.0 / self.dx;
        let (start, s, ratio) = (self.grid.cell_start(), &self.sorted, &self.density_ratio);
        let (u, cells) = (&mut self.u, &mut self.cells);
        let (faces, band_cells) = (P2G_ROWS * (shape.nx + 1), P2G_ROWS * shape.nx);
        u.vel
            .par_chunks_mut(faces)
            .zip(u.weight.par_chunks_mut(faces))
            .zip(
                cells
                    .fill
                    .par_chunks_mut(band_cells)
                    .zip(u.coef.par_chunks_mut(faces))
                    .zip(cells.fluid.par_chunks_mut(band_cells)),
            )
            .zip(u.sums.par_chunks_mut(faces))
            .enumerate()
            .with_max_len(1)
            .for_each(|(band, (((vel, weight), ((fill, coef), fluid)), sums))| {
                let r0 = band * P2G_ROWS;
                let starts = &start[shape.cell(0, r0)..=shape.cell(0, r0) + fluid.len()];
                for (f, s) in fluid.iter_mut().zip(starts.windows(2)) {
                    *f = s[1] > s[0];
                }
                sums.fill([0.0; 4]);
                fill.fill(0.0);
                let band = Band::new(shape, r0, fluid.len() / shape.nx);
                for k in band.particles(start, -1, 1) {
                    let carried = f32x4::from([s.vx[k], 1.0, ratio[k], 0.0]);
                    band.add_to_u_faces(sums, fill, (s.x[k] * inv, s.y[k] * inv), carried);
                }
                normalise(sums, vel, coef, weight);
            });
    }

    /// The transfer to the v faces (x = (i + ½) dx, y = j dx), ny + 1 rows,
    /// in bands as [`Self::particles_to_u_faces`].
    fn particles_to_v_faces(&mut self) {
        let shape = self.shape;
        let inv = 1.0 / self.dx;
        let (start, s, ratio) = (self.grid.cell_start(), &self.sorted, &self.density_ratio);
        let v = &mut self.v;
        let faces = P2G_ROWS * shape.nx;
        v.vel
            .par_chunks_mut(faces)
            .zip(
                v.weight
                    .par_chunks_mut(faces)
                    .zip(v.coef.par_chunks_mut(faces)),
            )
            .zip(v.sums.par_chunks_mut(faces))
            .enumerate()
            .with_max_len(1)
            .for_each(|(band, ((vel, (weight, coef)), sums))| {
                sums.fill([0.0; 4]);
                let band = Band::new(shape, band * P2G_ROWS, vel.len() / shape.nx);
                for k in band.particles(start, -1, 0) {
                    let carried = f32x4::from([s.vy[k], 1.0, ratio[k], 0.0]);
                    band.add_to_v_faces(sums, (s.x[k] * inv, s.y[k] * inv), carried);
                }
                normalise(sums, vel, coef, weight);
            });
    }

    /// Keeps the transferred velocities for the FLIP update, adds gravity,
    /// and closes the side walls and the floor (the lid is left to the
    /// particles' wall pass, see [`Poisson::setup`]).
    fn body_forces(&mut self, params: &Params, dt: f32) {
        let shape = self.shape;
        let g = params.gravity * dt;
        self.u.keep_and_accelerate(g.x);
        self.v.keep_and_accelerate(g.y);
        for j in 0..shape.ny {
            self.u.vel[shape.u(0, j)] = 0.0;
            self.u.vel[shape.u(shape.nx, j)] = 0.0;
        }
        self.v.vel[..shape.v(0, 1)].fill(0.0);
    }

    /// Makes the cells whose centre lies inside `solid` walls that move: no
    /// fluid there, and each face next to one closed, with the solid's
    /// velocity across it; the faces of pockets of water the solid shuts
    /// off from the air are all but closed instead ([`SOLID_LEAK`]).
    fn close_solid_faces(&mut self, solid: &KinematicSolid) {
        let (shape, dx) = (self.shape, self.dx);
        let (nx, ny) = (shape.nx, shape.ny);
        let cells = &mut self.cells;
        cells.solid.clear();
        cells.solid.extend((0..shape.cells()).map(|c| {
            let (i, j) = shape.cell_at(c);
            let centre = Vec2::new(i as f32 + 0.5, j as f32 + 0.5) * dx;
            solid.distance(centre).is_some_and(|d| d < 0.0)
        }));
        let inside = &cells.solid;
        for (f, is_fluid) in cells.fluid.iter_mut().enumerate() {
            *is_fluid &= !inside[f];
        }
        for j in 0..ny {
            for i in 1..nx {
                if inside[shape.cell(i - 1, j)] || inside[shape.cell(i, j)] {
                    let face = Vec2::new(i as f32, j as f32 + 0.5) * dx;
                    self.u.vel[shape.u(i, j)] = solid.velocity(face).x;
                    self.u.coef[shape.u(i, j)] = 0.0;
                }
            }
        }
        for j in 1..=ny {
            for i in 0..nx {
                let above = j < ny && inside[shape.cell(i, j)];
                if above || inside[shape.cell(i, j - 1)] {
                    let face = Vec2::new(i as f32 + 0.5, j as f32) * dx;
                    self.v.vel[shape.v(i, j)] = solid.velocity(face).y;
                    self.v.coef[shape.v(i, j)] = 0.0;
                }
            }
        }
        self.tie_pockets();
    }

    /// Finds the fluid cells with no way to the air through open faces
    /// (flooding from the air cells and the open top), and gives the faces
    /// between such a pocket and the solid [`SOLID_LEAK`].
    fn tie_pockets(&mut self) {
        let shape = self.shape;
        let (nx, ny) = (shape.nx, shape.ny);
        let cells = &mut self.cells;
        let (fluid, solid) = (&cells.fluid, &cells.solid);
        let (u, v) = (&mut self.u.coef, &mut self.v.coef);
        let open = &mut cells.open;
        open.clear();
        open.resize(shape.cells(), false);
        let stack = &mut cells.flood;
        stack.clear();
        for c in 0..shape.cells() {
            let (i, j) = shape.cell_at(c);
            let air = !fluid[c] && !solid[c];
            let top = j == ny - 1 && fluid[c] && v[shape.v(i, ny)] > 0.0;
            if air || top {
                open[c] = true;
                stack.push(c as u32);
            }
        }
        // Neighbours of a cell through faces whose coefficient is not 0.
        while let Some(c) = stack.pop() {
            let (i, j) = shape.cell_at(c as usize);
            let steps = [
                (i > 0).then(|| (shape.cell(i - 1, j), u[shape.u(i, j)])),
                (i + 1 < nx).then(|| (shape.cell(i + 1, j), u[shape.u(i + 1, j)])),
                (j > 0).then(|| (shape.cell(i, j - 1), v[shape.v(i, j)])),
                (j + 1 < ny).then(|| (shape.cell(i, j + 1), v[shape.v(i, j + 1)])),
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
                let c = shape.cell(i, j);
                if !fluid[c] || open[c] {
                    continue;
                }
                if i > 0 && solid[shape.cell(i - 1, j)] {
                    u[shape.u(i, j)] = SOLID_LEAK;
                }
                if i + 1 < nx && solid[shape.cell(i + 1, j)] {
                    u[shape.u(i + 1, j)] = SOLID_LEAK;
                }
                if j > 0 && solid[shape.cell(i, j - 1)] {
                    v[shape.v(i, j)] = SOLID_LEAK;
                }
                if j + 1 < ny && solid[shape.cell(i, j + 1)] {
                    v[shape.v(i, j + 1)] = SOLID_LEAK;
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
        let (shape, dx) = (self.shape, self.dx);
        self.pressure_rhs();
        let (fluid, u, v) = (&self.cells.fluid, &self.u.coef, &self.v.coef);
        self.poisson.setup(shape.nx, shape.ny, fluid, u, v);
        self.u.no_drift(shape.u_faces());
        self.v.no_drift(shape.v_faces());
        let drift = last && self.drift_rhs(params);
        let pressure_limits = (
            params.flip.pressure_tolerance * dx * dx / dt,
            params.flip.max_iterations,
        );
        let drift_limits = (
            params.flip.pressure_tolerance * dx * dx,
            params.flip.max_iterations,
        );
        let projection = Projection {
            u_coef: &self.u.coef,
            v_coef: &self.v.coef,
            fluid: &self.cells.fluid,
            solid: &self.cells.solid,
            shape,
            dx,
        };
        // The two solves share the matrix and nothing else. With both to do
        // they run side by side, one thread each; a single solve runs on a
        // team of every thread (see `Workspace::set_team`).
        let poisson = &self.poisson;
        let (rhs, phi) = (&self.cells.rhs, &mut self.cells.phi);
        let (drift_rhs, psi) = (&self.cells.drift_rhs, &mut self.cells.psi);
        let (u, v) = (&mut self.u.vel, &mut self.v.vel);
        let (du, dv) = (&mut self.u.drift, &mut self.v.drift);
        let (pressure_work, drift_work) = (&mut self.pressure_work, &mut self.drift_work);
        // (Side by side beat the two solves one after the other, each on a
        // team, by 1.6x at 50,000 particles settled, and by 12% in the dam
        // break's flow once they shared the matrix.)
        let (pressure, drifted) = if drift {
            pressure_work.set_team(1);
            rayon::join(
                || projection.project(poisson, pressure_work, rhs, phi, (u, v), pressure_limits),
                || {
                    let faces = (&mut du[..], &mut dv[..]);
                    Some(projection.project(
                        poisson,
                        drift_work,
                        drift_rhs,
                        psi,
                        faces,
                        drift_limits,
                    ))
                },
            )
        } else {
            pressure_work.set_team(rayon::current_num_threads());
            let pressure =
                projection.project(poisson, pressure_work, rhs, phi, (u, v), pressure_limits);
            (pressure, None)
        };
        let ((pressure, (u_max, v_max)), drifted) = (pressure, drifted.map(|d| d.0));
        for report in std::iter::once(pressure).chain(drifted) {
            counters.pressure_iterations += report.iterations as u64;
            counters.pressure_unconverged += !report.converged as u64;
        }
        self.grid_speed = u_max.hypot(v_max);
    }

    /// The pressure solve's right-hand side, -dx times each fluid cell's
    /// outflow, a row a task.
    fn pressure_rhs(&mut self) {
        let (shape, dx) = (self.shape, self.dx);
        let cells = &mut self.cells;
        cells.rhs.resize(shape.cells(), 0.0);
        let (u, v, fluid) = (&self.u.vel, &self.v.vel, &cells.fluid);
        cells
            .rhs
            .par_chunks_mut(shape.nx)
            .enumerate()
            .for_each(|(j, row)| {
                for (i, b) in row.iter_mut().enumerate() {
                    *b = if fluid[shape.cell(i, j)] {
                        let outflow = u[shape.u(i + 1, j)] - u[shape.u(i, j)]
                            + v[shape.v(i, j + 1)]
                            - v[shape.v(i, j)];
                        -dx * outflow
                    } else {
                        0.0
                    };
                }
            });
    }

    /// Drift compensation: the displacement field, a gradient on the faces,
    /// that moves the particles of each cell toward its rest count; overfull
    /// cells expand, underfull cells contract only inside the water, where
    /// every neighbour is water too (surface cells are partly empty at rest).
    /// It moves positions only, so it adds no energy to the flow.
    /// This fills its right-hand side and says whether there is anything to
    /// solve; [`Self::project`] solves it beside the pressure.
    fn drift_rhs(&mut self, params: &Params) -> bool {
        let (shape, dx) = (self.shape, self.dx);
        let kappa = params.flip.drift_compensation;
        if kappa <= 0.0 {
            return false;
        }
        let rule = DriftRule {
            rest_fill: (dx / params.particle_spacing).powi(2),
            scale: dx * dx * kappa,
        };
        let cells = &mut self.cells;
        let (fill, fluid) = (&cells.fill, &cells.fluid);
        cells.drift_rhs.resize(shape.cells(), 0.0);
        cells
            .drift_rhs
            .par_chunks_mut(shape.nx)
            .enumerate()
            .for_each(|(j, row)| rule.row(shape, j, fluid, fill, row));
        if cells.drift_rhs.iter().all(|b| *b == 0.0) {
            // Every cell within its dead band (a tank at rest): no drift.
            cells.psi.fill(0.0);
            return false;
        }
        true
    }

    /// New particle velocities (FLIP change blended with the PIC velocity),
    /// depth damping, and the move, in place in cell order; then the
    /// particles written back, with the density and pressure of each
    /// particle's cell for the dumps.
    fn grid_to_particles(&mut self, particles: &mut Particles, params: &Params, dt: f32) {
        let damping = params.depth_damping;
        if damping.enabled {
            self.surface.measure(&self.grid);
        }
        self.u.pack_samples();
        self.v.pack_samples();
        let transfer = GridToParticle {
            u: &self.u.samples,
            v: &self.v.samples,
            shape: self.shape,
            inv: 1.0 / self.dx,
            alpha: params.flip.flip_ratio,
        };
        let n = particles.len();
        let (grid, surface) = (&self.grid, &self.surface);
        let damper = passes::Damper::new(&damping, dt);
        let s = &mut self.sorted;
        s.x[..n]
            .par_iter_mut()
            .zip(s.y[..n].par_iter_mut())
            .zip(s.vx[..n].par_iter_mut().zip(s.vy[..n].par_iter_mut()))
            .enumerate()
            .with_min_len(2048)
            .for_each(|(k, ((x, y), (vx, vy)))| {
                let pos = Vec2::new(*x, *y);
                let (mut vel, drift) = transfer.particle(pos, Vec2::new(*vx, *vy));
                if damping.enabled {
                    let depth = surface.depth(grid, grid.sorted_cell()[k], pos.y);
                    vel *= damper.factor(depth);
                }
                let moved = pos + vel * dt + drift;
                (*x, *y, *vx, *vy) = (moved.x, moved.y, vel.x, vel.y);
            });
        let rest_fill = (self.dx / params.particle_spacing).powi(2);
        let (rho0, to_pressure) = (params.rest_density, params.rest_density / dt);
        let (fill, phi, cell_of) = (&self.cells.fill, &self.cells.phi, self.grid.cell_of());
        self.sorted.scatter(particles, self.grid.rank(), |i, _| {
            let c = cell_of[i] as usize;
            (rho0 * fill[c] / rest_fill, phi[c] * to_pressure)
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
        // Over the cell order's positions, whose padding past the last
        // particle lets the loop below read whole vectors.
        self.sorted.x[..n]
            .par_iter_mut()
            .zip(self.sorted.y[..n].par_iter_mut())
            .enumerate()
            .with_min_len(4096)
            .for_each(|(k, (x, y))| {
                let p = pos[order[k] as usize];
                *x = p.x;
                *y = p.y;
            });
        let rule = Separation::new(params.particle_spacing, strength);
        self.shift.resize(n, Vec2::ZERO);
        let (sx, sy, grid) = (&self.sorted.x, &self.sorted.y, &self.grid);
        self.shift
            .par_chunks_mut(SEPARATION_CHUNK)
            .enumerate()
            .for_each(|(chunk, out)| rule.pushes(grid, sx, sy, chunk * SEPARATION_CHUNK, out));
        let (rank, shift) = (self.grid.rank(), &self.shift);
        particles
            .pos
            .par_iter_mut()
            .enumerate()
            .with_min_len(4096)
            .for_each(|(i, x)| *x += shift[rank[i] as usize]);
    }
}

/// The rows `r0..r1` of faces (and cells) that one task of the transfer to
/// the grid sums, in a grid of `shape`.
#[derive(Clone, Copy)]
struct Band {
    shape: Shape,
    r0: isize,
    r1: isize,
}

impl Band {
    /// The `rows` rows from `r0`.
    fn new(shape: Shape, r0: usize, rows: usize) -> Self {
        Self {
            shape,
            r0: r0 as isize,
            r1: (r0 + rows) as isize,
        }
    }

    /// Sorted positions of the particles of the cell rows from the band's
    /// first `+ below` to its last `+ above` (clamped to the grid), from
    /// the counting sort's cell starts `start`.
    fn particles(&self, start: &[u32], below: isize, above: isize) -> Range<usize> {
        let ny = self.shape.ny as isize;
        let first = (self.r0 + below).clamp(0, ny) as usize;
        let end = (self.r1 + above).clamp(0, ny) as usize;
        start[self.shape.cell(0, first)] as usize..start[self.shape.cell(0, end)] as usize
    }

    /// Adds a particle at grid coordinates `(gx, gy)` (position / dx)
    /// carrying `carried` to the u faces of the band's rows (`sums`, the
    /// band's own), and its weight to the cell centres' `fill`.
    #[inline(always)]
    fn add_to_u_faces(
        &self,
        sums: &mut [[f32; 4]],
        fill: &mut [f32],
        (gx, gy): (f32, f32),
        carried: f32x4,
    ) {
        let (nx, ny) = (self.shape.nx, self.shape.ny as isize);
        let (j0, ty) = below_centre(gy);
        let (i0, tx) = split(gx, nx - 1);
        let (c0, tc) = below_centre(gx);
        for (j, wy) in [(j0, 1.0 - ty), (j0 + 1, ty)] {
            if j < self.r0 || j >= self.r1 {
                continue;
            }
            let at = (j - self.r0) as usize;
            let face = self.shape.u(i0, at);
            add_weighted(&mut sums[face], (1.0 - tx) * wy, carried);
            add_weighted(&mut sums[face + 1], tx * wy, carried);
            // The weight a wall row or column would get folds back onto the
            // border, so cells at walls count as full.
            let wf = if (j == 0 && j0 == -1) || (j == ny - 1 && j0 == j) {
                1.0
            } else {
                wy
            };
            for (c, w) in [(c0, 1.0 - tc), (c0 + 1, tc)] {
                let c = c.clamp(0, nx as isize - 1) as usize;
                fill[self.shape.cell(c, at)] += w * wf;
            }
        }
    }

    /// Adds a particle at grid coordinates `(gx, gy)` carrying `carried`
    /// to the v faces of the band's rows (`sums`, the band's own).
    #[inline(always)]
    fn add_to_v_faces(&self, sums: &mut [[f32; 4]], (gx, gy): (f32, f32), carried: f32x4) {
        let nx = self.shape.nx;
        let (j0, ty) = split(gy, self.shape.ny - 1);
        let j0 = j0 as isize;
        let (i0, tx) = below_centre(gx);
        for (j, wy) in [(j0, 1.0 - ty), (j0 + 1, ty)] {
            if j < self.r0 || j >= self.r1 {
                continue;
            }
            let at = (j - self.r0) as usize;
            for (i, w) in [(i0, 1.0 - tx), (i0 + 1, tx)] {
                if (0..nx as isize).contains(&i) {
                    add_weighted(&mut sums[self.shape.v(i as usize, at)], w * wy, carried);
                }
            }
        }
    }
}

/// Drift compensation's rule for a cell: its outward displacement flux
/// [m] times dx from its fill.
struct DriftRule {
    /// Particles a cell holds at rest.
    rest_fill: f32,
    /// dx² times `flip.drift_compensation`.
    scale: f32,
}

impl DriftRule {
    /// The flux of a cell (`on`: fluid) holding `fill`: contraction answers
    /// only what lies beyond a dead band (acting on both sides of rest at
    /// once makes neighbouring cells trade particles for ever), and only in
    /// a cell `surrounded` by water. Selects, not branches, so that the rows
    /// vectorise.
    #[inline(always)]
    fn flux(&self, on: bool, fill: f32, surrounded: bool) -> f32 {
        let excess = fill / self.rest_fill - 1.0;
        let excess = if excess >= 0.0 {
            excess.min(MAX_EXCESS)
        } else if surrounded {
            (excess + CONTRACT_DEAD_BAND).clamp(-MAX_EXCESS, 0.0)
        } else {
            0.0
        };
        if on { self.scale * excess } else { 0.0 }
    }

    /// The fluxes of cell row `j` into `out`, from the cells' `fluid` flags
    /// and `fill`.
    fn row(&self, shape: Shape, j: usize, fluid: &[bool], fill: &[f32], out: &mut [f32]) {
        let (nx, ny) = (shape.nx, shape.ny);
        let (on, fill) = (
            &fluid[shape.cell(0, j)..][..nx],
            &fill[shape.cell(0, j)..][..nx],
        );
        if j == 0 || j + 1 == ny || nx < 3 {
            // Every cell of the row touches a wall.
            for (b, (&on, &fill)) in out.iter_mut().zip(on.iter().zip(fill)) {
                *b = self.flux(on, fill, false);
            }
            return;
        }
        out[0] = self.flux(on[0], fill[0], false);
        out[nx - 1] = self.flux(on[nx - 1], fill[nx - 1], false);
        // The cells between the walls, every slice cut to the loop's length
        // first.
        let m = nx - 2;
        let (below, above) = (
            &fluid[shape.cell(1, j - 1)..][..m],
            &fluid[shape.cell(1, j + 1)..][..m],
        );
        let (left, right) = (&on[..m], &on[2..][..m]);
        let (out, here, fill) = (&mut out[1..][..m], &on[1..][..m], &fill[1..][..m]);
        for i in 0..m {
            let surrounded = left[i] & right[i] & below[i] & above[i];
            out[i] = self.flux(here[i], fill[i], surrounded);
        }
    }
}

/// The transfer back to the particles: the faces' packed samples
/// ([`Faces::samples`]) of a grid of `shape`, and the FLIP ratio.
struct GridToParticle<'a> {
    u: &'a [[f32; 4]],
    v: &'a [[f32; 4]],
    shape: Shape,
    /// 1 / dx [1/m].
    inv: f32,
    alpha: f32,
}

impl GridToParticle<'_> {
    /// A particle at `pos` with velocity `vel`: its new velocity, `alpha`
    /// of the grid's change added to its own blended with the grid's
    /// velocity there, and the drift displacement there [m].
    #[inline(always)]
    fn particle(&self, pos: Vec2, vel: Vec2) -> (Vec2, Vec2) {
        let Shape { nx, ny } = self.shape;
        let (x, y) = (pos.x * self.inv, pos.y * self.inv);
        let su = Stencil::new(nx + 1, ny, x, y - 0.5, false);
        let sv = Stencil::new(nx, ny + 1, x - 0.5, y, true);
        let [ux, ux_old, drift_x, _] = su.sample3(self.u, nx + 1);
        let [vy, vy_old, drift_y, _] = sv.sample3(self.v, nx);
        let pic = Vec2::new(ux, vy);
        let flip = Vec2::new(vel.x + (ux - ux_old), vel.y + (vy - vy_old));
        let vel = self.alpha * flip + (1.0 - self.alpha) * pic;
        (vel, Vec2::new(drift_x, drift_y))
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

    /// The pushes on the sorted positions from `k0`, one into each of
    /// `out`: the particles of a cell four, two or one at a time, each
    /// vector of candidates loaded once for all of them (inlined into the
    /// walk, as WCSPH's loops are). The scalar path takes each particle
    /// through the reference ([`Self::push_one`]), which the vectors match
    /// to the bit, as does a particle the vectors hand back.
    fn pushes(&self, grid: &Grid, sx: &[f32], sy: &[f32], k0: usize, out: &mut [Vec2]) {
        let scalar = crate::simd::selected() == crate::simd::Path::Scalar;
        for_each_group(
            grid,
            k0..k0 + out.len(),
            #[inline(always)]
            |runs, group| {
                let mut put = |first: usize, pushes: &[Option<Vec2>]| {
                    for (k, push) in (first..).zip(pushes) {
                        out[k - k0] = push.unwrap_or_else(|| self.push_one(sx, sy, k, runs));
                    }
                };
                match group {
                    Group::Four(k) if scalar => put(k, &[None; 4]),
                    Group::Two(k) if scalar => put(k, &[None; 2]),
                    Group::One(k) if scalar => put(k, &[None]),
                    Group::Four(k) => put(k, &self.push_lanes::<4>(sx, sy, k, runs)),
                    Group::Two(k) => put(k, &self.push_lanes::<2>(sx, sy, k, runs)),
                    Group::One(k) => put(k, &self.push_lanes::<1>(sx, sy, k, runs)),
                }
            },
        );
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
    /// takes `push_one`). `sx` and `sy` are padded by [`lanes::LANES`] values.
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
struct Projection<'a> {
    u_coef: &'a [f32],
    v_coef: &'a [f32],
    fluid: &'a [bool],
    /// Cells inside a moving solid (empty without one): the faces next to
    /// them keep the solid's velocity.
    solid: &'a [bool],
    shape: Shape,
    dx: f32,
}

impl Projection<'_> {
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
        let largest = |row: &[f32]| row.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        let u_rows = u
            .par_chunks_mut(self.shape.nx + 1)
            .map(Some)
            .chain(rayon::iter::once(None));
        v.par_chunks_mut(self.shape.nx)
            .zip(u_rows)
            .enumerate()
            .map(|(j, (v_row, u_row))| {
                let mut u_max = 0.0;
                if let Some(row) = u_row {
                    self.subtract_from_u_row(j, row, phi);
                    u_max = largest(row);
                }
                if j > 0 {
                    self.subtract_from_v_row(j, v_row, phi);
                }
                (u_max, largest(v_row))
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)))
    }

    /// Whether cell `c` lies inside the moving solid.
    #[inline(always)]
    fn solid(&self, c: usize) -> bool {
        self.solid.get(c).copied().unwrap_or(false)
    }

    /// [`Self::subtract_gradient`] on the inner faces of u row `j`.
    #[inline(always)]
    fn subtract_from_u_row(&self, j: usize, row: &mut [f32], phi: &[f32]) {
        let (shape, fluid, inv) = (self.shape, self.fluid, 1.0 / self.dx);
        // The faces between cells i - 1 and i (the walls' are left alone).
        for (i, u) in (1..shape.nx).zip(&mut row[1..]) {
            let (l, r) = (shape.cell(i - 1, j), shape.cell(i, j));
            if (fluid[l] || fluid[r]) && !self.solid(l) && !self.solid(r) {
                *u -= (phi[r] - phi[l]) * inv * self.u_coef[shape.u(i, j)];
            }
        }
    }

    /// [`Self::subtract_gradient`] on v row `j` (0 < j <= ny; row ny is the
    /// open top, with zero potential above it).
    #[inline(always)]
    fn subtract_from_v_row(&self, j: usize, row: &mut [f32], phi: &[f32]) {
        let (shape, fluid, inv) = (self.shape, self.fluid, 1.0 / self.dx);
        for (i, v) in row.iter_mut().enumerate() {
            let b = shape.cell(i, j - 1);
            let (fluid_t, phi_t, solid_t) = if j < shape.ny {
                let t = shape.cell(i, j);
                (fluid[t], phi[t], self.solid(t))
            } else {
                (false, 0.0, false)
            };
            if (fluid[b] || fluid_t) && !self.solid(b) && !solid_t {
                *v -= (phi_t - phi[b]) * inv * self.v_coef[shape.v(i, j)];
            }
        }
    }
}

/// The centre at or below grid coordinate `g` (centres at i + ½) and the
/// fraction of the way to the next, for bilinear weights whose neighbours
/// may lie outside the grid (the caller says what they count).
#[inline(always)]
fn below_centre(g: f32) -> (isize, f32) {
    let f = g - 0.5;
    let i = f.floor();
    (i as isize, f - i)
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
    use crate::lanes::LANES;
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
