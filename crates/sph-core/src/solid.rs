//! A moving solid the water flows around (in Rutsubo, a visitor's live
//! shadow): a signed distance field on a regular grid placed in the tank, and
//! the solid's velocity at each cell.
//!
//! Every solver keeps particles out of it ([`crate::passes::push_out_of_solid`]:
//! a particle inside moves to the surface along the field's gradient and
//! takes the solid's normal velocity), and a grid solver also closes the
//! faces it covers in its pressure solve, so the water feels it as a moving
//! wall.

use glam::Vec2;
use rayon::prelude::*;

/// Distance given to cells with no solid cell anywhere [m].
const FAR: f32 = 1.0e6;

/// Below this speed [m/s] a solid pushes what is inside it out to the
/// nearest face; above it, out of the face ahead when the nearest one trails.
pub const SWEEP_SPEED: f32 = 0.05;

/// A solid whose motion is given, not computed (kinematic, as in rigid-body
/// engines: the visitor moves it). The water takes its push and gives
/// nothing back, so it is a boundary every solver obeys, not a
/// [`crate::Coupling`] of forces. Stored as a signed distance field:
/// negative inside, zero on the surface, sampled at cell centres of a
/// `cols` x `rows` grid whose cell (0, 0) has its lower-left corner at
/// `origin` (rows go up, as y does), with the solid's velocity at each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct KinematicSolid {
    origin: Vec2,
    cell: f32,
    cols: usize,
    rows: usize,
    phi: Vec<f32>,
    vel: Vec<Vec2>,
    inside: usize,
    scratch: Scratch,
}

/// A particle's contact with the solid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// How far inside the point is [m] (positive).
    pub depth: f32,
    /// Outward unit normal of the surface nearest to the point.
    pub normal: Vec2,
    /// The solid's velocity there [m/s].
    pub velocity: Vec2,
}

#[derive(Clone, Debug, Default, PartialEq)]
struct Scratch {
    /// Squared distance [cells²] from each cell to the nearest cell of the
    /// other kind (inside for a cell outside, outside for one inside).
    other: Vec<f32>,
}

impl KinematicSolid {
    /// Sets the solid to the cells where `mask` is true (row-major, row 0 at
    /// the bottom), `cell` metres wide with the grid's lower-left corner at
    /// `origin`; velocities become zero. Exact Euclidean distances (two 1-D
    /// passes, Felzenszwalb and Huttenlocher 2012), allocation reused.
    pub fn set_mask(&mut self, origin: Vec2, cell: f32, cols: usize, rows: usize, mask: &[bool]) {
        assert_eq!(mask.len(), cols * rows, "one mask value per cell");
        self.origin = origin;
        self.cell = cell;
        self.cols = cols;
        self.rows = rows;
        self.inside = mask.iter().filter(|&&m| m).count();
        let n = cols * rows;
        let other = &mut self.scratch.other;
        column_distances(mask, cols, rows, other);
        // Every value is written: the buffer is only sized.
        self.phi.resize(n, 0.0);
        rows_transform(other, mask, cols, cell, &mut self.phi);
        self.vel.clear();
        self.vel.resize(n, Vec2::ZERO);
    }

    /// Removes the solid (nothing is inside).
    pub fn clear(&mut self) {
        self.inside = 0;
        self.phi.clear();
        self.vel.clear();
        self.cols = 0;
        self.rows = 0;
    }

    /// True when no cell is inside the solid.
    pub fn is_empty(&self) -> bool {
        self.inside == 0
    }

    /// Cells inside the solid.
    pub fn inside_cells(&self) -> usize {
        self.inside
    }

    /// Grid size (columns, rows), cell edge [m] and lower-left corner.
    pub fn layout(&self) -> (usize, usize, f32, Vec2) {
        (self.cols, self.rows, self.cell, self.origin)
    }

    /// Signed distance at each cell centre [m], row-major from the bottom.
    pub fn distances(&self) -> &[f32] {
        &self.phi
    }

    /// The solid's velocity at each cell centre [m/s], to be set by whoever
    /// moves the solid.
    pub fn velocities_mut(&mut self) -> &mut [Vec2] {
        &mut self.vel
    }

