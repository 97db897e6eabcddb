//! Visitors' pictures for the `picture` style: the camera frame a body was
//! made of, cropped as the pixelizer crops it, cut out by the same cell mask
//! and kept at (up to) the camera's resolution, in a bounded atlas of
//! equal slots for as long as the body lives.
//!
//! Guarantee: an atlas never holds more than its slots; when every slot is
//! taken, a new picture takes the slot of the picture kept longest (that
//! body is then drawn in its particles' colours, as water is).

use crate::{Frame, Silhouette};

/// An RGBA8 picture, rows top to bottom; alpha 255 inside the visitor, 0
/// (and black) outside: premultiplied, as filtering needs it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Picture {
    /// Width [px].
    pub width: u32,
    /// Height [px].
    pub height: u32,
    /// `width * height * 4` bytes.
    pub rgba: Vec<u8>,
}

impl Picture {
    /// The pixel at (x, y), RGBA.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }
}

/// The region of a `width` x `height` frame the pixelizer averages into a
/// `cols` x `rows` grid: the largest centred crop of the grid's aspect, as
/// (x0, y0, w, h).
pub fn crop(width: u32, height: u32, cols: u32, rows: u32) -> (u32, u32, u32, u32) {
    let (fw, fh) = (width as u64, height as u64);
    let (cw, ch) = if fw * rows as u64 > fh * cols as u64 {
        (fh * cols as u64 / rows as u64, fh)
    } else {
        (fw, fw * rows as u64 / cols as u64)
    };
    let (cw, ch) = (cw.clamp(1, fw), ch.clamp(1, fh));
    (
        ((fw - cw) / 2) as u32,
        ((fh - ch) / 2) as u32,
        cw as u32,
        ch as u32,
    )
}

/// The visitor of `silhouette` cut out of `frame` (the frame it was made
/// of): the pixelizer's crop, mirrored as it was, shrunk by area averages to
/// fit in `max` (never enlarged), each pixel opaque where its cell is an
/// object cell. `None` when the silhouette has no grid or the frame does
/// not match its size.
pub fn cut_out(frame: &Frame, silhouette: &Silhouette, max: (u32, u32)) -> Option<Picture> {
    let (cols, rows) = (silhouette.cols, silhouette.rows);
    if cols == 0 || rows == 0 || frame.validate().is_err() {
        return None;
    }
    let (x0, y0, cw, ch) = crop(frame.width, frame.height, cols, rows);
    // One scale for both sides keeps the crop's aspect (the grid's).
    let scale = (max.0.max(1) as f64 / cw as f64)
        .min(max.1.max(1) as f64 / ch as f64)
        .min(1.0);
    let w = ((cw as f64 * scale).round() as u32).clamp(1, cw);
    let h = ((ch as f64 * scale).round() as u32).clamp(1, ch);
    let mask = object_mask(silhouette);
    let mut rgba = vec![0u8; (w * h * 4) as usize];
    let stride = frame.width as usize * 3;
    // Source span of output pixel k of n over a crop of `len` pixels.
    let span = |k: u32, n: u32, len: u32| {
        let (a, b) = crate::person::span(k as usize, n as usize, len as usize);
        (a as u32, b as u32)
    };
    for y in 0..h {
        let row = (y as u64 * rows as u64 / h as u64) as usize;
        let (ya, yb) = span(y, h, ch);
        for x in 0..w {
            // A mirrored picture reads the crop from its right.
            let sx = if silhouette.mirror { w - 1 - x } else { x };
            let (xa, xb) = span(sx, w, cw);
            let col = (x as u64 * cols as u64 / w as u64) as usize;
            // Premultiplied: nothing of the wall outside the visitor, so
            // filtering at the cut edge cannot bleed its colour in.
            if !mask[row * cols as usize + col] {
                continue;
            }
            let mut sum = [0u32; 3];
            for yy in ya..yb {
                let line = &frame.rgb[(y0 + yy) as usize * stride..];
                for xx in xa..xb {
                    let p = ((x0 + xx) * 3) as usize;
                    for k in 0..3 {
                        sum[k] += u32::from(line[p + k]);
                    }
                }
            }
            let n = (yb - ya) * (xb - xa);
            let o = ((y * w + x) * 4) as usize;
            for k in 0..3 {
                rgba[o + k] = ((sum[k] + n / 2) / n) as u8;
            }
            rgba[o + 3] = 255;
        }
    }
    Some(Picture {
        width: w,
        height: h,
        rgba,
    })
}

