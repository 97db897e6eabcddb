//! The passes every solver calls: the substep planner, depth damping
//! (section 2.5.2), walls (section 2.5.1), the divergence guard, the push
//! out of a moving solid, the coupling's particles gathered and moved
//! ([`CoupledState`]), and the particles' copy in cell order ([`CellOrdered`]).
//!
//! Each is a gather over particles or grid columns, so its result does not
//! depend on the number of threads.

use glam::Vec2;
use rayon::prelude::*;
use wide::{CmpEq, CmpGt, CmpLt, f32x8, i32x8};

use crate::counters::Counters;
use crate::grid::Grid;
use crate::lanes::LANES;
use crate::method::{Coupling, FrameReport};
use crate::params::{DepthDamping, Params};
use crate::particles::Particles;
use crate::solid::KinematicSolid;

/// Largest particle speed, capped at the guard's `max_speed` [m/s].
pub fn max_speed(particles: &Particles, params: &Params) -> f32 {
    particles
        .vel
        .par_iter()
        .map(|v| v.length())
        .reduce(|| 0.0, f32::max)
        .min(params.max_speed)
}

/// The particles a [`Coupling`] acts on, gathered out of the particles
/// (positions and velocities indexed like [`Coupling::coupled`]), for the
/// coupling to move them over a substep and a solver to write them back.
#[derive(Clone, Debug, Default)]
pub struct CoupledState {
    /// Positions [m].
    pub pos: Vec<Vec2>,
    /// Velocities [m/s].
    pub vel: Vec<Vec2>,
}

impl CoupledState {
    /// Gathers the coupled particles' positions and velocities from
    /// `particles` (after [`Coupling::prepare`]).
    pub fn gather(&mut self, coupling: &dyn Coupling, particles: &Particles) {
        let index = coupling.coupled();
        self.pos.clear();
        self.pos
            .extend(index.iter().map(|&i| particles.pos[i as usize]));
        self.vel.clear();
        self.vel
            .extend(index.iter().map(|&i| particles.vel[i as usize]));
    }

    /// [`Self::gather`] from a cell-ordered copy instead, each coupled
    /// particle `i` at its sorted position `slot[i]`: a solver that keeps
    /// the state there need not write all of it back first.
    pub(crate) fn gather_sorted(
        &mut self,
        coupling: &dyn Coupling,
        sorted: &CellOrdered,
        slot: &[u32],
    ) {
        self.pos.clear();
        self.vel.clear();
        for &i in coupling.coupled() {
            let k = slot[i as usize] as usize;
            self.pos.push(Vec2::new(sorted.x[k], sorted.y[k]));
            self.vel.push(Vec2::new(sorted.vx[k], sorted.vy[k]));
        }
    }

    /// Takes the coupled particles' velocities from `particles`, keeping
    /// the gathered positions.
    pub fn take_velocities(&mut self, coupling: &dyn Coupling, particles: &Particles) {
        self.vel.clear();
        self.vel.extend(
            coupling
                .coupled()
                .iter()
                .map(|&i| particles.vel[i as usize]),
        );
    }

    /// Writes the gathered positions and velocities back into `particles`.
    pub fn scatter(&self, coupling: &dyn Coupling, particles: &mut Particles) {
        for (k, &i) in coupling.coupled().iter().enumerate() {
            particles.pos[i as usize] = self.pos[k];
            particles.vel[i as usize] = self.vel[k];
        }
    }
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
    /// Per cell, in the grid's order, the height of the top of the run of
    /// occupied cells it belongs to [m] (0 for an empty cell), and a row of
    /// zeros above the top row.
    top: Vec<f32>,
    /// The grid's columns and rows `top` was measured for.
    shape: (usize, usize),
    /// The rows the last measure wrote (the others are all 0).
    rows: std::ops::Range<usize>,
}

