//! From a frame to a silhouette: average into cells, segment against a white
//! wall (the paper's rule), a calibrated background or by a network that
//! finds people ([`crate::person`]), remove noise.
//!
//! Aspect: the frame is centre-cropped to the grid's aspect ratio (cells are
//! square in the picture), so nothing is stretched; the cropped-off margins
//! are ignored.

use crate::person::{self, PersonNet};
use crate::{CaptureError, Frame};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How a visitor's cells are told from the room.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Segmentation {
    /// The paper: a cell is an object when R, G and B are all below the threshold.
    #[default]
    WhiteWall,
    /// Against a captured empty scene: a cell is an object when its colour
    /// differs from the background by more than `background_tolerance`.
    Calibrated,
    /// A neural network's person probability above one half, smoothed over
    /// frames; nobody unless the body is large and confident enough.
    Person,
}

/// Pixelizer and segmenter settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PixelizeParams {
    /// Cells across (the paper: 64).
    pub cols: u32,
    /// Cells down (the paper: 96).
    pub rows: u32,
    /// White-wall threshold on each channel, 0..1.
    pub threshold: f32,
    /// Segmentation rule.
    pub segmentation: Segmentation,
    /// Calibrated mode: largest per-channel difference still counted as wall, 0..1.
    pub background_tolerance: f32,
    /// Calibrated mode: while nobody is present, the background follows the
    /// scene at this rate per frame (0 = never), for slow light changes.
    pub background_adapt_rate: f32,
    /// An object cell with fewer object cells among its 8 neighbours is noise.
    pub min_neighbours: u32,
    /// Flip left and right, so the screen acts as a mirror.
    pub mirror: bool,
    /// Someone is present when at least this many object cells remain.
    pub presence_min_cells: u32,
    /// Person rule: the weight of the earlier frames in a cell's
    /// probability (0: this frame only), so an outline does not flicker.
    pub person_smoothing: f32,
    /// Person rule: the least mean probability over a body's cells for it
    /// to be a person (the network is surer of people than of objects).
    pub person_confidence: f32,
    /// Person rule: the least fraction of the grid a body covers for it to
    /// be a visitor (a small distant figure is not).
    pub person_min_area: f32,
}

impl Default for PixelizeParams {
    fn default() -> Self {
        Self {
            cols: 64,
            rows: 96,
            threshold: 0.9,
            segmentation: Segmentation::WhiteWall,
            background_tolerance: 0.12,
            background_adapt_rate: 0.02,
            min_neighbours: 2,
            mirror: true,
            presence_min_cells: 60,
            person_smoothing: 0.5,
            person_confidence: 0.85,
            person_min_area: 0.05,
        }
    }
}

/// A capture parameter with a value it cannot take.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("parameter `{key}` = {value}: {reason}")]
pub struct ParamError {
    /// The full dotted key as in the config file, e.g. `capture.cols`.
    pub key: &'static str,
    /// The offending value, as written.
    pub value: String,
    /// What the value must be.
    pub reason: &'static str,
}

impl PixelizeParams {
    /// Checks every value; errors name the key and the allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |key, value: String, reason| Err(ParamError { key, value, reason });
        if !(1..=1024).contains(&self.cols) {
            return bad(
                "capture.cols",
                self.cols.to_string(),
                "must lie in 1..=1024",
            );
        }
        if !(1..=1024).contains(&self.rows) {
            return bad(
                "capture.rows",
                self.rows.to_string(),
                "must lie in 1..=1024",
            );
        }
        for (key, v) in [
            ("capture.threshold", self.threshold),
            ("capture.background_tolerance", self.background_tolerance),
            ("capture.background_adapt_rate", self.background_adapt_rate),
            ("capture.person_confidence", self.person_confidence),
            ("capture.person_min_area", self.person_min_area),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad(key, v.to_string(), "must lie in 0..=1");
            }
        }
        let s = self.person_smoothing;
        if !(s.is_finite() && (0.0..1.0).contains(&s)) {
            return bad(
                "capture.person_smoothing",
                s.to_string(),
                "must lie in 0..1 (1 would never change)",
            );
        }
        if self.min_neighbours > 8 {
            let value = self.min_neighbours.to_string();
            return bad("capture.min_neighbours", value, "must lie in 0..=8");
        }
        Ok(())
    }
}

/// One object cell: grid position (row 0 at the top) and colour 0..1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectCell {
    /// Column, 0 at the left of the (mirrored, if so) picture.
    pub col: u32,
    /// Row, 0 at the top.
    pub row: u32,
    /// Mean RGB of the cell, 0..1.
    pub color: [f32; 3],
}

