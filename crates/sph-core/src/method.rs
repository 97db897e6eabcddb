//! The seam every method plugs into, a leaf of the crate: [`Method`] (one
//! way of advancing particles by a frame), [`Coupling`] (other physics
//! acting on the particles), [`FrameReport`], [`Readback`] (when a method
//! that computes on a device brings the particles back), and [`Control`]
//! (a tunable a method offers the tuning panel). The registry that picks a method is
//! `solver.rs`; the methods live in `solvers/`.

use glam::Vec2;
use std::fmt::Debug;

use std::ops::Range;

use crate::counters::Counters;
use crate::params::Params;
use crate::particles::Particles;
use crate::solid::KinematicSolid;

/// Other physics acting on some of the particles (the jelly's links): it
/// moves its particles over a step itself, from the state the method gave
/// them. The method owns the flow: each substep it moves every particle
/// (its forces and gravity in the velocity), then hands the coupled ones to
/// [`Self::advance`] from where that substep started them, and puts them
/// back before its walls and the solid's push-out. The coupling's own
/// stiffness sets no limit on the method's step: it must stay stable at any
/// `dt` it is given. `()` couples nothing. (`Send`: a frame runs on a
/// thread of the rayon pool, see [`crate::Solver::step`].)
pub trait Coupling: Send {
    /// Brings the coupling up to date with `particles` (their indices move
    /// when particles are added, removed or reordered), before a substep
    /// reads [`Self::coupled`].
    fn prepare(&mut self, particles: &Particles) {
        let _ = particles;
    }

    /// The particles it acts on, as ascending indices into `particles`
    /// (none: nothing to couple now).
    fn coupled(&self) -> &[u32] {
        &[]
    }

    /// Moves the coupled particles (indexed like [`Self::coupled`]) over
    /// `dt` seconds: they start at `pos` [m] with the velocities `vel`
    /// [m/s] the method gave them, and leave where the coupling's own
    /// constraints hold, with the velocities that took them there.
    /// Particles have mass `particle_mass` [kg]. Its own steps keep them
    /// out of `bounds` (the moving solid as it stands this frame, inside
    /// the tank). Without constraints, each moves on at its velocity.
    fn advance(
        &mut self,
        pos: &mut [Vec2],
        vel: &mut [Vec2],
        particle_mass: f32,
        dt: f32,
        bounds: &Bounds,
    ) {
        let _ = (particle_mass, bounds);
        for (x, v) in pos.iter_mut().zip(vel.iter()) {
            *x += *v * dt;
        }
    }

    /// Its [`Self::advance`] as plain data, for a method that runs it
    /// itself (on a device), with the steps it takes over `dt` for
    /// particles of `particle_mass`; `None`: only `advance` moves them.
    fn lattice(&self, particle_mass: f32, dt: f32) -> Option<(&Lattice, LatticeSteps)> {
        let _ = (particle_mass, dt);
        None
    }
}

impl Coupling for () {}

/// A coupling's move as plain data ([`Coupling::lattice`]): the coupled
/// particles in pieces, each moved over a solver's step in short steps
/// ([`LatticeSteps`]). Each short step every particle moves at its
/// velocity; then, by turns forward and backward (first step forward), each
/// link in turn moves its two ends along it by `soft` of its stretch each
/// and into its strain limits: a piece's bands side by side, then the links
/// between them (backward: those first); then every particle out of the
/// solid and into the tank, its velocity the step's displacement. After the
/// steps each piece is matched to its rest shape, turned and moved to fit
/// best (rigid shape matching): each particle goes `alpha` of the way to its
/// place there, the move over the solver's step added to its velocity. The
/// coupling's own `advance` does exactly this.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Lattice {
    /// Changes whenever anything else here does.
    pub generation: u64,
    /// The members of every piece, piece by piece and band by band: slots
    /// of [`Coupling::coupled`].
    pub members: Vec<u32>,
    /// Each member's place in its piece's rest shape, less the piece's
    /// centroid [m].
    pub shape: Vec<Vec2>,
    /// The links: two members (indices into `members`) and a rest length
    /// [m], each band's together, a piece's bands in order, then its seams.
    pub links: Vec<(u32, u32, f32)>,
    /// The bands: their members and their links (ranges of `members` and
    /// `links`).
    pub bands: Vec<(Range<u32>, Range<u32>)>,
    /// The pieces: their members, their bands (a range of `bands`) and the
    /// links between their bands (a range of `links`).
    pub pieces: Vec<LatticePiece>,
}