/// The silhouette's own cells as a picture, one pixel a cell: what a body
/// shows when no frame came with its silhouette (a replay).
pub fn from_cells(silhouette: &Silhouette) -> Option<Picture> {
    let (cols, rows) = (silhouette.cols, silhouette.rows);
    if cols == 0 || rows == 0 {
        return None;
    }
    let mut rgba = vec![0u8; (cols * rows * 4) as usize];
    for c in &silhouette.cells {
        if c.col < cols && c.row < rows {
            let o = ((c.row * cols + c.col) * 4) as usize;
            for k in 0..3 {
                rgba[o + k] = (c.color[k].clamp(0.0, 1.0) * 255.0).round() as u8;
            }
            rgba[o + 3] = 255;
        }
    }
    Some(Picture {
        width: cols,
        height: rows,
        rgba,
    })
}

fn object_mask(silhouette: &Silhouette) -> Vec<bool> {
    let (cols, rows) = (silhouette.cols as usize, silhouette.rows as usize);
    let mut mask = vec![false; cols * rows];
    for c in &silhouette.cells {
        if (c.col as usize) < cols && (c.row as usize) < rows {
            mask[c.row as usize * cols + c.col as usize] = true;
        }
    }
    mask
}

/// Where a slot lies in the atlas [px]: left, top, width, height.
pub type SlotRect = [u32; 4];

/// A kept picture: whose it is, where it lies, and a number that changes
/// whenever the slot gets a new picture (what a renderer uploads by).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Slot {
    /// The body it belongs to.
    pub body: u32,
    /// The picture, at most the slot's size.
    pub picture: Picture,
    /// Changes with each new picture in this slot.
    pub generation: u64,
    /// When it was kept (counts up), to find the oldest.
    kept: u64,
}

/// A fixed number of equal slots in a `width` x `height` texture.
#[derive(Clone, Debug)]
pub struct PictureAtlas {
    slot: (u32, u32),
    across: u32,
    slots: Vec<Option<Slot>>,
    counter: u64,
}

impl PictureAtlas {
    /// An atlas of `across` x `down` slots of `slot` pixels each.
    pub fn new(slot: (u32, u32), across: u32, down: u32) -> Self {
        let slot = (slot.0.max(1), slot.1.max(1));
        Self {
            slot,
            across: across.max(1),
            slots: vec![None; (across.max(1) * down.max(1)) as usize],
            counter: 0,
        }
    }

    /// The texture's size [px].
    pub fn size(&self) -> (u32, u32) {
        let down = self.slots.len() as u32 / self.across;
        (self.slot.0 * self.across, self.slot.1 * down)
    }

    /// The largest picture a slot takes [px].
    pub fn slot_size(&self) -> (u32, u32) {
        self.slot
    }

    /// How many pictures it holds at most.
    pub fn capacity(&self) -> usize {
        self.slots.len()
    }

    /// Where slot `index` lies.
    pub fn rect(&self, index: usize) -> SlotRect {
        let (i, across) = (index as u32, self.across);
        [
            (i % across) * self.slot.0,
            (i / across) * self.slot.1,
            self.slot.0,
            self.slot.1,
        ]
    }

    /// Every slot, taken or not, by index.
    pub fn slots(&self) -> &[Option<Slot>] {
        &self.slots
    }

    /// The slot holding `body`'s picture.
    pub fn find(&self, body: u32) -> Option<usize> {
        self.slots
            .iter()
            .position(|s| s.as_ref().is_some_and(|s| s.body == body))
    }

    /// Keeps `picture` (cut to the slot's size when larger) for `body`: in
    /// a free slot, or in the slot kept longest when none is free. Returns
    /// the slot and the body that lost its picture, if one did.
    pub fn keep(&mut self, body: u32, mut picture: Picture) -> (usize, Option<u32>) {
        if picture.width > self.slot.0 || picture.height > self.slot.1 {
            picture = cropped(&picture, self.slot);
        }
        let index = self
            .find(body)
            .or_else(|| self.slots.iter().position(Option::is_none))
            .unwrap_or_else(|| {
                (0..self.slots.len())
                    .min_by_key(|&i| self.slots[i].as_ref().map_or(0, |s| s.kept))
                    .unwrap_or(0)
            });
        let evicted = self.slots[index]
            .as_ref()
            .map(|s| s.body)
            .filter(|&b| b != body);
        self.counter += 1;
        self.slots[index] = Some(Slot {
            body,
            picture,
            generation: self.counter,
            kept: self.counter,
        });
        (index, evicted)
    }

    /// Frees the slots of bodies `alive` says are gone.
    pub fn retain(&mut self, mut alive: impl FnMut(u32) -> bool) {
        for s in &mut self.slots {
            if s.as_ref().is_some_and(|slot| !alive(slot.body)) {
                *s = None;
            }
        }
    }

    /// Frees every slot.
    pub fn clear(&mut self) {
        self.slots.iter_mut().for_each(|s| *s = None);
    }