/// The result of one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Silhouette {
    /// Grid width in cells.
    pub cols: u32,
    /// Grid height in cells.
    pub rows: u32,
    /// The object cells, row by row.
    pub cells: Vec<ObjectCell>,
    /// Enough object cells to say someone is there.
    pub present: bool,
    /// Cells whose object/wall state differs from the previous frame.
    pub changed_cells: u32,
    /// Whether the grid is mirrored (column 0 at the frame's right).
    pub mirror: bool,
    /// The frame it was made of, where it was kept
    /// ([`Segmenter::process_keeping`]): what the `picture` style cuts the
    /// visitor out of. Shared, not copied.
    pub frame: Option<std::sync::Arc<Frame>>,
}

/// Per-cell colours of a background.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Background {
    cols: u32,
    rows: u32,
    cells: Vec<[f32; 3]>,
}

/// Averages `frame` into `cols` x `rows` cells after a centre crop to the
/// grid's aspect. Returns the cell colours row by row, 0..1.
pub fn pixelize(
    frame: &Frame,
    cols: u32,
    rows: u32,
    mirror: bool,
    out: &mut Vec<[f32; 3]>,
) -> Result<(), CaptureError> {
    frame.validate()?;
    if cols == 0 || rows == 0 {
        return Err(CaptureError::BadFrame(format!(
            "grid {cols}x{rows} has no cells"
        )));
    }
    let (fw, fh) = (frame.width as u64, frame.height as u64);
    // Crop: the largest centred region with the grid's aspect.
    let (cw, ch) = if fw * rows as u64 > fh * cols as u64 {
        (fh * cols as u64 / rows as u64, fh)
    } else {
        (fw, fw * rows as u64 / cols as u64)
    };
    let (cw, ch) = (cw.max(1), ch.max(1));
    let (x0, y0) = ((fw - cw) / 2, (fh - ch) / 2);
    // Every cell is written: the buffer is only sized.
    out.resize((cols * rows) as usize, [0.0; 3]);
    // Each cell's pixel columns [xa, xb), the same for every row of cells.
    let span = |c: u64| {
        let xa = x0 + c * cw / cols as u64;
        let xb = (x0 + (c + 1) * cw / cols as u64).max(xa + 1).min(fw);
        (xa as usize, xb as usize)
    };
    // The spans only grow, so the cropped pixels lie in [first.0, last.1).
    let (lo, hi) = (span(0).0, span(cols as u64 - 1).1);
    // Each cell channel's place in a row's running sums (below), and its
    // pixel columns times 255: one entry per value of a row of cells.
    let channels: Vec<Channel> = (0..cols as u64)
        .map(span)
        .flat_map(|(xa, xb)| {
            (0..3).map(move |k| Channel {
                start: (xa - lo) * 3 + k,
                end: (xb - lo) * 3 + k,
                width: (xb - xa) as f32 * 255.0,
            })
        })
        .collect();
    let stride = frame.width as usize * 3;
    out.par_chunks_mut(cols as usize)
        .enumerate()
        .with_min_len(8)
        .for_each_init(Vec::new, |sums: &mut Vec<u32>, (r, line)| {
            let ya = y0 + r as u64 * ch / rows as u64;
            let yb = (y0 + (r as u64 + 1) * ch / rows as u64).max(ya + 1).min(fh);
            // Each channel of each cropped pixel column summed over the
            // cell row's pixel rows, after a pixel of zeros: one pass over
            // the pixels in memory order; integer sums, so the order does
            // not change them.
            sums.clear();
            sums.resize((hi - lo + 1) * 3, 0);
            for y in ya as usize..yb as usize {
                let pixels = &frame.rgb[y * stride + lo * 3..y * stride + hi * 3];
                for (sum, &v) in sums[3..].iter_mut().zip(pixels) {
                    *sum += u32::from(v);
                }
            }
            // Running sums along the row: a cell's channel is then the
            // difference of two of them, whatever the cell's width. The
            // difference is exact even where a running sum wraps.
            let mut run = [0u32; 3];
            for pixel in sums.chunks_exact_mut(3) {
                for (r, s) in run.iter_mut().zip(pixel) {
                    *r = r.wrapping_add(*s);
                    *s = *r;
                }
            }
            // Each channel's sum over its pixel count times 255, in one
            // flat loop. The count is exact in f32 (below 2^24 / 255 pixels
            // a cell), so the division is the cell-by-cell one.
            let n = (yb - ya) as f32;
            let sums = &sums[..];
            for (c, ch) in line.as_flattened_mut().iter_mut().zip(&channels) {
                *c = sums[ch.end].wrapping_sub(sums[ch.start]) as f32 / (n * ch.width);
            }
            if mirror {
                line.reverse();
            }
        });
    Ok(())
}