impl Surface {
    /// Measures the runs of occupied cells of `grid`, a whole row at a time
    /// from the top row down, eight cells at a time (on one thread: 150,000
    /// cells take about 35 µs; the compiler left the plain loop scalar and
    /// branching, five times slower), and only the rows from the lowest
    /// occupied cell's to the highest's (the first and last sorted cells):
    /// the others are empty (in a tank of air above the water, most rows).
    pub fn measure(&mut self, grid: &Grid) {
        let (nx, ny) = (grid.nx(), grid.ny());
        if self.shape != (nx, ny) {
            self.top.clear();
            self.top.resize(nx * (ny + 1), 0.0);
            (self.shape, self.rows) = ((nx, ny), 0..0);
        }
        let occupied = match (grid.sorted_cell().first(), grid.sorted_cell().last()) {
            (Some(&low), Some(&high)) => low as usize / nx..high as usize / nx + 1,
            _ => 0..0,
        };
        for cy in self.rows.clone() {
            if !occupied.contains(&cy) {
                self.top[cy * nx..(cy + 1) * nx].fill(0.0);
            }
        }
        self.rows = occupied.clone();
        let cells = |c: &[u32], k: usize| -> i32x8 {
            bytemuck::cast::<[u32; 8], _>(c[k..k + 8].try_into().expect("eight cells"))
        };
        let tops = |t: &[f32], k: usize| {
            f32x8::from(<[f32; 8]>::try_from(&t[k..k + 8]).expect("eight cells"))
        };
        for cy in occupied.rev() {
            let (row, above) = self.top[cy * nx..(cy + 2) * nx].split_at_mut(nx);
            // A cell is empty where its start is the next cell's; an occupied
            // one takes the top of the cell above, or its own upper edge
            // where that one is empty.
            let starts = &grid.cell_start()[cy * nx..=(cy + 1) * nx];
            let edge = (cy + 1) as f32 * grid.cell_size();
            let whole = nx - nx % 8;
            for k in (0..whole).step_by(8) {
                let empty: f32x8 = bytemuck::cast(cells(starts, k).simd_eq(cells(starts, k + 1)));
                let up = tops(above, k);
                let run_top = up.simd_eq(f32x8::ZERO).blend(f32x8::splat(edge), up);
                let top = empty.blend(f32x8::ZERO, run_top);
                row[k..k + 8].copy_from_slice(&top.to_array());
            }
            for k in whole..nx {
                let run_top = if above[k] == 0.0 { edge } else { above[k] };
                row[k] = if starts[k] != starts[k + 1] {
                    run_top
                } else {
                    0.0
                };
            }
        }
    }

    /// Depth [m] below the surface of a particle at height `y` in `cell`.
    /// The top is measured on cell edges, so a surface particle reads at most
    /// one cell deep; the cell is subtracted.
    #[inline]
    pub fn depth(&self, grid: &Grid, cell: u32, y: f32) -> f32 {
        self.top[cell as usize] - y - grid.cell_size()
    }
}

/// The factor depth damping multiplies a velocity by over `dt` at `depth`:
/// nothing above `start_depth`, ramping linearly to full at `full_depth`,
/// where the speed halves every `half_life`.
#[inline]
pub fn damping_factor(d: &DepthDamping, depth: f32, dt: f32) -> f32 {
    Damper::new(d, dt).factor(depth)
}

/// [`damping_factor`] for many particles over one `dt`: the factor at full
/// depth, where most of a deep tank is, is computed once.
#[derive(Clone, Copy, Debug)]
pub struct Damper {
    start: f32,
    /// 1 / (full_depth - start_depth).
    inv_ramp: f32,
    /// -dt / half_life: the exponent (of 2) at full depth.
    rate: f32,
    /// The same times ln 2: the exponent of e.
    rate_e: f32,
    full: f32,
}

/// Arguments of e^u no larger than this take [`exp_small`].
const SMALL_EXP: f32 = 0.125;

/// e^u for |u| <= [`SMALL_EXP`], by its Taylor series to u^5: the first term
/// left out is below 6e-9 of the result, under f32's rounding. Several
/// times cheaper than the library's exponential, which was most of depth
/// damping's cost (a substep's exponent is about -0.01 for WCSPH, -0.17 at
/// most for FLIP at the default half-life: times ln 2, within the bound).
#[inline]
fn exp_small(u: f32) -> f32 {
    let c = [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0];
    c.iter().fold(0.0, |acc, &c| acc.mul_add(u, c))
}

impl Damper {
    /// The rule `d` over a substep of `dt` [s].
    pub fn new(d: &DepthDamping, dt: f32) -> Self {
        let rate = -dt / d.half_life;
        Self {
            start: d.start_depth,
            inv_ramp: 1.0 / (d.full_depth - d.start_depth),
            rate,
            rate_e: rate * std::f32::consts::LN_2,
            full: rate.exp2(),
        }
    }

