//! Standard set-ups used by the tests, the benches and `rutsubo simulate`.
//!
//! Particles are laid on a square lattice at `particle_spacing`, offset by half
//! a spacing from the walls, which is the rest state the particle mass is
//! calibrated for.

use glam::Vec2;
use serde::{Deserialize, Serialize};

use crate::params::{Params, Tank};
use crate::particles::{Material, NewParticle, Particles};

/// Which scenario to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ScenarioKind {
    /// A water column released in the left corner of the tank.
    #[default]
    DamBreak,
    /// A tank filled to a depth, to settle (hydrostatics).
    SettledTank,
    /// A square block falling from the top of the tank.
    Block,
    /// The common dam break of particle-fluid benchmarks: a 4 x 4 m box,
    /// the water a 2 x 2 m square in its lower left corner (the particle
    /// spacing follows from the count).
    CollapseBox,
}

/// A scenario and its sizes [m].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Which set-up.
    pub kind: ScenarioKind,
    /// When non-zero, the particle count; the scenario's sizes and the tank
    /// are then derived from it (see [`Scenario::sized`]).
    pub particles: usize,
    /// Dam-break column width [m].
    pub column_width: f32,
    /// Dam-break column height [m].
    pub column_height: f32,
    /// Settled-tank water depth [m].
    pub fill_depth: f32,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            kind: ScenarioKind::DamBreak,
            particles: 0,
            column_width: 0.96,
            column_height: 1.28,
            fill_depth: 1.0,
        }
    }
}

/// Most particles a scenario may ask for: about 0.5 GB of particle state
/// and solver scratch.
pub const MAX_SCENARIO_PARTICLES: usize = 4_000_000;

impl Scenario {
    /// Checks the sizes before anything is built; the error names the key
    /// (`scenario.particles`, ...).
    pub fn validate(&self) -> Result<(), crate::ParamError> {
        let err = |key, value: String, reason| Err(crate::ParamError { key, value, reason });
        if self.particles > MAX_SCENARIO_PARTICLES {
            return err(
                "scenario.particles",
                self.particles.to_string(),
                "must lie in 0..=4000000 (0: sized by the lengths)",
            );
        }
        for (key, v) in [
            ("scenario.column_width", self.column_width),
            ("scenario.column_height", self.column_height),
            ("scenario.fill_depth", self.fill_depth),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return err(key, v.to_string(), "must lie in (0, 1000] metres");
            }
        }
        Ok(())
    }

    /// Builds the particles, adjusting `params.tank` when the scenario is
    /// sized by particle count.
    pub fn build(&self, params: &mut Params) -> Particles {
        match (self.kind, self.particles) {
            (ScenarioKind::DamBreak, 0) => dam_break(params, self.column_width, self.column_height),
            (ScenarioKind::DamBreak, n) => dam_break_with(params, n),
            (ScenarioKind::SettledTank, 0) => settled_tank(params, self.fill_depth),
            (ScenarioKind::SettledTank, n) => settled_tank_with(params, n),
            (ScenarioKind::Block, 0) => falling_block(params, 6144),
            (ScenarioKind::Block, n) => falling_block(params, n),
            (ScenarioKind::CollapseBox, 0) => collapse_box(params, 4900),
            (ScenarioKind::CollapseBox, n) => collapse_box(params, n),
        }
    }
}

/// `n` particles on a lattice of `cols` columns, row by row from `origin`
/// (the centre of the bottom-left particle), coloured by height.
pub fn lattice(
    origin: Vec2,
    cols: usize,
    n: usize,
    spacing: f32,
) -> impl Iterator<Item = NewParticle> {
    let cols = cols.max(1);
    let rows = n.div_ceil(cols).max(1);
    (0..n).map(move |k| {
        let (c, r) = (k % cols, k / cols);
        let t = r as f32 / rows as f32;
        NewParticle {
            pos: origin + Vec2::new(c as f32, r as f32) * spacing,
            vel: Vec2::ZERO,
            color: [0.15 + 0.3 * t, 0.45 + 0.3 * t, 0.9],
        }
    })
}

fn spawn(params: &Params, it: impl Iterator<Item = NewParticle>, n: usize) -> Particles {
    let mut p = Particles::with_capacity(n);
    p.spawn_body(it, Material::Water, params.rest_density);
    p
}

/// A water column `width` x `height` [m] in the left corner of the tank.
pub fn dam_break(params: &Params, width: f32, height: f32) -> Particles {
    let s = params.particle_spacing;
    let cols = (width.min(params.tank.width) / s).floor() as usize;
    let rows = (height.min(params.tank.height) / s).floor() as usize;
    let n = cols * rows;
    spawn(params, lattice(Vec2::splat(0.5 * s), cols, n, s), n)
}

/// A dam break of exactly `n` particles: a column twice as high as wide in a
/// tank four columns wide and 1.25 columns high (`params.tank` is replaced).
pub fn dam_break_with(params: &mut Params, n: usize) -> Particles {
    let s = params.particle_spacing;
    let cols = ((n as f32 / 2.0).sqrt().round() as usize).max(1);
    let rows = n.div_ceil(cols);
    params.tank = Tank {
        width: 4.0 * cols as f32 * s,
        height: 1.25 * rows as f32 * s,
    };
    spawn(params, lattice(Vec2::splat(0.5 * s), cols, n, s), n)
}

