//! The paper's weakly compressible SPH: density, pressure, forces, extra
//! forces, integration, walls (eqs. 2-8, section 2.5), in substeps whose length
//! the speed of sound sets.
//!
//! Every pass is a gather over particles that reads neighbours and writes only
//! its own slot, so the result is the same bit for bit for any number of
//! threads. For a whole frame the solver keeps its own copy of the particles
//! in cell order: each substep sorts that copy again (it is nearly in order,
//! so the sort streams), the neighbour loops read each cell's candidates
//! straight from it as three contiguous runs, eight particles at a time in
//! the lanes of one vector (`lanes.rs`, on the path `simd.rs` selects: every
//! path gives the same bits), and every other pass streams over it too. The particles are written back once
//! a frame, or before the coupling where it acts on any.

pub mod walls;

use glam::Vec2;
use rayon::prelude::*;
use std::ops::Range;
use std::time::Instant;
use wide::f32x8;

use crate::counters::Counters;
use crate::grid::Grid;
use crate::kernels::Kernels;
use crate::lanes::{LANES, Lane, Plain};
use crate::method::{Control, Coupling, Frame, FrameReport, Method};
use crate::params::{Params, PressureForm};
use crate::particles::Particles;
use crate::passes::{self, CellOrdered, Surface, pad_to};
use crate::simd;
use crate::solid::KinematicSolid;
use crate::windows::for_each_row_group;
use walls::WallTable;

/// What the tuning panel offers of WCSPH.
pub const CONTROLS: &[Control] = &[
    Control {
        key: "sph.wcsph.viscosity",
        label: "viscosity",
        range: (0.0, 20.0),
        value: |p| &mut p.wcsph.viscosity,
    },
    Control {
        key: "sph.wcsph.cfl",
        label: "sound CFL (less: finer, slower)",
        range: (0.05, 0.5),
        value: |p| &mut p.wcsph.cfl,
    },
];

/// Particles the integration stream steps at once (`f32x8`).
const STREAM_LANES: usize = 8;

/// Particles one task of a parallel pass takes.
const CHUNK: usize = 512;

/// WCSPH scratch: the particles in cell order for the frame, and the grid
/// that sorted them. World state lives in [`Particles`], passed in, and is
/// written back at the end of each frame.
#[derive(Clone, Debug, Default)]
pub struct Wcsph {
    /// The grid of the cell-ordered copy, as the last substep sorted it (its
    /// `order` maps to the copy's order before that sort, not to particles).
    grid: Grid,
    /// The particles in cell order (index = sorted position).
    sorted: CellOrdered,
    /// The order before the last sort; swapped with `sorted` by each sort.
    spare: CellOrdered,
    /// The density stage's results.
    dens: Densities,
    /// Accelerations of the force stage, plus the coupling's [m/s²], in
    /// cell order.
    ax: Vec<f32>,
    ay: Vec<f32>,
    /// The coupling's particles, gathered for it to move them, and their
    /// velocities before it did.
    coupled: passes::CoupledState,
    coupled_start: Vec<Vec2>,
    /// Sorted position of each particle (by particle index), for writing back.
    slot: Vec<u32>,
    /// Particles found broken this frame, by particle index.
    broken: Vec<u32>,
    walls: WallTable,
    surface: Surface,
}

/// The density stage's results, in cell order, each column padded as
/// [`CellOrdered`]'s are.
#[derive(Clone, Debug, Default)]
struct Densities {
    /// Density [kg/m²], pressure and 1/density.
    rho: Vec<f32>,
    p: Vec<f32>,
    inv_rho: Vec<f32>,
    /// Each particle's own factors in the force loop as a neighbour: p/ρ
    /// times the pressure constant and 1/ρ times the viscosity constant
    /// ([`ForceScales`]).
    p_term: Vec<f32>,
    visc_term: Vec<f32>,
}

/// Chunks of the four state columns, for one task of a parallel pass.
type StateChunks<'a> = (
    (&'a mut [f32], &'a mut [f32]),
    (&'a mut [f32], &'a mut [f32]),
);

/// The first `n` positions of the copy's x, y, vx and vy, in chunks of
/// [`CHUNK`], and the particle indices beside them.
fn par_state_chunks(
    c: &mut CellOrdered,
    n: usize,
) -> (
    impl IndexedParallelIterator<Item = StateChunks<'_>>,
    &mut [u32],
) {
    let state = c.x[..n]
        .par_chunks_mut(CHUNK)
        .zip(c.y[..n].par_chunks_mut(CHUNK))
        .zip(
            c.vx[..n]
                .par_chunks_mut(CHUNK)
                .zip(c.vy[..n].par_chunks_mut(CHUNK)),
        );
    (state, &mut c.id[..n])
}

/// The longest run [`copy_run`] copies as one fixed-length move (the f32
/// columns are padded by at least this many).
const SHORT_RUN: usize = 8;
const _: () = assert!(LANES >= SHORT_RUN, "the padding holds a short run's move");

