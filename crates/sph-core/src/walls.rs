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

use crate::kernels::Kernels;

const SAMPLES: usize = 64;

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
}
