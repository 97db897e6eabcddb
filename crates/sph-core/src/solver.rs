//! The solver seam: one [`Solver`] that the show, `rutsubo simulate`, the
//! benches and the tests call, whatever method `Params::solver` names.
//!
//! A method is a [`Method`] (`method.rs`, the seam's traits) in `solvers/`;
//! adding one is a new folder there, its variant of [`SolverKind`] and its
//! `[sph.<name>]` section in `params.rs`, and its entry in
//! [`registration`] (the compiler asks for it).
//! Every method keeps the guarantees of the crate:
//! the same bits for any number of threads, no particle outside the tank, a
//! non-finite particle parked and queued for removal.

use crate::counters::Counters;
use crate::method::{Control, Frame, FrameReport, Method, Readback};
use crate::params::{Params, SolverKind};
use crate::particles::Particles;
use crate::solvers;

/// A method's entry in the registry.
#[derive(Clone, Copy, Debug)]
pub struct Registration {
    /// Its kind, what `sph.solver` names.
    pub kind: SolverKind,
    /// Its name as `sph.solver` spells it.
    pub name: &'static str,
    /// What it is, for the config reference.
    pub about: &'static str,
    /// The `[sph.<section>]` its parameters live in.
    pub section: &'static str,
    /// The tunables it offers the panel.
    pub controls: &'static [Control],
    /// How this crate makes one; `None` for a method another crate provides
    /// (the GPU's), which the program installs ([`Solver::install`]).
    make: Option<fn() -> Box<dyn Method>>,
}

const FLIP: Registration = Registration {
    kind: SolverKind::Flip,
    name: "flip",
    about: "FLIP on the CPU: water at real gravity, incompressible",
    section: "flip",
    controls: solvers::flip::CONTROLS,
    make: Some(|| Box::new(solvers::flip::Flip::default())),
};

const GPU_FLIP: Registration = Registration {
    kind: SolverKind::GpuFlip,
    name: "gpu-flip",
    about: "FLIP in compute shaders on the GPU; flip where there is none",
    section: "flip",
    controls: solvers::flip::CONTROLS,
    make: None,
};

const WCSPH: Registration = Registration {
    kind: SolverKind::Wcsph,
    name: "wcsph",
    about: "the paper's weakly compressible SPH",
    section: "wcsph",
    controls: solvers::wcsph::CONTROLS,
    make: Some(|| Box::new(solvers::wcsph::Wcsph::default())),
};

/// Every method's entry, one arm each: a new [`SolverKind`] does not
/// compile until it has one. `auto` has the entry of `flip`, what it runs
/// on the CPU.
pub fn registration(kind: SolverKind) -> &'static Registration {
    match kind {
        SolverKind::Auto | SolverKind::Flip => &FLIP,
        SolverKind::GpuFlip => &GPU_FLIP,
        SolverKind::Wcsph => &WCSPH,
    }
}

/// Every method's entry, in the order [`SolverKind`] declares them
/// (`auto`, which is not a method, left out): what the panel offers.
pub fn registry() -> impl Iterator<Item = &'static Registration> {
    use strum::VariantArray;
    SolverKind::VARIANTS
        .iter()
        .filter(|&&k| k != SolverKind::Auto)
        .map(|&k| registration(k))
}

/// The method of `kind` this crate makes (`auto`: `flip`), or `None` where
/// another crate provides it.
fn method_for(kind: SolverKind) -> Option<(SolverKind, Box<dyn Method>)> {
    let r = registration(kind);
    r.make.map(|make| (r.kind, make()))
}

/// The solver the rest of the program calls: a method chosen by
/// `params.solver` (switched at the next frame when it changes), and its
/// counters.
#[derive(Debug)]
pub struct Solver {
    kind: SolverKind,
    method: Box<dyn Method>,
    /// The pool the frames run on, when the solver has one of its own;
    /// else the caller's (rayon's global pool outside any).
    pool: Option<std::sync::Arc<rayon::ThreadPool>>,
    /// Stage timers and guard counts of every frame stepped.
    pub counters: Counters,
    /// Whether the particles' density and pressure are kept current
    /// ([`Method::keep_density_and_pressure`]), for every method it runs.
    keep_density_and_pressure: bool,
    /// When the particles come back from a device
    /// ([`Method::set_readback`]), for every method it runs.
    readback: Readback,
    /// The method a new one replaced before the next frame, kept until that
    /// frame lands what it left on its way back.
    retired: Option<Box<dyn Method>>,
}

impl Default for Solver {
    fn default() -> Self {
        Self::new(SolverKind::default())
    }
}