/// Copies the run `from[j..j + len]` to `to[k..]`. A run of up to
/// [`SHORT_RUN`] (most of them while the water moves fast) is copied as
/// one fixed-length move, not a call to `memmove`, where `to` has room: the
/// values it writes past the run's end are the next run's place, and the
/// next run, copied after it, writes them again (a run that ends `to` has
/// no room, and is copied exactly, as is one too near the end of `from`).
#[inline(always)]
fn copy_run<T: Copy>(to: &mut [T], k: usize, from: &[T], j: usize, len: usize) {
    if len <= SHORT_RUN && k + SHORT_RUN <= to.len() && j + SHORT_RUN <= from.len() {
        to[k..k + SHORT_RUN].copy_from_slice(&from[j..j + SHORT_RUN]);
    } else {
        to[k..k + len].copy_from_slice(&from[j..j + len]);
    }
}

impl Method for Wcsph {
    fn step_frame(&mut self, frame: Frame<'_>, counters: &mut Counters) -> FrameReport {
        let Frame {
            particles,
            params,
            dt: frame_dt,
            coupling,
            solid,
        } = frame;
        let mass = params.particle_mass();
        // State edited between frames (spawns, user forces) is checked too.
        passes::walls_and_guard(particles, params, counters);
        let report = self.plan_frame(particles, params, frame_dt);
        if particles.is_empty() {
            for _ in 0..report.substeps {
                counters.count_substep(0);
            }
            return report;
        }
        self.load(particles);
        for _ in 0..report.substeps {
            self.sorted_substep(
                particles,
                params,
                mass,
                report.dt,
                (coupling, solid),
                counters,
            );
        }
        self.store(particles);
        report
    }

    fn cell_order(&self) -> Option<&[u32]> {
        Some(&self.sorted.id)
    }

    /// The next load keeps the last sort's order ([`Self::load`]), which
    /// follows the particles to their new indices.
    fn reordered(&mut self, remap: &[u32]) {
        for i in &mut self.sorted.id {
            *i = remap[*i as usize];
        }
    }
}

impl Wcsph {
    /// Chooses the number of substeps for a frame: a CFL limit on sound and
    /// particle speed and a viscous limit.
    pub fn plan_frame(&self, particles: &Particles, params: &Params, frame_dt: f32) -> FrameReport {
        let h = params.support_radius;
        let v_max = passes::max_speed(particles, params);
        let mut dt = params.wcsph.cfl * h / (params.sound_speed() + v_max);
        if params.wcsph.viscosity > 0.0 {
            let nu = params.wcsph.viscosity / params.rest_density;
            dt = dt.min(0.125 * h * h / nu);
        }
        passes::plan_substeps(frame_dt, dt, params.time_stepping.max_substeps)
    }

    /// One substep of length `dt` on its own: [`Self::load`], the stages of
    /// a substep, [`Self::store`]. (A frame loads and stores once.)
    pub fn substep(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        mass: f32,
        dt: f32,
        coupled: (&mut dyn Coupling, Option<&KinematicSolid>),
        counters: &mut Counters,
    ) {
        if particles.is_empty() {
            counters.count_substep(0);
            return;
        }
        self.load(particles);
        self.sorted_substep(particles, params, mass, dt, coupled, counters);
        self.store(particles);
    }

    /// The stages of a substep, in order, timed, on the loaded particles:
    /// sort, density, forces, `coupling`'s forces, and integration with the
    /// walls, the guard and the push out of the solid.
    fn sorted_substep(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        mass: f32,
        dt: f32,
        (coupling, solid): (&mut dyn Coupling, Option<&KinematicSolid>),
        counters: &mut Counters,
    ) {
        counters.count_substep(self.len());
        let t = Instant::now();
        self.neighbour_stage(params);
        let t = counters.lap("grid", t);
        self.density_stage(params, mass);
        let t = counters.lap("density", t);
        self.force_stage(params, mass);
        let t = counters.lap("forces", t);
        coupling.prepare(particles);
        if !coupling.coupled().is_empty() {
            // The coupling's particles, read at their sorted positions
            // (`slot`), moved over dt by the coupling from the velocity the
            // force stage gives them; the change of velocity it made is
            // their acceleration, which the integration then applies (at
            // WCSPH's short substeps the links take one step of their own,
            // which ends where the integration puts the particle).
            self.sorted.slots(&mut self.slot);
            let state = &mut self.coupled;
            state.gather_sorted(&*coupling, &self.sorted, &self.slot);
            let start = &mut self.coupled_start;
            start.clear();
            start.extend_from_slice(&state.vel);
            for (&i, v) in coupling.coupled().iter().zip(&mut state.vel) {
                let k = self.slot[i as usize] as usize;
                *v += Vec2::new(self.ax[k], self.ay[k]) * dt;
            }
            let bounds = crate::method::Bounds {
                solid,
                tank: Vec2::new(params.tank.width, params.tank.height),
            };
            coupling.advance(&mut state.pos, &mut state.vel, mass, dt, &bounds);
            for ((&i, v), v0) in coupling.coupled().iter().zip(&state.vel).zip(start.iter()) {
                let k = self.slot[i as usize] as usize;
                let a = (*v - *v0) / dt;
                (self.ax[k], self.ay[k]) = (a.x, a.y);
            }
        }
        let t = counters.lap("springs", t);
        self.integrate_stage(params, dt, solid, counters);
        counters.lap("integrate", t);
    }