/// Where one channel of one cell of [`pixelize`]'s rows lies in a row's
/// running sums, and its pixel columns times 255.
struct Channel {
    start: usize,
    end: usize,
    width: f32,
}

/// Stateful segmentation: background model, noise removal, presence and change.
#[derive(Debug, Default)]
pub struct Segmenter {
    /// Settings.
    pub params: PixelizeParams,
    background: Option<Background>,
    cells: Vec<[f32; 3]>,
    mask: Vec<bool>,
    /// Visitor cells among each cell and its left and right neighbours.
    across: Vec<u8>,
    clean: Vec<bool>,
    previous: Vec<bool>,
    recalibrate: bool,
    people: People,
}

/// The person rule's network and its smoothed cells.
#[derive(Debug, Default)]
struct People {
    /// Loaded at the first frame that needs it.
    net: Option<PersonNet>,
    /// This frame's probabilities over the network's picture.
    pixels: Vec<f32>,
    /// This frame's probabilities over the cells.
    fresh: Vec<f32>,
    /// The cells' probabilities smoothed over frames.
    cells: Vec<f32>,
}

impl Segmenter {
    /// A segmenter with these settings.
    pub fn new(params: PixelizeParams) -> Self {
        Self {
            params,
            ..Self::default()
        }
    }

    /// Takes the next frame as the empty background; a segmenter on the
    /// white-wall rule switches to the calibrated background for good (a wall
    /// that is not white enough is what a technician presses the key for).
    pub fn request_calibration(&mut self) {
        self.recalibrate = true;
        if self.params.segmentation != Segmentation::Calibrated {
            log::info!("background: switching from the white-wall rule to a calibrated background");
            self.params.segmentation = Segmentation::Calibrated;
        }
    }

    /// Whether a background has been captured.
    pub fn has_background(&self) -> bool {
        self.background.is_some()
    }

    /// [`Self::process`], keeping `frame` in the silhouette.
    pub fn process_keeping(
        &mut self,
        frame: std::sync::Arc<Frame>,
        out: &mut Silhouette,
    ) -> Result<(), CaptureError> {
        self.process(&frame, out)?;
        out.frame = Some(frame);
        Ok(())
    }

    /// Pixelizes and segments `frame` into `out` (reusing its buffer).
    pub fn process(&mut self, frame: &Frame, out: &mut Silhouette) -> Result<(), CaptureError> {
        let p = self.params;
        pixelize(frame, p.cols, p.rows, p.mirror, &mut self.cells)?;
        if p.segmentation == Segmentation::Person {
            self.find_people(frame)?;
        }
        self.calibrate_if_asked();
        self.segment();
        self.remove_noise();
        if p.segmentation == Segmentation::Person {
            self.keep_only_a_person();
        }
        self.write_silhouette(out);
        if !out.present {
            self.adapt_background();
        }
        Ok(())
    }

    /// The network's person probability of each cell, smoothed with the
    /// earlier frames'. A frame the network fails on changes nothing.
    fn find_people(&mut self, frame: &Frame) -> Result<(), CaptureError> {
        let p = self.params;
        let people = &mut self.people;
        let net = match &mut people.net {
            Some(net) => net,
            None => people.net.insert(PersonNet::load()?),
        };
        net.run(frame, p.cols, p.rows, &mut people.pixels)?;
        person::cell_probabilities(&people.pixels, p.cols, p.rows, p.mirror, &mut people.fresh);
        if people.cells.len() == people.fresh.len() {
            let keep = p.person_smoothing;
            for (s, &f) in people.cells.iter_mut().zip(&people.fresh) {
                *s = keep * *s + (1.0 - keep) * f;
            }
        } else {
            people.cells.clone_from(&people.fresh);
        }
        Ok(())
    }

    /// The person rule's verdict on the clean mask: a body too small or
    /// too uncertain to be a person is nobody, and leaves no cell.
    fn keep_only_a_person(&mut self) {
        let p = self.params;
        let (count, sum) = self
            .clean
            .iter()
            .zip(&self.people.cells)
            .filter(|(on, _)| **on)
            .fold((0usize, 0.0f32), |(n, s), (_, &prob)| (n + 1, s + prob));
        let large = count as f32 >= p.person_min_area * self.clean.len() as f32;
        let sure = count > 0 && sum / count as f32 >= p.person_confidence;
        if !(large && sure) {
            self.clean.fill(false);
        }
    }

