//! The tank: particles, jelly links and the solver, and the verbs that change
//! them. Particles are added only by [`Tank::spawn`] (or [`Tank::load`]),
//! removed only by [`Tank::remove_marked`] and put in another order only by
//! [`Tank::reorder`], the two places links and each particle's place in its
//! body's picture ([`Tank::lattice`]) follow the particles' new indices.

use sph_core::{
    Counters, Frame, FrameReport, KinematicSolid, Material, Melt, NewParticle, Params, Particles,
    REMOVED, Readback, Solver,
};
use springs::{SpringParams, Springs};

use crate::show::gpu_solver::GpuSolvers;

/// Frames between two reorders of the particles into the solver's cell
/// order ([`Solver::reorder`]): about a second of the show. Water moves
/// little in a second, so the order stays near cell order, and a reorder
/// (every column and link rewritten, about a millisecond at 50,000
/// particles) costs little against the frames it speeds up.
const REORDER_EVERY: u64 = 60;

/// Particles, their links and the solver that moves them.
#[derive(Debug)]
pub struct Tank {
    particles: Particles,
    springs: Springs,
    solver: Solver,
    /// The threads the solver's own pool was given ([`Self::set_threads`]).
    threads: Option<usize>,
    /// Frames stepped, for [`REORDER_EVERY`].
    frames: u64,
    /// The GPU's solver, where `sph.solver` asks for it.
    gpu: GpuSolvers,
    /// The particles it has room for: the show's size, which `auto`
    /// measures the solvers at.
    capacity: usize,
    /// Each particle's cell (column, row) in its body's picture grid.
    lattice: Vec<[u16; 2]>,
    /// Counts every change of which particles there are, their order or
    /// their links, so that what is built from them is built again.
    generation: u64,
    /// The water's colours melting together, after each frame.
    melt: Melt,
}

impl Tank {
    /// An empty tank with room for `capacity` particles, solved as `sph`
    /// says, jelly linked as `springs` says.
    pub fn new(sph: &Params, springs: SpringParams, capacity: usize) -> Self {
        Self::with_gpu(sph, springs, capacity, GpuSolvers::default())
    }

    /// [`Self::new`] with the GPU's solvers (its adapter) of an earlier tank.
    fn with_gpu(sph: &Params, springs: SpringParams, capacity: usize, gpu: GpuSolvers) -> Self {
        let mut tank = Self {
            particles: Particles::with_capacity(capacity),
            springs: Springs::new(springs),
            solver: Solver::for_params(sph),
            threads: None,
            frames: 0,
            gpu,
            capacity,
            lattice: Vec::with_capacity(capacity),
            generation: 0,
            melt: Melt::default(),
        };
        tank.gpu.provide(&mut tank.solver, sph, capacity);
        tank
    }

    /// Where the simulation runs and why, where `sph.solver` is `auto` or
    /// `gpu-flip` (see [`GpuSolvers::choice`]).
    pub fn solver_choice(&self) -> Option<&str> {
        self.gpu.choice()
    }

    /// Runs the GPU's solver on `compute`, the renderer's device
    /// ([`GpuSolvers::adopt`]).
    pub fn share_device(&mut self, compute: sph_gpu::Compute) {
        self.gpu.adopt(compute, &mut self.solver);
    }

    /// The device the GPU's solver runs on, once one was opened.
    pub fn solver_device(&self) -> Option<&wgpu::Device> {
        self.gpu.device()
    }

    /// The buffer and count of the positions the GPU's solver left on the
    /// renderer's device for the first particles, while it runs there on a
    /// device shared ([`Self::share_device`], [`sph_gpu::GpuFlip::positions`]).
    pub fn device_positions(&self) -> Option<(&wgpu::Buffer, usize)> {
        if !self.gpu.shared() {
            return None;
        }
        self.solver.method::<sph_gpu::GpuFlip>()?.positions()
    }

    /// The method the solver runs (for `auto`, the one it chose).
    pub fn solver_kind(&self) -> sph_core::SolverKind {
        self.solver.kind()
    }

    /// Runs the solver on a pool of its own with `threads` workers (0: one
    /// a core), when that is not already so. Where the system refuses the
    /// threads, it says so once and the solver stays on the pool it had.
    pub fn set_threads(&mut self, threads: usize) {
        if self.threads == Some(threads) {
            return;
        }
        self.threads = Some(threads);
        match self.solver.use_own_pool(threads) {
            Ok(()) => log::info!("simulation on {} threads", self.solver.threads()),
            Err(e) => log::warn!("show.threads = {threads}: cannot start the threads ({e})"),
        }
    }

    /// The particles.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The jelly links.
    pub fn springs(&self) -> &Springs {
        &self.springs
    }

