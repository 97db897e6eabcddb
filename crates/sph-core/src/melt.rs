//! Colours that melt together ("rutsubo" is a melting pot): a water
//! particle's colour diffuses to its neighbours' where the water mixes, and
//! stays where it does not.
//!
//! The tank is cut into cells `reach` wide (shifted by half a cell every
//! other time). At every other frame, over both frames' time, a water
//! particle's *stir* `s` is how far its velocity differs from the mean
//! velocity of the water around it (its cell and the eight beside it), over
//! `mixing_speed`, at most 1: water at rest, or moving as one (a body
//! falling whole, a pool sliding), stirs nothing; a splash or a churning
//! pool stirs fully. Each particle then moves `rate · dt · s` of the way
//! to its cell's colour, the mean of the cell's particles weighted by their
//! stir. Over a cell the changes, each weighted by the same stir, add up to
//! nothing: the water's colour, summed over all particles, is kept (to
//! rounding; the test holds it). Jelly takes no part: a body keeps its
//! colours (and its picture) while it lives.
//!
//! Each particle's own work is a gather; the cells' sums are taken by
//! fixed chunks of particles and added in chunk order: the same bits for
//! any number of threads, on any processor (no fused operations, no
//! estimates).

use glam::Vec2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use wide::f32x4;

use crate::params::Params;
use crate::particles::{Material, Particles};

/// How fast colours melt (`[sph.melt]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeltParams {
    /// Where water mixes fully, the fraction of the way a particle's colour
    /// moves to its neighbours' in a second [1/s]; 0 switches melting off.
    pub rate: f32,
    /// How much faster or slower than the water around it a particle must
    /// move to mix fully [m/s]; slower, it mixes in proportion.
    pub mixing_speed: f32,
    /// How far a colour melts across at once [m]: the width of the cells
    /// whose particles meet (at least the support radius).
    pub reach: f32,
}

impl Default for MeltParams {
    /// Chosen side by side on the demo: bodies that just fell keep their
    /// colours, a pool stirred for half a minute has melted into shared
    /// hues, water left still keeps its streaks.
    fn default() -> Self {
        Self {
            rate: 0.05,
            mixing_speed: 0.05,
            reach: 0.2,
        }
    }
}

/// The fraction of the way to its cell's colour a fully stirred particle
/// moves in one call, at most: above a half, a cell's colours could swap
/// instead of meeting.
const MAX_STEP: f32 = 0.5;

/// Marks a particle that takes no part (jelly) in [`Melt`]'s cell list.
const NONE: u32 = u32::MAX;

/// The melting pass's scratch: a cell grid over the tank, with each cell's
/// sums, and each particle's cell and stir.
#[derive(Clone, Debug, Default)]
pub struct Melt {
    /// Calls so far: the colours melt at every other call, over the time
    /// of both (the pass is cheap enough every frame only in half), and at
    /// every other melt the cells are shifted by half a cell each way, so
    /// that the grid's edges are no edges of the colours.
    calls: u64,
    /// Time since the colours last melted [s].
    pending: f32,
    /// Per cell, the sums of velocity [m/s] and count.
    vel: Vec<[f32; 4]>,
    /// Per cell, the sums of stir · colour and stir.
    color: Vec<[f32; 4]>,
    /// Each cell's mean velocity over it and the eight beside it.
    around: Vec<Vec2>,
    /// Each cell's colour: its particles' mean, weighted by their stir.
    mean: Vec<[f32; 3]>,
    /// Each particle's cell ([`NONE`] for jelly).
    cell_of: Vec<u32>,
    /// Each chunk's cell sums, before they are added up.
    partial: Vec<[f32; 4]>,
    stir: Vec<f32>,
}

/// Adds each particle's four values into its cell's sums (`cells`; a
/// particle of cell [`NONE`] adds nothing). Neighbouring particles mostly
/// share a cell: a run of them is summed in a register and the run's total
/// added to its cell when the run ends (a sum kept in memory would make
/// each add wait for the last one's store); the order is fixed by the
/// particles' order alone, so the bits are the same on every run.
fn sum_runs(each: impl Iterator<Item = (u32, [f32; 4])>, cells: &mut [[f32; 4]]) {
    let mut run = NONE;
    let mut sum = f32x4::ZERO;
    for (c, value) in each {
        if c != run {
            if run != NONE {
                let cell = &mut cells[run as usize];
                *cell = (f32x4::from(*cell) + sum).into();
            }
            (run, sum) = (c, f32x4::ZERO);
        }
        sum += f32x4::from(value);
    }
    if run != NONE {
        let cell = &mut cells[run as usize];
        *cell = (f32x4::from(*cell) + sum).into();
    }
}

