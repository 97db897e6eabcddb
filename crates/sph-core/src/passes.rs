//! The passes every solver calls: the substep planner, depth damping
//! (section 2.5.2), walls (section 2.5.1), the divergence guard and the
//! push out of a moving solid.
//!
//! Each is a gather over particles or grid columns, so its result does not
//! depend on the number of threads.

use glam::Vec2;
use rayon::prelude::*;

use crate::counters::Counters;
use crate::grid::Grid;
use crate::params::{DepthDamping, Params};
use crate::particles::Particles;
use crate::solid::Solid;
use crate::solver::FrameReport;

/// Largest particle speed, capped at the guard's `max_speed` [m/s].
pub fn max_speed(particles: &Particles, params: &Params) -> f32 {
    particles
        .vel
        .par_iter()
        .map(|v| v.length())
        .reduce(|| 0.0, f32::max)
        .min(params.max_speed)
}

/// Cuts `frame_dt` into the fewest equal substeps no longer than `dt_limit`,
/// at most `max_substeps` of them (then longer, and `capped` says so).
pub fn plan_substeps(frame_dt: f32, dt_limit: f32, max_substeps: u32) -> FrameReport {
    let wanted = if dt_limit > 0.0 {
        (frame_dt / dt_limit).ceil().max(1.0)
    } else {
        f32::INFINITY
    };
    let cap = max_substeps.max(1) as f32;
    let substeps = wanted.min(cap) as u32;
    FrameReport {
        substeps,
        dt: frame_dt / substeps as f32,
        capped: wanted > cap,
    }
}

/// Depth below the free surface, from which cells of a grid are occupied.
///
/// Depth is measured from the top of the contiguous run of occupied cells a
/// particle's cell belongs to, so a body still falling through the air above
/// the water does not count as water above it.
#[derive(Clone, Debug, Default)]
pub struct Surface {
    /// Per column (column-major), the height of the top of the run of
    /// occupied cells each cell belongs to [m].
    top: Vec<f32>,
}

impl Surface {
    /// Measures the runs of occupied cells of `grid`.
    pub fn measure(&mut self, grid: &Grid) {
        let (nx, ny) = (grid.nx, grid.ny);
        self.top.resize(nx * ny, 0.0);
        self.top
            .par_chunks_mut(ny)
            .enumerate()
            .for_each(|(cx, column)| {
                let mut top = 0.0;
                for cy in (0..ny).rev() {
                    let c = cy * nx + cx;
                    let occupied = grid.cell_start[c] != grid.cell_start[c + 1];
                    if !occupied {
                        top = 0.0;
                    } else if top == 0.0 {
                        top = (cy + 1) as f32 * grid.cell_size;
                    }
                    column[cy] = top;
                }
            });
    }

    /// Depth [m] below the surface of a particle at height `y` in `cell`.
    /// The top is measured on cell edges, so a surface particle reads at most
    /// one cell deep; the cell is subtracted.
    pub fn depth(&self, grid: &Grid, cell: u32, y: f32) -> f32 {
        let (cx, cy) = grid.cell_xy(cell);
        self.top[cx * grid.ny + cy] - y - grid.cell_size
    }
}

/// The factor depth damping multiplies a velocity by over `dt` at `depth`:
/// nothing above `start_depth`, ramping linearly to full at `full_depth`,
/// where the speed halves every `half_life`.
#[inline]
pub fn damping_factor(d: &DepthDamping, depth: f32, dt: f32) -> f32 {
    let ramp = ((depth - d.start_depth) / (d.full_depth - d.start_depth)).clamp(0.0, 1.0);
    if ramp > 0.0 {
        (-dt * ramp / d.half_life).exp2()
    } else {
        1.0
    }
}

/// Applies depth damping over `dt` to every particle sorted into `grid`.
pub fn damp_deep_particles(
    particles: &mut Particles,
    params: &Params,
    grid: &Grid,
    surface: &mut Surface,
    dt: f32,
) {
    let d = params.depth_damping;
    if !d.enabled {
        return;
    }
    surface.measure(grid);
    let surface = &*surface;
    particles
        .vel
        .par_iter_mut()
        .zip(particles.pos.par_iter())
        .enumerate()
        .with_min_len(2048)
        .for_each(|(i, (v, x))| {
            let depth = surface.depth(grid, grid.cell_of[i], x.y);
            *v *= damping_factor(&d, depth, dt);
        });
}

/// Walls (section 2.5.1) and the divergence guard: speeds above `max_speed`
/// are clamped; a particle outside the tank is put back on the wall, its
/// normal velocity zeroed and its tangential velocity scaled by
/// `wall_friction`; a non-finite particle is parked and queued for removal.
pub fn walls_and_guard(particles: &mut Particles, params: &Params, counters: &mut Counters) {
    let (w, h) = (params.tank.width, params.tank.height);
    let friction = params.wall_friction;
    let max_speed = params.max_speed;
    let (clamped, bad) = particles
        .vel
        .par_iter_mut()
        .zip(particles.pos.par_iter_mut())
        .with_min_len(4096)
        .map(|(v, x)| {
            let mut clamped = 0u64;
            let speed = v.length();
            if speed > max_speed {
                *v *= max_speed / speed;
                clamped = 1;
            }
            if x.x < 0.0 || x.x > w {
                x.x = x.x.clamp(0.0, w);
                v.x = 0.0;
                v.y *= friction;
            }
            if x.y < 0.0 || x.y > h {
                x.y = x.y.clamp(0.0, h);
                v.y = 0.0;
                v.x *= friction;
            }
            let bad = !(x.is_finite() && v.is_finite()) as u64;
            (clamped, bad)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    counters.speed_clamped += clamped;
    if bad > 0 {
        // Park the broken particles where they harm no one until the
        // frame's structural edit removes them.
        let park = Vec2::new(0.5 * w, h);
        for i in 0..particles.len() {
            if !(particles.pos[i].is_finite() && particles.vel[i].is_finite()) {
                particles.pos[i] = park;
                particles.vel[i] = Vec2::ZERO;
                particles.mark_removed(i);
            }
        }
        counters.diverged += bad;
    }
}

/// Keeps particles out of `solid`: a particle inside moves to the surface
/// along the distance field's gradient, and its velocity relative to the
/// solid loses the part that points into it (the solid's push; the part
/// along the surface is kept, so water slides past). Runs after the walls,
/// and keeps particles in the tank (where the solid covers a wall, one may
/// stay on the wall). Returns how many particles were inside.
pub fn push_out_of_solid(particles: &mut Particles, solid: &Solid, params: &Params) -> u64 {
    if solid.is_empty() {
        return 0;
    }
    let (w, h) = (params.tank.width, params.tank.height);
    particles
        .pos
        .par_iter_mut()
        .zip(particles.vel.par_iter_mut())
        .with_min_len(4096)
        .map(|(x, v)| {
            let Some((out, c)) = solid.push_out(*x) else {
                return 0;
            };
            *x = out.clamp(Vec2::ZERO, Vec2::new(w, h));
            let into = (*v - c.velocity).dot(c.normal);
            if into < 0.0 {
                *v -= into * c.normal;
            }
            1
        })
        .sum()
}