    /// Each particle's cell (column, row) in the picture grid of its body
    /// at spawn, by particle index: where its picture is pinned to it.
    pub fn lattice(&self) -> &[[u16; 2]] {
        &self.lattice
    }

    /// The jelly's pieces: the sets of particles their links join (particle
    /// indices, ascending), as the tank stands now.
    pub fn linked_pieces(&mut self) -> Vec<Vec<u32>> {
        self.springs.pieces(&self.particles)
    }

    /// Changes whenever particles come or go, change order, or links tear.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Whether each particle's density and pressure are kept current after
    /// a frame (on unless told otherwise: a dump reads them; the GPU's
    /// solver then reads them back a frame, 8 bytes a particle).
    pub fn keep_density_and_pressure(&mut self, keep: bool) {
        self.solver.keep_density_and_pressure(keep);
    }

    /// When the particles come back from a device ([`Readback`]; each
    /// frame unless told). The tank's own verbs are the only changes made
    /// to the particles between frames, and each reports its moves to the
    /// solver, as the other ways need.
    pub fn set_readback(&mut self, readback: Readback) {
        self.solver.set_readback(readback);
    }

    /// Brings the particles up to the last frame where part of it is still
    /// on its way back from the device (a dump, a test).
    pub fn settle(&mut self) {
        self.solver.settle(&mut self.particles);
    }

    /// The solver's stage timers and guard counts.
    pub fn counters(&self) -> &Counters {
        &self.solver.counters
    }

    /// Particles in the tank, those queued for removal included.
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    /// True when the tank holds no particle.
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// Particles that stay after the queued removals.
    pub fn alive(&self) -> usize {
        self.particles.len() - self.particles.pending_removals()
    }

    /// Adds one body of `material` (linked when it is jelly), at particle
    /// spacing and rest density of `sph`, its particles at the cells
    /// `lattice` names in its picture grid (missing ones at cell 0, 0).
    /// Returns its body id.
    pub fn spawn(
        &mut self,
        body: impl IntoIterator<Item = NewParticle>,
        lattice: &[[u16; 2]],
        material: Material,
        sph: &Params,
    ) -> u32 {
        let (id, range) = self.particles.spawn_body(body, material, sph.rest_density);
        let cells = lattice.iter().copied().chain(std::iter::repeat([0, 0]));
        self.lattice.extend(cells.take(range.len()));
        if sph.material(material).linked {
            self.springs
                .link_body(&self.particles, range, sph.particle_spacing);
        }
        self.generation += 1;
        id
    }

    /// Replaces everything in the tank with `particles` (a prepared scene:
    /// benches, scenarios), linking each body of a linked material; each
    /// body's particles get the cells of a grid of one spacing over the
    /// body as it lies (row 0 at its top).
    pub fn load(&mut self, particles: Particles, sph: &Params) {
        let spacing = sph.particle_spacing;
        self.particles = particles;
        self.solver.replaced();
        self.lattice.clear();
        self.generation += 1;
        self.springs.clear();
        let p = &self.particles;
        let mut start = 0;
        while start < p.len() {
            let body = p.body()[start];
            let end = (start..p.len())
                .find(|&i| p.body()[i] != body)
                .unwrap_or(p.len());
            if sph.material(p.kind()[start]).linked {
                self.springs.link_body(p, start..end, spacing);
            }
            let pos = &p.pos()[start..end];
            let left = pos.iter().map(|q| q.x).fold(f32::INFINITY, f32::min);
            let top = pos.iter().map(|q| q.y).fold(f32::NEG_INFINITY, f32::max);
            let cell = |d: f32| (d / spacing).round().clamp(0.0, f32::from(u16::MAX)) as u16;
            self.lattice
                .extend(pos.iter().map(|q| [cell(q.x - left), cell(top - q.y)]));
            start = end;
        }
    }

    /// Queues every particle for removal.
    pub fn clear(&mut self) {
        self.particles.mark_all_removed();
    }

    /// Removes the particles queued for removal; links follow.
    pub fn remove_marked(&mut self) {
        if let Some(remap) = self.solver.apply_removals(&mut self.particles) {
            self.springs.remap(remap);
            follow(&mut self.lattice, remap);
            self.generation += 1;
        }
    }

    /// Takes new spring settings from the next frame.
    pub fn set_spring_params(&mut self, params: SpringParams) {
        self.springs.params = params;
    }

    /// Advances the tank by `dt` seconds, around `solid` when there is one
    /// (a visitor's live shadow); over-stretched links tear and particles
    /// the divergence guard gave up on go, links with them.
    pub fn step(&mut self, sph: &Params, dt: f32, solid: Option<&KinematicSolid>) -> FrameReport {
        self.gpu.provide(&mut self.solver, sph, self.capacity);
        let report = self.solver.step(
            Frame::new(&mut self.particles, sph, dt)
                .coupled(&mut self.springs)
                .around(solid),
        );
        if self.springs.tear(&self.particles) > 0 {
            self.generation += 1;
        }
        self.remove_marked();
        let t = std::time::Instant::now();
        let (melt, particles) = (&mut self.melt, &mut self.particles);
        self.solver.on_pool(|| melt.apply(particles, sph, dt));
        self.solver.counters.lap("melt", t);
        self.frames += 1;
        if self.frames.is_multiple_of(REORDER_EVERY) {
            self.reorder();
        }
        report
    }

