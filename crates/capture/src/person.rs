//! The person rule: a neural network finds the people in the frame, for
//! rooms with no white wall and no still background.
//!
//! The network is MediaPipe's selfie segmentation (Apache-2.0), converted
//! to plain ONNX by `tools/convert_selfie_segmentation.py` and built into
//! the program (`models/`, with its licence). `tract` runs it on the CPU:
//! nothing is downloaded, no system library is needed.
//!
//! Input: the pixelizer's crop of the frame, averaged down (or repeated up)
//! to [`INPUT`] x [`INPUT`] RGB values in 0..1, stretched as MediaPipe
//! stretches it. Output: the probability that each of those pixels shows a
//! person.
//!
//! The network marks what stands out in a picture, not only people (a
//! close-up of a cup or a cat's face), but it is sure of people: the rule
//! built on it ([`crate::Segmenter`]) asks for a confident, large enough
//! body before it says someone is there.

use crate::picture::crop;
use crate::{CaptureError, Frame};
use std::sync::Arc;
use tract_onnx::prelude::*;

/// The network's input and output edge [px].
pub const INPUT: usize = 256;

/// The converted network, ONNX (opset 17), 452,217 bytes.
const MODEL: &[u8] = include_bytes!("../models/selfie_segmentation.onnx");

/// The person segmenter, loaded and optimised once.
pub struct PersonNet {
    plan: Arc<TypedRunnableModel>,
    /// The network's input, reused: `INPUT * INPUT * 3` values.
    input: Vec<f32>,
    /// Scratch for the input, reused.
    scratch: Scratch,
}

/// What filling the input needs from frame to frame: each input column's
/// span of the crop, and one input row's sums of the crop's columns.
#[derive(Debug, Default)]
struct Scratch {
    columns: Vec<(usize, usize)>,
    line: Vec<u32>,
}

impl std::fmt::Debug for PersonNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PersonNet")
            .field("input", &format_args!("{INPUT}x{INPUT}"))
            .finish_non_exhaustive()
    }
}

impl PersonNet {
    /// Reads and optimises the built-in network (about a tenth of a
    /// second).
    pub fn load() -> Result<Self, CaptureError> {
        let fail = |e: TractError| CaptureError::Model(format!("{e:#}"));
        let plan = tract_onnx::onnx()
            .model_for_read(&mut std::io::Cursor::new(MODEL))
            .map_err(fail)?
            .into_optimized()
            .map_err(fail)?
            .into_runnable()
            .map_err(fail)?;
        Ok(Self {
            plan,
            input: Vec::with_capacity(INPUT * INPUT * 3),
            scratch: Scratch::default(),
        })
    }

    /// The person probability of each pixel of the network's picture of
    /// `frame` (the crop the pixelizer takes for a `cols` x `rows` grid, not
    /// mirrored), row by row from the top, into `out`.
    pub fn run(
        &mut self,
        frame: &Frame,
        cols: u32,
        rows: u32,
        out: &mut Vec<f32>,
    ) -> Result<(), CaptureError> {
        frame.validate()?;
        let crop = crop(frame.width, frame.height, cols, rows);
        fill_input(frame, crop, &mut self.scratch, &mut self.input);
        let fail = |e: TractError| CaptureError::Model(format!("{e:#}"));
        let input = Tensor::from_shape(&[1, INPUT, INPUT, 3], &self.input).map_err(fail)?;
        let result = self.plan.run(tvec!(input.into())).map_err(fail)?;
        let probs = result[0].to_plain_array_view::<f32>().map_err(fail)?;
        if probs.len() != INPUT * INPUT {
            return Err(CaptureError::Model(format!(
                "the network gave {} values, expected {}",
                probs.len(),
                INPUT * INPUT
            )));
        }
        out.clear();
        // A NaN (never seen) counts as nobody rather than reaching the mask.
        out.extend(probs.iter().map(|&p| if p.is_finite() { p } else { 0.0 }));
        Ok(())
    }
}

/// The span of source pixels that output pixel `k` of `n` averages over a
/// source of `len` pixels: at least one (the picture's cut-out takes the
/// same spans).
pub(crate) fn span(k: usize, n: usize, len: usize) -> (usize, usize) {
    let a = k * len / n;
    let b = ((k + 1) * len / n).max(a + 1).min(len);
    (a, b)
}

