//! Measurements of a particle state that do not depend on the solver that
//! made it: density from particle positions (eq. 2 with the poly6 kernel, the
//! mass calibrated so that a lattice at rest reads exactly the rest density),
//! and the interior of a body of water, away from its surface and the walls.
//! Tests and benches judge every solver by these.

use rayon::prelude::*;

use crate::grid::Grid;
use crate::kernels::Kernels;
use crate::params::Params;
use crate::particles::Particles;

/// Density of every particle from the positions alone [kg/m²].
pub fn density_from_positions(particles: &Particles, params: &Params) -> Vec<f32> {
    let h = params.support_radius;
    let kern = Kernels::new(h, params.kernel_norm);
    let mass = params.particle_mass();
    let mut grid = Grid::default();
    grid.build(&particles.pos, params.tank.width, params.tank.height, h);
    let pos = &particles.pos;
    (0..particles.len())
        .into_par_iter()
        .map(|i| {
            let mut sum = kern.poly6(0.0);
            grid.for_each_neighbour(pos, i, h, |j| {
                sum += kern.poly6((pos[j] - pos[i]).length());
            });
            mass * sum
        })
        .collect()
}

/// Summary of the density of a body of water.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DensityReport {
    /// Mean density of the interior particles over rest, minus one.
    pub interior_mean_error: f32,
    /// Highest density of an interior particle over rest, minus one.
    pub interior_max_error: f32,
    /// Interior particles (more than `margin` below the local surface and
    /// from the walls).
    pub interior: usize,
    /// Mean height of the free surface over the columns that hold water [m].
    pub surface: f32,
}

/// Density of the particles more than `margin` [m] from the walls and below
/// the top particle of their column (columns one support radius wide).
pub fn density_report(particles: &Particles, params: &Params, margin: f32) -> DensityReport {
    let rho = density_from_positions(particles, params);
    let h = params.support_radius;
    let cols = ((params.tank.width / h).ceil() as usize).max(1);
    let mut top = vec![f32::NEG_INFINITY; cols];
    for p in &particles.pos {
        let c = ((p.x / h) as usize).min(cols - 1);
        top[c] = top[c].max(p.y);
    }
    let (w, rho0) = (params.tank.width, params.rest_density as f64);
    let (mut sum, mut max, mut count) = (0.0f64, f64::NEG_INFINITY, 0usize);
    for (p, &d) in particles.pos.iter().zip(&rho) {
        let c = ((p.x / h) as usize).min(cols - 1);
        let inside = p.x > margin && p.x < w - margin && p.y > margin && p.y < top[c] - margin;
        if inside {
            sum += d as f64;
            max = max.max(d as f64);
            count += 1;
        }
    }
    let filled: Vec<f32> = top.iter().copied().filter(|t| t.is_finite()).collect();
    DensityReport {
        interior_mean_error: if count > 0 {
            (sum / count as f64 / rho0 - 1.0) as f32
        } else {
            0.0
        },
        interior_max_error: if count > 0 {
            (max / rho0 - 1.0) as f32
        } else {
            0.0
        },
        interior: count,
        surface: filled.iter().sum::<f32>() / filled.len().max(1) as f32
            + 0.5 * params.particle_spacing,
    }
}

/// Mean particle speed [m/s].
pub fn mean_speed(particles: &Particles) -> f32 {
    if particles.is_empty() {
        return 0.0;
    }
    (particles.vel.iter().map(|v| v.length() as f64).sum::<f64>() / particles.len() as f64) as f32
}
