//! FLIP in wgpu compute shaders, behind sph-core's solver seam
//! ([`sph_core::Method`]): `sph.solver = "gpu-flip"`, or `"auto"` on a
//! hardware adapter. FLIP after sph-core's CPU FLIP (MAC grid, transfers
//! both ways, a pressure solve to the same tolerance, drift compensation,
//! separation, walls, the moving solid, couplings such as the springs of
//! jelly), depth damping, in WGSL under `shaders/`. The structs and
//! constants both sides share have one source (a test reflects each WGSL
//! struct's layout with naga and holds it against the Rust one; buffers bind
//! by the shader's names). It is not yet the same physics: it ties every
//! solid face to the air (the CPU only those of closed pockets), runs the walls, the guard and the solid's push-out
//! once a frame (the CPU every substep), moves the jelly from the end of
//! the transfer rather than from before it, and tunes its multigrid apart.
//!
//! Guarantees: the same inputs give the same bits on the same adapter and
//! driver, run after run (the transfer to the grid sums in fixed-point
//! integer atomics, every other sum is a tree in a fixed order); a lost or
//! failing device hands the frame to the CPU FLIP, with every particle kept.

mod device;
mod flip;
mod kernels;

pub use device::{Compute, GpuError, check_limits, hardware};
pub use flip::GpuFlip;