impl Solver {
    /// A solver of `kind` with empty scratch (`auto`, and a kind another
    /// crate provides: `flip` until [`Self::install`] gives it one).
    pub fn new(kind: SolverKind) -> Self {
        let (kind, method) = method_for(kind)
            .unwrap_or_else(|| method_for(SolverKind::Flip).expect("flip is this crate's"));
        Self {
            kind,
            method,
            pool: None,
            counters: Counters::default(),
            keep_density_and_pressure: true,
            readback: Readback::EachFrame,
            retired: None,
        }
    }

    /// Runs `method` from the next frame on, as a method of `kind` (one
    /// another crate provides, such as the GPU's); the particles stay where
    /// they are, the method starts with fresh scratch.
    pub fn install(&mut self, kind: SolverKind, method: Box<dyn Method>) {
        self.kind = kind;
        let old = std::mem::replace(&mut self.method, method);
        // One retired already: the method now replaced has not stepped since.
        self.retired.get_or_insert(old);
        self.configure();
    }

    /// Tells the running method what the solver was told.
    fn configure(&mut self) {
        self.method
            .keep_density_and_pressure(self.keep_density_and_pressure);
        self.method.set_readback(self.readback);
    }

    /// When the particles come back from a device, for this method and
    /// every later one ([`Readback::EachFrame`] until told otherwise; for
    /// the others the caller reports its removals,
    /// [`Self::apply_removals`], and replacements, [`Self::replaced`]).
    pub fn set_readback(&mut self, readback: Readback) {
        self.readback = readback;
        self.method.set_readback(readback);
    }

    /// When the particles come back from a device.
    pub fn readback(&self) -> Readback {
        self.readback
    }

    /// Brings `particles` up to the last frame, where part of it is still
    /// on its way back ([`Method::settle`]).
    pub fn settle(&mut self, particles: &mut Particles) {
        self.land_retired(particles);
        self.method.settle(particles, &mut self.counters);
    }

    /// Lands what the method a new one replaced left on its way back, and
    /// lets it go.
    fn land_retired(&mut self, particles: &mut Particles) {
        if let Some(mut retired) = self.retired.take() {
            retired.settle(particles, &mut self.counters);
        }
    }

    /// Removes the particles queued for removal
    /// ([`Particles::apply_removals`]) and tells the method where the
    /// others went; returns the map from old index to new, or `None` when
    /// nothing was queued.
    pub fn apply_removals<'p>(&mut self, particles: &'p mut Particles) -> Option<&'p [u32]> {
        let remap = particles.apply_removals()?;
        self.moved(Some(remap));
        Some(remap)
    }

    /// Tells the method that every particle was replaced (a scene loaded):
    /// nothing on its way back lands on the new ones.
    pub fn replaced(&mut self) {
        self.moved(None);
    }

    fn moved(&mut self, remap: Option<&[u32]>) {
        if let Some(retired) = &mut self.retired {
            retired.moved(remap);
        }
        self.method.moved(remap);
    }

    /// Whether each particle's density and pressure must be the last
    /// substep's after a frame, for this method and every later one (on
    /// until told otherwise; see [`Method::keep_density_and_pressure`]).
    pub fn keep_density_and_pressure(&mut self, keep: bool) {
        self.keep_density_and_pressure = keep;
        self.method.keep_density_and_pressure(keep);
    }

    /// Whether the particles' density and pressure are kept current.
    pub fn keeps_density_and_pressure(&self) -> bool {
        self.keep_density_and_pressure
    }

    /// The kind `params` asks for where the running method does not meet it
    /// and this crate cannot make it: the program installs one or leaves
    /// the running method on.
    pub fn wanted_from_outside(&self, params: &Params) -> Option<SolverKind> {
        let wanted = params.solver;
        (!wanted.is_met_by(self.kind) && method_for(wanted).is_none()).then_some(wanted)
    }

    /// The solver `params` asks for.
    pub fn for_params(params: &Params) -> Self {
        Self::new(params.solver)
    }

    /// The method in use (never `auto`).
    pub fn kind(&self) -> SolverKind {
        self.kind
    }

    /// The method in use as a `T`, where it is one and offers itself
    /// ([`Method::as_any`]).
    pub fn method<T: 'static>(&self) -> Option<&T> {
        self.method.as_any()?.downcast_ref()
    }

    /// Runs the frames on a pool of the solver's own with `threads` workers
    /// (0: `RAYON_NUM_THREADS` where set, else one a core), so that other
    /// rayon work of the program (capture's) and the solver's never wait
    /// for each other's workers, and the pressure solve's team barrier
    /// blocks none but the solver's own. The results are the same bits for
    /// any number of threads. An error (and no change) when the system
    /// refuses the threads.
    pub fn use_own_pool(&mut self, threads: usize) -> Result<(), rayon::ThreadPoolBuildError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("solver-{i}"))
            .build()?;
        self.pool = Some(std::sync::Arc::new(pool));
        Ok(())
    }

    /// Threads a frame runs on.
    pub fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or_else(rayon::current_num_threads, |p| p.current_num_threads())
    }

    /// Advances `particles` by `frame_dt` seconds with nothing coupled and
    /// no solid.
    pub fn step_frame(
        &mut self,
        particles: &mut Particles,
        params: &Params,
        frame_dt: f32,
    ) -> FrameReport {
        self.step(Frame::new(particles, params, frame_dt))
    }

    /// Advances the `frame`'s particles with its coupling (springs) plugged
    /// in, around its solid (a visitor's shadow: the water flows around it
    /// and takes its push). When `params.solver` names another method than
    /// the last frame's, the new one takes over with fresh scratch (one
    /// this crate makes; see [`Self::wanted_from_outside`] for the others).
    pub fn step(&mut self, frame: Frame<'_>) -> FrameReport {
        if !frame.params.solver.is_met_by(self.kind)
            && let Some((kind, method)) = method_for(frame.params.solver)
        {
            self.install(kind, method);
        }
        // Before the new method steps.
        self.land_retired(frame.particles);
        let solid = frame.solid.filter(|s| !s.is_empty());
        let frame = Frame { solid, ..frame };
        let (method, counters) = (&mut self.method, &mut self.counters);
        // The whole frame runs on a thread of the solver's pool, or of the
        // caller's (at once where the caller is one of its threads). Called
        // from another thread, each of the frame's parallel loops would be
        // sent to the pool and waited for on its own, which costs a wake-up
        // of a worker and of the caller each time: tens of microseconds on
        // a virtual machine, several times a substep.
        let report = on(self.pool.as_deref(), || method.step_frame(frame, counters));
        self.counters.frames += 1;
        report
    }

    /// Runs `f` as a frame runs: on a thread of the solver's pool, or of
    /// the caller's where it has none (see [`Self::step`]), so that what
    /// the program does to the particles between frames in parallel (the
    /// tank's melting of colours) uses the same threads.
    pub fn on_pool<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        on(self.pool.as_deref(), f)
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
        if let Some(retired) = &mut self.retired {
            retired.moved(Some(remap));
        }
        Some(remap)
    }
}

