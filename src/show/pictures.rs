//! The `picture` style's side of the show: each jelly body's picture (the
//! visitor cut out of the frame its silhouette came from) kept in capture's
//! atlas while the body lives, and the triangles over its links that carry
//! it. A triangle joins three particles of one body at neighbouring cells
//! of its picture grid and is drawn while all three links between them hold:
//! a torn link tears the picture. Rebuilt when the tank's particles or links
//! change, in particle order (the same triangles, in the same order, for
//! the same tank).

use std::collections::{HashMap, HashSet};

use capture::{Picture, PictureAtlas, Silhouette, picture};
use render::{PictureMesh, PictureSlot};

use crate::show::tank::Tank;

/// One slot of the atlas [px]: a 64 x 96 grid at four pixels a cell, about
/// a 640 x 480 camera's crop of a standing visitor.
pub const SLOT: (u32, u32) = (256, 384);

/// Slots across and down: 40 pictures, a 2048 x 1920 texture (15 MB). The
/// particle cap holds about 15 bodies of 64 x 96 cells, so the atlas is full
/// only when most bodies in the tank are small; then the body kept longest
/// loses its picture and is drawn in its particles' colours.
pub const SLOTS: (u32, u32) = (8, 5);

/// The pictures of the tank's jelly bodies and their triangles.
#[derive(Debug)]
pub struct Pictures {
    atlas: PictureAtlas,
    /// Each kept picture's grid (columns, rows), by slot.
    grids: Vec<(u32, u32)>,
    /// Three corners a triangle: particle index and atlas place.
    corners: Vec<(u32, [f32; 2])>,
    /// The tank generation and atlas change the corners were built for.
    built: Option<(u64, u64)>,
    /// Counts changes of the atlas.
    changes: u64,
    /// The tank generation [`Self::follow`] last looked at.
    followed: Option<u64>,
    /// Each particle's place in the atlas, by particle index, and the
    /// corners' particles, three a triangle: the renderer's mesh.
    uv: Vec<[f32; 2]>,
    triangles: Vec<u32>,
    /// Counts the meshes built.
    meshes: u64,
}

impl Default for Pictures {
    fn default() -> Self {
        let atlas = PictureAtlas::new(SLOT, SLOTS.0, SLOTS.1);
        Self {
            grids: vec![(0, 0); atlas.capacity()],
            atlas,
            corners: Vec::new(),
            built: None,
            changes: 0,
            followed: None,
            uv: Vec::new(),
            triangles: Vec::new(),
            meshes: 0,
        }
    }
}

impl Pictures {
    /// The picture of a body made of `silhouette`: cut out of its frame,
    /// or its cells' colours where it came without one.
    pub fn cut_out(silhouette: &Silhouette) -> Option<Picture> {
        silhouette
            .frame
            .as_deref()
            .and_then(|f| picture::cut_out(f, silhouette, SLOT))
            .or_else(|| picture::from_cells(silhouette))
    }

    /// Keeps `made` as the picture of body `body`, whose lattice is a
    /// `grid` (columns, rows) of cells.
    pub fn keep(&mut self, body: u32, made: Picture, grid: (u32, u32)) {
        let (slot, evicted) = self.atlas.keep(body, made);
        if let Some(old) = evicted {
            log::info!(
                "picture atlas full ({} pictures): body {old} is drawn in its colours from now on",
                self.atlas.capacity()
            );
        }
        self.grids[slot] = grid;
        self.changes += 1;
    }

    /// Forgets every picture.
    pub fn clear(&mut self) {
        self.atlas.clear();
        self.changes += 1;
    }

    /// Pictures kept.
    pub fn len(&self) -> usize {
        self.atlas.len()
    }

    /// Whether none is kept.
    pub fn is_empty(&self) -> bool {
        self.atlas.is_empty()
    }

    /// Frees the pictures of bodies no longer in `tank`, when its particles
    /// changed since the last look.
    pub fn follow(&mut self, tank: &Tank) {
        if self.atlas.is_empty() || self.followed == Some(tank.generation()) {
            return;
        }
        self.followed = Some(tank.generation());
        let alive: HashSet<u32> = tank.particles().body().iter().copied().collect();
        let before = self.atlas.len();
        self.atlas.retain(|b| alive.contains(&b));
        if self.atlas.len() != before {
            self.changes += 1;
        }
    }

    /// The triangles over `tank`'s particles, found again only when the
    /// tank or the atlas changed; returns how many there are. They move
    /// with the particles where the renderer draws them, so a frame that
    /// changes neither builds nothing.
    pub fn build(&mut self, tank: &Tank) -> usize {
        let key = (tank.generation(), self.changes);
        if self.built != Some(key) {
            self.follow(tank);
            self.corners = corners(tank, &self.atlas, &self.grids);
            self.built = Some((tank.generation(), self.changes));
            self.uv.clear();
            self.uv.resize(tank.len(), [0.0; 2]);
            for &(i, uv) in &self.corners {
                self.uv[i as usize] = uv;
            }
            self.triangles.clear();
            self.triangles.extend(self.corners.iter().map(|&(i, _)| i));
            self.meshes += 1;
        }
        self.triangles.len() / 3
    }