/// Particles a task of the pass takes at once. Fixed, not one share a
/// thread: each chunk sums into cell sums of its own and the chunks' sums
/// are added in chunk order, so the bits are the same for any number of
/// threads.
const CHUNK: usize = 8192;

/// One pass over the particles in parallel: `each(i, slot)` writes
/// particle `i`'s own `slot` of `column` and gives its cell and four
/// values, which are summed into `cells`, the chunks of [`CHUNK`]
/// particles side by side into `partial` (scratch), then added in chunk
/// order.
fn sum_cells<T: Send>(
    column: &mut [T],
    each: impl Fn(usize, &mut T) -> (u32, [f32; 4]) + Sync,
    partial: &mut Vec<[f32; 4]>,
    cells: &mut [[f32; 4]],
) {
    let n_cells = cells.len();
    let chunks = column.len().div_ceil(CHUNK);
    partial.clear();
    partial.resize(chunks * n_cells, [0.0; 4]);
    partial
        .par_chunks_mut(n_cells)
        .zip(column.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(k, (sums, slots))| {
            let first = k * CHUNK;
            let each = slots
                .iter_mut()
                .enumerate()
                .map(|(j, slot)| each(first + j, slot));
            sum_runs(each, sums);
        });
    for sums in partial.chunks_exact(n_cells) {
        for (cell, sum) in cells.iter_mut().zip(sums) {
            *cell = (f32x4::from(*cell) + f32x4::from(*sum)).into();
        }
    }
}

impl Melt {
    /// Melts the water's colours in `particles` over `dt` seconds, as
    /// `params.melt` says (nothing when its rate is 0): at every second
    /// call, over the time of both.
    pub fn apply(&mut self, particles: &mut Particles, params: &Params, dt: f32) {
        self.calls += 1;
        self.pending += dt;
        if self.calls % 2 == 1 {
            return;
        }
        let step = (params.melt.rate * self.pending).min(MAX_STEP);
        self.pending = 0.0;
        if !step.is_finite() || step <= 0.0 || particles.is_empty() {
            return;
        }
        let shift = if self.calls.is_multiple_of(4) {
            0.5
        } else {
            0.0
        };
        let (nx, ny) = self.sum_velocities(particles, params, shift);
        self.blur_velocities(nx, ny);
        self.sum_colors(particles, params.melt.mixing_speed);
        self.blend(particles, step);
    }

    /// Sizes the grid for the tank (cells `params.melt.reach` wide, at
    /// least a support radius, shifted by `shift` cells each way, so one
    /// more each way), notes each particle's cell and sums each cell's
    /// water velocities; returns the grid's columns and rows.
    fn sum_velocities(
        &mut self,
        particles: &Particles,
        params: &Params,
        shift: f32,
    ) -> (usize, usize) {
        let h = params.melt.reach.max(params.support_radius);
        let nx = ((params.tank.width / h).ceil() as usize).max(1) + 1;
        let ny = ((params.tank.height / h).ceil() as usize).max(1) + 1;
        let cells = nx * ny;
        for sums in [&mut self.vel, &mut self.color] {
            sums.clear();
            sums.resize(cells, [0.0; 4]);
        }
        let inv = 1.0 / h;
        self.cell_of.resize(particles.len(), NONE);
        let (pos, vel, kind) = (&particles.pos, &particles.vel, &particles.kind);
        let each = |i: usize, cell: &mut u32| {
            // `as` saturates and takes NaN to 0: every particle has a cell.
            let cx = ((pos[i].x * inv + shift) as i32).clamp(0, nx as i32 - 1);
            let cy = ((pos[i].y * inv + shift) as i32).clamp(0, ny as i32 - 1);
            *cell = if kind[i] == Material::Water {
                (cy * nx as i32 + cx) as u32
            } else {
                NONE
            };
            (*cell, [vel[i].x, vel[i].y, 1.0, 0.0])
        };
        sum_cells(&mut self.cell_of, each, &mut self.partial, &mut self.vel);
        (nx, ny)
    }