    /// Particles loaded.
    fn len(&self) -> usize {
        self.sorted.id.len()
    }

    /// Copies `particles` into the solver's columns, in the order of the
    /// last load's last sort where there are as many particles as then (most
    /// often the same ones, moved a frame on), else in index order. The first
    /// substep's sort puts them into cell order: from the last order it finds
    /// them nearly sorted, as every later substep does, instead of scattered
    /// (water that has mixed for a while has its indices all over the tank).
    /// Any order sorts into the same cells; only the order within a cell,
    /// and so the last bits of the sums, depends on it.
    pub fn load(&mut self, particles: &Particles) {
        let n = particles.len();
        if self.sorted.len() != n {
            self.sorted.id.clear();
            self.sorted.id.extend(0..n as u32);
        }
        self.broken.clear();
        self.sorted.gather(particles);
    }

    /// Writes the loaded particles' state back to `particles` and marks the
    /// particles the guard found broken for removal.
    pub fn store(&mut self, particles: &mut Particles) {
        self.store_state(particles);
        for &i in &self.broken {
            particles.mark_removed(i as usize);
        }
        self.broken.clear();
    }

    /// Position, velocity, density and pressure back into `particles`.
    fn store_state(&mut self, particles: &mut Particles) {
        debug_assert_eq!(
            self.len(),
            particles.len(),
            "particles changed inside a frame"
        );
        self.sorted.slots(&mut self.slot);
        let (rho, p) = (&self.dens.rho, &self.dens.p);
        self.sorted
            .scatter(particles, &self.slot, |_, k| (rho[k], p[k]));
    }

    /// Stage 1: sorts the loaded particles into the grid again (stable, so
    /// the order depends only on the positions and the order before).
    /// (The stages are public so benchmarks time what a substep runs.)
    pub fn neighbour_stage(&mut self, params: &Params) {
        let n = self.len();
        let h = params.support_radius;
        let nx = ((params.tank.width / h).ceil() as usize).max(1);
        let ny = ((params.tank.height / h).ceil() as usize).max(1);
        self.grid
            .build_cells_xy(&self.sorted.x[..n], &self.sorted.y[..n], nx, ny, h);
        self.spare.resize(n);
        let (from, to, order) = (&self.sorted, &mut self.spare, self.grid.order());
        // The state columns with their padding (a short run's move may read
        // past the last particle); the indices have none.
        let (fx, fy, fvx, fvy, fid) = (
            &from.x[..n + SHORT_RUN],
            &from.y[..n + SHORT_RUN],
            &from.vx[..n + SHORT_RUN],
            &from.vy[..n + SHORT_RUN],
            &from.id[..n],
        );
        let (state, ids) = par_state_chunks(to, n);
        state
            .zip(ids.par_chunks_mut(CHUNK))
            .zip(order[..n].par_chunks(CHUNK))
            .for_each(|((((x, y), (vx, vy)), id), order)| {
                // Most particles keep their place beside the same others: the
                // order is mostly runs of consecutive positions, each copied
                // whole.
                let mut k = 0;
                for run in order.chunk_by(|&a, &b| b == a + 1) {
                    let (j, len) = (run[0] as usize, run.len());
                    copy_run(x, k, fx, j, len);
                    copy_run(y, k, fy, j, len);
                    copy_run(vx, k, fvx, j, len);
                    copy_run(vy, k, fvy, j, len);
                    copy_run(id, k, fid, j, len);
                    k += len;
                }
            });
        std::mem::swap(&mut self.sorted, &mut self.spare);
    }