/// One piece of a [`Lattice`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LatticePiece {
    pub members: Range<u32>,
    pub bands: Range<u32>,
    pub seams: Range<u32>,
}

/// The steps a [`Lattice`] takes over one solver step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LatticeSteps {
    /// Short steps, and each one's length [s].
    pub steps: u32,
    pub h: f32,
    /// The part of a link's stretch each end moves a step.
    pub soft: f32,
    /// A link's length stays within (1 - compression, 1 + stretch) times
    /// its rest length.
    pub compression: f32,
    pub stretch: f32,
    /// The way to the rest shape each particle goes after the steps.
    pub alpha: f32,
}

/// What a coupling's particles must stay out of while it moves them: the
/// moving solid, where there is one, and the outside of the tank.
#[derive(Clone, Copy, Debug)]
pub struct Bounds<'a> {
    /// The solid, as it stands this frame.
    pub solid: Option<&'a KinematicSolid>,
    /// The tank's far corner [m] (its near one is the origin).
    pub tank: Vec2,
}

impl Bounds<'_> {
    /// Puts a particle at `x` moving at `v` back on the solid's surface
    /// where it is inside it (its velocity into the surface taken away),
    /// then inside the tank.
    pub fn keep_out(&self, x: &mut Vec2, v: &mut Vec2) {
        if let Some(solid) = self.solid.filter(|s| !s.is_empty()) {
            crate::passes::push_one_out(x, v, solid, self.tank);
        }
        *x = x.clamp(Vec2::ZERO, self.tank);
    }
}

/// One frame's world, as the program hands it to [`crate::Solver::step`]
/// and the solver to its method: the particles, the parameters, the frame's
/// length, the coupling and the solid.
pub struct Frame<'a> {
    /// The particles to advance.
    pub particles: &'a mut Particles,
    /// The parameters of every crate's physics.
    pub params: &'a Params,
    /// The frame's length [s].
    pub dt: f32,
    /// Other physics acting on some particles (`()`: none).
    pub coupling: &'a mut dyn Coupling,
    /// A moving solid the water flows around, where there is one.
    pub solid: Option<&'a KinematicSolid>,
}

impl<'a> Frame<'a> {
    /// A frame of `dt` seconds with nothing coupled and no solid.
    pub fn new(particles: &'a mut Particles, params: &'a Params, dt: f32) -> Self {
        Self {
            particles,
            params,
            dt,
            // `()` is of size zero: leaking one allocates nothing.
            coupling: Box::leak(Box::new(())),
            solid: None,
        }
    }

    /// This frame with `coupling` plugged in.
    pub fn coupled(self, coupling: &'a mut dyn Coupling) -> Self {
        Self { coupling, ..self }
    }

    /// The same frame borrowed again, to hand on and keep (a method that
    /// falls back on another when the first fails).
    pub fn reborrow(&mut self) -> Frame<'_> {
        Frame {
            particles: self.particles,
            params: self.params,
            dt: self.dt,
            coupling: self.coupling,
            solid: self.solid,
        }
    }

    /// This frame around `solid` (a visitor's shadow), where there is one.
    pub fn around(self, solid: Option<&'a KinematicSolid>) -> Self {
        Self { solid, ..self }
    }
}

impl Debug for Frame<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frame")
            .field("particles", &self.particles.len())
            .field("dt", &self.dt)
            .field("solid", &self.solid.is_some())
            .finish_non_exhaustive()
    }
}

/// What one frame did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameReport {
    /// Substeps taken.
    pub substeps: u32,
    /// Length of each substep [s].
    pub dt: f32,
    /// True when the stability limit wanted more than `max_substeps`.
    pub capped: bool,
}