    /// Whether the ramp's exponentials are all within [`SMALL_EXP`], so
    /// [`exp_small`] gives them.
    #[inline]
    fn series(&self) -> bool {
        self.rate_e.abs() <= SMALL_EXP
    }

    /// The factor at `depth` [m] below the surface.
    #[inline]
    pub fn factor(&self, depth: f32) -> f32 {
        let ramp = ((depth - self.start) * self.inv_ramp).clamp(0.0, 1.0);
        if ramp >= 1.0 {
            self.full
        } else if ramp > 0.0 {
            if self.series() {
                exp_small(self.rate_e * ramp)
            } else {
                (self.rate * ramp).exp2()
            }
        } else {
            1.0
        }
    }
}

/// Walls (section 2.5.1) and the divergence guard: speeds above `max_speed`
/// are clamped; a particle outside the tank is put back on the wall, its
/// normal velocity zeroed and its tangential velocity scaled by
/// `wall_friction`; a non-finite particle is parked and queued for removal.
pub fn walls_and_guard(particles: &mut Particles, params: &Params, counters: &mut Counters) {
    walls_and_guard_from(particles, 0, params, counters);
}

/// [`walls_and_guard`] on the particles from index `first` on only (those
/// added since a device last sent the others back).
pub fn walls_and_guard_from(
    particles: &mut Particles,
    first: usize,
    params: &Params,
    counters: &mut Counters,
) {
    let guard = Guard::new(params);
    let first = first.min(particles.len());
    let (clamped, bad) = particles.vel[first..]
        .par_iter_mut()
        .zip(particles.pos[first..].par_iter_mut())
        .with_min_len(4096)
        .map(|(v, x)| guard.apply(x, v))
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    counters.speed_clamped += clamped;
    if bad > 0 {
        let mut broken = Vec::new();
        let states = particles.pos[first..]
            .iter_mut()
            .zip(&mut particles.vel[first..]);
        let states = states.map(|(x, v)| [&mut x.x, &mut x.y, &mut v.x, &mut v.y]);
        guard.park_broken(states, |i| broken.push(first + i));
        for i in broken {
            particles.mark_removed(i);
        }
        counters.diverged += bad;
    }
}

/// The particles in cell order as columns (index: sorted position), which
/// a solver's passes stream over: gathered from [`Particles`] in an order
/// (the grid's), scattered back, and parked by the guard where broken.
#[derive(Clone, Debug, Default)]
pub(crate) struct CellOrdered {
    /// Position [m] and velocity [m/s], each padded by a vector of
    /// [`LANES`] zeros, so that the neighbour loops may read a whole vector
    /// past the last particle.
    pub(crate) x: Vec<f32>,
    pub(crate) y: Vec<f32>,
    pub(crate) vx: Vec<f32>,
    pub(crate) vy: Vec<f32>,
    /// The particle index at each sorted position.
    pub(crate) id: Vec<u32>,
}

impl CellOrdered {
    /// Particles held.
    pub(crate) fn len(&self) -> usize {
        self.id.len()
    }

    /// Room for `n` particles, the padding zeroed.
    pub(crate) fn resize(&mut self, n: usize) {
        for col in [&mut self.x, &mut self.y, &mut self.vx, &mut self.vy] {
            pad_to(col, n);
        }
        self.id.resize(n, 0);
    }

    /// Gathers the positions and velocities of `particles` in `order`, and
    /// `extra[k] = value(i)` for the particle `i` at each sorted position
    /// `k`, in one pass (a parallel pass costs a wake-up of every worker:
    /// on a virtual machine, tens of microseconds).
    pub(crate) fn gather_in_with(
        &mut self,
        particles: &Particles,
        order: &[u32],
        extra: &mut Vec<f32>,
        value: impl Fn(usize) -> f32 + Sync,
    ) {
        self.id.clear();
        self.id.extend_from_slice(order);
        let n = self.len();
        self.resize(n);
        extra.resize(n, 0.0);
        let (pos, vel) = (&particles.pos, &particles.vel);
        self.x[..n]
            .par_iter_mut()
            .zip(self.y[..n].par_iter_mut())
            .zip(self.vx[..n].par_iter_mut().zip(self.vy[..n].par_iter_mut()))
            .zip(extra.par_iter_mut().zip(self.id.par_iter()))
            .with_min_len(4096)
            .for_each(|(((x, y), (vx, vy)), (e, &i))| {
                let i = i as usize;
                (*x, *y, *vx, *vy) = (pos[i].x, pos[i].y, vel[i].x, vel[i].y);
                *e = value(i);
            });
    }

