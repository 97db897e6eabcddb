//! The build on different processors: every vector path gives the same bits,
//! and a processor below the build's minimum is told so.

mod old_cpu;
mod simd;