/// When a method that computes away from the CPU brings the particles'
/// state back ([`Method::set_readback`]). But for [`Self::EachFrame`], the
/// particles a frame leaves on the CPU may be older than the frame, and the
/// caller changes them between frames only by adding particles at the end
/// and by the removals and replacements it reports ([`Method::moved`]);
/// [`Method::settle`] brings them up to the last frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Readback {
    /// At each frame's end, waiting for the device: the particles a frame
    /// leaves are its own, and the caller may change them in any way.
    #[default]
    EachFrame,
    /// At the next frame's start: the particles a frame leaves are the
    /// frame before's until then, so that no frame waits for the device it
    /// has just given work to (the show, which draws them a frame late).
    FrameLate,
    /// Only when settled, or when the caller removed particles or some are
    /// not finite (the CPU's guard parks them): a run that reads them only
    /// for its dumps. The frame's counters come back each frame.
    WhenAsked,
}

/// One way of advancing particles by a frame. Implementations hold only
/// scratch; the world state comes in as arguments.
pub trait Method: Debug + Send {
    /// Advances the frame's particles by its `dt` in as many substeps as
    /// the method needs (up to `params.time_stepping.max_substeps`), with
    /// its coupling plugged in and around its solid when there is one,
    /// timing its stages in `counters`. The solid is a boundary, not a
    /// coupling: its motion is given, and every substep ends with no
    /// particle inside it ([`crate::passes::push_out_of_solid`]); a grid
    /// method also closes its faces at its velocity.
    fn step_frame(&mut self, frame: Frame<'_>, counters: &mut Counters) -> FrameReport;

    /// The particle indices in the order of the method's last sort into
    /// cells, if it keeps one (see [`Solver::reorder`]).
    fn cell_order(&self) -> Option<&[u32]> {
        None
    }

    /// The particles were put in another order (`remap[old]` is the new
    /// index): a method that keeps particle indices between frames follows.
    fn reordered(&mut self, remap: &[u32]) {
        let _ = remap;
    }

    /// Whether each particle's density and pressure must be the last
    /// substep's after a frame (a dump reads them; the show does not). On
    /// until told otherwise. A method that pays to bring them to the CPU
    /// (the GPU's readback) leaves them as they were while this is off;
    /// the CPU's methods compute them anyway.
    fn keep_density_and_pressure(&mut self, keep: bool) {
        let _ = keep;
    }

    /// When the particles' state comes back to the CPU from where the
    /// method computes it (a GPU's); a method that computes on the CPU has
    /// nothing to bring back.
    fn set_readback(&mut self, readback: Readback) {
        let _ = readback;
    }

    /// Brings `particles` up to the method's last frame where part of it is
    /// still on its way back, waiting for it if need be.
    fn settle(&mut self, particles: &mut Particles, counters: &mut Counters) {
        let _ = (particles, counters);
    }

    /// Particles were removed between frames (`remap[old]` is the new index
    /// or [`crate::REMOVED`]), or, with `None`, all replaced: what is still
    /// on its way back follows them to their new indices.
    fn moved(&mut self, remap: Option<&[u32]>) {
        let _ = remap;
    }

    /// The method as `Any`, for a caller that knows its type and reaches
    /// what only that type offers (the app: gpu-flip's positions on the
    /// device, drawn from there; see [`Solver::method`]); `None` for a
    /// method that offers nothing of the kind.
    fn as_any(&self) -> Option<&dyn std::any::Any> {
        None
    }
}

/// One tunable a method offers the tuning panel, which draws it as a slider
/// without knowing the method: the config key it edits, a label, the range
/// offered (the config may allow more), and where the value lives.
#[derive(Clone, Copy)]
pub struct Control {
    /// The full dotted key, e.g. `sph.flip.flip_ratio`.
    pub key: &'static str,
    /// What the slider says.
    pub label: &'static str,
    /// Lowest and highest value the slider offers.
    pub range: (f32, f32),
    /// The value in a configuration.
    pub value: fn(&mut Params) -> &mut f32,
}

impl Debug for Control {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Control")
            .field("key", &self.key)
            .field("range", &self.range)
            .finish_non_exhaustive()
    }
}
