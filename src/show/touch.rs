//! Visitors touch the water: the newest silhouette, placed in the tank as a
//! spawn would place it but standing on the floor ([`crate::show::placement`]),
//! becomes a moving solid ([`sph_core::KinematicSolid`]) every solver flows around.
//!
//! Its velocity comes from how the shadow's distance field changed since the
//! previous silhouette: a surface moving with normal speed `vₙ` changes the
//! field by `∂φ/∂t = -vₙ`, so each cell near the surface moves with
//! `-(φ_now - φ_before) / Δt` along the field's gradient. Where the shadow
//! stands still the field does not change and the water stays at rest; a
//! waving arm sweeps its surface through the water and splashes it. The
//! estimate is clamped to `touch.max_speed`, smoothed over
//! `touch.smoothing` seconds, and dropped when the camera sends nothing new
//! for a while (a frozen picture is a shadow at rest).
//!
//! Everything runs on the silhouette's grid (64x96 up to 256x384 cells); the
//! parallel passes write one row each, so the result does not depend on the
//! thread count.

use capture::Silhouette;
use rayon::prelude::*;
use sph_core::{KinematicSolid, Params, Vec2};

use crate::config::TouchParams;
use crate::show::placement;

/// Without a new silhouette for this long [s], the shadow is taken as still.
const HOLD: f64 = 0.25;

/// Cells farther from the surface than this many cells (plus what the
/// fastest shadow moves in a frame) get no velocity: no particle reaches them
/// before the push moves it to the surface.
const BAND_CELLS: f32 = 3.0;

/// The live shadow and its motion.
#[derive(Debug, Default)]
pub struct Touch {
    now: KinematicSolid,
    before: KinematicSolid,
    mask: Vec<bool>,
    vel: Vec<Vec2>,
    /// Show time of the silhouette `now` was made of [s].
    updated: Option<f64>,
}

impl Touch {
    /// The shadow as a solid, when there is one.
    pub fn solid(&self) -> Option<&KinematicSolid> {
        (!self.now.is_empty()).then_some(&self.now)
    }

    /// Removes the shadow (touch turned off, or the tank started afresh).
    pub fn clear(&mut self) {
        self.now.clear();
        self.before.clear();
        self.updated = None;
    }

    /// Takes the frame's silhouette at show time `time` [s]: `fresh` when
    /// capture delivered it this frame (else the shadow stays where it was,
    /// and comes to rest after a while).
    pub fn update(
        &mut self,
        sil: &Silhouette,
        fresh: bool,
        time: f64,
        sph: &Params,
        params: &TouchParams,
    ) {
        if !fresh {
            if self.updated.is_some_and(|t| time - t > HOLD) {
                self.now.velocities_mut().fill(Vec2::ZERO);
            }
            return;
        }
        let Some(origin) = placement::shadow_origin(sil, sph, params.base) else {
            self.now.clear();
            self.updated = Some(time);
            return;
        };
        let dt = self.updated.map(|t| (time - t) as f32);
        self.updated = Some(time);
        std::mem::swap(&mut self.now, &mut self.before);
        placement::shadow_mask(sil, &mut self.mask);
        let (cols, rows) = (sil.cols as usize, sil.rows as usize);
        self.now
            .set_mask(origin, sph.particle_spacing, cols, rows, &self.mask);
        match dt {
            Some(dt) if dt > 0.0 && dt <= HOLD as f32 && !self.before.is_empty() => {
                estimate_velocity(&self.now, &self.before, dt, params, &mut self.vel);
                self.now.velocities_mut().copy_from_slice(&self.vel);
            }
            // The first shadow, or one after a pause: it only displaces.
            _ => {}
        }
    }
}

/// Velocity of each cell of `now` near its surface, from how the distance
/// field changed since `before`, `dt` seconds earlier, into `vel` (one row
/// per task: the same result for any number of threads).
fn estimate_velocity(
    now: &KinematicSolid,
    before: &KinematicSolid,
    dt: f32,
    params: &TouchParams,
    vel: &mut Vec<Vec2>,
) {
    let (cols, rows, cell, _) = now.layout();
    let band = BAND_CELLS * cell + params.max_speed * dt;
    let keep = if params.smoothing > 0.0 {
        (-dt / params.smoothing).exp()
    } else {
        0.0
    };
    let max = params.max_speed;
    let phi = now.distances();
    let at = |i: usize, j: usize| phi[j * cols + i];
    let earlier = Earlier::new(now, before, band);
    vel.clear();
    vel.resize(cols * rows, Vec2::ZERO);
    vel.par_chunks_mut(cols)
        .enumerate()
        .with_min_len(32)
        .for_each(|(j, row)| {
            for (i, out) in row.iter_mut().enumerate() {
                let p = at(i, j);
                // Only cells a particle can touch: inside as deep as the shadow
                // moves in a frame, outside as far as the bilinear sample reaches.
                if p > 2.0 * cell || p < -band {
                    continue;
                }
                let (was, old) = earlier.at(now, i, j);
                let was = was.min(band);
                // The field's gradient (a unit normal, where it is defined).
                let gx = at((i + 1).min(cols - 1), j) - at(i.saturating_sub(1), j);
                let gy = at(i, (j + 1).min(rows - 1)) - at(i, j.saturating_sub(1));
                let Some(normal) = Vec2::new(gx, gy).try_normalize() else {
                    continue;
                };
                let speed = (-(p - was) / dt).clamp(-max, max);
                let raw = normal * speed * params.strength;
                *out = raw + (old - raw) * keep;
            }
        });
}

