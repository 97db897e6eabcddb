//! The tank walls as seen by the kernels.
//!
//! Section 2.5.1 clamps particles to the walls. On its own that leaves a
//! particle near a wall with half a kernel of neighbours: its density reads
//! low, its pressure cannot hold the water above it, and the bottom layers
//! pack tighter than the rest. Here each wall also counts as fluid at rest
//! density and at the particle's own pressure beyond it: the wall adds the
//! density and the pressure push that the missing half of the kernel would
//! give. Both are integrals over the half-plane beyond the wall that depend
//! only on the distance to it, tabulated once per set of constants.

use wide::{CmpLe, CmpLt, f32x8};

use crate::kernels::Kernels;

const SAMPLES: usize = 64;

/// Particles the walls' passes test at once ([`WallTable::add_density`],
/// [`WallTable::add_push`]).
const BLOCK: usize = 8;

/// Density and pressure-push profiles of a straight wall.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WallTable {
    key: [f32; 4],
    h: f32,
    /// Density the wall adds at distance `d` [kg/m²], sampled on [0, h].
    density: Vec<f32>,
    /// Push away from the wall per unit pressure, sampled on [0, h] [1/m].
    push: Vec<f32>,
}

impl WallTable {
    /// Makes sure the table matches the kernel, particle mass, spacing and
    /// rest density; rebuilds it only when one of them changed.
    pub fn update(&mut self, kern: &Kernels, mass: f32, spacing: f32, rest_density: f32) {
        let key = [kern.poly6_coef, mass, spacing, rest_density];
        if key == self.key && !self.density.is_empty() {
            return;
        }
        self.key = key;
        self.h = kern.h;
        let h = kern.h;
        // Wall fluid: particles of mass m at number density 1/s², rest density.
        let n = 1.0 / (spacing as f64 * spacing as f64);
        let steps = 160;
        let du = h as f64 / steps as f64;
        self.density.clear();
        self.push.clear();
        for k in 0..=SAMPLES {
            let d = h as f64 * k as f64 / SAMPLES as f64;
            let (mut w_sum, mut g_sum) = (0.0f64, 0.0f64);
            // Midpoint rule over u in [d, h] (normal offset) and v in [-h, h].
            for a in 0..steps {
                let u = d + (a as f64 + 0.5) * (h as f64 - d) / steps as f64;
                let du_a = (h as f64 - d) / steps as f64;
                for b in 0..2 * steps {
                    let v = -(h as f64) + (b as f64 + 0.5) * du;
                    let r = (u * u + v * v).sqrt();
                    if r >= h as f64 {
                        continue;
                    }
                    w_sum += kern.poly6(r as f32) as f64 * du_a * du;
                    // |∇W| component along the normal, eq. (7).
                    let t = h as f64 - r;
                    g_sum += kern.spiky_coef as f64 * t * t / r * u * du_a * du;
                }
            }
            self.density.push((n * mass as f64 * w_sum) as f32);
            self.push
                .push((n * mass as f64 / rest_density as f64 * g_sum) as f32);
        }
    }

    fn lookup(table: &[f32], h: f32, d: f32) -> f32 {
        // Beyond the support radius, or NaN: no wall contribution.
        if d.partial_cmp(&h) != Some(std::cmp::Ordering::Less) {
            return 0.0;
        }
        let x = (d.max(0.0) / h) * SAMPLES as f32;
        let k = (x as usize).min(SAMPLES - 1);
        let f = x - k as f32;
        table[k] * (1.0 - f) + table[k + 1] * f
    }

    /// Density added by the walls to a particle at `(x, y)` in a tank `w` x `h`.
    #[inline]
    pub fn density(&self, x: f32, y: f32, w: f32, h: f32) -> f32 {
        let t = &self.density;
        Self::lookup(t, self.h, x)
            + Self::lookup(t, self.h, w - x)
            + Self::lookup(t, self.h, y)
            + Self::lookup(t, self.h, h - y)
    }

    /// Pressure-force density from the walls on a particle with pressure `p`.
    #[inline]
    pub fn push(&self, x: f32, y: f32, w: f32, h: f32, p: f32) -> [f32; 2] {
        let t = &self.push;
        let fx = Self::lookup(t, self.h, x) - Self::lookup(t, self.h, w - x);
        let fy = Self::lookup(t, self.h, y) - Self::lookup(t, self.h, h - y);
        // Symmetric form with the wall at the particle's own pressure: p + p.
        [2.0 * p * fx, 2.0 * p * fy]
    }

