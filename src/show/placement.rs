//! Where a silhouette goes in the tank: one particle spacing per grid cell,
//! horizontally where the visitor stands in the camera's frame. A spawned
//! body hangs from the top of the tank; the live shadow that touches the water
//! stands on its floor.

use capture::Silhouette;
use sph_core::{NewParticle, Params, Vec2};

/// Left edge in the tank [m] of column 0 of `sil`: the visitor's place in the
/// frame (their mean column) picks the place in the tank, and the grid, at one
/// spacing a cell, is kept inside the tank. `None` for an empty silhouette.
pub fn left_edge(sil: &Silhouette, sph: &Params) -> Option<f32> {
    if sil.cells.is_empty() || sil.cols == 0 {
        return None;
    }
    let s = sph.particle_spacing;
    let tw = sph.tank.width;
    let mean_col = sil.cells.iter().map(|c| c.col as f32).sum::<f32>() / sil.cells.len() as f32;
    let centre = (mean_col + 0.5) / sil.cols as f32 * tw;
    let body_w = sil.cols as f32 * s;
    Some((centre - (mean_col + 0.5) * s).clamp(0.5 * s, (tw - body_w).max(0.5 * s)))
}

/// The particles of a body made of `sil`, its top row `margin` below the
/// tank's top, at rest, each the colour of its cell.
pub fn body(sil: &Silhouette, sph: &Params, margin: f32) -> Vec<NewParticle> {
    let Some(left) = left_edge(sil, sph) else {
        return Vec::new();
    };
    let s = sph.particle_spacing;
    let (tw, th) = (sph.tank.width, sph.tank.height);
    let min_row = sil.cells.iter().map(|c| c.row).min().unwrap_or(0) as f32;
    let top = th - margin - 0.5 * s;
    sil.cells
        .iter()
        .map(|c| NewParticle {
            pos: Vec2::new(
                (left + (c.col as f32 + 0.5) * s).clamp(0.0, tw),
                (top - (c.row as f32 - min_row) * s).clamp(0.0, th),
            ),
            vel: Vec2::ZERO,
            color: c.color,
        })
        .collect()
}

/// Each cell's (column, row) in `sil`'s grid, in the order of its cells (of
/// [`body`]'s particles): where a body's picture is pinned to it.
pub fn cells(sil: &Silhouette) -> Vec<[u16; 2]> {
    let at = |v: u32| v.min(u32::from(u16::MAX)) as u16;
    sil.cells.iter().map(|c| [at(c.col), at(c.row)]).collect()
}

/// The live shadow's grid in the tank: lower-left corner [m] of the frame's
/// bottom-left cell, the frame's bottom row `base` metres above the tank
/// floor; the cell edge is the particle spacing. `None` for an empty
/// silhouette.
pub fn shadow_origin(sil: &Silhouette, sph: &Params, base: f32) -> Option<Vec2> {
    let left = left_edge(sil, sph)?;
    Some(Vec2::new(left, base))
}

/// The silhouette as a mask, row 0 at the bottom (the order of a
/// [`sph_core::KinematicSolid`]), into `mask` (its allocation kept).
pub fn shadow_mask(sil: &Silhouette, mask: &mut Vec<bool>) {
    let (cols, rows) = (sil.cols as usize, sil.rows as usize);
    mask.clear();
    mask.resize(cols * rows, false);
    for c in &sil.cells {
        let (col, row) = (c.col as usize, c.row as usize);
        if col < cols && row < rows {
            mask[(rows - 1 - row) * cols + col] = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use capture::ObjectCell;

    fn silhouette(cells: &[(u32, u32)]) -> Silhouette {
        Silhouette {
            cols: 64,
            rows: 96,
            cells: cells
                .iter()
                .map(|&(col, row)| ObjectCell {
                    col,
                    row,
                    color: [1.0, 0.5, 0.0],
                })
                .collect(),
            present: true,
            changed_cells: 0,
            ..Silhouette::default()
        }
    }

    #[test]
    fn a_body_hangs_below_the_margin_where_the_visitor_stands() {
        let sph = Params::default();
        let s = sph.particle_spacing;
        // A visitor at the right edge of the frame lands at the right of the tank.
        let sil = silhouette(&[(60, 40), (61, 40), (60, 41), (61, 41)]);
        let body = body(&sil, &sph, 0.05);
        assert_eq!(body.len(), 4);
        let top = body.iter().map(|p| p.pos.y).fold(f32::MIN, f32::max);
        assert!((top - (sph.tank.height - 0.05 - 0.5 * s)).abs() < 1e-5);
        let mean_x = body.iter().map(|p| p.pos.x).sum::<f32>() / 4.0;
        assert!(mean_x > 0.9 * sph.tank.width, "x = {mean_x}");
        assert!(body.iter().all(|p| p.pos.x <= sph.tank.width));
        // Neighbouring cells one spacing apart.
        assert!((body[1].pos.x - body[0].pos.x - s).abs() < 1e-5);
        assert!((body[0].pos.y - body[2].pos.y - s).abs() < 1e-5);
    }

    #[test]
    fn the_shadow_stands_on_the_floor_and_matches_the_spawn_columns() {
        let sph = Params::default();
        let sil = silhouette(&[(10, 95), (10, 0)]);
        let mut mask = Vec::new();
        shadow_mask(&sil, &mut mask);
        assert!(mask[10], "the frame's bottom row is row 0");
        assert!(mask[95 * 64 + 10]);
        assert_eq!(mask.iter().filter(|&&m| m).count(), 2);
        let origin = shadow_origin(&sil, &sph, 0.0).unwrap();
        assert_eq!(origin.y, 0.0);
        let spawned = body(&sil, &sph, 0.05);
        let s = sph.particle_spacing;
        assert!((origin.x + 10.5 * s - spawned[0].pos.x).abs() < 1e-5);
        assert!(shadow_origin(&silhouette(&[]), &sph, 0.0).is_none());
    }
}