    /// The signed distances with the velocities to set, at once (a
    /// velocity computed from the field goes straight into place).
    pub fn distances_and_velocities_mut(&mut self) -> (&[f32], &mut [Vec2]) {
        (&self.phi, &mut self.vel)
    }

    /// The solid's velocity at each cell centre [m/s].
    pub fn velocities(&self) -> &[Vec2] {
        &self.vel
    }

    /// Centre of cell (`col`, `row`) in the tank [m].
    pub fn cell_centre(&self, col: usize, row: usize) -> Vec2 {
        self.origin + (Vec2::new(col as f32, row as f32) + 0.5) * self.cell
    }

    /// Bilinear weights at `p`: the lower-left cell and the fractions, or
    /// `None` more than half a cell outside the grid (no solid there).
    fn locate(&self, p: Vec2) -> Option<(usize, usize, f32, f32)> {
        if self.cols == 0 || self.rows == 0 || !p.is_finite() {
            return None;
        }
        let f = (p - self.origin) / self.cell - 0.5;
        let (w, h) = ((self.cols - 1) as f32, (self.rows - 1) as f32);
        if f.x < -1.0 || f.y < -1.0 || f.x > w + 1.0 || f.y > h + 1.0 {
            return None;
        }
        let (x, y) = (f.x.clamp(0.0, w), f.y.clamp(0.0, h));
        let (i, j) = (
            (x as usize).min(self.cols.saturating_sub(2)),
            (y as usize).min(self.rows.saturating_sub(2)),
        );
        Some((i, j, x - i as f32, y - j as f32))
    }

    /// Signed distance to the surface at `p` [m] (bilinear between cell
    /// centres); `None` outside the grid.
    pub fn distance(&self, p: Vec2) -> Option<f32> {
        let (i, j, tx, ty) = self.locate(p)?;
        let [a, b, c, d] = self.corners(&self.phi, i, j);
        Some(lerp(lerp(a, b, tx), lerp(c, d, tx), ty))
    }

    /// The solid's velocity at `p` [m/s] (bilinear); zero outside the grid.
    pub fn velocity(&self, p: Vec2) -> Vec2 {
        match self.locate(p) {
            Some((i, j, tx, ty)) => {
                let [a, b, c, d] = self.corners(&self.vel, i, j);
                a.lerp(b, tx).lerp(c.lerp(d, tx), ty)
            }
            None => Vec2::ZERO,
        }
    }

    /// Signed distance [m] and outward unit normal of the nearest surface
    /// at `p`; `None` outside the grid.
    pub fn surface(&self, p: Vec2) -> Option<(f32, Vec2)> {
        let (i, j, tx, ty) = self.locate(p)?;
        let [a, b, c, d] = self.corners(&self.phi, i, j);
        let phi = lerp(lerp(a, b, tx), lerp(c, d, tx), ty);
        // The field's gradient has unit length (a change of a cell per
        // cell) except on the medial axis, where the slopes of two sides
        // cancel: there the nearest cell's own slope says which side is out.
        let grad = Vec2::new(lerp(b - a, d - c, ty), lerp(c - a, d - b, tx));
        let normal = if grad.length() > 0.5 * self.cell {
            grad.normalize()
        } else {
            let (ni, nj) = (i + (tx > 0.5) as usize, j + (ty > 0.5) as usize);
            self.cell_normal(ni.min(self.cols - 1), nj.min(self.rows - 1))
        };
        Some((phi, normal))
    }

    /// Where `p` lies inside the solid: depth, outward normal, velocity;
    /// `None` outside.
    pub fn contact(&self, p: Vec2) -> Option<Contact> {
        if self.inside == 0 {
            return None;
        }
        let (phi, normal) = self.surface(p)?;
        if phi >= 0.0 {
            return None;
        }
        Some(Contact {
            depth: -phi,
            normal,
            velocity: self.velocity(p),
        })
    }