    /// Pictures held.
    pub fn len(&self) -> usize {
        self.slots.iter().flatten().count()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The top-left `size` of `picture`.
fn cropped(picture: &Picture, size: (u32, u32)) -> Picture {
    let (w, h) = (picture.width.min(size.0), picture.height.min(size.1));
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        let start = (y * picture.width * 4) as usize;
        rgba.extend_from_slice(&picture.rgba[start..start + (w * 4) as usize]);
    }
    Picture {
        width: w,
        height: h,
        rgba,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ObjectCell;

    fn silhouette(cols: u32, rows: u32, cells: &[(u32, u32)], mirror: bool) -> Silhouette {
        Silhouette {
            cols,
            rows,
            cells: cells
                .iter()
                .map(|&(col, row)| ObjectCell {
                    col,
                    row,
                    color: [0.5; 3],
                })
                .collect(),
            present: true,
            mirror,
            ..Silhouette::default()
        }
    }

    /// A 40x20 frame whose left half is red and right half blue.
    fn halves() -> Frame {
        let mut f = Frame::filled(40, 20, [0, 0, 255]);
        for y in 0..20 {
            for x in 0..20 {
                let i = ((y * 40 + x) * 3) as usize;
                f.rgb[i..i + 3].copy_from_slice(&[255, 0, 0]);
            }
        }
        f
    }

    #[test]
    fn the_picture_is_the_pixelizers_crop_masked_by_its_cells() {
        // A 2x2 grid takes the centred 20x20 of the 40x20 frame: its left
        // half red, its right half blue. Only the top-left cell is object.
        let sil = silhouette(2, 2, &[(0, 0)], false);
        let p = cut_out(&halves(), &sil, (100, 100)).unwrap();
        assert_eq!((p.width, p.height), (20, 20), "camera resolution kept");
        assert_eq!(p.pixel(2, 2), [255, 0, 0, 255]);
        assert_eq!(p.pixel(2, 15)[3], 0, "below the object cell: cut away");
        assert_eq!(p.pixel(15, 2), [0, 0, 0, 0], "premultiplied");
    }

    #[test]
    fn a_mirrored_silhouette_gets_a_mirrored_picture() {
        let sil = silhouette(2, 2, &[(0, 0)], true);
        let p = cut_out(&halves(), &sil, (100, 100)).unwrap();
        assert_eq!(
            p.pixel(2, 2),
            [0, 0, 255, 255],
            "the blue side is on the left"
        );
    }

    #[test]
    fn a_large_frame_is_shrunk_by_area_averages_to_fit() {
        let sil = silhouette(2, 2, &[(0, 0), (1, 1)], false);
        let p = cut_out(&halves(), &sil, (8, 8)).unwrap();
        assert!(p.width <= 8 && p.height <= 8, "{}x{}", p.width, p.height);
        assert_eq!(p.width, p.height, "the grid's aspect");
        assert_eq!(p.pixel(0, 0), [255, 0, 0, 255]);
    }

    #[test]
    fn a_frame_of_the_wrong_size_gives_no_picture() {
        let mut f = halves();
        f.rgb.pop();
        assert!(cut_out(&f, &silhouette(2, 2, &[(0, 0)], false), (10, 10)).is_none());
    }

    #[test]
    fn cells_make_a_picture_of_one_pixel_a_cell() {
        let p = from_cells(&silhouette(3, 2, &[(2, 1)], false)).unwrap();
        assert_eq!((p.width, p.height), (3, 2));
        assert_eq!(p.pixel(2, 1), [128, 128, 128, 255]);
        assert_eq!(p.pixel(0, 0)[3], 0);
    }

    fn picture(w: u32, h: u32) -> Picture {
        Picture {
            width: w,
            height: h,
            rgba: vec![255; (w * h * 4) as usize],
        }
    }

    #[test]
    fn a_full_atlas_gives_the_oldest_slot_to_the_new_picture() {
        let mut atlas = PictureAtlas::new((4, 6), 2, 1);
        assert_eq!(atlas.size(), (8, 6));
        assert_eq!(atlas.keep(10, picture(4, 6)), (0, None));
        assert_eq!(atlas.keep(11, picture(4, 6)), (1, None));
        assert_eq!(
            atlas.keep(12, picture(4, 6)),
            (0, Some(10)),
            "body 10 was oldest"
        );
        assert_eq!(atlas.find(10), None);
        assert_eq!(atlas.len(), 2, "never more than its slots");
        atlas.retain(|b| b != 11);
        assert_eq!(atlas.find(11), None);
        assert_eq!(atlas.keep(13, picture(9, 9)), (1, None), "the freed slot");
        let s = atlas.slots()[1].as_ref().unwrap();
        assert_eq!(
            (s.picture.width, s.picture.height),
            (4, 6),
            "cut to the slot"
        );
        assert_eq!(atlas.rect(1), [4, 0, 4, 6]);
    }
}
