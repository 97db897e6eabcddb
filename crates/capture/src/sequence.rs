//! Image sequences: a folder of PNG/JPEG frames in name order, or an
//! animated GIF, played at a frame rate and looped.

use crate::{CaptureError, Frame, FrameSource};
use image::AnimationDecoder;
use std::path::{Path, PathBuf};

/// Frames decoded from disk at start-up.
#[derive(Debug)]
pub struct ImageSequence {
    name: String,
    frames: Vec<Frame>,
    fps: f64,
    last: Option<usize>,
    /// Files that could not be decoded, skipped with a warning.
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

impl ImageSequence {
    /// Opens a folder of `.png`/`.jpg`/`.jpeg` files or a `.gif`. A missing
    /// path, an empty folder or one where no file decodes is an error; an
    /// undecodable file among good ones is skipped and named in a warning.
    pub fn open(path: &Path, fps: f64) -> Result<Self, CaptureError> {
        let err = |reason: String| CaptureError::Path {
            path: path.to_path_buf(),
            reason,
        };
        if !(fps.is_finite() && fps > 0.0) {
            return Err(err(format!("frame rate {fps} must be positive")));
        }
        let meta = std::fs::metadata(path).map_err(|e| err(format!("cannot open: {e}")))?;
        let mut seq = Self {
            name: path.display().to_string(),
            frames: Vec::new(),
            fps,
            last: None,
            skipped: Vec::new(),
        };
        if meta.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| err(format!("cannot list folder: {e}")))?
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
                return Err(err("folder holds no .png, .jpg or .jpeg frames".into()));
            }
            for f in files {
                match image::open(&f) {
                    Ok(img) => seq.frames.push(to_frame(img)),
                    Err(e) => {
                        log::warn!("skipping frame {}: {e}", f.display());
                        seq.skipped.push(f);
                    }
                }
            }
        } else {
            let file = std::fs::File::open(path).map_err(|e| err(format!("cannot open: {e}")))?;
            let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file))
                .map_err(|e| err(format!("not a readable GIF: {e}")))?;
            for frame in decoder.into_frames() {
                match frame {
                    Ok(f) => seq
                        .frames
                        .push(to_frame(image::DynamicImage::ImageRgba8(f.into_buffer()))),
                    Err(e) => {
                        log::warn!("{}: stopping at a corrupt GIF frame: {e}", path.display());
                        break;
                    }
                }
            }
        }
        if seq.frames.is_empty() {
            return Err(err("no frame could be decoded".into()));
        }
        Ok(seq)
    }

    /// Number of decoded frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when there are no frames (never, after a successful open).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Index of the frame shown at `time` [s] (looping).
    pub fn index_at(&self, time: f64) -> usize {
        ((time.max(0.0) * self.fps) as usize) % self.frames.len()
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
        Ok(Some(self.frames[i].clone()))
    }
}