    /// Takes this frame's cells as the background when the calibrated
    /// rule asks for one (a request, none yet, or another grid).
    fn calibrate_if_asked(&mut self) {
        let p = self.params;
        let grid_changed = self
            .background
            .as_ref()
            .is_some_and(|b| b.cols != p.cols || b.rows != p.rows);
        if p.segmentation == Segmentation::Calibrated
            && (self.recalibrate || self.background.is_none() || grid_changed)
        {
            self.background = Some(Background {
                cols: p.cols,
                rows: p.rows,
                cells: self.cells.clone(),
            });
            self.recalibrate = false;
        }
    }

    /// The mask of visitor cells: those unlike the calibrated background, or
    /// (the paper's rule) those whose red, green and blue are all below the
    /// threshold.
    fn segment(&mut self) {
        let p = self.params;
        self.mask.clear();
        match (&self.background, p.segmentation) {
            (_, Segmentation::Person) => self
                .mask
                .extend(self.people.cells.iter().map(|&prob| prob > 0.5)),
            (Some(bg), Segmentation::Calibrated) => {
                self.mask
                    .extend(self.cells.iter().zip(&bg.cells).map(|(c, b)| {
                        (0..3).map(|k| (c[k] - b[k]).abs()).fold(0.0, f32::max)
                            > p.background_tolerance
                    }))
            }
            // A calibrated rule always has its background by now.
            (_, Segmentation::WhiteWall) | (None, Segmentation::Calibrated) => self.mask.extend(
                self.cells
                    .iter()
                    .map(|c| c.iter().all(|&v| v < p.threshold)),
            ),
        }
    }

    /// Noise: the mask without the visitor cells that have too few visitor
    /// neighbours, into `clean`. A cell's nine are three rows' sums of three
    /// cells side by side (`across`, with a row of zeros above and below the
    /// grid), less its own.
    fn remove_noise(&mut self) {
        let p = self.params;
        let cols = p.cols as usize;
        self.across.clear();
        self.across.resize(cols, 0);
        for row in self.mask.chunks_exact(cols) {
            self.across.extend((0..cols).map(|c| {
                let left = c > 0 && row[c - 1];
                let right = c + 1 < cols && row[c + 1];
                u8::from(left) + u8::from(row[c]) + u8::from(right)
            }));
        }
        self.across.resize(self.across.len() + cols, 0);
        self.clean.clear();
        for (r, row) in self.mask.chunks_exact(cols).enumerate() {
            let three = |k: usize| &self.across[(r + k) * cols..(r + k + 1) * cols];
            let (above, middle, below) = (three(0), three(1), three(2));
            self.clean.extend(row.iter().enumerate().map(|(c, &m)| {
                let nine = u32::from(above[c] + middle[c] + below[c]);
                // Its own cell is one of the nine.
                m && nine > p.min_neighbours
            }));
        }
    }

    /// The clean mask's cells with their colours into `out`, whether a
    /// visitor is present, and how many cells changed since the last frame.
    fn write_silhouette(&mut self, out: &mut Silhouette) {
        let p = self.params;
        out.cols = p.cols;
        out.rows = p.rows;
        out.mirror = p.mirror;
        out.frame = None;
        out.cells.clear();
        let cols = p.cols as usize;
        let rows = self
            .clean
            .chunks_exact(cols)
            .zip(self.cells.chunks_exact(cols));
        for (row, (clean, colors)) in rows.enumerate() {
            for (col, (&obj, &color)) in clean.iter().zip(colors).enumerate() {
                if obj {
                    out.cells.push(ObjectCell {
                        col: col as u32,
                        row: row as u32,
                        color,
                    });
                }
            }
        }
        out.present = out.cells.len() as u32 >= p.presence_min_cells.max(1);
        out.changed_cells = if self.previous.len() == self.clean.len() {
            self.previous
                .iter()
                .zip(&self.clean)
                .filter(|(a, b)| a != b)
                .count() as u32
        } else {
            out.cells.len() as u32
        };
        // `clean` is made afresh each frame: its buffer is next frame's.
        std::mem::swap(&mut self.previous, &mut self.clean);
    }

    /// Follows slow light changes while the scene is empty.
    fn adapt_background(&mut self) {
        let a = self.params.background_adapt_rate;
        if let Some(bg) = &mut self.background {
            for (b, c) in bg.cells.iter_mut().zip(&self.cells) {
                for k in 0..3 {
                    b[k] += a * (c[k] - b[k]);
                }
            }
        }
    }
}
