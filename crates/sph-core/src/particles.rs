//! Particle state as a struct of arrays, with spawn and deferred removal.
//!
//! Particle indices are stable between structural edits. Removal is two-phase
//! (as in salva): [`Particles::mark_removed`] queues, and
//! [`Particles::apply_removals`] compacts once, keeping the survivors' order
//! and returning the old-to-new index map so that links can follow.

use glam::Vec2;
use serde::{Deserialize, Serialize};

/// What a particle is made of; what each does is the table in
/// [`crate::material`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
#[repr(u8)]
pub enum Material {
    /// Pure SPH fluid.
    #[default]
    Water,
    /// SPH fluid held together by springs (the `springs` crate).
    Jelly,
}

/// Marker in a remap table for a particle that was removed.
pub const REMOVED: u32 = u32::MAX;

/// All particles of the tank. The columns are read as slices and edited in
/// place through the `_mut` views; only [`Particles::spawn_body`] adds
/// particles and only [`Particles::apply_removals`] removes them, so every
/// column always has one entry per particle.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// Position [m].
    pub(crate) pos: Vec<Vec2>,
    /// Velocity [m/s].
    pub(crate) vel: Vec<Vec2>,
    /// Colour, linear RGB in 0..1 (the camera cell's colour).
    pub(crate) color: Vec<[f32; 3]>,
    /// Density from the last substep, eq. (2) [kg/m²].
    pub(crate) density: Vec<f32>,
    /// Pressure from the last substep, eq. (3) [Pa·m].
    pub(crate) pressure: Vec<f32>,
    /// Material of each particle.
    pub(crate) kind: Vec<Material>,
    /// Which spawned body each particle came from.
    pub(crate) body: Vec<u32>,
    doomed: Vec<bool>,
    pending: Vec<u32>,
    remap: Vec<u32>,
    next_body: u32,
}

/// One particle to add.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewParticle {
    /// Position [m].
    pub pos: Vec2,
    /// Velocity [m/s].
    pub vel: Vec2,
    /// Colour, linear RGB 0..1.
    pub color: [f32; 3],
}

