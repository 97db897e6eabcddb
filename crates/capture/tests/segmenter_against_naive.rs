//! The segmenter's fast loops (pixelize by column sums, the noise filter by
//! row sums of three) against the plain per-pixel, per-neighbour ones they
//! replaced: the same silhouette bit for bit on random frames, grids and
//! settings.

use capture::{Frame, ObjectCell, PixelizeParams, Segmenter, Silhouette};
use proptest::prelude::*;

/// Each cell's mean colour, pixel by pixel (the plain rule).
fn naive_pixelize(frame: &Frame, cols: u32, rows: u32, mirror: bool) -> Vec<[f32; 3]> {
    let (fw, fh) = (frame.width as u64, frame.height as u64);
    let (cw, ch) = if fw * rows as u64 > fh * cols as u64 {
        (fh * cols as u64 / rows as u64, fh)
    } else {
        (fw, fw * rows as u64 / cols as u64)
    };
    let (cw, ch) = (cw.max(1), ch.max(1));
    let (x0, y0) = ((fw - cw) / 2, (fh - ch) / 2);
    let mut out = Vec::new();
    for r in 0..rows as u64 {
        let ya = y0 + r * ch / rows as u64;
        let yb = (y0 + (r + 1) * ch / rows as u64).max(ya + 1).min(fh);
        let mut line = Vec::new();
        for c in 0..cols as u64 {
            let xa = x0 + c * cw / cols as u64;
            let xb = (x0 + (c + 1) * cw / cols as u64).max(xa + 1).min(fw);
            let mut sum = [0u32; 3];
            for y in ya..yb {
                for x in xa..xb {
                    let p = frame.pixel(x as u32, y as u32);
                    for k in 0..3 {
                        sum[k] += p[k] as u32;
                    }
                }
            }
            let n = ((yb - ya) * (xb - xa)) as f32 * 255.0;
            line.push([sum[0] as f32 / n, sum[1] as f32 / n, sum[2] as f32 / n]);
        }
        if mirror {
            line.reverse();
        }
        out.extend(line);
    }
    out
}

/// The white-wall rule and the noise filter, neighbour by neighbour.
fn naive_cells(p: &PixelizeParams, colors: &[[f32; 3]]) -> Vec<ObjectCell> {
    let (cols, rows) = (p.cols as i64, p.rows as i64);
    let mask: Vec<bool> = colors
        .iter()
        .map(|c| c.iter().all(|&v| v < p.threshold))
        .collect();
    let mut cells = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let i = (r * cols + c) as usize;
            if !mask[i] {
                continue;
            }
            let mut nb = 0;
            for dr in -1..=1 {
                for dc in -1..=1 {
                    let (rr, cc) = (r + dr, c + dc);
                    if (dr, dc) != (0, 0) && (0..rows).contains(&rr) && (0..cols).contains(&cc) {
                        nb += mask[(rr * cols + cc) as usize] as u32;
                    }
                }
            }
            if nb >= p.min_neighbours {
                cells.push(ObjectCell {
                    col: c as u32,
                    row: r as u32,
                    color: colors[i],
                });
            }
        }
    }
    cells
}

/// A frame of dark blobs on a bright wall with speckle, from `seed`.
fn frame(width: u32, height: u32, seed: u64) -> Frame {
    let mut state = seed | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let blobs: Vec<(f32, f32, f32)> = (0..4)
        .map(|_| {
            let x = (next() % width as u64) as f32;
            let y = (next() % height as u64) as f32;
            let r = 1.0 + (next() % (width.max(height) as u64 / 3 + 1)) as f32;
            (x, y, r)
        })
        .collect();
    let mut rgb = Vec::with_capacity((width * height * 3) as usize);
    for y in 0..height {
        for x in 0..width {
            let inside = blobs
                .iter()
                .any(|&(bx, by, r)| (x as f32 - bx).hypot(y as f32 - by) < r);
            for _ in 0..3 {
                let noise = (next() % 64) as u8;
                rgb.push(if inside { noise } else { 255 - noise });
            }
        }
    }
    Frame { width, height, rgb }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn the_segmenter_gives_the_plain_rules_silhouette(
        (width, height) in (1u32..120, 1u32..120),
        (cols, rows) in (1u32..90, 1u32..90),
        mirror in any::<bool>(),
        min_neighbours in 0u32..=8,
        threshold in 0.05f32..1.0,
        seed in any::<u64>(),
    ) {
        let params = PixelizeParams {
            cols,
            rows,
            mirror,
            min_neighbours,
            threshold,
            ..PixelizeParams::default()
        };
        let mut seg = Segmenter::new(params);
        let mut got = Silhouette::default();
        let (a, b) = (frame(width, height, seed), frame(width, height, seed ^ 0x9e37));
        seg.process(&a, &mut got).unwrap();
        seg.process(&b, &mut got).unwrap();
        let want_a = naive_cells(&params, &naive_pixelize(&a, cols, rows, mirror));
        let want = naive_cells(&params, &naive_pixelize(&b, cols, rows, mirror));
        let bits = |cells: &[ObjectCell]| -> Vec<(u32, u32, [u32; 3])> {
            cells.iter().map(|c| (c.col, c.row, c.color.map(f32::to_bits))).collect()
        };
        prop_assert_eq!(bits(&got.cells), bits(&want));
        let changed = {
            let set = |cells: &[ObjectCell]| -> std::collections::HashSet<(u32, u32)> {
                cells.iter().map(|c| (c.col, c.row)).collect()
            };
            set(&want_a).symmetric_difference(&set(&want)).count() as u32
        };
        prop_assert_eq!(got.changed_cells, changed);
        prop_assert_eq!(got.present, want.len() as u32 >= params.presence_min_cells.max(1));
    }
}