    /// Gathers the positions and velocities of `particles` in the order it
    /// holds ([`Self::id`]), in one pass.
    pub(crate) fn gather(&mut self, particles: &Particles) {
        let n = self.len();
        self.resize(n);
        let (pos, vel) = (&particles.pos, &particles.vel);
        self.x[..n]
            .par_iter_mut()
            .zip(self.y[..n].par_iter_mut())
            .zip(self.vx[..n].par_iter_mut().zip(self.vy[..n].par_iter_mut()))
            .zip(self.id.par_iter())
            .with_min_len(4096)
            .for_each(|(((x, y), (vx, vy)), &i)| {
                let i = i as usize;
                (*x, *y, *vx, *vy) = (pos[i].x, pos[i].y, vel[i].x, vel[i].y);
            });
    }

    /// Positions and velocities back into `particles`, particle `i` from
    /// sorted position `slot[i]`, and its density and pressure as
    /// `density_pressure(i, slot[i])` gives them, in one pass.
    pub(crate) fn scatter(
        &self,
        particles: &mut Particles,
        slot: &[u32],
        density_pressure: impl Fn(usize, usize) -> (f32, f32) + Sync,
    ) {
        particles
            .pos
            .par_iter_mut()
            .zip(particles.vel.par_iter_mut())
            .zip(
                particles
                    .density
                    .par_iter_mut()
                    .zip(particles.pressure.par_iter_mut()),
            )
            .enumerate()
            .with_min_len(4096)
            .for_each(|(i, ((x, v), (rho, p)))| {
                let k = slot[i] as usize;
                *x = Vec2::new(self.x[k], self.y[k]);
                *v = Vec2::new(self.vx[k], self.vy[k]);
                (*rho, *p) = density_pressure(i, k);
            });
    }

    /// The sorted position of each particle (the inverse of [`Self::id`])
    /// into `slot`.
    pub(crate) fn slots(&self, slot: &mut Vec<u32>) {
        slot.resize(self.len(), 0);
        for (k, &i) in self.id.iter().enumerate() {
            slot[i as usize] = k as u32;
        }
    }

    /// Parks the broken (non-finite) particles ([`Guard::park_broken`]) and
    /// adds their particle indices to `broken`, for the write-back to mark
    /// them removed.
    pub(crate) fn park_broken(&mut self, guard: &Guard, broken: &mut Vec<u32>) {
        let n = self.len();
        let states = self.x[..n].iter_mut().zip(&mut self.y[..n]);
        let states = states.zip(self.vx[..n].iter_mut().zip(&mut self.vy[..n]));
        let states = states.map(|((x, y), (vx, vy))| [x, y, vx, vy]);
        let id = &self.id;
        guard.park_broken(states, |k| broken.push(id[k]));
    }
}

/// Resizes `col` to `n` values plus a vector of zeros.
pub(crate) fn pad_to(col: &mut Vec<f32>, n: usize) {
    col.resize(n + LANES, 0.0);
    col[n..].fill(0.0);
}

/// The walls and the divergence guard for one particle at a time, for a
/// solver that keeps its particles in its own order (see [`walls_and_guard`]).
#[derive(Clone, Copy, Debug)]
pub struct Guard {
    width: f32,
    height: f32,
    friction: f32,
    max_speed: f32,
}

impl Guard {
    /// The tank, friction and speed limit of `params`.
    pub fn new(params: &Params) -> Self {
        Self {
            width: params.tank.width,
            height: params.tank.height,
            friction: params.wall_friction,
            max_speed: params.max_speed,
        }
    }

    /// Clamps the speed and puts a particle outside the tank back on the
    /// wall. Returns (1 if the speed was clamped, 1 if the particle is not
    /// finite) for summing.
    #[inline]
    pub fn apply(&self, x: &mut Vec2, v: &mut Vec2) -> (u64, u64) {
        let Vec2 { x: px, y: py } = x;
        let Vec2 { x: vx, y: vy } = v;
        self.apply_xy([px, py], [vx, vy])
    }