    /// Stage 2: density and pressure, eqs. (2)-(3), in cell order.
    /// Needs [`Self::neighbour_stage`] first.
    pub fn density_stage(&mut self, params: &Params, mass: f32) {
        let kern = Kernels::new(params.support_radius, params.kernel_norm);
        if params.wcsph.wall_compensation {
            self.walls
                .update(&kern, mass, params.particle_spacing, params.rest_density);
        }
        let n = self.len();
        let d = &mut self.dens;
        let columns = [
            &mut d.rho,
            &mut d.p,
            &mut d.inv_rho,
            &mut d.p_term,
            &mut d.visc_term,
        ];
        for col in columns {
            pad_to(col, n);
        }
        let scales = ForceScales::new(params, mass, &kern);
        let (grid, c) = (&self.grid, &self.sorted);
        let kernel = DensityKernel::new(c, &kern);
        let scale = mass * kern.poly6_coef;
        let (k, rho0, clamp) = (
            params.wcsph.pressure_stiffness,
            params.rest_density,
            params.wcsph.clamp_negative_pressure,
        );
        let walls = params.wcsph.wall_compensation.then_some(&self.walls);
        let (w, h) = (params.tank.width, params.tank.height);
        let terms = d.p_term[..n]
            .par_chunks_mut(CHUNK)
            .zip(d.visc_term[..n].par_chunks_mut(CHUNK));
        d.rho[..n]
            .par_chunks_mut(CHUNK)
            .zip(d.p[..n].par_chunks_mut(CHUNK))
            .zip(d.inv_rho[..n].par_chunks_mut(CHUNK))
            .zip(terms)
            .enumerate()
            .for_each(|(chunk, (((rho, p), inv), (p_term, visc_term)))| {
                let (k0, len) = (chunk * CHUNK, rho.len());
                // The neighbour sums first, into the chunk's own buffer, then
                // the rest as a stream over it.
                let mut sums = [0.0; CHUNK];
                kernel.sums_into(grid, k0..k0 + len, &mut sums[..len]);
                for (r, sum) in rho.iter_mut().zip(&sums[..len]) {
                    *r = scale * sum; // eq. (2)
                }
                if let Some(walls) = walls {
                    let (x, y) = (&c.x[k0..k0 + len], &c.y[k0..k0 + len]);
                    walls.add_density(x, y, (w, h), rho);
                }
                // Apart from the walls' branches, so that the compiler
                // vectorises it (the division was a tenth of the stage).
                let terms = p_term.iter_mut().zip(visc_term.iter_mut());
                let outs = p.iter_mut().zip(inv.iter_mut()).zip(terms);
                for (((p, inv), (pt, vt)), &r) in outs.zip(&*rho) {
                    let pressure = k * (r - rho0); // eq. (3)
                    *p = if clamp { pressure.max(0.0) } else { pressure };
                    *inv = 1.0 / r;
                    *pt = *p * *inv * scales.pressure;
                    *vt = *inv * scales.viscosity;
                }
            });
    }

    /// The accelerations of the last force stage (with the coupling's, in a
    /// substep that had them), by particle index [m/s²]. Allocates: for tests
    /// and tools.
    pub fn accelerations(&self) -> Vec<Vec2> {
        let mut acc = vec![Vec2::ZERO; self.len()];
        for (k, &i) in self.sorted.id.iter().enumerate() {
            acc[i as usize] = Vec2::new(self.ax[k], self.ay[k]);
        }
        acc
    }

    /// Stage 3: pressure, viscosity and gravity, eqs. (4)-(5), as
    /// accelerations in cell order. Needs the density stage.
    pub fn force_stage(&mut self, params: &Params, mass: f32) {
        let kern = Kernels::new(params.support_radius, params.kernel_norm);
        let n = self.len();
        self.ax.resize(n, 0.0);
        self.ay.resize(n, 0.0);
        let (grid, c, sp, sinv) = (&self.grid, &self.sorted, &self.dens.p, &self.dens.inv_rho);
        let gravity = params.gravity;
        let walls = params.wcsph.wall_compensation.then_some(&self.walls);
        let (w, th) = (params.tank.width, params.tank.height);
        let kernel = ForceKernel::new(c, &self.dens, params, mass, &kern);
        self.ax
            .par_chunks_mut(CHUNK)
            .zip(self.ay.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(chunk, (ax, ay))| {
                let (k0, len) = (chunk * CHUNK, ax.len());
                // As in the density stage: the sums into a buffer, then a stream.
                let mut sums = [[0.0; 2]; CHUNK];
                kernel.sums_into(grid, k0..k0 + len, &mut sums[..len]);
                if let Some(walls) = walls {
                    let points = (&c.x[k0..k0 + len], &c.y[k0..k0 + len], &sp[k0..k0 + len]);
                    walls.add_push(points, (w, th), &mut sums[..len]);
                }
                let inv = &sinv[k0..k0 + len];
                for ((ax, ay), (&f, &inv)) in ax.iter_mut().zip(ay).zip(sums.iter().zip(inv)) {
                    let a = Vec2::from(f) * inv + gravity;
                    (*ax, *ay) = (a.x, a.y);
                }
            });
    }

