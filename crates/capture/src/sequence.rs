//! Image sequences: a folder of PNG/JPEG frames in name order, or an
//! animated GIF, played at a frame rate and looped.
//!
//! A folder is read lazily: opening it checks each file's header (format and
//! size, no pixels), and a frame is decoded when it is shown, so a folder of
//! any length holds one decoded frame in memory. A GIF is one file and is
//! decoded at opening, up to [`MAX_GIF_BYTES`] of frames.

use crate::{CaptureError, Frame, FrameSource};
use image::AnimationDecoder;
use std::path::{Path, PathBuf};

/// Most decoded RGB bytes an animated GIF may hold (frames past it are
/// dropped with a warning): 512 MB, about 580 frames of 720p.
pub const MAX_GIF_BYTES: usize = 512 << 20;

/// Where the frames come from.
#[derive(Debug)]
enum Frames {
    /// Files whose headers read, decoded one at a time when shown; `bad[i]`
    /// marks a file whose pixels turned out not to decode.
    Folder { files: Vec<PathBuf>, bad: Vec<bool> },
    /// Frames decoded at opening (a GIF).
    Decoded(Vec<Frame>),
}

/// A sequence of frames played at a frame rate, looped.
#[derive(Debug)]
pub struct ImageSequence {
    name: String,
    frames: Frames,
    fps: f64,
    last: Option<usize>,
    /// Files that could not be decoded, skipped with a warning (at opening
    /// when their header is unreadable, when shown when their pixels are).
    pub skipped: Vec<PathBuf>,
}

fn to_frame(img: image::DynamicImage) -> Frame {
    let rgb = img.to_rgb8();
    Frame {
        width: rgb.width(),
        height: rgb.height(),
        rgb: rgb.into_raw(),
    }
}

/// Whether `f`'s header names a readable image (its pixels are not read).
fn header_reads(f: &Path) -> Result<(), image::ImageError> {
    image::ImageReader::open(f)?
        .with_guessed_format()?
        .into_dimensions()?;
    Ok(())
}

/// A folder's frames: its `.png`/`.jpg`/`.jpeg` files in name order, those
/// whose header does not read left out (named in a warning and added to
/// `skipped`). The error is why the folder gives none.
fn folder(path: &Path, skipped: &mut Vec<PathBuf>) -> Result<Frames, String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| format!("cannot list folder: {e}"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let ext = p
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            matches!(ext.as_deref(), Some("png" | "jpg" | "jpeg"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err("folder holds no .png, .jpg or .jpeg frames".into());
    }
    files.retain(|f| match header_reads(f) {
        Ok(()) => true,
        Err(e) => {
            log::warn!("skipping frame {}: {e}", f.display());
            skipped.push(f.clone());
            false
        }
    });
    let bad = vec![false; files.len()];
    Ok(Frames::Folder { files, bad })
}

/// A GIF's frames, decoded, up to [`MAX_GIF_BYTES`] in all; decoding stops
/// (with a warning) at a corrupt or empty frame. The error is why the file
/// is no readable GIF.
fn gif(path: &Path) -> Result<Frames, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let mut decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file))
        .map_err(|e| format!("not a readable GIF: {e}"))?;
    // A frame's own header may claim more than the picture: no frame may
    // reserve more than the whole GIF may hold.
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_GIF_BYTES as u64);
    image::ImageDecoder::set_limits(&mut decoder, limits)
        .map_err(|e| format!("not a readable GIF: {e}"))?;
    // Each frame is decoded at the GIF's full size: a header that claims a
    // huge picture must not reserve it (a 40-byte file claimed 43536 x
    // 43690, 7.6 GB a frame).
    let (w, h) = image::ImageDecoder::dimensions(&decoder);
    if w as usize * h as usize * 4 > MAX_GIF_BYTES {
        return Err(format!(
            "a GIF of {w}x{h} is larger than {} MB a frame",
            MAX_GIF_BYTES >> 20
        ));
    }
    let mut frames = Vec::new();
    let mut bytes = 0usize;
    for frame in decoder.into_frames() {
        let f = match frame {
            Ok(f) => to_frame(image::DynamicImage::ImageRgba8(f.into_buffer())),
            Err(e) => {
                log::warn!("{}: stopping at a corrupt GIF frame: {e}", path.display());
                break;
            }
        };
        // A GIF of zero height or width has no picture to show.
        if let Err(e) = f.validate() {
            log::warn!(
                "{}: stopping at a frame with no picture: {e}",
                path.display()
            );
            break;
        }
        bytes += f.rgb.len();
        if bytes > MAX_GIF_BYTES {
            log::warn!(
                "{}: playing the first {} frames; the rest would pass {} MB",
                path.display(),
                frames.len(),
                MAX_GIF_BYTES >> 20
            );
            break;
        }
        frames.push(f);
    }
    Ok(Frames::Decoded(frames))
}

