//! Jelly: spring links between the particles of one body (paper section 2.4,
//! eq. 9). Springs are an `sph-core` `Coupling`: the linked particles, their
//! eq. (9) accelerations at the positions a solver gives, and the fastest
//! mode of the network (Gershgorin); the solver integrates them as it
//! integrates everything else (WCSPH each substep, FLIP in sub-cycles).
//! Jelly particles are fluid particles too, so
//! the solver's pressure makes jellies collide with each other and with water.
//!
//! Guarantees: forces are gathers over a per-particle adjacency (CSR), so a
//! step gives the same bits for any number of threads; after
//! [`Springs::remap`] no link points at a removed particle.

use glam::Vec2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sph_core::{Coupling, Grid, Particles, REMOVED};
use std::f32::consts::PI;
use std::ops::Range;

/// How stiff the springs are.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Stiffness {
    /// The paper's k of eq. (9) [N/m in 2D: force per unit stretch].
    SpringConstant(f32),
    /// The frequency [Hz] at which two linked particles alone would
    /// oscillate; independent of the particle mass, so easier to tune:
    /// k = (m/2)(2πf)².
    FrequencyHz(f32),
}

impl Stiffness {
    /// The spring constant k [N/m] for particles of mass `mass` [kg].
    pub fn spring_constant(self, mass: f32) -> f32 {
        match self {
            Stiffness::SpringConstant(k) => k,
            Stiffness::FrequencyHz(f) => 0.5 * mass * (2.0 * PI * f).powi(2),
        }
    }
}

/// Parameters of the spring network.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpringParams {
    /// Link every pair of the same body closer than this many particle
    /// spacings at spawn. 1.5 links the 8-neighbourhood of the pixel grid.
    pub link_radius: f32,
    /// Spring stiffness.
    pub stiffness: Stiffness,
    /// A link whose length exceeds its rest length by this fraction breaks
    /// (the jelly tears). 0 disables tearing.
    pub tear_strain: f32,
}

impl Default for SpringParams {
    fn default() -> Self {
        // 80 Hz: a body 30 cm tall dropped from 1 m squashes to 63% of its
        // height and wobbles back to within 2% of its height at rest
        // (springs' `a_dropped_body_squashes_and_springs_back`), and sags 4%
        // lying on the floor, at FLIP's three substeps a frame with jelly.
        // 60 Hz sags 5.5% and tears in that drop; 40 Hz (two substeps) sags
        // 11% and falls apart; 100 Hz takes four substeps.
        // Tearing is on: a jelly that hits the floor harder splits into
        // chunks; at 1.5 a link must stretch to 2.5 times its length first
        // (at 1.0 the 1 m drop tore 2% of the links).
        Self {
            link_radius: 1.5,
            stiffness: Stiffness::FrequencyHz(80.0),
            tear_strain: 1.5,
        }
    }
}

/// A spring parameter with a value it cannot take: sph-core's error, with
/// the full dotted key (`springs.tear_strain`).
pub use sph_core::ParamError;

impl SpringParams {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |key, value: f32, reason| {
            Err(ParamError {
                key,
                value: value.to_string(),
                reason,
            })
        };
        if !(self.link_radius.is_finite() && self.link_radius >= 1.0 && self.link_radius <= 2.0) {
            return bad(
                "springs.link_radius",
                self.link_radius,
                "must lie in 1..=2 particle spacings",
            );
        }
        let (key, v) = match self.stiffness {
            Stiffness::SpringConstant(k) => ("springs.stiffness.spring_constant", k),
            Stiffness::FrequencyHz(f) => ("springs.stiffness.frequency_hz", f),
        };
        if !(v.is_finite() && v > 0.0) {
            return bad(key, v, "must be positive");
        }
        if !(self.tear_strain.is_finite() && self.tear_strain >= 0.0) {
            return bad(
                "springs.tear_strain",
                self.tear_strain,
                "must be zero (off) or positive",
            );
        }
        Ok(())
    }
}

/// One spring between particles `a` and `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    /// First particle.
    pub a: u32,
    /// Second particle.
    pub b: u32,
    /// Rest length r0 [m]: the distance at spawn.
    pub rest: f32,
}