    /// [`Self::apply`] for a particle held as separate coordinates.
    #[inline(always)]
    pub fn apply_xy(&self, [x, y]: [&mut f32; 2], [vx, vy]: [&mut f32; 2]) -> (u64, u64) {
        let mut clamped = 0u64;
        let speed2 = *vx * *vx + *vy * *vy;
        if speed2 > self.max_speed * self.max_speed {
            let scale = self.max_speed / speed2.sqrt();
            *vx *= scale;
            *vy *= scale;
            clamped = 1;
        }
        if *x < 0.0 || *x > self.width {
            *x = x.clamp(0.0, self.width);
            *vx = 0.0;
            *vy *= self.friction;
        }
        if *y < 0.0 || *y > self.height {
            *y = y.clamp(0.0, self.height);
            *vy = 0.0;
            *vx *= self.friction;
        }
        let bad = !(x.is_finite() && y.is_finite() && vx.is_finite() && vy.is_finite()) as u64;
        (clamped, bad)
    }

    /// [`Self::apply_xy`] for eight particles at once, with the same
    /// operations in the same order, so the same bits (lanes under the speed
    /// limit are multiplied by one, which is exact). Returns how many were
    /// clamped and how many are not finite.
    #[inline(always)]
    pub fn apply_x8(&self, [x, y]: [&mut f32x8; 2], [vx, vy]: [&mut f32x8; 2]) -> (u64, u64) {
        let zero = f32x8::ZERO;
        let max_speed = f32x8::splat(self.max_speed);
        let speed2 = *vx * *vx + *vy * *vy;
        let fast = speed2.simd_gt(max_speed * max_speed);
        let scale = fast.blend(max_speed / speed2.sqrt(), f32x8::ONE);
        (*vx, *vy) = (*vx * scale, *vy * scale);
        let friction = f32x8::splat(self.friction);
        let (width, height) = (f32x8::splat(self.width), f32x8::splat(self.height));
        let out = x.simd_lt(zero) | x.simd_gt(width);
        *x = out.blend(x.max(zero).min(width), *x);
        (*vx, *vy) = (out.blend(zero, *vx), out.blend(*vy * friction, *vy));
        let out = y.simd_lt(zero) | y.simd_gt(height);
        *y = out.blend(y.max(zero).min(height), *y);
        (*vx, *vy) = (out.blend(*vx * friction, *vx), out.blend(zero, *vy));
        let finite = x.is_finite() & y.is_finite() & vx.is_finite() & vy.is_finite();
        let clamped = fast.to_bitmask().count_ones() as u64;
        let bad = 8 - finite.to_bitmask().count_ones() as u64;
        (clamped, bad)
    }

    /// Parks a broken (non-finite) particle where it harms no one until the
    /// frame's structural edit removes it; returns whether it was broken, so
    /// the caller marks it for removal.
    #[inline]
    pub fn park_if_broken(&self, x: &mut Vec2, v: &mut Vec2) -> bool {
        if x.is_finite() && v.is_finite() {
            return false;
        }
        *x = Vec2::new(0.5 * self.width, self.height);
        *v = Vec2::ZERO;
        true
    }

    /// [`Self::park_if_broken`] for each particle of `states` (position
    /// and velocity as coordinates: x, y, vx, vy); gives `broken` the place
    /// in `states` of each one parked. The guard's one loop over broken
    /// particles, for [`Particles`] and for a [`CellOrdered`] copy.
    pub fn park_broken<'a>(
        &self,
        states: impl Iterator<Item = [&'a mut f32; 4]>,
        mut broken: impl FnMut(usize),
    ) {
        for (k, [x, y, vx, vy]) in states.enumerate() {
            let (mut pos, mut vel) = (Vec2::new(*x, *y), Vec2::new(*vx, *vy));
            if self.park_if_broken(&mut pos, &mut vel) {
                (*x, *y, *vx, *vy) = (pos.x, pos.y, vel.x, vel.y);
                broken(k);
            }
        }
    }
}

/// Keeps particles out of `solid`: a particle inside moves to the surface
/// along the distance field's gradient, and its velocity relative to the
/// solid loses the part that points into it (the solid's push; the part
/// along the surface is kept, so water slides past). Runs after the walls,
/// and keeps particles in the tank (where the solid covers a wall, one may
/// stay on the wall). Returns how many particles were inside.
pub fn push_out_of_solid(
    particles: &mut Particles,
    solid: &KinematicSolid,
    params: &Params,
) -> u64 {
    if solid.is_empty() {
        return 0;
    }
    let tank = Vec2::new(params.tank.width, params.tank.height);
    particles
        .pos
        .par_iter_mut()
        .zip(particles.vel.par_iter_mut())
        .with_min_len(4096)
        .map(|(x, v)| push_one_out(x, v, solid, tank) as u64)
        .sum()
}