impl ImageSequence {
    /// Opens a folder of `.png`/`.jpg`/`.jpeg` files or a `.gif`. A missing
    /// path, an empty folder or one where no file reads is an error; an
    /// unreadable file among good ones is skipped and named in a warning.
    pub fn open(path: &Path, fps: f64) -> Result<Self, CaptureError> {
        let err = |reason: String| CaptureError::Path {
            path: path.to_path_buf(),
            reason,
        };
        if !(fps.is_finite() && fps > 0.0) {
            return Err(err(format!("frame rate {fps} must be positive")));
        }
        let meta = std::fs::metadata(path).map_err(|e| err(format!("cannot open: {e}")))?;
        let mut skipped = Vec::new();
        let frames = if meta.is_dir() {
            folder(path, &mut skipped).map_err(err)?
        } else {
            gif(path).map_err(err)?
        };
        let seq = Self {
            name: path.display().to_string(),
            frames,
            fps,
            last: None,
            skipped,
        };
        if seq.is_empty() {
            return Err(err("no frame could be decoded".into()));
        }
        Ok(seq)
    }

    /// Number of frames in the loop.
    pub fn len(&self) -> usize {
        match &self.frames {
            Frames::Folder { files, .. } => files.len(),
            Frames::Decoded(frames) => frames.len(),
        }
    }

    /// True when there are no frames (never, after a successful open).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Decoded frames held in memory: all of a GIF's, none of a folder's
    /// (a folder's frame is decoded when shown and handed out).
    pub fn frames_in_memory(&self) -> usize {
        match &self.frames {
            Frames::Folder { .. } => 0,
            Frames::Decoded(frames) => frames.len(),
        }
    }

    /// Index of the frame shown at `time` [s] (looping).
    pub fn index_at(&self, time: f64) -> usize {
        ((time.max(0.0) * self.fps) as usize) % self.len()
    }
}

impl FrameSource for ImageSequence {
    fn name(&self) -> String {
        format!("sequence {}", self.name)
    }

    fn frame_at(&mut self, time: f64) -> Result<Option<Frame>, CaptureError> {
        let i = self.index_at(time);
        if self.last == Some(i) {
            return Ok(None);
        }
        self.last = Some(i);
        match &mut self.frames {
            Frames::Decoded(frames) => Ok(Some(frames[i].clone())),
            Frames::Folder { files, bad } => {
                if bad[i] {
                    return Ok(None);
                }
                match image::open(&files[i]) {
                    Ok(img) => Ok(Some(to_frame(img))),
                    Err(e) => {
                        // Told once; the show keeps the last good silhouette.
                        log::warn!("skipping frame {}: {e}", files[i].display());
                        bad[i] = true;
                        self.skipped.push(files[i].clone());
                        if bad.iter().all(|b| *b) {
                            return Err(CaptureError::BadFrame(format!(
                                "{}: no frame of the folder decodes",
                                self.name
                            )));
                        }
                        Ok(None)
                    }
                }
            }
        }
    }
}
