//! Jelly: links between the particles of one body (paper section 2.4,
//! eq. 9), moved as position constraints. Each link is the paper's spring
//! (stiffness k, rest length, tearing), solved as a compliant distance
//! constraint (XPBD: Macklin, Müller and Chentanez 2016) in short steps of
//! the lattice alone inside each step a solver hands it (Macklin et al.,
//! "Small steps in physics simulation", 2019), and held between a least and
//! a greatest length (strain limiting, Provot 1995), so an impact faster
//! than the lattice's own waves squashes a body instead of crushing it.
//! Springs are an `sph-core` `Coupling`: a solver moves every particle,
//! then the links move theirs again from where that step started; nothing
//! of the links limits the solver's step. Jelly particles are fluid
//! particles too, so the solver's pressure makes jellies collide with each
//! other and with water.
//!
//! Guarantees: each piece's links are solved in a fixed order (a large
//! piece's bands side by side, the links between them after), pieces side
//! by side, so a step gives the same bits for any number of threads; after [`Springs::remap`] no link points at a removed
//! particle.

use glam::Vec2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sph_core::{Bounds, Coupling, Grid, Lattice, LatticePiece, LatticeSteps, Particles, REMOVED};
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
    /// Strain limit: the most a link is stretched (as a fraction of its
    /// rest length) before it stops giving and holds like a rope.
    pub max_stretch: f32,
    /// Strain limit: the most a link is squeezed (as a fraction of its
    /// rest length) before it holds like a rod.
    pub max_compression: f32,
    /// How fast each piece of a body turns back to its shape as a whole
    /// [Hz]: shape matching pulls every particle towards where the piece's
    /// rest shape, turned and moved to fit, puts it, as a spring of this
    /// frequency would (0: off, the links alone hold it).
    pub shape_frequency_hz: f32,
}