/// [`push_out_of_solid`] for one particle in a tank of size `tank` [m];
/// returns whether it was inside.
#[inline]
pub fn push_one_out(x: &mut Vec2, v: &mut Vec2, solid: &KinematicSolid, tank: Vec2) -> bool {
    let Some((out, c)) = solid.push_out(*x) else {
        return false;
    };
    *x = out.clamp(Vec2::ZERO, tank);
    let into = (*v - c.velocity).dot(c.normal);
    if into < 0.0 {
        *v -= into * c.normal;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The short series is the exponential to f32's rounding over all its
    /// range, and the damping factor on the ramp is libm's to rounding.
    #[test]
    fn the_small_exponential_is_the_exponential() {
        for k in -1000..=1000 {
            let u = SMALL_EXP * k as f32 / 1000.0;
            let (got, want) = (exp_small(u) as f64, (u as f64).exp());
            assert!(
                (got - want).abs() <= 2.0 * f32::EPSILON as f64 * want,
                "e^{u}: {got} against {want}"
            );
        }
        let d = DepthDamping::default();
        for dt in [1.0 / 1200.0, 1.0 / 60.0] {
            let damper = Damper::new(&d, dt);
            assert!(damper.series(), "dt {dt}");
            for k in 1..100 {
                let ramp = k as f32 / 100.0;
                let depth = d.start_depth + ramp * (d.full_depth - d.start_depth);
                let want = (-(dt as f64) / d.half_life as f64 * ramp as f64).exp2();
                let got = damper.factor(depth) as f64;
                assert!(
                    (got - want).abs() < 4e-7,
                    "dt {dt}, ramp {ramp}: {got} against {want}"
                );
            }
        }
        // A half-life far shorter than the substep takes the library's.
        let short = DepthDamping {
            half_life: 1e-4,
            ..d
        };
        assert!(!Damper::new(&short, 0.01).series());
    }

    /// Each occupied cell's top is the upper edge of the highest cell of the
    /// unbroken run of occupied cells above it in its column (a body in
    /// the air over the water has its own top), an empty cell's is 0: for
    /// rows wider than a vector and not a multiple of one.
    #[test]
    fn surface_tops_are_the_tops_of_each_columns_runs() {
        let (nx, ny, size) = (21, 7, 0.02f32);
        let mut seed = 0x1234_5678u32;
        let mut occupied = vec![false; nx * ny];
        // Water in rows 1 to 4 only, with holes.
        for (c, o) in occupied.iter_mut().enumerate() {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            *o = seed % 5 < 3 && (1..5).contains(&(c / nx));
        }
        let centre = |c: usize| ((c % nx) as f32 + 0.5, (c / nx) as f32 + 0.5);
        let pos: Vec<Vec2> = (0..nx * ny)
            .filter(|&c| occupied[c])
            .map(|c| Vec2::from(centre(c)) * size)
            .collect();
        let mut grid = Grid::default();
        grid.build_cells(&pos, nx, ny, size);
        // The same surface measured before for water in other rows (all of
        // them, then the top three), which it must forget.
        let mut surface = Surface::default();
        for rows in [0..ny, ny - 3..ny] {
            let other: Vec<Vec2> = (0..nx * ny)
                .filter(|&c| rows.contains(&(c / nx)))
                .map(|c| Vec2::from(centre(c)) * size)
                .collect();
            let mut before = Grid::default();
            before.build_cells(&other, nx, ny, size);
            surface.measure(&before);
        }
        surface.measure(&grid);
        for c in 0..nx * ny {
            let (cx, cy) = (c % nx, c / nx);
            let want = if occupied[c] {
                let top = (cy..ny)
                    .take_while(|&y| occupied[y * nx + cx])
                    .last()
                    .expect("the cell itself");
                (top + 1) as f32 * size
            } else {
                0.0
            };
            let y = centre(c).1 * size;
            let depth = surface.depth(&grid, c as u32, y);
            assert!(
                (depth - (want - y - size)).abs() < 1e-6,
                "cell ({cx}, {cy}): depth {depth}, top {want}"
            );
        }
    }
}