impl Particles {
    /// An empty set with room for `capacity` particles before any reallocation.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut p = Self::default();
        p.reserve(capacity);
        p
    }

    /// Makes room for `additional` more particles in every array.
    pub fn reserve(&mut self, additional: usize) {
        self.pos.reserve(additional);
        self.vel.reserve(additional);
        self.color.reserve(additional);
        self.density.reserve(additional);
        self.pressure.reserve(additional);
        self.kind.reserve(additional);
        self.body.reserve(additional);
        self.doomed.reserve(additional);
    }

    /// Positions [m].
    pub fn pos(&self) -> &[Vec2] {
        &self.pos
    }

    /// Velocities [m/s].
    pub fn vel(&self) -> &[Vec2] {
        &self.vel
    }

    /// Colours, linear RGB 0..1.
    pub fn color(&self) -> &[[f32; 3]] {
        &self.color
    }

    /// Densities of the last substep [kg/m²].
    pub fn density(&self) -> &[f32] {
        &self.density
    }

    /// Pressures of the last substep [Pa·m].
    pub fn pressure(&self) -> &[f32] {
        &self.pressure
    }

    /// Materials.
    pub fn kind(&self) -> &[Material] {
        &self.kind
    }

    /// The spawned body of each particle.
    pub fn body(&self) -> &[u32] {
        &self.body
    }

    /// Positions to edit in place.
    pub fn pos_mut(&mut self) -> &mut [Vec2] {
        &mut self.pos
    }

    /// Velocities to edit in place.
    pub fn vel_mut(&mut self) -> &mut [Vec2] {
        &mut self.vel
    }

    /// Colours to edit in place.
    pub fn color_mut(&mut self) -> &mut [[f32; 3]] {
        &mut self.color
    }

    /// Positions and velocities to edit together.
    pub fn pos_vel_mut(&mut self) -> (&mut [Vec2], &mut [Vec2]) {
        (&mut self.pos, &mut self.vel)
    }

    /// Positions, velocities, densities and pressures to write together: a
    /// solver that keeps its particles elsewhere (on a GPU) copies its state
    /// back through it.
    pub fn state_mut(&mut self) -> (&mut [Vec2], &mut [Vec2], &mut [f32], &mut [f32]) {
        (
            &mut self.pos,
            &mut self.vel,
            &mut self.density,
            &mut self.pressure,
        )
    }

    /// Materials to edit in place (a body turned to jelly).
    pub fn kind_mut(&mut self) -> &mut [Material] {
        &mut self.kind
    }

    /// For the panic drill only: breaks the one-entry-per-particle rule, as
    /// a bug would, so that the next step panics.
    #[doc(hidden)]
    pub fn break_columns_for_drill(&mut self) {
        self.pos.push(Vec2::ZERO);
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when the tank is empty.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Adds one body made of `material`; returns its body id and the index
    /// range its particles occupy. Densities start at `rest_density`.
    pub fn spawn_body(
        &mut self,
        particles: impl IntoIterator<Item = NewParticle>,
        material: Material,
        rest_density: f32,
    ) -> (u32, std::ops::Range<usize>) {
        let body = self.next_body;
        self.next_body = self.next_body.wrapping_add(1);
        let start = self.len();
        for p in particles {
            self.pos.push(p.pos);
            self.vel.push(p.vel);
            self.color.push(p.color);
            self.density.push(rest_density);
            self.pressure.push(0.0);
            self.kind.push(material);
            self.body.push(body);
            self.doomed.push(false);
        }
        (body, start..self.len())
    }

    /// Queues particle `i` for removal at the next [`Self::apply_removals`].
    pub fn mark_removed(&mut self, i: usize) {
        if !self.doomed[i] {
            self.doomed[i] = true;
            self.pending.push(i as u32);
        }
    }

    /// Queues every particle for removal.
    pub fn mark_all_removed(&mut self) {
        for i in 0..self.len() {
            self.mark_removed(i);
        }
    }

    /// Number of particles queued for removal.
    pub fn pending_removals(&self) -> usize {
        self.pending.len()
    }

    /// Whether particle `i` is queued for removal.
    pub fn is_marked(&self, i: usize) -> bool {
        self.doomed[i]
    }

    /// Removes the queued particles, keeping the order of the rest. Returns
    /// the map from old index to new index ([`REMOVED`] for removed ones), or
    /// `None` when nothing was queued. Allocates nothing in the steady state.
    pub fn apply_removals(&mut self) -> Option<&[u32]> {
        if self.pending.is_empty() {
            return None;
        }
        self.pending.clear();
        self.remap.clear();
        let mut next = 0u32;
        for &d in &self.doomed {
            if d {
                self.remap.push(REMOVED);
            } else {
                self.remap.push(next);
                next += 1;
            }
        }
        retain_alive(&mut self.pos, &self.doomed);
        retain_alive(&mut self.vel, &self.doomed);
        retain_alive(&mut self.color, &self.doomed);
        retain_alive(&mut self.density, &self.doomed);
        retain_alive(&mut self.pressure, &self.doomed);
        retain_alive(&mut self.kind, &self.doomed);
        retain_alive(&mut self.body, &self.doomed);
        self.doomed.clear();
        self.doomed.resize(next as usize, false);
        Some(&self.remap)
    }

    /// Puts the particles in the order `order` (new index `k` is old
    /// index `order[k]`), every column together, and returns the map from
    /// old index to new so that links can follow. `None`, and nothing
    /// changed, when `order` is not a permutation of the indices or when
    /// removals are queued (they are applied first).
    pub fn reorder(&mut self, order: &[u32]) -> Option<&[u32]> {
        let n = self.len();
        if order.len() != n || !self.pending.is_empty() {
            return None;
        }
        self.remap.clear();
        self.remap.resize(n, REMOVED);
        for (k, &i) in order.iter().enumerate() {
            match self.remap.get_mut(i as usize) {
                Some(slot) if *slot == REMOVED => *slot = k as u32,
                _ => return None,
            }
        }
        permute(&mut self.pos, order);
        permute(&mut self.vel, order);
        permute(&mut self.color, order);
        permute(&mut self.density, order);
        permute(&mut self.pressure, order);
        permute(&mut self.kind, order);
        permute(&mut self.body, order);
        Some(&self.remap)
    }

    /// Total kinetic energy ½ m Σ |v|² for particle mass `mass` [J/m].
    pub fn kinetic_energy(&self, mass: f32) -> f64 {
        0.5 * mass as f64
            * self
                .vel
                .iter()
                .map(|v| v.length_squared() as f64)
                .sum::<f64>()
    }

    /// Total momentum m Σ v for particle mass `mass`.
    pub fn momentum(&self, mass: f32) -> [f64; 2] {
        let (x, y) = self
            .vel
            .iter()
            .fold((0.0, 0.0), |(x, y), v| (x + v.x as f64, y + v.y as f64));
        [x * mass as f64, y * mass as f64]
    }
}

/// `v[k]` becomes the old `v[order[k]]` (`order` a permutation); the room
/// reserved beyond the particles stays.
fn permute<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
    let mut moved = Vec::with_capacity(v.capacity());
    moved.extend(order.iter().map(|&i| v[i as usize]));
    *v = moved;
}

/// Keeps the elements of `v` whose `doomed` flag is false, in order.
fn retain_alive<T>(v: &mut Vec<T>, doomed: &[bool]) {
    let mut flags = doomed.iter();
    v.retain(|_| !*flags.next().expect("one flag per particle"));
}
