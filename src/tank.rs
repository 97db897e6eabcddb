//! The tank: particles, jelly links and the solver, and the verbs that change
//! them. Particles are added only by [`Tank::spawn`] (or [`Tank::load`]),
//! removed only by [`Tank::remove_marked`] and put in another order only by
//! [`Tank::reorder`], the two places links follow the particles' new
//! indices.

use sph_core::{
    Counters, FrameReport, KinematicSolid, Material, NewParticle, Params, Particles, Solver,
};
use springs::{SpringParams, Springs};

use crate::gpu_solver::GpuSolvers;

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
        };
        tank.gpu.provide(&mut tank.solver, sph);
        tank
    }

    /// Where the simulation runs and why, where `sph.solver` is `auto` or
    /// `gpu-flip` (see [`GpuSolvers::choice`]).
    pub fn solver_choice(&self) -> Option<&str> {
        self.gpu.choice()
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
    /// spacing and rest density of `sph`.
    pub fn spawn(
        &mut self,
        body: impl IntoIterator<Item = NewParticle>,
        material: Material,
        sph: &Params,
    ) {
        let (_, range) = self.particles.spawn_body(body, material, sph.rest_density);
        if sph.material(material).linked {
            self.springs
                .link_body(&self.particles, range, sph.particle_spacing);
        }
    }

    /// Replaces everything in the tank with `particles` (a prepared scene:
    /// benches, scenarios), linking each body of a linked material.
    pub fn load(&mut self, particles: Particles, sph: &Params) {
        let spacing = sph.particle_spacing;
        self.particles = particles;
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
            start = end;
        }
    }

    /// Queues every particle for removal.
    pub fn clear(&mut self) {
        self.particles.mark_all_removed();
    }

    /// Removes the particles queued for removal; links follow.
    pub fn remove_marked(&mut self) {
        if let Some(remap) = self.particles.apply_removals() {
            self.springs.remap(remap);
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
        self.gpu.provide(&mut self.solver, sph);
        let report =
            self.solver
                .step_frame_around(&mut self.particles, sph, dt, &mut self.springs, solid);
        self.springs.tear(&self.particles);
        self.remove_marked();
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
        }
    }

    /// Empties the tank whatever state a panic left it in: particles, links
    /// and solver scratch are rebuilt; the counters are kept.
    pub fn reset(&mut self, sph: &Params, springs: SpringParams, capacity: usize) {
        let counters = std::mem::take(&mut self.solver.counters);
        let threads = self.threads;
        let gpu = std::mem::take(&mut self.gpu);
        *self = Self::with_gpu(sph, springs, capacity, gpu);
        self.solver.counters = counters;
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
        tank.reorder();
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