    /// Stage 5 (after the coupling's forces), one stream over the particles:
    /// semi-implicit Euler with depth damping (section 2.5.2) over `dt`, then
    /// the walls and the divergence guard (see [`passes::walls_and_guard`])
    /// and the push out of `solid`. Needs the force stage.
    pub fn integrate_stage(
        &mut self,
        params: &Params,
        dt: f32,
        solid: Option<&KinematicSolid>,
        counters: &mut Counters,
    ) {
        let damping = params.depth_damping;
        if damping.enabled {
            self.surface.measure(&self.grid);
        }
        let n = self.len();
        let (grid, surface) = (&self.grid, &self.surface);
        let damper = passes::Damper::new(&damping, dt);
        let guard = passes::Guard::new(params);
        let solid = solid.filter(|s| !s.is_empty());
        let tank = Vec2::new(params.tank.width, params.tank.height);
        let (ax, ay) = (&self.ax, &self.ay);
        let c = &mut self.sorted;
        let (clamped, bad, touched) = par_state_chunks(c, n)
            .0
            .enumerate()
            .map(|(chunk, ((x, y), (vx, vy)))| {
                let (k0, len) = (chunk * CHUNK, x.len());
                // The scalar part first, into the chunk's own buffer: the
                // damping factor.
                let (a_x, a_y) = (&ax[k0..k0 + len], &ay[k0..k0 + len]);
                let mut factor = [1.0; CHUNK];
                if damping.enabled {
                    let cells = &grid.sorted_cell()[k0..k0 + len];
                    for ((f, &cell), &y) in factor.iter_mut().zip(cells).zip(&*y) {
                        *f = damper.factor(surface.depth(grid, cell, y));
                    }
                }
                // Then the stream proper, eight particles at a time.
                let step = Integrator { dt, guard };
                let mut sums = (0u64, 0u64, 0u64);
                let whole = len - len % STREAM_LANES;
                for o in (0..whole).step_by(STREAM_LANES) {
                    let span = o..o + STREAM_LANES;
                    let (c, b) = step.eight(
                        [&mut x[span.clone()], &mut y[span.clone()]],
                        [&mut vx[span.clone()], &mut vy[span.clone()]],
                        [&a_x[span.clone()], &a_y[span.clone()]],
                        &factor[span],
                    );
                    sums.0 += c;
                    sums.1 += b;
                }
                for o in whole..len {
                    let (c, b) = step.one(
                        [&mut x[o], &mut y[o]],
                        [&mut vx[o], &mut vy[o]],
                        [a_x[o], a_y[o]],
                        factor[o],
                    );
                    sums.0 += c;
                    sums.1 += b;
                }
                if let Some(solid) = solid {
                    for o in 0..len {
                        let mut pos = Vec2::new(x[o], y[o]);
                        let mut vel = Vec2::new(vx[o], vy[o]);
                        if passes::push_one_out(&mut pos, &mut vel, solid, tank) {
                            (x[o], y[o], vx[o], vy[o]) = (pos.x, pos.y, vel.x, vel.y);
                            sums.2 += 1;
                        }
                    }
                }
                sums
            })
            .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        counters.speed_clamped += clamped;
        counters.touched += touched;
        if bad > 0 {
            c.park_broken(&guard, &mut self.broken);
            counters.diverged += bad;
        }
    }
}

/// A neighbour loop's sums over row groups ([`for_each_row_group`]): the
/// particles in lanes, their candidates one at a time, rather than a cell's
/// particles four at a time against a vector of candidates (as FLIP's
/// separation walks). With eight lanes, four particles' sums and operands do
/// not fit AVX2's sixteen registers beside a vector of candidates, and each
/// group would end in lane sums; with the particles in lanes a lane
/// evaluates about 46 candidates instead of 40, but the loop keeps its
/// operands and sums in registers: density 1.06-1.12x and forces 1.14-1.19x
/// faster, measured in one process with the two alternating call by call.
trait RowSums {
    type Sum: Copy;

    /// The sums of the [`LANES`] particles from sorted position `first`, one
    /// a lane, over `runs` (a row group's) a candidate at a time, in lanes
    /// `L`. The lanes past the group hold the next positions or the columns'
    /// padding; their sums are not used.
    fn row_sums<L: Lane>(&self, runs: &[Range<usize>; 3], first: usize) -> [Self::Sum; LANES];

    /// The sums for the sorted positions `range` into `out` (one per
    /// position), on the selected path ([`simd::selected`]): both give the
    /// same bits.
    #[inline(always)]
    fn sums_into(&self, grid: &Grid, range: Range<usize>, out: &mut [Self::Sum])
    where
        Self: Sized,
    {
        match simd::selected() {
            #[cfg(all(
                target_arch = "x86_64",
                target_feature = "avx2",
                target_feature = "fma"
            ))]
            simd::Path::Avx2 => self.sums_into_with::<wide::f32x8>(grid, range, out),
            _ => self.sums_into_with::<Plain>(grid, range, out),
        }
    }

    /// [`Self::sums_into`] in lanes `L`. The group's closure is inlined into
    /// the walk: left as a call per group (the compiler's choice for a body
    /// this large), the density stage took 6-10% longer and the force stage
    /// 3-5%.
    #[inline(always)]
    fn sums_into_with<L: Lane>(&self, grid: &Grid, range: Range<usize>, out: &mut [Self::Sum])
    where
        Self: Sized,
    {
        let k0 = range.start;
        for_each_row_group(
            grid,
            range,
            LANES,
            #[inline(always)]
            |first, len, runs| {
                let sums = self.row_sums::<L>(runs, first);
                // All the lanes' sums where `out` has room (the groups after
                // this one write over the rest): a fixed-size move, not a
                // call to `memcpy` for a few values a group (3% of the
                // density stage).
                let at = first - k0;
                if at + LANES <= out.len() {
                    out[at..at + LANES].copy_from_slice(&sums);
                } else {
                    out[at..at + len].copy_from_slice(&sums[..len]);
                }
            },
        );
    }
}