    /// Where a particle at `p` inside the solid goes: moved along the
    /// field's gradient until it is out (a few steps: near the medial axis
    /// the sampled field underestimates the depth), with the last contact's
    /// normal and the solid's velocity there. `None` when `p` is outside.
    ///
    /// A point the solid swept over (its nearest face is the one moving away
    /// from it, as inside a thin shape moving faster than half its width a
    /// frame) goes out ahead instead, along the solid's motion: what it
    /// swept over, it pushes along.
    pub fn push_out(&self, p: Vec2) -> Option<(Vec2, Contact)> {
        let mut contact = self.contact(p)?;
        let speed = contact.velocity.length();
        if speed > SWEEP_SPEED
            && contact.velocity.dot(contact.normal) < -0.3 * speed
            && let Some(ahead) = self.out_along(p, contact.velocity / speed)
        {
            return Some(ahead);
        }
        let mut x = p;
        for _ in 0..4 {
            x += contact.normal * contact.depth;
            match self.contact(x) {
                Some(c) if c.depth > 1e-4 * self.cell => contact = c,
                _ => break,
            }
        }
        Some((x, contact))
    }

    /// From `p` inside, along `dir` to the surface (sphere tracing: a step
    /// of the distance never crosses the surface; at least half a cell);
    /// `None` when the grid's edge comes first.
    fn out_along(&self, p: Vec2, dir: Vec2) -> Option<(Vec2, Contact)> {
        let mut x = p;
        for _ in 0..256 {
            let (phi, normal) = self.surface(x)?;
            if phi >= 0.0 {
                let contact = Contact {
                    depth: 0.0,
                    normal,
                    velocity: self.velocity(x),
                };
                return Some((x, contact));
            }
            x += dir * (-phi).max(0.5 * self.cell);
        }
        None
    }

    /// Outward normal at cell (`i`, `j`) from central differences (one side
    /// where the other is the grid's edge); up where the field is flat.
    fn cell_normal(&self, i: usize, j: usize) -> Vec2 {
        let at = |i: usize, j: usize| self.phi[j * self.cols + i];
        let (l, r) = (i.saturating_sub(1), (i + 1).min(self.cols - 1));
        let (b, t) = (j.saturating_sub(1), (j + 1).min(self.rows - 1));
        Vec2::new(at(r, j) - at(l, j), at(i, t) - at(i, b))
            .try_normalize()
            .unwrap_or(Vec2::Y)
    }