    /// Puts the particles in the solver's last cell order, links following
    /// (nothing happens where the solver has none for them).
    pub fn reorder(&mut self) {
        if let Some(remap) = self.solver.reorder(&mut self.particles) {
            self.springs.remap(remap);
            follow(&mut self.lattice, remap);
            self.generation += 1;
        }
    }

    /// Empties the tank whatever state a panic left it in: particles, links
    /// and solver scratch are rebuilt; the counters are kept.
    pub fn reset(&mut self, sph: &Params, springs: SpringParams, capacity: usize) {
        let counters = std::mem::take(&mut self.solver.counters);
        let threads = self.threads;
        let gpu = std::mem::take(&mut self.gpu);
        let generation = self.generation + 1;
        let keep = self.solver.keeps_density_and_pressure();
        let readback = self.solver.readback();
        *self = Self::with_gpu(sph, springs, capacity, gpu);
        self.generation = generation;
        self.solver.counters = counters;
        self.solver.keep_density_and_pressure(keep);
        self.solver.set_readback(readback);
        if let Some(threads) = threads {
            self.set_threads(threads);
        }
    }

    /// For the panic drill only: breaks the invariant every solver relies on
    /// (all particle columns the same length), as a bug would.
    #[doc(hidden)]
    pub fn break_columns_for_drill(&mut self) {
        self.particles.break_columns_for_drill();
    }
}

/// `column` after particles moved: `remap[old]` is the new index or
/// [`REMOVED`].
fn follow<T: Copy + Default>(column: &mut Vec<T>, remap: &[u32]) {
    let kept = remap.iter().filter(|&&n| n != REMOVED).count();
    let mut moved = vec![T::default(); kept];
    for (old, &new) in remap.iter().enumerate() {
        if new != REMOVED
            && let (Some(slot), Some(&v)) = (moved.get_mut(new as usize), column.get(old))
        {
            *slot = v;
        }
    }
    *column = moved;
}

#[cfg(test)]
mod tests {
    use super::*;
    use sph_core::{Vec2, scenario};

    /// A reorder moves every column and every link with the particles: each
    /// link joins the same two particles (found by their positions) after
    /// it as before, and a jelly body's particles are still jelly.
    #[test]
    fn links_follow_the_particles_into_cell_order() {
        let mut sph = Params::default();
        let (particles, body) = scenario::pool_with_falling_body(&mut sph, 3000);
        let mut tank = Tank::new(&sph, SpringParams::default(), 4000);
        let mut jelly = particles;
        for k in jelly.kind_mut()[body].iter_mut() {
            *k = Material::Jelly;
        }
        tank.load(jelly, &sph);
        assert!(!tank.springs().links().is_empty(), "the body is linked");
        for _ in 0..5 {
            tank.step(&sph, 1.0 / 60.0, None);
        }
        let pos = tank.particles().pos().to_vec();
        let kinds = tank.particles().kind().to_vec();
        let ends = |t: &Tank| -> Vec<(Vec2, Vec2)> {
            let p = t.particles().pos();
            t.springs()
                .links()
                .iter()
                .map(|l| (p[l.a as usize], p[l.b as usize]))
                .collect()
        };
        let before = ends(&tank);
        let cell_of = |t: &Tank| -> Vec<(Vec2, [u16; 2])> {
            let mut v: Vec<_> = t
                .particles()
                .pos()
                .iter()
                .copied()
                .zip(t.lattice().iter().copied())
                .collect();
            v.sort_by(|a, b| a.0.x.total_cmp(&b.0.x).then(a.0.y.total_cmp(&b.0.y)));
            v
        };
        let cells = cell_of(&tank);
        tank.reorder();
        assert_eq!(
            cell_of(&tank),
            cells,
            "each particle keeps its picture cell"
        );
        assert_ne!(tank.particles().pos(), &pos[..], "the order changed");
        assert_eq!(ends(&tank), before, "every link joins the same particles");
        for (k, p) in tank.particles().pos().iter().enumerate() {
            let old = pos.iter().position(|q| q == p).expect("the same particles");
            assert_eq!(tank.particles().kind()[k], kinds[old], "particle at {p}");
        }
        // And the tank steps on.
        let report = tank.step(&sph, 1.0 / 60.0, None);
        assert!(report.substeps >= 1);
    }
}
