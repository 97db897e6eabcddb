//! The methods behind the [`crate::Solver`] seam, a folder each with what
//! only that method uses: FLIP's pressure solve (`flip/poisson.rs`) and its
//! thread team (`flip/team.rs`), WCSPH's wall table (`wcsph/walls.rs`).

pub mod flip;
pub mod wcsph;