    fn corners<T: Copy>(&self, f: &[T], i: usize, j: usize) -> [T; 4] {
        let (i1, j1) = ((i + 1).min(self.cols - 1), (j + 1).min(self.rows - 1));
        let at = |i: usize, j: usize| f[j * self.cols + i];
        [at(i, j), at(i1, j), at(i, j1), at(i1, j1)]
    }
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

/// First pass of the distance transform (Meijster et al. 2000): per column,
/// the squared distance [cells²] from each cell to the nearest cell of the
/// other kind, by a sweep up and one down; every column at once, so the
/// sweeps run along rows and vectorise.
fn column_distances(mask: &[bool], cols: usize, rows: usize, out: &mut Vec<f32>) {
    const NONE: f32 = 1.0e4;
    // Every value is written: the buffer is only sized.
    out.resize(cols * rows, NONE);
    out[..cols].fill(NONE);
    // The next cell is of the other kind, or as far from one as that cell
    // plus one.
    let step = |next: f32, same: bool| if same { next + 1.0 } else { 1.0 };
    for j in 1..rows {
        let (done, row) = out.split_at_mut(j * cols);
        let below = &done[(j - 1) * cols..];
        let (m0, m1) = (&mask[(j - 1) * cols..], &mask[j * cols..]);
        for (((d, &b), &k0), &k1) in row[..cols].iter_mut().zip(below).zip(m0).zip(m1) {
            *d = step(b, k0 == k1);
        }
    }
    for j in (0..rows.saturating_sub(1)).rev() {
        let (row, above) = out[j * cols..].split_at_mut(cols);
        let (m0, m1) = (&mask[j * cols..], &mask[(j + 1) * cols..]);
        for (((d, &a), &k0), &k1) in row.iter_mut().zip(&above[..cols]).zip(m0).zip(m1) {
            *d = d.min(step(a, k0 == k1));
        }
    }
    for d in out.iter_mut() {
        *d = if *d >= NONE { FAR } else { *d * *d };
    }
}

/// Second pass: along each row, the lower envelope of the columns'
/// parabolas, one run of cells of a kind at a time. The cells of the other
/// kind on either side of a run are at distance zero from what the run's
/// cells look for, and nearer than any cell past them, so a run's envelope
/// needs only its own cells and those two. Then the signed distance [m] of
/// each cell `cell` metres wide into `phi`. Rows are independent, so they
/// run in parallel with the same result.
fn rows_transform(grid: &mut [f32], mask: &[bool], cols: usize, cell: f32, phi: &mut [f32]) {
    grid.par_chunks_mut(cols)
        .zip(mask.par_chunks(cols))
        .zip(phi.par_chunks_mut(cols))
        .with_min_len(128)
        .for_each_init(Line::default, |line, ((values, kinds), phi)| {
            let mut a = 0;
            while a < cols {
                let b = a + kinds[a..].iter().take_while(|&&k| k == kinds[a]).count();
                line.transform_run(values, a, b);
                a = b;
            }
            // Between centres a surface lies half a cell from each side.
            for ((p, &d), &inside) in phi.iter_mut().zip(&*values).zip(kinds) {
                let d = if d >= FAR { FAR } else { d.sqrt() - 0.5 };
                *p = if inside { -d * cell } else { d * cell };
            }
        });
}

/// The lower envelope of a run's parabolas, in the run's own coordinates
/// (its first parabola at 0): the 1-D transform's scratch.
#[derive(Default)]
struct Line {
    hull: Vec<Parabola>,
}

/// A parabola of a 1-D transform: rooted at `at`, `height` above the axis,
/// the lowest of the envelope from `from` on.
#[derive(Clone, Copy)]
struct Parabola {
    at: f32,
    height: f32,
    from: f32,
}

impl Line {
    /// The transform of the run `values[a..b]` in place, between the cells
    /// of the other kind at `a - 1` and `b` where the row has them.
    fn transform_run(&mut self, values: &mut [f32], a: usize, b: usize) {
        // The run's first cell lies at 1 where a cell of the other kind
        // precedes it, at 0 where the row starts with it.
        let first = if a > 0 { 1.0 } else { 0.0 };
        let after = b < values.len();
        let run = &mut values[a..b];
        self.hull.clear();
        if a > 0 {
            self.push(0.0, 0.0);
        }
        for (i, &v) in run.iter().enumerate() {
            if v < FAR {
                self.push(first + i as f32, v);
            }
        }
        if after {
            self.push(first + run.len() as f32, 0.0);
        }
        if self.hull.is_empty() {
            // No cell of the other kind in the row or its columns: the run
            // stays as far as its column distances say.
            return;
        }
        // The envelope holds its parabolas' heights, so the run is
        // overwritten as it is read.
        let mut k = 0;
        for (i, out) in run.iter_mut().enumerate() {
            let x = first + i as f32;
            while k + 1 < self.hull.len() && self.hull[k + 1].from < x {
                k += 1;
            }
            let p = self.hull[k];
            let d = x - p.at;
            *out = (d * d + p.height).min(FAR);
        }
    }

