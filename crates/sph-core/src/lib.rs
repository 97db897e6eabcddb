//! Weakly compressible SPH in two dimensions, after Rutsubo (Hirato and
//! Kawaguchi 2009), eqs. (1)-(8) and section 2.5: density, linear equation
//! of state, pressure and viscosity forces, gravity, semi-implicit Euler,
//! wall clamping and deep-water damping, on a uniform grid in parallel.
//!
//! Guarantees: every pass is a gather, so a step gives the same bits for any
//! number of threads; particles never leave the tank; a particle that turns
//! non-finite is parked and queued for removal instead of spreading NaN.
//!
//! ```
//! use sph_core::{Params, Solver, scenario};
//! let params = Params::default();
//! let mut particles = scenario::dam_break(&params, 0.2, 0.2);
//! let mut solver = Solver::new();
//! solver.step_frame(&mut particles, &params, 1.0 / 60.0);
//! assert!(particles.pos.iter().all(|p| p.x >= 0.0 && p.y >= 0.0));
//! ```

pub mod counters;
pub mod grid;
pub mod kernels;
pub mod params;
pub mod particles;
pub mod scenario;
pub mod solver;
pub mod walls;

pub use counters::Counters;
pub use glam::Vec2;
pub use grid::Grid;
pub use kernels::{KernelNorm, Kernels};
pub use params::{DepthDamping, ParamError, Params, PressureForm, Tank, TimeStepping};
pub use particles::{Material, NewParticle, Particles, REMOVED};
pub use scenario::{Scenario, ScenarioKind};
pub use solver::{ExtraForces, FrameReport, Solver};