/// The constants of the force loop's two terms, eqs. (4) and (5): the
/// signs of eq. (7) and of r_ij are folded into the loop's use of r_i - r_j,
/// and the printed 1/2 is dropped (see `PressureForm`). The loop works with
/// 2/r and 2 (h - r) ([`Lane::twice_inverse_sqrt`]): the pressure term,
/// (h - r)² / r, comes out 8 times too large and the viscosity term, h - r,
/// twice, so the constants carry 1/8 and 1/2. Powers of two, they change no
/// bit of the force.
#[derive(Clone, Copy)]
struct ForceScales {
    pressure: f32,
    viscosity: f32,
}

impl ForceScales {
    fn new(params: &Params, mass: f32, kern: &Kernels) -> Self {
        Self {
            pressure: mass * kern.spiky_coef / 8.0,
            viscosity: params.wcsph.viscosity * mass * kern.visc_coef / 2.0,
        }
    }
}

/// One substep's semi-implicit Euler step with the walls and the guard
/// ([`passes::Guard`]), for one particle or eight: the same operations in
/// the same order, so both give the same bits.
struct Integrator {
    dt: f32,
    guard: passes::Guard,
}

impl Integrator {
    /// Steps one particle with acceleration `a` and velocity factor `f`.
    /// Returns (1 if its speed was clamped, 1 if it is not finite).
    #[inline(always)]
    fn one(
        &self,
        [x, y]: [&mut f32; 2],
        [vx, vy]: [&mut f32; 2],
        [ax, ay]: [f32; 2],
        f: f32,
    ) -> (u64, u64) {
        *vx = (*vx + ax * self.dt) * f;
        *vy = (*vy + ay * self.dt) * f;
        *x += *vx * self.dt;
        *y += *vy * self.dt;
        self.guard.apply_xy([x, y], [vx, vy])
    }

    /// [`Self::one`] for the eight particles of the slices (each of length
    /// [`STREAM_LANES`]); returns how many were clamped and how many not finite.
    #[inline(always)]
    fn eight(
        &self,
        [x, y]: [&mut [f32]; 2],
        [vx, vy]: [&mut [f32]; 2],
        [ax, ay]: [&[f32]; 2],
        f: &[f32],
    ) -> (u64, u64) {
        let dt = f32x8::splat(self.dt);
        let f = eight(f);
        let mut u = (eight(vx) + eight(ax) * dt) * f;
        let mut w = (eight(vy) + eight(ay) * dt) * f;
        let mut px = eight(x) + u * dt;
        let mut py = eight(y) + w * dt;
        let counts = self.guard.apply_x8([&mut px, &mut py], [&mut u, &mut w]);
        for (col, v) in [(x, px), (y, py), (vx, u), (vy, w)] {
            col.copy_from_slice(&v.to_array());
        }
        counts
    }
}

/// What the density loop reads: the sorted columns and h².
struct DensityKernel<'a> {
    c: &'a CellOrdered,
    h2: f32,
}

impl<'a> DensityKernel<'a> {
    fn new(c: &'a CellOrdered, kern: &Kernels) -> Self {
        Self { c, h2: kern.h2 }
    }
}

impl RowSums for DensityKernel<'_> {
    type Sum = f32;

    /// Σ_j (h² - r²)³ over the candidates (eqs. 2 and 6 without their
    /// constant), into four sums a lane (one sum would wait on each addition
    /// before the next).
    #[inline(always)]
    fn row_sums<L: Lane>(&self, runs: &[Range<usize>; 3], first: usize) -> [f32; LANES] {
        let c = self.c;
        let (xi, yi) = (L::load(&c.x, first), L::load(&c.y, first));
        let (h2, zero) = (L::splat(self.h2), L::splat(0.0));
        let mut acc = [zero; 4];
        let add = |acc: &mut L, xj: f32, yj: f32| {
            let dx = xi - L::splat(xj);
            let dy = yi - L::splat(yj);
            let w = dx.mul_neg_add(dx, dy.mul_neg_add(dy, h2)).max_of(zero);
            *acc = (w * w).mul_add(w, *acc); // eq. (6)
        };
        for run in runs {
            let xs = &c.x[run.clone()];
            let ys = &c.y[run.clone()][..xs.len()];
            let whole = xs.len() - xs.len() % 4;
            for (x, y) in xs[..whole].chunks_exact(4).zip(ys[..whole].chunks_exact(4)) {
                for q in 0..4 {
                    add(&mut acc[q], x[q], y[q]);
                }
            }
            for (q, (&x, &y)) in xs[whole..].iter().zip(&ys[whole..]).enumerate() {
                add(&mut acc[q], x, y);
            }
        }
        ((acc[0] + acc[1]) + (acc[2] + acc[3])).to_array()
    }
}

