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
                estimate_velocity(&mut self.now, &self.before, dt, params);
            }
            // The first shadow, or one after a pause: it only displaces.
            _ => {}
        }
    }
}

/// Velocity of each cell of `now` near its surface, from how the distance
/// field changed since `before`, `dt` seconds earlier, into `now`'s
/// velocities (zero elsewhere, as a new mask leaves them; one row per task:
/// the same result for any number of threads).
fn estimate_velocity(
    now: &mut KinematicSolid,
    before: &KinematicSolid,
    dt: f32,
    params: &TouchParams,
) {
    let (cols, rows, cell, origin) = now.layout();
    let band = BAND_CELLS * cell + params.max_speed * dt;
    let keep = if params.smoothing > 0.0 {
        (-dt / params.smoothing).exp()
    } else {
        0.0
    };
    let rule = Rule {
        near: 2.0 * cell,
        band,
        dt,
        max: params.max_speed,
        strength: params.strength,
        keep,
    };
    let earlier = Earlier::new(now, before, band);
    let (phi, vel) = now.distances_and_velocities_mut();
    let line = |j: usize| &phi[j * cols..(j + 1) * cols];
    vel.par_chunks_mut(cols)
        .enumerate()
        .with_min_len(32)
        .for_each_init(Samples::default, |e, (j, out)| {
            let (here, below, above) = (
                line(j),
                line(j.saturating_sub(1)),
                line((j + 1).min(rows - 1)),
            );
            earlier.row(origin, cell, cols, j, e);
            // The field's gradient: central differences, one-sided at the
            // grid's sides, which are taken apart so the loop between them
            // has no branch; each component in a row of its own, so the
            // loop vectorises.
            let last = cols - 1;
            let (was, ox, oy) = (&e.distance[..cols], &e.vx[..cols], &e.vy[..cols]);
            let (above, below) = (&above[..cols], &below[..cols]);
            e.out_x.resize(cols, 0.0);
            e.out_y.resize(cols, 0.0);
            let (vx, vy) = (&mut e.out_x[..cols], &mut e.out_y[..cols]);
            let mut put = |i: usize, p: f32, gx: f32| {
                (vx[i], vy[i]) = rule.velocity(p, was[i], ox[i], oy[i], gx, above[i] - below[i]);
            };
            put(0, here[0], here[1.min(last)] - here[0]);
            if last > 0 {
                put(last, here[last], here[last] - here[last - 1]);
            }
            for i in 1..last {
                let gx = here[i + 1] - here[i - 1];
                (vx[i], vy[i]) =
                    rule.velocity(here[i], was[i], ox[i], oy[i], gx, above[i] - below[i]);
            }
            for (o, (&x, &y)) in out.iter_mut().zip(vx.iter().zip(vy.iter())) {
                *o = Vec2::new(x, y);
            }
        });
}

/// How a cell's velocity follows from its field now and before.
struct Rule {
    /// Farthest outside a particle samples the field from [m].
    near: f32,
    /// Deepest inside the shadow moves in a frame [m].
    band: f32,
    dt: f32,
    max: f32,
    strength: f32,
    /// Share of the earlier velocity kept.
    keep: f32,
}

impl Rule {
    /// The velocity of a cell whose field is `p` now and `was` before,
    /// with the earlier velocity (`ox`, `oy`) and the field's differences `gx`,
    /// `gy` (twice its gradient, or once at a side): along the normal at
    /// `-(p - was) / dt`, clamped and smoothed; zero where no particle can
    /// touch the cell or the field has no slope. Computed whole and chosen
    /// at the end, so a row of cells runs without branches.
    #[inline(always)]
    fn velocity(&self, p: f32, was: f32, ox: f32, oy: f32, gx: f32, gy: f32) -> (f32, f32) {
        let was = was.min(self.band);
        // A unit normal where the gradient has a length (as `try_normalize`).
        let rcp = 1.0 / (gx * gx + gy * gy).sqrt();
        let (nx, ny) = (gx * rcp, gy * rcp);
        // As `clamp` (the field is finite), without its check in the loop.
        let speed = (-(p - was) / self.dt).max(-self.max).min(self.max);
        let (rx, ry) = (nx * speed * self.strength, ny * speed * self.strength);
        let (vx, vy) = (rx + (ox - rx) * self.keep, ry + (oy - ry) * self.keep);
        // Only cells a particle can touch: inside as deep as the shadow
        // moves in a frame, outside as far as the bilinear sample reaches.
        let touched = !(p > self.near || p < -self.band);
        let moving = touched && rcp.is_finite() && rcp > 0.0;
        (if moving { vx } else { 0.0 }, if moving { vy } else { 0.0 })
    }
}

/// One row of the earlier shadow sampled at the new grid's cells (its
/// distance and velocity), and the row's new velocities, a component each.
#[derive(Default)]
struct Samples {
    distance: Vec<f32>,
    vx: Vec<f32>,
    vy: Vec<f32>,
    out_x: Vec<f32>,
    out_y: Vec<f32>,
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
        // A shift as large as the grid (the tank resized, the shadow's
        // base moved) leaves nothing of the old grid near: sampled as
        // another grid's, which also keeps the row's indices in range.
        if !(shift.x.abs() < c1 as f32 && shift.y.abs() < r1 as f32) {
            return Earlier::Other(before, far);
        }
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

