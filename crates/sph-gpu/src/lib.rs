//! FLIP in wgpu compute shaders, behind sph-core's solver seam
//! ([`sph_core::Method`]): `sph.solver = "gpu-flip"`, or `"auto"` where it
//! measures faster than the CPU's. FLIP after sph-core's CPU FLIP, pass for
//! pass in WGSL under `shaders/`: the MAC grid, transfers both ways, a
//! pressure solve to the same tolerance, drift compensation, separation,
//! depth damping, walls, the moving solid (its pockets' faces alone tied
//! to the air, its push-out every substep), the jelly's lattice (XPBD links
//! in short steps, strain limits, shape matching: `shaders/jelly.wgsl`,
//! from the springs' own description, moved from before the transfer and
//! after separation). The structs
//! and constants both sides share have one source: a test reflects each
//! WGSL struct with naga and holds its layout against the Rust one, buffers
//! bind by the shader's names, and sph-core's constants (the drift rule's,
//! the pockets' tie, the solid's sweep speed, the multigrid's ω and sweeps)
//! reach the shaders as overrides or uniforms. Where it still differs: the
//! multigrid stops coarsening at 256 cells (one workgroup solves the
//! coarsest), the CPU's at 4x4; both solve to the same tolerance.
//!
//! Guarantees: the same inputs give the same bits on the same adapter and
//! driver, run after run (the transfer to the grid sums in fixed-point
//! integer atomics, every other sum is a tree in a fixed order), whenever
//! the particles are brought back ([`sph_core::Readback`]); a lost or
//! failing device, or one that does not answer within [`WATCHDOG`], hands
//! the frame to the CPU FLIP, with every particle kept.

mod device;
mod flip;
mod kernels;
mod mirror;

pub use device::{Compute, GpuError, check_limits, hardware};
pub use flip::{GpuFlip, WATCHDOG};