    /// Adds the parabola at `at` (past every other) to the envelope,
    /// dropping those it hides.
    fn push(&mut self, at: f32, height: f32) {
        while let Some(last) = self.hull.last() {
            let from =
                ((height + at * at) - (last.height + last.at * last.at)) / (2.0 * (at - last.at));
            if from > last.from {
                self.hull.push(Parabola { at, height, from });
                return;
            }
            self.hull.pop();
        }
        self.hull.push(Parabola {
            at,
            height,
            from: f32::NEG_INFINITY,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(mask: &[bool], cols: usize, rows: usize, cell: f32) -> Vec<f32> {
        (0..cols * rows)
            .map(|c| {
                let (ci, cj) = ((c % cols) as f32, (c / cols) as f32);
                let inside = mask[c];
                let d = (0..cols * rows)
                    .filter(|&q| mask[q] != inside)
                    .map(|q| {
                        let (qi, qj) = ((q % cols) as f32, (q / cols) as f32);
                        ((ci - qi).powi(2) + (cj - qj).powi(2)).sqrt()
                    })
                    .fold(f32::INFINITY, f32::min);
                let d = if d.is_finite() {
                    (d - 0.5) * cell
                } else {
                    FAR * cell
                };
                if inside { -d } else { d }
            })
            .collect()
    }

    #[test]
    fn distances_are_exact_against_a_brute_force_search() {
        let (cols, rows) = (23, 17);
        // An irregular shape: a disc, a bar and a lone cell.
        let mask: Vec<bool> = (0..cols * rows)
            .map(|c| {
                let (i, j) = ((c % cols) as f32, (c / cols) as f32);
                (i - 7.0).hypot(j - 8.0) < 4.5
                    || (15..19).contains(&(i as i32)) && j > 3.0
                    || c == 200
            })
            .collect();
        let mut solid = KinematicSolid::default();
        solid.set_mask(Vec2::new(0.3, 0.1), 0.01, cols, rows, &mask);
        let want = brute(&mask, cols, rows, 0.01);
        for (c, (got, want)) in solid.distances().iter().zip(&want).enumerate() {
            assert!((got - want).abs() < 1e-6, "cell {c}: {got} vs {want}");
        }
        assert_eq!(solid.inside_cells(), mask.iter().filter(|&&m| m).count());
    }

    #[test]
    fn distances_are_exact_on_random_masks_and_thin_grids() {
        // Noise, blobs and edges of every kind: runs that touch the grid's
        // sides, single-cell runs, rows and columns of one kind.
        let mut next = crate::testing::uniform(0x9e37_79b9);
        for (cols, rows, fill) in [
            (19, 13, 0.2),
            (13, 19, 0.5),
            (1, 9, 0.3),
            (9, 1, 0.3),
            (16, 16, 0.8),
        ] {
            for _ in 0..4 {
                let mask: Vec<bool> = (0..cols * rows).map(|_| next() < fill).collect();
                let mut solid = KinematicSolid::default();
                solid.set_mask(Vec2::ZERO, 1.0, cols, rows, &mask);
                let want = brute(&mask, cols, rows, 1.0);
                for (c, (got, want)) in solid.distances().iter().zip(&want).enumerate() {
                    assert!(
                        (got - want).abs() < 1e-4 * want.abs().max(1.0),
                        "{cols}x{rows}, cell {c}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_point_inside_a_block_is_pushed_toward_the_nearest_face() {
        let (cols, rows) = (20, 20);
        let mask: Vec<bool> = (0..cols * rows)
            .map(|c| (5..15).contains(&(c % cols)) && (5..15).contains(&(c / cols)))
            .collect();
        let mut solid = KinematicSolid::default();
        solid.set_mask(Vec2::ZERO, 0.1, cols, rows, &mask);
        // The block spans 0.5..1.5 m; a point 0.15 m inside its left face.
        let c = solid.contact(Vec2::new(0.65, 1.0)).expect("inside");
        assert!((c.depth - 0.15).abs() < 0.01, "{c:?}");
        assert!(c.normal.dot(Vec2::NEG_X) > 0.99, "{c:?}");
        assert!(solid.contact(Vec2::new(0.3, 1.0)).is_none());
        assert!(
            solid.contact(Vec2::new(5.0, 5.0)).is_none(),
            "outside the grid"
        );
        assert!(solid.contact(Vec2::NAN).is_none());
    }

    #[test]
    fn a_point_on_the_medial_axis_is_pushed_out_to_a_side() {
        // A bar six cells wide: points on its centre line see no slope.
        let (cols, rows) = (12, 10);
        let mask: Vec<bool> = (0..cols * rows)
            .map(|c| (3..9).contains(&(c % cols)))
            .collect();
        let mut solid = KinematicSolid::default();
        solid.set_mask(Vec2::ZERO, 0.01, cols, rows, &mask);
        for x in [0.0598, 0.06, 0.0602] {
            let p = Vec2::new(x, 0.05);
            let (out, c) = solid.push_out(p).expect("inside");
            let d = solid.distance(out).unwrap();
            assert!(d.abs() < 1e-4, "x = {x}: {c:?} lands at {d}");
            assert!(out.y == p.y, "straight out to a side: {out}");
        }
    }

    #[test]
    fn an_empty_mask_is_no_solid() {
        let mut solid = KinematicSolid::default();
        solid.set_mask(Vec2::ZERO, 0.1, 4, 3, &[false; 12]);
        assert!(solid.is_empty());
        assert!(solid.contact(Vec2::new(0.2, 0.2)).is_none());
        assert!(solid.distance(Vec2::new(0.2, 0.2)).unwrap() > 1.0);
    }
}