/// The crop `(x0, y0, w, h)` of `frame` averaged into `INPUT` x `INPUT`
/// RGB values in 0..1, interleaved (the network's NHWC layout).
fn fill_input(
    frame: &Frame,
    (x0, y0, w, h): (u32, u32, u32, u32),
    Scratch { columns, line }: &mut Scratch,
    input: &mut Vec<f32>,
) {
    let (x0, y0, w, h) = (x0 as usize, y0 as usize, w as usize, h as usize);
    let stride = frame.width as usize * 3;
    columns.clear();
    columns.extend((0..INPUT).map(|x| span(x, INPUT, w)));
    line.resize(w * 3, 0);
    input.clear();
    for y in 0..INPUT {
        let (ya, yb) = span(y, INPUT, h);
        // The rows of this output row summed first, then each column span.
        line.fill(0);
        for yy in ya..yb {
            let start = (y0 + yy) * stride + x0 * 3;
            for (sum, &v) in line.iter_mut().zip(&frame.rgb[start..start + w * 3]) {
                *sum += u32::from(v);
            }
        }
        for &(xa, xb) in columns.iter() {
            let n = ((yb - ya) * (xb - xa)) as f32 * 255.0;
            for k in 0..3 {
                let s: u32 = (xa..xb).map(|x| line[x * 3 + k]).sum();
                input.push(s as f32 / n);
            }
        }
    }
}

/// The mean of the network's probabilities `probs` over each cell of a
/// `cols` x `rows` grid laid over its picture, row by row, columns reversed
/// when `mirror` (as the pixelizer's cells), into `out`.
pub fn cell_probabilities(probs: &[f32], cols: u32, rows: u32, mirror: bool, out: &mut Vec<f32>) {
    let (cols, rows) = (cols as usize, rows as usize);
    out.clear();
    for r in 0..rows {
        let (ya, yb) = span(r, rows, INPUT);
        let start = out.len();
        for c in 0..cols {
            let (xa, xb) = span(c, cols, INPUT);
            let sum: f32 = (ya..yb)
                .map(|y| probs[y * INPUT + xa..y * INPUT + xb].iter().sum::<f32>())
                .sum();
            out.push(sum / ((yb - ya) * (xb - xa)) as f32);
        }
        if mirror {
            out[start..].reverse();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_input_averages_the_crop_and_the_cells_average_the_output() {
        // A 2:3 grid over a 300x300 frame crops the middle 200 columns; the
        // left half of the crop is black, the right half white.
        let mut frame = Frame::filled(300, 300, [0, 0, 0]);
        for y in 0..300 {
            for x in 150..300 {
                let i = (y * 300 + x) * 3;
                frame.rgb[i..i + 3].copy_from_slice(&[255, 255, 255]);
            }
        }
        let mut input = Vec::new();
        fill_input(
            &frame,
            crop(300, 300, 64, 96),
            &mut Scratch::default(),
            &mut input,
        );
        assert_eq!(input.len(), INPUT * INPUT * 3);
        let at = |x: usize, y: usize| input[(y * INPUT + x) * 3];
        assert_eq!(at(10, 100), 0.0);
        assert_eq!(at(INPUT - 10, 100), 1.0);
        // The half-way column of the crop is output column 128.
        assert_eq!(at(127, 0), 0.0);
        assert_eq!(at(128, 0), 1.0);

        let probs: Vec<f32> = (0..INPUT * INPUT)
            .map(|i| if i % INPUT < INPUT / 2 { 1.0 } else { 0.0 })
            .collect();
        let mut cells = Vec::new();
        cell_probabilities(&probs, 4, 6, false, &mut cells);
        assert_eq!(&cells[..4], &[1.0, 1.0, 0.0, 0.0]);
        cell_probabilities(&probs, 4, 6, true, &mut cells);
        assert_eq!(&cells[..4], &[0.0, 0.0, 1.0, 1.0]);
        // A grid finer than the network's picture repeats its pixels.
        cell_probabilities(&probs, 512, 384, false, &mut cells);
        assert_eq!(cells.len(), 512 * 384);
        assert_eq!((cells[255], cells[256]), (1.0, 0.0));
    }
}