    /// Distance and velocity at the `cols` cells of row `j` of the new grid
    /// into `out`: [`Self::at`] at each, the cells whose four samples all
    /// lie on the old grid (nearly all) in one loop over two rows of it.
    fn row(&self, origin: Vec2, cell: f32, cols: usize, j: usize, out: &mut Samples) {
        out.distance.clear();
        out.vx.clear();
        out.vy.clear();
        let scalar = |out: &mut Samples, cells: std::ops::Range<usize>| {
            for i in cells {
                let (d, v) = self.at(origin, cell, i, j);
                out.distance.push(d);
                out.vx.push(v.x);
                out.vy.push(v.y);
            }
        };
        let Earlier::Shifted {
            before,
            di,
            dj,
            fx,
            fy,
            ..
        } = *self
        else {
            return scalar(out, 0..cols);
        };
        let rows = before.layout().1;
        let j0 = j as isize + dj;
        if j0 < 0 || j0 + 1 >= rows as isize {
            return scalar(out, 0..cols);
        }
        // Cells i with i + di and i + di + 1 both on the old grid.
        let lo = (-di).clamp(0, cols as isize) as usize;
        let hi = (cols as isize - 1 - di).clamp(lo as isize, cols as isize) as usize;
        scalar(out, 0..lo);
        let k = (lo as isize + di) as usize;
        let n = hi - lo;
        let line = |f: &'a [f32], r: usize| &f[r * cols + k..r * cols + k + n + 1];
        let (phi, vel) = (before.distances(), before.velocities());
        let (b0, b1) = (line(phi, j0 as usize), line(phi, j0 as usize + 1));
        let vline = |r: usize| &vel[r * cols + k..r * cols + k + n + 1];
        let (v0, v1) = (vline(j0 as usize), vline(j0 as usize + 1));
        let w = taps(fx, fy);
        out.distance.extend(
            (0..n).map(|i| w[0] * b0[i] + w[1] * b0[i + 1] + w[2] * b1[i] + w[3] * b1[i + 1]),
        );
        out.vx
            .extend((0..n).map(|i| {
                w[0] * v0[i].x + w[1] * v0[i + 1].x + w[2] * v1[i].x + w[3] * v1[i + 1].x
            }));
        out.vy
            .extend((0..n).map(|i| {
                w[0] * v0[i].y + w[1] * v0[i + 1].y + w[2] * v1[i].y + w[3] * v1[i + 1].y
            }));
        scalar(out, hi..cols);
    }

    /// Distance and velocity at cell (`i`, `j`) of the new grid, whose
    /// lower-left corner is `origin` and cell `cell` metres wide.
    fn at(&self, origin: Vec2, cell: f32, i: usize, j: usize) -> (f32, Vec2) {
        match *self {
            Earlier::Other(before, far) => {
                let x = origin + (Vec2::new(i as f32, j as f32) + 0.5) * cell;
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
                for ((a, b), w) in [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .into_iter()
                    .zip(taps(fx, fy))
                {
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

/// The bilinear weights of the four cells (lower left, lower right, upper
/// left, upper right) at fractions `fx`, `fy`.
fn taps(fx: f32, fy: f32) -> [f32; 4] {
    [
        (1.0 - fx) * (1.0 - fy),
        fx * (1.0 - fy),
        (1.0 - fx) * fy,
        fx * fy,
    ]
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
    fn a_finer_or_coarser_grid_between_two_frames_still_gives_the_motion() {
        // The grid changes with capture.cols/rows (a reload, the panel):
        // the earlier shadow is sampled where its cells lie in the tank.
        let sph = Params::default();
        let params = TouchParams {
            smoothing: 0.0,
            ..TouchParams::default()
        };
        for (a, b) in [((64, 96), (32, 48)), ((32, 48), (64, 96))] {
            let mut touch = Touch::default();
            touch.update(&block(a.0, a.1, a.0 / 4, a.0 / 6), true, 0.0, &sph, &params);
            touch.update(
                &block(b.0, b.1, b.0 / 4 + 2, b.0 / 6),
                true,
                0.03,
                &sph,
                &params,
            );
            let solid = touch.solid().expect("a shadow");
            assert_eq!(solid.layout().0, b.0 as usize);
            assert!(solid.velocities().iter().all(|v| v.is_finite()));
            assert!(
                solid.velocities().iter().any(|v| *v != Vec2::ZERO),
                "{a:?} to {b:?}"
            );
        }
    }

    #[test]
    fn a_shadow_moved_further_than_its_grid_between_two_frames_is_a_new_one() {
        // Its base or the tank changed between two frames (a reload, the
        // panel, OSC): the earlier shadow is nowhere near, so the new one
        // moves as a shadow that has just appeared (at most the top speed,
        // outward), as when the grid changes size.
        let params = TouchParams {
            smoothing: 0.0,
            ..TouchParams::default()
        };
        let sph = Params::default();
        let mut wide = Params::default();
        wide.tank.width *= 40.0;
        let far_up = TouchParams {
            base: 60.0,
            ..params
        };
        let far_down = TouchParams {
            base: -60.0,
            ..params
        };
        for (second, touch_params) in [(&wide, &params), (&sph, &far_up), (&sph, &far_down)] {
            let mut touch = Touch::default();
            touch.update(&block(64, 96, 40, 10), true, 0.0, &sph, &params);
            touch.update(&block(64, 96, 41, 10), true, 0.03, second, touch_params);
            let solid = touch.solid().expect("a shadow");
            let top = touch_params.max_speed * touch_params.strength * 1.001;
            assert!(
                solid
                    .velocities()
                    .iter()
                    .all(|v| v.is_finite() && v.length() <= top),
                "{:?}",
                solid.layout()
            );
        }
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