    /// `rho[k] +=` [`Self::density`] of the point `(x[k], y[k])` in a tank
    /// `w` x `h`. A block of [`BLOCK`] points that all lie a support radius or
    /// more from every wall gets exactly 0 from each wall and is skipped: in
    /// a tank of any size most are, and the lookups, one point at a time,
    /// were a fifth of the density stage.
    pub fn add_density(&self, x: &[f32], y: &[f32], (w, h): (f32, f32), rho: &mut [f32]) {
        let blocks = x
            .chunks(BLOCK)
            .zip(y.chunks(BLOCK))
            .zip(rho.chunks_mut(BLOCK));
        for ((x, y), rho) in blocks {
            if self.any_near(x, y, (w, h)) {
                for ((&x, &y), r) in x.iter().zip(y).zip(rho) {
                    *r += self.density(x, y, w, h);
                }
            }
        }
    }

    /// `force[k] +=` [`Self::push`] on the point `(x[k], y[k])` with pressure
    /// `p[k]`, skipping as [`Self::add_density`] does a block far from every
    /// wall whose pressures are all finite (each push is then ±0, which adds
    /// nothing; a pressure that is not finite makes it NaN). The one
    /// difference from adding every push: a force component that is exactly
    /// -0.0 keeps its sign where adding +0.0 would make it +0.0, an equal
    /// value (the force stage then adds gravity, which gives both the same
    /// bits unless a component of gravity is itself -0.0).
    pub fn add_push(
        &self,
        (x, y, p): (&[f32], &[f32], &[f32]),
        (w, h): (f32, f32),
        force: &mut [[f32; 2]],
    ) {
        let points = x.chunks(BLOCK).zip(y.chunks(BLOCK)).zip(p.chunks(BLOCK));
        for (((x, y), p), force) in points.zip(force.chunks_mut(BLOCK)) {
            if self.any_near(x, y, (w, h)) || !all_finite(p) {
                for (((&x, &y), &p), f) in x.iter().zip(y).zip(p).zip(force) {
                    let [px, py] = self.push(x, y, w, h, p);
                    *f = [f[0] + px, f[1] + py];
                }
            }
        }
    }

    /// Whether any of the points `(x[k], y[k])` (a block of [`BLOCK`]; true
    /// for a shorter one) lies nearer than the support radius to a wall,
    /// the test [`Self::lookup`] makes, eight points at once.
    #[inline]
    fn any_near(&self, x: &[f32], y: &[f32], (w, h): (f32, f32)) -> bool {
        let (Ok(x), Ok(y)) = (<[f32; BLOCK]>::try_from(x), <[f32; BLOCK]>::try_from(y)) else {
            return true;
        };
        let (x, y, r) = (f32x8::from(x), f32x8::from(y), f32x8::splat(self.h));
        let near = x.simd_lt(r)
            | (f32x8::splat(w) - x).simd_lt(r)
            | y.simd_lt(r)
            | (f32x8::splat(h) - y).simd_lt(r);
        near.to_bitmask() != 0
    }
}