/// All springs of the tank.
#[derive(Clone, Debug, Default)]
pub struct Springs {
    /// Parameters in use.
    pub params: SpringParams,
    links: Vec<Link>,
    /// CSR adjacency: particle i's links are `adj[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<u32>,
    adj: Vec<(u32, f32)>,
    max_degree: u32,
    dirty: bool,
    /// Links broken by tearing since creation.
    pub torn: u64,
    grid: Grid,
    local: Vec<Vec2>,
    /// Particles with at least one link, in index order, and their
    /// adjacency in indices of that list (for the sub-cycled forces).
    linked: Vec<u32>,
    local_offsets: Vec<u32>,
    local_adj: Vec<(u32, f32)>,
}

impl Springs {
    /// An empty network.
    pub fn new(params: SpringParams) -> Self {
        Self {
            params,
            ..Self::default()
        }
    }

    /// The links.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Links every particle in `body` to its neighbours of the same body
    /// within `link_radius` spacings; rest length = current distance.
    /// Uses a grid over the body, not an O(n²) scan.
    pub fn link_body(&mut self, particles: &Particles, body: Range<usize>, spacing: f32) {
        if body.is_empty() {
            return;
        }
        let radius = self.params.link_radius * spacing;
        let pos = &particles.pos()[body.clone()];
        let min = pos
            .iter()
            .fold(Vec2::splat(f32::INFINITY), |m, p| m.min(*p));
        let max = pos
            .iter()
            .fold(Vec2::splat(f32::NEG_INFINITY), |m, p| m.max(*p));
        self.local.clear();
        self.local.extend(pos.iter().map(|p| *p - min));
        let extent = (max - min).max(Vec2::splat(radius));
        self.grid.build(&self.local, extent.x, extent.y, radius);
        for i in 0..self.local.len() {
            let local = &self.local;
            let links = &mut self.links;
            self.grid.for_each_neighbour(local, i, radius, |j| {
                if j > i {
                    let rest = (local[j] - local[i]).length();
                    links.push(Link {
                        a: (body.start + i) as u32,
                        b: (body.start + j) as u32,
                        rest,
                    });
                }
            });
        }
        self.dirty = true;
    }

    /// Follows a removal: `remap[old]` is the new index or [`REMOVED`].
    /// Links touching a removed particle are dropped.
    pub fn remap(&mut self, remap: &[u32]) {
        self.links.retain_mut(|l| {
            let (a, b) = (remap[l.a as usize], remap[l.b as usize]);
            l.a = a;
            l.b = b;
            a != REMOVED && b != REMOVED
        });
        self.dirty = true;
    }

    /// Removes every link.
    pub fn clear(&mut self) {
        self.links.clear();
        self.dirty = true;
    }

    /// Breaks the links stretched beyond `tear_strain`; returns how many.
    pub fn tear(&mut self, particles: &Particles) -> usize {
        let limit = self.params.tear_strain;
        if limit <= 0.0 {
            return 0;
        }
        let before = self.links.len();
        let pos = particles.pos();
        self.links
            .retain(|l| (pos[l.a as usize] - pos[l.b as usize]).length() <= l.rest * (1.0 + limit));
        let torn = before - self.links.len();
        if torn > 0 {
            self.torn += torn as u64;
            self.dirty = true;
        }
        torn
    }

    /// Mean |strain| of the links, |r|/r0 - 1.
    pub fn mean_strain(&self, particles: &Particles) -> f32 {
        if self.links.is_empty() {
            return 0.0;
        }
        let sum: f64 = self
            .links
            .iter()
            .map(|l| {
                ((particles.pos()[l.a as usize] - particles.pos()[l.b as usize]).length() / l.rest
                    - 1.0)
                    .abs() as f64
            })
            .sum();
        (sum / self.links.len() as f64) as f32
    }

