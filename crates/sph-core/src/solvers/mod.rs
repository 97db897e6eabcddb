//! The methods behind the [`crate::Solver`] seam, one file each.

pub mod flip;
pub mod poisson;
pub mod wcsph;