    /// Each cell's mean water velocity over it and its eight neighbours
    /// (zero where there is no water).
    fn blur_velocities(&mut self, nx: usize, ny: usize) {
        self.around.clear();
        for cy in 0..ny {
            let rows = cy.saturating_sub(1)..(cy + 2).min(ny);
            for cx in 0..nx {
                let cols = cx.saturating_sub(1)..(cx + 2).min(nx);
                let mut sum = [0.0; 3];
                for y in rows.clone() {
                    for cell in &self.vel[y * nx + cols.start..y * nx + cols.end] {
                        for (s, &x) in sum.iter_mut().zip(&cell[..3]) {
                            *s += x;
                        }
                    }
                }
                let mean = if sum[2] > 0.0 {
                    Vec2::new(sum[0], sum[1]) / sum[2]
                } else {
                    Vec2::ZERO
                };
                self.around.push(mean);
            }
        }
    }

    /// Each water particle's stir, each cell's stir-weighted colour sums,
    /// and from them each cell's colour.
    fn sum_colors(&mut self, particles: &Particles, mixing_speed: f32) {
        let inv_speed = 1.0 / mixing_speed;
        self.stir.resize(particles.len(), 0.0);
        let (around, cell_of) = (&self.around, &self.cell_of);
        let (vel, color) = (&particles.vel, &particles.color);
        let each = |i: usize, stir: &mut f32| {
            let c = cell_of[i];
            if c == NONE {
                *stir = 0.0;
                return (NONE, [0.0; 4]);
            }
            let s = ((vel[i] - around[c as usize]).length() * inv_speed).min(1.0);
            *stir = s;
            let color = color[i];
            (c, [s * color[0], s * color[1], s * color[2], s])
        };
        sum_cells(&mut self.stir, each, &mut self.partial, &mut self.color);
        self.mean.clear();
        self.mean.extend(self.color.iter().map(|sum| {
            if sum[3] > 0.0 {
                [sum[0] / sum[3], sum[1] / sum[3], sum[2] / sum[3]]
            } else {
                [0.0; 3]
            }
        }));
    }

    /// Moves each stirred particle `step · s` of the way to its cell's colour.
    fn blend(&self, particles: &mut Particles, step: f32) {
        let each = self.cell_of.par_iter().zip(&self.stir);
        particles
            .color
            .par_iter_mut()
            .zip(each)
            .for_each(|(color, (&c, &s))| {
                if s > 0.0 {
                    let mean = &self.mean[c as usize];
                    let k = step * s;
                    for (channel, &m) in color.iter_mut().zip(mean) {
                        *channel += k * (m - *channel);
                    }
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::NewParticle;

    /// Two particles in one cell, one still, one stirring: only the one
    /// that stirs moves, and it moves to the cell's stir-weighted colour
    /// (its own), so nothing changes; with both stirring they meet halfway
    /// at the step's rate, and the sum of their colours is kept.
    #[test]
    fn stirred_particles_meet_and_keep_their_sum_still_ones_do_not_move() {
        let params = Params {
            melt: MeltParams {
                rate: 1.0,
                mixing_speed: 0.1,
                reach: 0.02,
            },
            ..Params::default()
        };
        let at = Vec2::new(1.005, 1.005);
        let spawn = |vel: [Vec2; 2]| {
            let mut p = Particles::default();
            p.spawn_body(
                [
                    NewParticle {
                        pos: at,
                        vel: vel[0],
                        color: [1.0, 0.0, 0.0],
                    },
                    NewParticle {
                        pos: at + Vec2::splat(0.001),
                        vel: vel[1],
                        color: [0.0, 0.0, 1.0],
                    },
                ],
                Material::Water,
                params.rest_density,
            );
            p
        };
        let mut melt = Melt::default();
        let mut still = spawn([Vec2::ZERO; 2]);
        melt.apply(&mut still, &params, 0.125);
        melt.apply(&mut still, &params, 0.125);
        assert_eq!(still.color(), spawn([Vec2::ZERO; 2]).color());
        let mut stirred = spawn([Vec2::new(1.0, 0.0), Vec2::new(-1.0, 0.0)]);
        // The first call waits; the second melts over both.
        melt.apply(&mut stirred, &params, 0.125);
        assert_eq!(stirred.color()[0], [1.0, 0.0, 0.0]);
        melt.apply(&mut stirred, &params, 0.125);
        let [a, b] = [stirred.color()[0], stirred.color()[1]];
        assert!(
            (a[0] - 0.875).abs() < 1e-6 && (a[2] - 0.125).abs() < 1e-6,
            "{a:?}"
        );
        assert!(
            (b[0] - 0.125).abs() < 1e-6 && (b[2] - 0.875).abs() < 1e-6,
            "{b:?}"
        );
        assert!((a[0] + b[0] - 1.0).abs() < 1e-6);
    }
}
