//! Particle fluids in two dimensions for Rutsubo (Hirato and Kawaguchi 2009)
//! behind one seam, [`Solver`]: the paper's weakly compressible SPH, eqs.
//! (1)-(8) and section 2.5 (`solvers/wcsph/`), and the default, FLIP, whose
//! grid pressure solve keeps water incompressible at real gravity with time
//! steps that follow the flow (`solvers/flip/`). Walls, deep-water damping
//! and the divergence guard are shared passes (`passes.rs`).
//!
//! Guarantees: every pass is a gather, so a step gives the same bits for any
//! number of threads, and on any processor and vector path ([`simd`]); particles never leave the tank; a particle that turns
//! non-finite is parked and queued for removal instead of spreading NaN.
//!
//! ```
//! use sph_core::{Params, Solver, scenario};
//! let params = Params::default();
//! let mut particles = scenario::dam_break(&params, 0.2, 0.2);
//! let mut solver = Solver::for_params(&params);
//! solver.step_frame(&mut particles, &params, 1.0 / 60.0);
//! assert!(particles.pos().iter().all(|p| p.x >= 0.0 && p.y >= 0.0));
//! ```

pub mod counters;
pub mod diagnostics;
pub mod grid;
pub mod kernels;
mod lanes;
pub mod material;
pub mod melt;
pub mod method;
pub mod params;
pub mod particles;
pub mod passes;
pub mod scenario;
pub mod simd;
pub mod solid;
pub mod solver;
pub mod solvers;
mod windows;

pub use counters::Counters;
pub use glam::Vec2;
pub use grid::Grid;
pub use kernels::{KernelNorm, Kernels};
pub use material::MaterialProps;
pub use melt::{Melt, MeltParams};
pub use method::{
    Bounds, Control, Coupling, Frame, FrameReport, Lattice, LatticePiece, LatticeSteps, Method,
    Readback,
};
pub use params::{
    DepthDamping, FlipParams, ParamError, Params, PressureForm, SolverKind, Tank, TimeStepping,
    WcsphParams,
};
pub use particles::{Material, NewParticle, Particles, REMOVED};
pub use scenario::{Scenario, ScenarioKind};
pub use solid::{Contact, KinematicSolid};
pub use solver::Solver;

/// What the crate's unit tests share.
#[cfg(test)]
mod testing {
    /// Uniform numbers in [0, 1) from a fixed `seed` (xorshift32): the same
    /// sequence on every run.
    pub(crate) fn uniform(mut seed: u32) -> impl FnMut() -> f32 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed >> 8) as f32 / (1 << 24) as f32
        }
    }
}