impl Default for SpringParams {
    fn default() -> Self {
        Self {
            link_radius: 1.5,
            stiffness: Stiffness::FrequencyHz(80.0),
            tear_strain: 1.5,
            max_stretch: 0.3,
            max_compression: 0.5,
            shape_frequency_hz: 8.0,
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
        if !(self.shape_frequency_hz.is_finite() && self.shape_frequency_hz >= 0.0) {
            return bad(
                "springs.shape_frequency_hz",
                self.shape_frequency_hz,
                "must be zero (off) or positive",
            );
        }
        if !(self.max_stretch.is_finite() && self.max_stretch > 0.0) {
            return bad("springs.max_stretch", self.max_stretch, "must be positive");
        }
        if !(self.max_compression.is_finite()
            && self.max_compression > 0.0
            && self.max_compression < 1.0)
        {
            return bad(
                "springs.max_compression",
                self.max_compression,
                "must lie in (0, 1): a fraction of the rest length",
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
    /// The particle count the pieces were last found for.
    built_for: usize,
    dirty: bool,
    /// Links broken by tearing since creation.
    pub torn: u64,
    grid: Grid,
    local: Vec<Vec2>,
    /// Particles with at least one link, in index order (the coupled ones).
    linked: Vec<u32>,
    /// Each particle's place in its body's shape at rest [m] (where it was
    /// linked), by particle index.
    shape: Vec<Vec2>,
    /// The linked particles piece by piece (the particles its links hold
    /// together), each piece's own lattice to solve.
    bodies: Vec<BodyLattice>,
    /// The pieces as one plain description, for a solver that moves them
    /// on a device ([`Coupling::lattice`]).
    lattice: Lattice,
}

/// One piece of a body (particles its links hold together), as its own
/// small problem: its particles (indices into the linked list, ascending),
/// their places in the shape at rest less its centroid, and its links
/// between them (indices into `members`), in the order they were made.
///
/// A large piece is cut into bands of rows of its rest shape
/// ([`BodyLattice::cut_into_bands`]), its members ordered band by band:
/// each band's own links are solved side by side with the other bands',
/// then the links between bands. The bands follow from the piece alone, so
/// the result is the same for any number of threads.
#[derive(Clone, Debug, Default)]
struct BodyLattice {
    members: Vec<u32>,
    shape: Vec<Vec2>,
    links: Vec<(u32, u32, f32)>,
    /// Each band's members and its links (ranges of `members`, `links`).
    bands: Vec<(Range<usize>, Range<usize>)>,
    /// The links between bands (a range of `links`, after every band's).
    seams: Range<usize>,
    /// Scratch of [`Coupling::advance`]: the members' positions and
    /// velocities, and their positions at the start of a lattice step.
    x: Vec<Vec2>,
    v: Vec<Vec2>,
    start: Vec<Vec2>,
}

/// Particles a band of a piece holds at least: a piece smaller than two
/// bands is solved whole on one thread, as a visitor's body is (a lattice
/// step of a band is a few microseconds, about what handing it to
/// another thread costs).
const BAND_PARTICLES: usize = 2048;

/// Most bands a piece is cut into.
const MAX_BANDS: usize = 16;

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
        if self.shape.len() < body.end {
            self.shape.resize(body.end, Vec2::ZERO);
        }
        self.shape[body.clone()].copy_from_slice(pos);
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
        let kept = remap.iter().filter(|&&n| n != REMOVED).count();
        let mut shape = vec![Vec2::ZERO; kept];
        for (old, &new) in remap.iter().enumerate() {
            if let (Some(slot), Some(&p)) = (shape.get_mut(new as usize), self.shape.get(old)) {
                *slot = p;
            }
        }
        self.shape = shape;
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

    /// Spring forces of eq. (9) on every particle [N], by particle index
    /// (the material's law; the show moves the links as constraints).
    pub fn forces(&self, particles: &Particles, mass: f32, out: &mut Vec<Vec2>) {
        out.clear();
        out.resize(particles.len(), Vec2::ZERO);
        let k = self.params.stiffness.spring_constant(mass);
        let pos = particles.pos();
        for l in &self.links {
            let (a, b) = (l.a as usize, l.b as usize);
            out[a] -= spring_force(pos[a] - pos[b], l.rest, k);
            out[b] -= spring_force(pos[b] - pos[a], l.rest, k);
        }
    }

    /// The linked particles piece by piece (particle indices, ascending):
    /// the sets of particles their links join, as the tank stands now.
    pub fn pieces(&mut self, particles: &Particles) -> Vec<Vec<u32>> {
        self.rebuild(particles.len());
        self.bodies
            .iter()
            .map(|b| b.members.iter().map(|&k| self.linked[k as usize]).collect())
            .collect()
    }

    /// Finds the linked particles and their pieces again after particles
    /// or links changed.
    fn rebuild(&mut self, n: usize) {
        if !self.dirty && self.built_for == n {
            return;
        }
        let mut linked = vec![false; n];
        for l in &self.links {
            linked[l.a as usize] = true;
            linked[l.b as usize] = true;
        }
        self.linked.clear();
        self.linked
            .extend((0..n as u32).filter(|&i| linked[i as usize]));
        self.find_pieces(n);
        self.describe_lattice();
        self.built_for = n;
        self.dirty = false;
    }

    /// [`Self::lattice`] from the pieces just found: their members, links,
    /// bands and seams one after another, indices made global.
    fn describe_lattice(&mut self) {
        let l = &mut self.lattice;
        l.generation += 1;
        l.members.clear();
        l.shape.clear();
        l.links.clear();
        l.bands.clear();
        l.pieces.clear();
        let at = |start: usize, r: &Range<usize>| (start + r.start) as u32..(start + r.end) as u32;
        for body in &self.bodies {
            let (m0, l0, b0) = (l.members.len(), l.links.len(), l.bands.len());
            l.members.extend_from_slice(&body.members);
            l.shape.extend_from_slice(&body.shape);
            l.links.extend(
                body.links
                    .iter()
                    .map(|&(a, b, rest)| (a + m0 as u32, b + m0 as u32, rest)),
            );
            l.bands.extend(
                body.bands
                    .iter()
                    .map(|(members, links)| (at(m0, members), at(l0, links))),
            );
            l.pieces.push(LatticePiece {
                members: m0 as u32..l.members.len() as u32,
                bands: b0 as u32..l.bands.len() as u32,
                seams: at(l0, &body.seams),
            });
        }
    }

    /// Splits the linked particles and their links into pieces, the sets
    /// of particles links join (a torn body is several), each piece in
    /// order of its first particle, its links in the list's order.
    fn find_pieces(&mut self, particles: usize) {
        let n = self.linked.len();
        let mut local = vec![u32::MAX; particles];
        for (k, &i) in self.linked.iter().enumerate() {
            local[i as usize] = k as u32;
        }
        // Union-find over the linked particles, the root the least index.
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn root(parent: &mut [u32], mut k: u32) -> u32 {
            while parent[k as usize] != k {
                let up = parent[parent[k as usize] as usize];
                parent[k as usize] = up;
                k = up;
            }
            k
        }
        for l in &self.links {
            let (a, b) = (
                root(&mut parent, local[l.a as usize]),
                root(&mut parent, local[l.b as usize]),
            );
            let (lo, hi) = (a.min(b), a.max(b));
            parent[hi as usize] = lo;
        }
        let mut piece = vec![u32::MAX; n];
        let mut place = vec![0u32; n];
        self.bodies.clear();
        for k in 0..n {
            let r = root(&mut parent, k as u32) as usize;
            if piece[r] == u32::MAX {
                piece[r] = self.bodies.len() as u32;
                self.bodies.push(BodyLattice::default());
            }
            let g = piece[r];
            piece[k] = g;
            let body = &mut self.bodies[g as usize];
            place[k] = body.members.len() as u32;
            body.members.push(k as u32);
            let i = self.linked[k] as usize;
            body.shape
                .push(self.shape.get(i).copied().unwrap_or(Vec2::ZERO));
        }
        for body in &mut self.bodies {
            let c = body.shape.iter().fold(Vec2::ZERO, |a, b| a + *b) / body.shape.len() as f32;
            for q in &mut body.shape {
                *q -= c;
            }
        }
        for l in &self.links {
            let (a, b) = (local[l.a as usize] as usize, local[l.b as usize] as usize);
            self.bodies[piece[a] as usize]
                .links
                .push((place[a], place[b], l.rest));
        }
        for body in &mut self.bodies {
            body.cut_into_bands();
        }
    }
}

/// Longest step [s] the lattice takes alone: a step a solver hands
/// [`Coupling::advance`] is cut into as many equal ones as need be.
const LATTICE_STEP: f32 = 1.0 / 600.0;

/// The limits of a link's length [m] for rest length `rest` and the
/// fractions `(stretch, compression)`.
#[inline]
fn limits(rest: f32, (stretch, compression): (f32, f32)) -> (f32, f32) {
    (rest * (1.0 - compression), rest * (1.0 + stretch))
}

impl BodyLattice {
    /// Cuts the piece into bands of equal height of its rest shape, one
    /// for every [`BAND_PARTICLES`] particles (at most [`MAX_BANDS`]):
    /// members reordered band by band (in their order within a band),
    /// links grouped by band in their order, the links between bands last.
    fn cut_into_bands(&mut self) {
        let n = self.members.len();
        let count = (n / BAND_PARTICLES).clamp(1, MAX_BANDS);
        let (lo, hi) = self.shape.iter().fold((f32::MAX, f32::MIN), |(lo, hi), q| {
            (lo.min(q.y), hi.max(q.y))
        });
        let height = (hi - lo).max(f32::MIN_POSITIVE);
        let band_of: Vec<usize> = self
            .shape
            .iter()
            .map(|q| (((q.y - lo) / height * count as f32) as usize).min(count - 1))
            .collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&k| band_of[k]);
        let mut place = vec![0u32; n];
        for (new, &old) in order.iter().enumerate() {
            place[old] = new as u32;
        }
        self.members = order.iter().map(|&k| self.members[k]).collect();
        self.shape = order.iter().map(|&k| self.shape[k]).collect();
        let mut grouped: Vec<Vec<(u32, u32, f32)>> = vec![Vec::new(); count + 1];
        for &(a, b, rest) in &self.links {
            let (ba, bb) = (band_of[a as usize], band_of[b as usize]);
            let group = if ba == bb { ba } else { count };
            grouped[group].push((place[a as usize], place[b as usize], rest));
        }
        self.links.clear();
        self.bands.clear();
        let mut first = 0;
        for (band, links) in grouped.iter().take(count).enumerate() {
            let members = band_of.iter().filter(|&&b| b == band).count();
            let start = self.links.len();
            self.links.extend_from_slice(links);
            self.bands
                .push((first..first + members, start..self.links.len()));
            first += members;
        }
        let start = self.links.len();
        self.links.extend_from_slice(&grouped[count]);
        self.seams = start..self.links.len();
    }

    /// Shape matching (Müller et al. 2005), rigid: moves each particle
    /// `alpha` of the way to where the piece's shape at rest, turned and
    /// moved to fit the particles best, puts it, and adds that move over
    /// `dt` to its velocity. The fit keeps the centroid, so the moves sum
    /// to zero: momentum is kept.
    fn match_shape(&mut self, alpha: f32, dt: f32) {
        let (x, v) = (&mut self.x, &mut self.v);
        if x.len() < 2 || alpha <= 0.0 {
            return;
        }
        let c = x.iter().fold(Vec2::ZERO, |a, b| a + *b) / x.len() as f32;
        // The rotation that fits best: the angle of Σ (x - c) against the
        // rest offsets q, from Σ q·p and Σ q×p.
        let (mut dot, mut cross) = (0.0f32, 0.0f32);
        for (p, q) in x.iter().zip(&self.shape) {
            let p = *p - c;
            dot += q.dot(p);
            cross += q.perp_dot(p);
        }
        let len = (dot * dot + cross * cross).sqrt();
        if len <= 0.0 {
            return;
        }
        let (cos, sin) = (dot / len, cross / len);
        let inv_dt = 1.0 / dt;
        for ((xi, vi), q) in x.iter_mut().zip(v.iter_mut()).zip(&self.shape) {
            let goal = c + Vec2::new(cos * q.x - sin * q.y, sin * q.x + cos * q.y);
            let d = (goal - *xi) * alpha;
            *xi += d;
            *vi += d * inv_dt;
        }
    }

    /// Moves the body's particles over `steps` steps of `h` seconds from
    /// `x`, `v` (its members' positions and velocities, in order): each
    /// step every particle moves at its velocity, then each link in turn
    /// (forward, then backward the next step, so no direction is favoured:
    /// the bands side by side, then the seams between them; backward, the
    /// seams first) moves its two ends along it by `soft` of its stretch
    /// each (XPBD's correction of a compliant constraint in one iteration)
    /// and then into its strain limits; then every particle out of `bounds`; the
    /// velocity is the step's displacement.
    fn advance(
        &mut self,
        (steps, h): (usize, f32),
        (soft, strain): (f32, (f32, f32)),
        bounds: &Bounds,
    ) {
        let (x, v, start) = (&mut self.x, &mut self.v, &mut self.start);
        start.resize(x.len(), Vec2::ZERO);
        let inv_h = 1.0 / h;
        for step in 0..steps {
            start.copy_from_slice(x);
            for (xi, vi) in x.iter_mut().zip(v.iter()) {
                *xi += *vi * h;
            }
            let forward = step % 2 == 0;
            let seams = &self.links[self.seams.clone()];
            if !forward {
                project(x, seams, 0, (soft, strain), forward);
            }
            if let [(_, links)] = &self.bands[..] {
                project(x, &self.links[links.clone()], 0, (soft, strain), forward);
            } else {
                let mut parts = Vec::with_capacity(self.bands.len());
                let mut rest = &mut x[..];
                for (members, links) in &self.bands {
                    let (part, tail) = rest.split_at_mut(members.len());
                    parts.push((part, members.start, &self.links[links.clone()]));
                    rest = tail;
                }
                parts.into_par_iter().for_each(|(part, first, links)| {
                    project(part, links, first, (soft, strain), forward);
                });
            }
            if forward {
                project(x, seams, 0, (soft, strain), forward);
            }
            for ((vi, xi), x0) in v.iter_mut().zip(x.iter_mut()).zip(start.iter()) {
                *vi = (*xi - *x0) * inv_h;
                bounds.keep_out(xi, vi);
            }
        }
    }
}

/// Moves the two ends of each of `links` in turn (forward or backward) along
/// it by `soft` of its stretch each, then into its strain limits; `x` holds
/// the members from `first` on.
fn project(
    x: &mut [Vec2],
    links: &[(u32, u32, f32)],
    first: usize,
    (soft, strain): (f32, (f32, f32)),
    forward: bool,
) {
    let mut one = |&(a, b, rest): &(u32, u32, f32)| {
        let (a, b) = (a as usize - first, b as usize - first);
        let d = x[b] - x[a];
        let len = d.length();
        if len > 0.0 {
            let (lo, hi) = limits(rest, strain);
            let target = (len - 2.0 * soft * (len - rest)).clamp(lo, hi);
            let shift = d * (0.5 * (len - target) / len);
            x[a] += shift;
            x[b] -= shift;
        }
    };
    if forward {
        links.iter().for_each(&mut one);
    } else {
        links.iter().rev().for_each(&mut one);
    }
}

/// One link's term of eq. (9), f_i = -Σ_l k (|r_il| - r0_il) r_il / |r_il|,
/// without its sign: k (|r| - r0) r / |r| for r = r_i - r_l.
fn spring_force(r: Vec2, rest: f32, k: f32) -> Vec2 {
    let len = r.length();
    if len > 0.0 {
        k * (len - rest) * (r / len)
    } else {
        Vec2::ZERO
    }
}

impl Springs {
    /// The lattice's steps over a solver's step of `dt` for particles of
    /// `particle_mass`.
    fn steps(&self, particle_mass: f32, dt: f32) -> LatticeSteps {
        let steps = ((dt / LATTICE_STEP).ceil() as usize).max(1);
        let h = dt / steps as f32;
        let beta = self.params.stiffness.spring_constant(particle_mass) * h * h / particle_mass;
        LatticeSteps {
            steps: steps as u32,
            h,
            soft: beta / (1.0 + 2.0 * beta),
            compression: self.params.max_compression,
            stretch: self.params.max_stretch,
            alpha: (2.0 * PI * self.params.shape_frequency_hz * dt)
                .powi(2)
                .min(1.0),
        }
    }
}

/// The links as a coupling: the linked particles, moved over a solver's
/// step by the lattice ([`BodyLattice::advance`]), each body on its own.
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

    /// The pieces and the steps [`Coupling::advance`] takes over `dt`.
    fn lattice(&self, particle_mass: f32, dt: f32) -> Option<(&Lattice, LatticeSteps)> {
        (!self.links.is_empty()).then(|| (&self.lattice, self.steps(particle_mass, dt)))
    }

    /// In steps of at most [`LATTICE_STEP`], each link's compliance 1/k of
    /// eq. (9): one XPBD iteration a step moves each end by
    /// β / (1 + 2β) of the link's stretch, β = k h² / m.
    fn advance(
        &mut self,
        pos: &mut [Vec2],
        vel: &mut [Vec2],
        particle_mass: f32,
        dt: f32,
        bounds: &Bounds,
    ) {
        if dt <= 0.0 || self.bodies.is_empty() {
            return;
        }
        let LatticeSteps {
            steps,
            h,
            soft,
            compression,
            stretch,
            alpha,
        } = self.steps(particle_mass, dt);
        let (steps, limits) = (steps as usize, (stretch, compression));
        let (from_pos, from_vel) = (&*pos, &*vel);
        self.bodies.par_iter_mut().for_each(|body| {
            body.x.clear();
            body.x
                .extend(body.members.iter().map(|&k| from_pos[k as usize]));
            body.v.clear();
            body.v
                .extend(body.members.iter().map(|&k| from_vel[k as usize]));
            body.advance((steps, h), (soft, limits), bounds);
            body.match_shape(alpha, dt);
        });
        for body in &self.bodies {
            for ((&k, x), v) in body.members.iter().zip(&body.x).zip(&body.v) {
                pos[k as usize] = *x;
                vel[k as usize] = *v;
            }
        }
    }
}