/// The tank filled to `depth` [m] across its whole width.
pub fn settled_tank(params: &Params, depth: f32) -> Particles {
    let s = params.particle_spacing;
    let cols = (params.tank.width / s).floor() as usize;
    let rows = (depth.min(params.tank.height) / s).floor() as usize;
    let n = cols * rows;
    spawn(params, lattice(Vec2::splat(0.5 * s), cols, n, s), n)
}

/// A settled tank of exactly `n` particles, keeping the tank width unless
/// the water would not fit, in which case the tank grows in both directions.
pub fn settled_tank_with(params: &mut Params, n: usize) -> Particles {
    let s = params.particle_spacing;
    let area = n as f32 * s * s;
    if area > 0.75 * params.tank.width * params.tank.height {
        let scale = (area / (0.75 * params.tank.width * params.tank.height)).sqrt();
        params.tank = Tank {
            width: params.tank.width * scale,
            height: params.tank.height * scale,
        };
    }
    let cols = (params.tank.width / s).floor() as usize;
    spawn(params, lattice(Vec2::splat(0.5 * s), cols, n, s), n)
}

/// A square block of `n` particles, centred at the top of the tank (which
/// grows when the block would not fit in its upper half).
pub fn falling_block(params: &mut Params, n: usize) -> Particles {
    let s = params.particle_spacing;
    let cols = ((n as f32).sqrt().ceil() as usize).max(1);
    let side = cols as f32 * s;
    if 2.0 * side > params.tank.height || side > params.tank.width {
        let scale = (2.0 * side / params.tank.height).max(side / params.tank.width);
        params.tank = Tank {
            width: params.tank.width * scale,
            height: params.tank.height * scale,
        };
    }
    let rows = n.div_ceil(cols) as f32;
    let origin = Vec2::new(
        0.5 * (params.tank.width - side) + 0.5 * s,
        params.tank.height - rows * s - 0.5 * s,
    );
    spawn(params, lattice(origin, cols, n, s), n)
}

/// The curve's scene: `n` particles, nine tenths a settled pool of water and
/// one tenth a square jelly body released above it. The tank keeps the
/// exhibition's 3:2 aspect and is sized to the count (the pool fills about
/// half its height), so every count sees the same geometry. Returns the
/// particles and the body's index range, for linking it.
pub fn pool_with_falling_body(
    params: &mut Params,
    n: usize,
) -> (Particles, std::ops::Range<usize>) {
    let s = params.particle_spacing;
    let body_n = (n / 10).max(1).min(n);
    let pool_n = n - body_n;
    let area = n as f32 * s * s / 0.6;
    let height = (area / 1.5).sqrt();
    params.tank = Tank {
        width: 1.5 * height,
        height,
    };
    let cols = (params.tank.width / s).floor() as usize;
    let mut p = Particles::with_capacity(n);
    p.spawn_body(
        lattice(Vec2::splat(0.5 * s), cols, pool_n, s),
        Material::Water,
        params.rest_density,
    );
    let side = (body_n as f32).sqrt().ceil() as usize;
    let rows = body_n.div_ceil(side) as f32;
    let origin = Vec2::new(
        0.5 * (params.tank.width - side as f32 * s) + 0.5 * s,
        params.tank.height - rows * s - 0.5 * s,
    );
    let body = lattice(origin, side, body_n, s).map(|mut q| {
        q.color = [0.95, 0.35, 0.25];
        q
    });
    let (_, range) = p.spawn_body(body, Material::Jelly, params.rest_density);
    (p, range)
}

/// The common dam break: `n` particles in a 2 x 2 m square in the lower
/// left corner of a 4 x 4 m box. The particle spacing becomes 2 m / sqrt(n)
/// and the support radius keeps its ratio to it (`params` is changed).
pub fn collapse_box(params: &mut Params, n: usize) -> Particles {
    let cols = ((n as f32).sqrt().round() as usize).max(1);
    let ratio = params.support_radius / params.particle_spacing;
    params.particle_spacing = 2.0 / cols as f32;
    params.support_radius = ratio * params.particle_spacing;
    params.tank = Tank {
        width: 4.0,
        height: 4.0,
    };
    let s = params.particle_spacing;
    spawn(params, lattice(Vec2::splat(0.5 * s), cols, n, s), n)
}

/// A pseudo-random permutation of `0..n` (the same for the same `seed`):
/// the index order of water that has mixed for long, for benches and tests
/// of a stirred tank (spawn its particles in this order).
pub fn stirred_order(n: usize, seed: u64) -> Vec<usize> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        order.swap(i, (state % (i as u64 + 1)) as usize);
    }
    order
}

/// Moves every particle by a pseudo-random offset of up to `amount` [m] in
/// each direction (the same offsets for the same `seed`), for starting from
/// a disordered state instead of a lattice.
pub fn jitter(particles: &mut Particles, amount: f32, seed: u64) {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    };
    for p in particles.pos.iter_mut() {
        *p += Vec2::new(next(), next()) * amount;
    }
}