/// Whether every value of `p` (a block of [`BLOCK`]; false for a shorter
/// one) is finite.
#[inline]
fn all_finite(p: &[f32]) -> bool {
    let Ok(p) = <[f32; BLOCK]>::try_from(p) else {
        return false;
    };
    let p = f32x8::from(p);
    p.abs().simd_le(f32x8::splat(f32::MAX)).to_bitmask() == 0xff
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn table() -> (WallTable, Params) {
        let params = Params::default();
        let kern = Kernels::new(params.support_radius, params.kernel_norm);
        let mut t = WallTable::default();
        t.update(
            &kern,
            params.particle_mass(),
            params.particle_spacing,
            params.rest_density,
        );
        (t, params)
    }

    #[test]
    fn a_wall_adds_half_a_kernel_of_rest_fluid_at_contact_and_nothing_beyond_h() {
        let (t, p) = table();
        let (w, h, r) = (1.0, 1.0, p.support_radius);
        // Fluid of mass m at 1/s² per area integrates to m/s² over the whole
        // plane (the kernel is normalised); the half-plane beyond a wall the
        // particle touches holds half of it.
        let half = 0.5 * p.particle_mass() / (p.particle_spacing * p.particle_spacing);
        let at_contact = t.density(0.0, 0.5, w, h);
        assert!(
            (at_contact / half - 1.0).abs() < 0.02,
            "{at_contact} vs {half}"
        );
        assert_eq!(t.density(r, 0.5, w, h), 0.0);
        assert_eq!(t.density(0.5, 0.5, w, h), 0.0, "far from every wall");
        // Falls off with distance, and a corner counts both walls.
        let samples: Vec<f32> = (0..=10)
            .map(|k| t.density(r * k as f32 / 10.0, 0.5, w, h))
            .collect();
        assert!(samples.windows(2).all(|s| s[1] <= s[0]), "{samples:?}");
        let corner = t.density(0.0, 0.0, w, h);
        assert!((corner - 2.0 * at_contact).abs() < 1e-3 * corner);
        // Mirror walls give the mirror value; NaN gives none.
        assert!((t.density(w, 0.5, w, h) - at_contact).abs() < 1e-3 * at_contact);
        assert_eq!(t.density(f32::NAN, 0.5, w, h), 0.0);
    }

    #[test]
    fn the_push_points_away_from_the_wall_and_scales_with_pressure() {
        let (t, p) = table();
        let (w, h) = (1.0, 1.0);
        let d = 0.25 * p.support_radius;
        let [fx, fy] = t.push(d, 0.5, w, h, 100.0);
        assert!(fx > 0.0 && fy == 0.0, "left wall pushes right: {fx} {fy}");
        let [gx, _] = t.push(w - d, 0.5, w, h, 100.0);
        assert!(
            (gx + fx).abs() < 1e-3 * fx,
            "right wall pushes left as hard"
        );
        let [fx2, _] = t.push(d, 0.5, w, h, 200.0);
        assert!((fx2 - 2.0 * fx).abs() < 1e-3 * fx2, "linear in pressure");
        assert_eq!(t.push(p.support_radius, 0.5, w, h, 100.0), [0.0, 0.0]);
        assert_eq!(t.push(d, 0.5, w, h, 0.0), [0.0, 0.0]);
    }

    /// The block passes give the bits of the point-by-point functions (a
    /// force that is exactly zero may keep the sign of zero it had, see
    /// [`WallTable::add_push`]): in blocks all far from the walls (skipped),
    /// blocks with one point near a wall or in a corner, a NaN position,
    /// pressures negative, zero, infinite and NaN, forces of -0.0, and a
    /// last block shorter than eight.
    #[test]
    fn the_block_passes_match_the_point_by_point_functions_bit_for_bit() {
        let (t, p) = table();
        let (w, h, r) = (1.0, 0.5, p.support_radius);
        let n = 8 * 12 + 5;
        let mut next = crate::testing::uniform(0x2545_f491);
        // Interior points, then a few placed near the walls.
        let mut x: Vec<f32> = (0..n).map(|_| 0.2 + 0.6 * next()).collect();
        let mut y: Vec<f32> = (0..n).map(|_| 0.1 + 0.3 * next()).collect();
        for (k, (px, py)) in [
            (9, (0.3 * r, 0.25)),
            (20, (w - 0.5 * r, 0.25)),
            (35, (0.5, 0.9 * r)),
            (44, (0.5, h - 0.1 * r)),
            (53, (0.0, 0.0)),
            (62, (f32::NAN, 0.25)),
            (n - 2, (0.5 * r, 0.25)),
        ] {
            (x[k], y[k]) = (px, py);
        }
        let mut pressure: Vec<f32> = (0..n).map(|_| 2000.0 * next() - 500.0).collect();
        for (k, v) in [(3, 0.0), (70, f32::INFINITY), (79, f32::NAN), (9, -0.0)] {
            pressure[k] = v;
        }
        let rho0: Vec<f32> = (0..n).map(|_| 900.0 + 200.0 * next()).collect();
        let force0: Vec<[f32; 2]> = (0..n)
            .map(|k| {
                if k % 5 == 0 {
                    [-0.0, -0.0]
                } else {
                    [next() - 0.5, next()]
                }
            })
            .collect();

        let mut rho = rho0.clone();
        t.add_density(&x, &y, (w, h), &mut rho);
        let mut force = force0.clone();
        t.add_push((&x, &y, &pressure), (w, h), &mut force);
        for k in 0..n {
            let want = rho0[k] + t.density(x[k], y[k], w, h);
            assert_eq!(rho[k].to_bits(), want.to_bits(), "density of point {k}");
            let [px, py] = t.push(x[k], y[k], w, h, pressure[k]);
            let want = [force0[k][0] + px, force0[k][1] + py];
            for a in 0..2 {
                let same = force[k][a].to_bits() == want[a].to_bits()
                    || (force[k][a] == 0.0 && want[a] == 0.0);
                assert!(
                    same,
                    "push on point {k}, axis {a}: {:?} against {want:?}",
                    force[k]
                );
            }
        }
        // The near points did get their walls.
        assert!(rho[9] > rho0[9] && rho[53] > rho0[53] && force[20][0] != force0[20][0]);
    }
}