/// What the force loop reads: the sorted columns, each candidate's own
/// factors (`p_term`, `visc_term`: the density stage's) and the kernel's
/// constants.
struct ForceKernel<'a> {
    c: &'a CellOrdered,
    sp: &'a [f32],
    sinv: &'a [f32],
    p_term: &'a [f32],
    visc_term: &'a [f32],
    /// Twice the support radius (see [`ForceScales`]).
    two_h: f32,
    r_min2: f32,
    /// `sign` (of the pressure form) times the pressure constant: p_i's.
    pi_scale: f32,
}

impl<'a> ForceKernel<'a> {
    fn new(
        c: &'a CellOrdered,
        d: &'a Densities,
        params: &Params,
        mass: f32,
        kern: &Kernels,
    ) -> Self {
        // With p_j + sign * p_i this is the symmetric (+1) or difference (-1) form.
        let sign = match params.wcsph.pressure_form {
            PressureForm::Symmetric => 1.0,
            PressureForm::Difference => -1.0,
        };
        let press_scale = ForceScales::new(params, mass, kern).pressure;
        Self {
            c,
            sp: &d.p,
            sinv: &d.inv_rho,
            p_term: &d.p_term,
            visc_term: &d.visc_term,
            two_h: 2.0 * kern.h,
            r_min2: (1e-6 * kern.h) * (1e-6 * kern.h),
            pi_scale: sign * press_scale,
        }
    }
}

impl<'a> RowSums for ForceKernel<'a> {
    type Sum = [f32; 2];

    /// The sums over the candidates of eq. (4) plus eq. (5), with their
    /// constants: the force on the particle without its 1/ρ_i, each pair's
    /// terms added in the candidates' order. The pressure and viscosity
    /// terms go into one sum per axis, their constants applied pair by pair.
    #[inline(always)]
    fn row_sums<L: Lane>(&self, runs: &[Range<usize>; 3], first: usize) -> [[f32; 2]; LANES] {
        let c = self.c;
        let at = |col: &[f32]| L::load(col, first);
        let (xi, yi, vxi, vyi) = (at(&c.x), at(&c.y), at(&c.vx), at(&c.vy));
        let pi = L::splat(self.pi_scale) * at(self.sp);
        let (two_h, r_min2, zero) = (L::splat(self.two_h), L::splat(self.r_min2), L::splat(0.0));
        let (mut fx, mut fy) = (zero, zero);
        for run in runs {
            let m = run.len();
            // Each of length m, so the loop's reads need no checks.
            let col = |col: &'a [f32]| &col[run.start..run.start + m];
            let (xs, ys, vxs, vys) = (col(&c.x), col(&c.y), col(&c.vx), col(&c.vy));
            let (invs, p_terms, visc_terms) =
                (col(self.sinv), col(self.p_term), col(self.visc_term));
            for k in 0..m {
                let inv_j = L::splat(invs[k]);
                let dx = xi - L::splat(xs[k]);
                let dy = yi - L::splat(ys[k]);
                // r_min² keeps r > 0 for the pair itself, which contributes 0.
                let r2 = dx.mul_add(dx, dy.mul_add(dy, r_min2));
                // Twice 1/r and twice h - r (see `ForceScales`).
                let inv_r = r2.twice_inverse_sqrt();
                let t = r2.mul_neg_add(inv_r, two_h).max_of(zero);
                // eq. (4): m (p_j ± p_i) / ρ_j |∇W| along r_i - r_j.
                let press = pi.mul_add(inv_j, L::splat(p_terms[k])) * inv_r * (t * t);
                // eq. (5): μ m (v_j - v_i) / ρ_j ∇²W.
                let visc = L::splat(visc_terms[k]) * t;
                fx = visc.mul_add(L::splat(vxs[k]) - vxi, press.mul_add(dx, fx));
                fy = visc.mul_add(L::splat(vys[k]) - vyi, press.mul_add(dy, fy));
            }
        }
        let (fx, fy) = (fx.to_array(), fy.to_array());
        std::array::from_fn(|q| [fx[q], fy[q]])
    }
}