    /// How many triangles [`Self::build`] found last.
    pub fn triangles(&self) -> usize {
        self.triangles.len() / 3
    }

    /// The triangles [`Self::build`] found last, for a renderer whose
    /// instances hold particle 0 at `first`.
    pub fn mesh(&self, first: u32) -> PictureMesh<'_> {
        PictureMesh {
            generation: self.meshes,
            first,
            uv: &self.uv,
            corners: &self.triangles,
        }
    }

    /// The atlas's size [px].
    pub fn atlas_size(&self) -> (u32, u32) {
        self.atlas.size()
    }

    /// The kept pictures, for the renderer.
    pub fn slots(&self) -> Vec<PictureSlot<'_>> {
        self.atlas
            .slots()
            .iter()
            .enumerate()
            .filter_map(|(index, s)| {
                let s = s.as_ref()?;
                let [x, y, _, _] = self.atlas.rect(index);
                Some(PictureSlot {
                    index,
                    rect: [x, y, s.picture.width, s.picture.height],
                    generation: s.generation,
                    rgba: &s.picture.rgba,
                })
            })
            .collect()
    }
}

/// The corners of every drawn triangle, in particle order.
fn corners(tank: &Tank, atlas: &PictureAtlas, grids: &[(u32, u32)]) -> Vec<(u32, [f32; 2])> {
    let particles = tank.particles();
    let (bodies, lattice) = (particles.body(), tank.lattice());
    let size = atlas.size();
    // Each pictured body's slot: where its picture lies and its grid.
    let mut places: HashMap<u32, ([f32; 4], (u32, u32))> = HashMap::new();
    for (index, slot) in atlas.slots().iter().enumerate() {
        if let Some(s) = slot {
            let [x, y, _, _] = atlas.rect(index);
            let rect = [
                x as f32 / size.0 as f32,
                y as f32 / size.1 as f32,
                s.picture.width as f32 / size.0 as f32,
                s.picture.height as f32 / size.1 as f32,
            ];
            places.insert(s.body, (rect, grids[index]));
        }
    }
    if places.is_empty() {
        return Vec::new();
    }
    let mut at: HashMap<(u32, u16, u16), u32> = HashMap::new();
    for (i, (&b, &[c, r])) in bodies.iter().zip(lattice).enumerate() {
        if places.contains_key(&b) {
            at.insert((b, c, r), i as u32);
        }
    }
    let key = |a: u32, b: u32| (a.min(b), a.max(b));
    let links: HashSet<(u32, u32)> = tank
        .springs()
        .links()
        .iter()
        .filter(|l| places.contains_key(&bodies[l.a as usize]))
        .map(|l| key(l.a, l.b))
        .collect();
    let linked = |a: u32, b: u32| links.contains(&key(a, b));
    let mut out = Vec::new();
    for (i, (&b, &[c, r])) in bodies.iter().zip(lattice).enumerate() {
        let Some(&(rect, (cols, rows))) = places.get(&b) else {
            continue;
        };
        let p = i as u32;
        let find = |dc: u16, dr: u16| {
            at.get(&(b, c.checked_add(dc)?, r.checked_add(dr)?))
                .copied()
        };
        let Some(diag) = find(1, 1) else {
            continue;
        };
        if !linked(p, diag) {
            continue;
        }
        let uv = |k: u32| {
            let [cc, rr] = lattice[k as usize];
            [
                rect[0] + rect[2] * (f32::from(cc) + 0.5) / cols.max(1) as f32,
                rect[1] + rect[3] * (f32::from(rr) + 0.5) / rows.max(1) as f32,
            ]
        };
        for side in [find(1, 0), find(0, 1)].into_iter().flatten() {
            if linked(p, side) && linked(side, diag) {
                out.extend([p, side, diag].map(|k| (k, uv(k))));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use capture::ObjectCell;
    use sph_core::{Material, Params};
    use springs::SpringParams;

    /// A `cols` x `rows` block of object cells of a 64 x 96 grid, coloured
    /// by place.
    fn block(cols: u32, rows: u32) -> Silhouette {
        let cells = (0..rows)
            .flat_map(|row| (0..cols).map(move |col| (col, row)))
            .map(|(col, row)| ObjectCell {
                col: 20 + col,
                row: 30 + row,
                color: [col as f32 / cols as f32, row as f32 / rows as f32, 0.5],
            })
            .collect();
        Silhouette {
            cols: 64,
            rows: 96,
            cells,
            present: true,
            ..Silhouette::default()
        }
    }

    fn keep(pictures: &mut Pictures, body: u32, sil: &Silhouette) {
        let made = Pictures::cut_out(sil).expect("a picture");
        pictures.keep(body, made, (sil.cols, sil.rows));
    }

    fn spawn(tank: &mut Tank, sil: &Silhouette, sph: &Params) -> u32 {
        let body = crate::show::placement::body(sil, sph, 0.05);
        let lattice: Vec<[u16; 2]> = sil
            .cells
            .iter()
            .map(|c| [c.col as u16, c.row as u16])
            .collect();
        tank.spawn(body, &lattice, Material::Jelly, sph)
    }

    /// The pairs of particles of each triangle.
    fn edges(v: &[(u32, [f32; 2])]) -> Vec<(u32, u32)> {
        v.chunks(3)
            .flat_map(|t| [(t[0].0, t[1].0), (t[1].0, t[2].0), (t[0].0, t[2].0)])
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect()
    }

    #[test]
    fn a_body_gets_two_triangles_a_cell_pinned_to_its_picture() {
        let sph = Params::default();
        let mut tank = Tank::new(&sph, SpringParams::default(), 1000);
        let sil = block(10, 8);
        let id = spawn(&mut tank, &sil, &sph);
        let mut pictures = Pictures::default();
        keep(&mut pictures, id, &sil);
        assert_eq!(
            pictures.build(&tank),
            2 * 9 * 7,
            "two triangles on each of the 9 x 7 cells"
        );
        // Each corner samples the picture at its particle's cell centre: a
        // picture made of the cells (no frame came), one pixel a cell.
        let (w, h) = pictures.atlas_size();
        let mesh = pictures.mesh(0);
        assert_eq!(mesh.uv.len(), tank.len(), "a place a particle");
        for (&corner, &(i, uv)) in mesh.corners.iter().zip(&pictures.corners) {
            assert_eq!(corner, i, "the corner is its particle");
            assert_eq!(mesh.uv[i as usize], uv, "particle {i}'s place");
            let [c, r] = tank.lattice()[i as usize];
            let want = [
                (f32::from(c) + 0.5) / w as f32,
                (f32::from(r) + 0.5) / h as f32,
            ];
            let off = (uv[0] - want[0]).abs().max((uv[1] - want[1]).abs());
            assert!(
                off < 1e-6,
                "particle {i} at cell {c}, {r}: {uv:?}, want {want:?}"
            );
        }
        // Cleared, the body's picture goes with it.
        tank.clear();
        tank.remove_marked();
        assert_eq!(pictures.build(&tank), 0);
        assert!(pictures.is_empty(), "the slot is freed");
    }

    #[test]
    fn a_torn_link_takes_its_triangles_with_it() {
        let sph = Params::default();
        // Links that tear at 12% stretch, under their strain limit: landing
        // tears some.
        let params = SpringParams {
            tear_strain: 0.12,
            ..SpringParams::default()
        };
        let mut tank = Tank::new(&sph, params, 1000);
        let sil = block(12, 10);
        let id = spawn(&mut tank, &sil, &sph);
        let mut pictures = Pictures::default();
        keep(&mut pictures, id, &sil);
        let full = pictures.build(&tank);
        for _ in 0..120 {
            tank.step(&sph, 1.0 / 60.0, None);
        }
        assert!(tank.springs().torn > 0, "the landing tore links");
        pictures.build(&tank);
        let left = pictures.corners.len() / 3;
        assert!(0 < left && left < full, "{left} of {full} triangles left");
        let links: HashSet<(u32, u32)> = tank
            .springs()
            .links()
            .iter()
            .map(|l| (l.a.min(l.b), l.a.max(l.b)))
            .collect();
        for e in edges(&pictures.corners) {
            assert!(links.contains(&e), "a triangle over the torn link {e:?}");
        }
    }

    #[test]
    fn a_full_atlas_takes_the_oldest_bodys_picture() {
        let sph = Params::default();
        let mut tank = Tank::new(&sph, SpringParams::default(), 10_000);
        let mut pictures = Pictures::default();
        let sil = block(3, 3);
        let ids: Vec<u32> = (0..pictures.atlas.capacity() + 1)
            .map(|_| {
                let id = spawn(&mut tank, &sil, &sph);
                keep(&mut pictures, id, &sil);
                id
            })
            .collect();
        assert_eq!(pictures.len(), pictures.atlas.capacity());
        assert_eq!(
            pictures.atlas.find(ids[0]),
            None,
            "the first body lost its picture"
        );
        assert!(pictures.atlas.find(ids[ids.len() - 1]).is_some());
        assert_eq!(
            pictures.build(&tank),
            2 * 4 * pictures.atlas.capacity(),
            "the first body has no triangles"
        );
    }
}