    /// Spring forces of eq. (9) on every particle [N], by particle index.
    pub fn forces(&mut self, particles: &Particles, mass: f32, out: &mut Vec<Vec2>) {
        self.rebuild(particles.len());
        out.clear();
        out.resize(particles.len(), Vec2::ZERO);
        let k = self.params.stiffness.spring_constant(mass);
        let (offsets, adj, pos) = (&self.offsets, &self.adj, particles.pos());
        out.par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, f)| {
                *f = spring_force(
                    pos,
                    i,
                    &adj[offsets[i] as usize..offsets[i + 1] as usize],
                    k,
                );
            });
    }

    fn rebuild(&mut self, n: usize) {
        if !self.dirty && self.offsets.len() == n + 1 {
            return;
        }
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        for l in &self.links {
            self.offsets[l.a as usize + 1] += 1;
            self.offsets[l.b as usize + 1] += 1;
        }
        self.max_degree = 0;
        self.linked.clear();
        for i in 0..n {
            self.max_degree = self.max_degree.max(self.offsets[i + 1]);
            if self.offsets[i + 1] > 0 {
                self.linked.push(i as u32);
            }
            self.offsets[i + 1] += self.offsets[i];
        }
        self.adj.clear();
        self.adj.resize(self.offsets[n] as usize, (0, 0.0));
        let mut cursor = self.offsets.clone();
        // Links are visited in a fixed order, so each row's order is fixed too.
        for l in &self.links {
            for (from, to) in [(l.a, l.b), (l.b, l.a)] {
                let c = &mut cursor[from as usize];
                self.adj[*c as usize] = (to, l.rest);
                *c += 1;
            }
        }
        // The same rows over the linked particles only: every link partner
        // is linked itself.
        let mut local = vec![u32::MAX; n];
        for (k, &i) in self.linked.iter().enumerate() {
            local[i as usize] = k as u32;
        }
        self.local_offsets.clear();
        self.local_offsets.push(0);
        self.local_adj.clear();
        for &i in &self.linked {
            let i = i as usize;
            let row = &self.adj[self.offsets[i] as usize..self.offsets[i + 1] as usize];
            self.local_adj
                .extend(row.iter().map(|&(j, rest)| (local[j as usize], rest)));
            self.local_offsets.push(self.local_adj.len() as u32);
        }
        self.dirty = false;
    }
}

/// eq. (9): f_i = -Σ_l k (|r_il| - r0_il) r_il / |r_il|, r_il = r_i - r_l.
fn spring_force(pos: &[Vec2], i: usize, links: &[(u32, f32)], k: f32) -> Vec2 {
    let mut f = Vec2::ZERO;
    for &(l, rest) in links {
        let r = pos[i] - pos[l as usize];
        let len = r.length();
        if len > 0.0 {
            f -= k * (len - rest) * (r / len);
        }
    }
    f
}

/// The links as a coupling: eq. (9) accelerations of the linked particles,
/// which the solver integrates (it knows nothing of springs). Gathers over a
/// fixed list: the same bits for any thread count.
impl Coupling for Springs {
    fn prepare(&mut self, particles: &Particles) {
        self.rebuild(particles.len());
    }

    /// The particles with at least one link.
    fn coupled(&self) -> &[u32] {
        if self.links.is_empty() {
            &[]
        } else {
            &self.linked
        }
    }

    fn accelerations(&self, pos: &[Vec2], _vel: &[Vec2], particle_mass: f32, acc: &mut [Vec2]) {
        let k_m = self.params.stiffness.spring_constant(particle_mass) / particle_mass;
        let (offsets, adj) = (&self.local_offsets, &self.local_adj);
        acc.par_iter_mut()
            .enumerate()
            .with_min_len(2048)
            .for_each(|(k, a)| {
                let row = &adj[offsets[k] as usize..offsets[k + 1] as usize];
                *a = spring_force(pos, k, row, k_m);
            });
    }

    fn max_angular_frequency(&self, particle_mass: f32) -> f32 {
        if self.links.is_empty() {
            return 0.0;
        }
        // Gershgorin: no mode of the network is faster than sqrt(2 d k / m)
        // for the largest number d of links on one particle.
        let d = if self.dirty {
            8
        } else {
            self.max_degree.max(1)
        } as f32;
        (2.0 * d * self.params.stiffness.spring_constant(particle_mass) / particle_mass).sqrt()
    }
}