/// Runs `f` on a thread of `pool`, or of the caller's pool where there is
/// none (at once where the caller is one of its threads).
fn on<R: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => rayon::scope(move |_| f()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind (the enum walked, not a list) has an entry of its own
    /// kind, spelt as the config spells it, and its controls edit keys of
    /// its own section; `auto` has flip's.
    #[test]
    fn every_kind_is_registered_under_its_config_name() {
        use strum::VariantArray;
        for &kind in SolverKind::VARIANTS {
            let r = registration(kind);
            if kind == SolverKind::Auto {
                assert_eq!(r.kind, SolverKind::Flip);
                continue;
            }
            assert_eq!(r.kind, kind);
            let spelt: String = toml::Value::try_from(kind).unwrap().try_into().unwrap();
            assert_eq!(r.name, spelt);
            let mut params = Params::default();
            for c in r.controls {
                assert!(
                    c.key.starts_with(&format!("sph.{}.", r.section)),
                    "{}",
                    c.key
                );
                assert!(c.range.0 < c.range.1, "{}", c.key);
                *(c.value)(&mut params) = c.range.1;
                params
                    .validate()
                    .unwrap_or_else(|e| panic!("{}: {e}", c.key));
            }
        }
    }

    /// `auto` runs FLIP, on the CPU here; a GPU kind is left to the program
    /// to install, and the CPU method goes on meanwhile.
    #[test]
    fn auto_runs_flip_and_a_provided_kind_waits_for_its_method() {
        let mut params = Params::default();
        assert_eq!(params.solver, SolverKind::Auto);
        let solver = Solver::for_params(&params);
        assert_eq!(solver.kind(), SolverKind::Flip);
        assert_eq!(solver.wanted_from_outside(&params), None);
        params.solver = SolverKind::GpuFlip;
        let mut solver = Solver::for_params(&params);
        assert_eq!(solver.kind(), SolverKind::Flip);
        assert_eq!(
            solver.wanted_from_outside(&params),
            Some(SolverKind::GpuFlip)
        );
        let mut particles = crate::scenario::settled_tank(&params, 0.1);
        solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        assert_eq!(solver.kind(), SolverKind::Flip);
        solver.install(
            SolverKind::GpuFlip,
            Box::new(crate::solvers::flip::Flip::default()),
        );
        assert_eq!(solver.wanted_from_outside(&params), None);
        params.solver = SolverKind::Auto;
        solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        assert_eq!(
            solver.kind(),
            SolverKind::GpuFlip,
            "auto is met by the GPU's FLIP"
        );
        params.solver = SolverKind::Wcsph;
        solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        assert_eq!(solver.kind(), SolverKind::Wcsph);
    }
}