/// The eight values of `col` (of length [`STREAM_LANES`]) as a vector.
#[inline(always)]
fn eight(col: &[f32]) -> f32x8 {
    let lanes: [f32; STREAM_LANES] = col.try_into().expect("eight values");
    f32x8::from(lanes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same value, or both not a number (whose payload is not promised).
    fn same(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// The scalar and the AVX2 lanes give the same density and force sums
    /// bit for bit, each particle's from its own candidates: a stirred,
    /// settling tank whose cells hold from none to many particles, over
    /// chunks of positions as the stages take them. (`tests/reference.rs`
    /// checks the sums against a brute-force sum.)
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    #[test]
    fn both_paths_give_the_same_sums_bit_for_bit() {
        let mut params = Params::paper_wcsph();
        let mut particles = crate::scenario::dam_break_with(&mut params, 3000);
        let mut solver = Wcsph::default();
        let mut counters = Counters::default();
        for _ in 0..20 {
            solver.step_frame(
                Frame::new(&mut particles, &params, 1.0 / 60.0),
                &mut counters,
            );
        }
        let mass = params.particle_mass();
        solver.load(&particles);
        solver.neighbour_stage(&params);
        solver.density_stage(&params, mass);
        let n = solver.len();
        fn by<L: Lane>(solver: &Wcsph, params: &Params, mass: f32) -> (Vec<f32>, Vec<[f32; 2]>) {
            let kern = Kernels::new(params.support_radius, params.kernel_norm);
            let density = DensityKernel::new(&solver.sorted, &kern);
            let force = ForceKernel::new(&solver.sorted, &solver.dens, params, mass, &kern);
            let n = solver.len();
            let (mut d, mut f) = (vec![0.0; n], vec![[0.0; 2]; n]);
            for k0 in (0..n).step_by(CHUNK) {
                let k1 = (k0 + CHUNK).min(n);
                density.sums_into_with::<L>(&solver.grid, k0..k1, &mut d[k0..k1]);
                force.sums_into_with::<L>(&solver.grid, k0..k1, &mut f[k0..k1]);
            }
            (d, f)
        }
        let (d_plain, f_plain) = by::<Plain>(&solver, &params, mass);
        let (d_avx, f_avx) = by::<wide::f32x8>(&solver, &params, mass);
        assert!(d_plain.iter().any(|&d| d > 0.0) && f_plain.iter().any(|f| f[0] != 0.0));
        for k in 0..n {
            assert_eq!(d_plain[k].to_bits(), d_avx[k].to_bits(), "density {k}");
            assert_eq!(
                f_plain[k].map(f32::to_bits),
                f_avx[k].map(f32::to_bits),
                "force {k}"
            );
        }
    }

    /// Runs of every length, copied one after another as the permutation
    /// copies them, leave exactly the runs' values in place: what a short
    /// run's move writes past its end is written again by the next run.
    #[test]
    fn runs_copied_in_order_give_the_gathered_values() {
        let from: Vec<u32> = (0..300).map(|k| 1000 + k).collect();
        let lengths = [1, 2, 3, 7, 8, 9, 16, 1, 5, 12, 4, 1, 1, 30];
        let mut order = Vec::new();
        let mut start = 40;
        for (r, &len) in lengths.iter().enumerate() {
            // Runs from all over the source, the last ending at its end.
            start = if r + 1 == lengths.len() {
                from.len() - len
            } else {
                (start * 7 + 13) % 250
            };
            order.extend(start..start + len);
        }
        let mut to = vec![0; order.len()];
        let mut k = 0;
        for run in order.chunk_by(|&a, &b| b == a + 1) {
            copy_run(&mut to, k, &from, run[0], run.len());
            k += run.len();
        }
        let want: Vec<u32> = order.iter().map(|&j| from[j]).collect();
        assert_eq!(to, want);
    }

    /// The eight-lane step gives the one-particle step's bits lane by lane,
    /// for particles inside, past each wall, in a corner, too fast and not
    /// finite, and counts as it does.
    #[test]
    fn eight_lanes_step_as_one_particle_does() {
        let params = Params::default();
        let guard = passes::Guard::new(&params);
        let (w, h) = (params.tank.width, params.tank.height);
        let step = Integrator { dt: 0.004, guard };
        let x0 = [
            0.5 * w,
            -0.01,
            w + 0.02,
            0.3 * w,
            0.7 * w,
            f32::NAN,
            0.0,
            0.2 * w,
        ];
        let y0 = [
            0.5 * h,
            0.4 * h,
            0.2 * h,
            -0.03,
            h + 0.01,
            0.5 * h,
            0.0,
            0.9 * h,
        ];
        let vx0 = [0.1, -2.0, 3.0, 0.0, 1.0, 0.0, -1.0, 50.0 * params.max_speed];
        let vy0 = [-0.2, 0.5, -1.0, -4.0, 2.0, 0.0, -1.0, 1.0];
        let ax = [0.0, 1.0, -3.0, 0.5, 0.0, 0.0, 0.0, 2.0];
        let ay = [-9.8; STREAM_LANES];
        let f = [1.0, 0.99, 0.5, 1.0, 0.9, 1.0, 1.0, 0.97];
        let (mut x, mut y, mut vx, mut vy) = (x0, y0, vx0, vy0);
        let eight = step.eight([&mut x, &mut y], [&mut vx, &mut vy], [&ax, &ay], &f);
        let mut one = (0, 0);
        for k in 0..STREAM_LANES {
            let (mut px, mut py, mut u, mut v) = (x0[k], y0[k], vx0[k], vy0[k]);
            let (c, b) = step.one([&mut px, &mut py], [&mut u, &mut v], [ax[k], ay[k]], f[k]);
            one = (one.0 + c, one.1 + b);
            for (got, want) in [(x[k], px), (y[k], py), (vx[k], u), (vy[k], v)] {
                assert!(same(got, want), "lane {k}: {got} against {want}");
            }
            if k != 5 {
                assert!(
                    (0.0..=w).contains(&px) && (0.0..=h).contains(&py),
                    "lane {k}"
                );
            }
        }
        // Lane 7 is too fast, lane 5 not finite.
        assert_eq!(one, (1, 1));
        assert_eq!(eight, one);
    }
}
