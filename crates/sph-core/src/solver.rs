//! The solver seam: one [`Solver`] that the show, `rutsubo simulate`, the
//! benches and the tests call, whatever method `Params::solver` names.
//!
//! A method is a [`Method`] (`method.rs`, the seam's traits) in `solvers/`;
//! adding one is a new file there and one line in [`method_for`]. Every method keeps the guarantees of the crate:
//! the same bits for any number of threads, no particle outside the tank, a
//! non-finite particle parked and queued for removal.

use crate::counters::Counters;
use crate::method::{Coupling, FrameReport, Method};
use crate::params::{Params, SolverKind};
use crate::particles::Particles;
use crate::solid::Solid;
use crate::solvers;

/// The registration table: the method of each kind.
fn method_for(kind: SolverKind) -> Box<dyn Method> {
    match kind {
        SolverKind::Wcsph => Box::new(solvers::wcsph::Wcsph::default()),
        SolverKind::Flip => Box::new(solvers::flip::Flip::default()),
    }
}

/// The solver the rest of the program calls: a method chosen by
/// `params.solver` (switched at the next frame when it changes), and its
/// counters.
#[derive(Debug)]
pub struct Solver {
    kind: SolverKind,
    method: Box<dyn Method>,
    /// Stage timers and guard counts of every frame stepped.
    pub counters: Counters,
}

impl Default for Solver {
    fn default() -> Self {
        Self::new(SolverKind::default())
    }
}

impl Solver {
    /// A solver of `kind` with empty scratch.
    pub fn new(kind: SolverKind) -> Self {
        Self {
            kind,
            method: method_for(kind),
            counters: Counters::default(),
        }
    }

    /// The solver `params` asks for.
    pub fn for_params(params: &Params) -> Self {
        Self::new(params.solver)
    }

    /// The method in use.
    pub fn kind(&self) -> SolverKind {
        self.kind
    }

    /// Advances `particles` by `frame_dt` seconds with nothing coupled.
    pub fn step_frame(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        frame_dt: f32,
    ) -> FrameReport {
        self.step_frame_with(particles, params, frame_dt, &mut ())
    }

    /// Advances `particles` by `frame_dt` seconds with `coupling` (springs)
    /// plugged in. When `params.solver` names another method than the last
    /// frame's, the new one takes over with fresh scratch.
    pub fn step_frame_with(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        frame_dt: f32,
        coupling: &mut dyn Coupling,
    ) -> FrameReport {
        self.step_frame_around(particles, params, frame_dt, coupling, None)
    }

    /// [`Self::step_frame_with`] around a moving `solid` (a visitor's
    /// shadow): the water flows around it and takes its push.
    pub fn step_frame_around(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        frame_dt: f32,
        coupling: &mut dyn Coupling,
        solid: Option<&Solid>,
    ) -> FrameReport {
        if params.solver != self.kind {
            self.kind = params.solver;
            self.method = method_for(params.solver);
        }
        let solid = solid.filter(|s| !s.is_empty());
        let (method, counters) = (&mut self.method, &mut self.counters);
        // The whole frame runs on a thread of the rayon pool (at once where
        // the caller is one). Called from another thread, each of the
        // frame's parallel loops would be sent to the pool and waited for
        // on its own, which costs a wake-up of a worker and of the caller
        // each time: tens of microseconds on a virtual machine, several
        // times a substep.
        let report = rayon::scope(|_| {
            method.step_frame(particles, params, frame_dt, coupling, solid, counters)
        });
        self.counters.frames += 1;
        report
    }

    /// Puts `particles` in the order of the method's last sort into cells,
    /// so that the next frames' gathers and write-backs run over memory
    /// nearly in order. (The index order of water stirred for long is
    /// random: FLIP's frame at 400,000 particles took twice as long.)
    /// Returns the map from old index to new, for the links to follow, or
    /// `None` and changes nothing where there is no such order (no frame
    /// yet, a method that keeps none, or particles added or removed since).
    pub fn reorder<'p>(&mut self, particles: &'p mut Particles) -> Option<&'p [u32]> {
        let remap = particles.reorder(self.method.cell_order()?)?;
        self.method.reordered(remap);
        Some(remap)
    }
}
