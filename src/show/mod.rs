//! The deterministic core: one frame of the exhibition. [`frame::Show`]
//! owns it all; the rest are its parts, each one job.

pub mod capture_link;
pub mod frame;
pub mod gpu_solver;
pub mod journal;
pub mod panic;
pub mod pictures;
pub mod placement;
pub mod policy;
pub mod tank;
pub mod touch;
pub mod view;
pub mod visitor;

pub use frame::Show;
