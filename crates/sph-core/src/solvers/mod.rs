//! The methods behind the [`crate::Solver`] seam, one file each.

pub mod flip;
pub mod poisson;
mod team;
pub mod wcsph;