/// The previous shadow's field and velocity at the cells of the new one.
/// The grids share their size and cell, and differ by where the visitor's
/// mean column placed them, so the sample is the same bilinear blend of four
/// cells at a fixed offset everywhere.
enum Earlier<'a> {
    Shifted {
        before: &'a KinematicSolid,
        di: isize,
        dj: isize,
        fx: f32,
        fy: f32,
        far: f32,
    },
    Other(&'a KinematicSolid, f32),
}

impl<'a> Earlier<'a> {
    fn new(now: &KinematicSolid, before: &'a KinematicSolid, far: f32) -> Self {
        let (c1, r1, cell1, o1) = now.layout();
        let (c0, r0, cell0, o0) = before.layout();
        if (c1, r1, cell1) != (c0, r0, cell0) {
            return Earlier::Other(before, far);
        }
        let shift = (o1 - o0) / cell1;
        let (fi, fj) = (shift.x.floor(), shift.y.floor());
        Earlier::Shifted {
            before,
            di: fi as isize,
            dj: fj as isize,
            fx: shift.x - fi,
            fy: shift.y - fj,
            far,
        }
    }

    /// Distance and velocity at cell (`i`, `j`) of `now`.
    fn at(&self, now: &KinematicSolid, i: usize, j: usize) -> (f32, Vec2) {
        match *self {
            Earlier::Other(before, far) => {
                let x = now.cell_centre(i, j);
                (before.distance(x).unwrap_or(far), before.velocity(x))
            }
            Earlier::Shifted {
                before,
                di,
                dj,
                fx,
                fy,
                far,
            } => {
                let (cols, rows, _, _) = before.layout();
                let (phi, vel) = (before.distances(), before.velocities());
                let (i0, j0) = (i as isize + di, j as isize + dj);
                let mut d = 0.0;
                let mut v = Vec2::ZERO;
                for (a, b, w) in [
                    (0, 0, (1.0 - fx) * (1.0 - fy)),
                    (1, 0, fx * (1.0 - fy)),
                    (0, 1, (1.0 - fx) * fy),
                    (1, 1, fx * fy),
                ] {
                    let (ci, cj) = (i0 + a, j0 + b);
                    if ci < 0 || cj < 0 || ci >= cols as isize || cj >= rows as isize {
                        // Beyond the old grid: no shadow there.
                        d += w * far;
                        continue;
                    }
                    let c = cj as usize * cols + ci as usize;
                    d += w * phi[c];
                    v += w * vel[c];
                }
                (d, v)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use capture::ObjectCell;

    fn block(cols: u32, rows: u32, left: u32, width: u32) -> Silhouette {
        let cells = (0..rows)
            .flat_map(|row| (0..cols).map(move |col| (col, row)))
            .filter(|&(col, row)| (left..left + width).contains(&col) && row >= rows / 2)
            .map(|(col, row)| ObjectCell {
                col,
                row,
                color: [1.0; 3],
            })
            .collect();
        Silhouette {
            cols,
            rows,
            cells,
            present: true,
            changed_cells: 0,
            ..Silhouette::default()
        }
    }

    #[test]
    fn a_still_shadow_has_no_velocity_and_a_moving_one_the_right_one() {
        let sph = Params::default();
        let params = TouchParams {
            smoothing: 0.0,
            ..TouchParams::default()
        };
        let mut touch = Touch::default();
        let dt: f32 = 1.0 / 30.0;
        touch.update(&block(64, 96, 20, 10), true, 0.0, &sph, &params);
        touch.update(&block(64, 96, 20, 10), true, dt as f64, &sph, &params);
        let solid = touch.solid().unwrap();
        assert!(solid.velocities().iter().all(|v| *v == Vec2::ZERO));
        // The placement follows the visitor's mean column: moving the block
        // one column moves its place in the tank by the frame-to-tank scale.
        let before_x = solid.layout().3.x;
        touch.update(&block(64, 96, 21, 10), true, 2.0 * dt as f64, &sph, &params);
        let solid = touch.solid().unwrap();
        let moved = solid.layout().3.x - before_x + sph.particle_spacing;
        let want = moved / dt;
        // The leading (right) face moves at the block's speed to the right.
        let (cols, _, cell, origin) = solid.layout();
        let y = origin.y + 20.5 * cell;
        let face = origin.x + (21.0 + 10.0) * cell;
        let v = solid.velocity(Vec2::new(face, y));
        assert!(
            (v.x - want.min(params.max_speed)).abs() < 0.15 * want,
            "{v} vs {want} m/s (cols {cols})"
        );
        assert!(v.y.abs() < 0.1 * want, "{v}");
    }

    #[test]
    fn a_frozen_picture_comes_to_rest_and_an_empty_one_removes_the_shadow() {
        let sph = Params::default();
        let params = TouchParams::default();
        let mut touch = Touch::default();
        touch.update(&block(64, 96, 20, 10), true, 0.0, &sph, &params);
        touch.update(&block(64, 96, 24, 10), true, 0.03, &sph, &params);
        assert!(
            touch
                .solid()
                .unwrap()
                .velocities()
                .iter()
                .any(|v| v.x > 0.0)
        );
        touch.update(&block(64, 96, 24, 10), false, 0.5, &sph, &params);
        assert!(
            touch
                .solid()
                .unwrap()
                .velocities()
                .iter()
                .all(|v| *v == Vec2::ZERO)
        );
        touch.update(&block(64, 96, 0, 0), true, 0.6, &sph, &params);
        assert!(touch.solid().is_none());
    }
}
