//! Everything between light and particles (paper section 2.3): frame
//! sources (a camera: V4L2 on Linux, nokhwa elsewhere, image sequences and GIFs,
//! a built-in demo of people walking in front of a white wall), background
//! models, a person segmenter, and the pixelizer that turns a frame into a silhouette of cells.
//!
//! Capture knows nothing of SPH: it hands out grid coordinates and colours.

pub mod camera;
pub mod decode;
pub mod demo;
pub mod device;
pub mod person;
pub mod picture;
pub mod pixelize;
pub mod sequence;

pub use demo::DemoSource;
pub use picture::{Picture, PictureAtlas};
pub use pixelize::{
    Background, ObjectCell, ParamError, PixelizeParams, Segmentation, Segmenter, Silhouette,
};
pub use sequence::ImageSequence;

use std::path::PathBuf;

/// One RGB8 frame, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, R, G, B.
    pub rgb: Vec<u8>,
}

impl Frame {
    /// A frame filled with one colour.
    pub fn filled(width: u32, height: u32, color: [u8; 3]) -> Self {
        let rgb = color
            .iter()
            .copied()
            .cycle()
            .take((width * height * 3) as usize)
            .collect();
        Self { width, height, rgb }
    }

    /// Checks that the buffer matches the size; a frame that does not is
    /// garbage and must not reach the pixelizer.
    pub fn validate(&self) -> Result<(), CaptureError> {
        if self.width == 0 || self.height == 0 {
            return Err(CaptureError::BadFrame(format!(
                "zero-sized frame {}x{}",
                self.width, self.height
            )));
        }
        let want = self.width as usize * self.height as usize * 3;
        if self.rgb.len() != want {
            return Err(CaptureError::BadFrame(format!(
                "{}x{} frame has {} bytes, expected {want}",
                self.width,
                self.height,
                self.rgb.len()
            )));
        }
        Ok(())
    }

    /// The pixel at (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * self.width + x) * 3) as usize;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// What can go wrong in capture.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CaptureError {
    /// A path that does not exist or cannot be read.
    #[error("{path}: {reason}")]
    Path {
        /// The path.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A frame that cannot be decoded or has the wrong size.
    #[error("bad frame: {0}")]
    BadFrame(String),
    /// The camera could not be opened or stopped delivering.
    #[error("camera: {0}")]
    Camera(String),
    /// The person segmenter's network could not be loaded or run.
    #[error("person segmenter: {0}")]
    Model(String),
}

/// How long a source waits before trying again after `error`: a device
/// error (the camera stopped or vanished) waits a second and reopens; a frame
/// that does not decode (one bad MJPEG frame) waits for nothing, the next
/// frame follows at once.
pub fn retry_after(error: &CaptureError) -> Option<std::time::Duration> {
    match error {
        CaptureError::Camera(_) => Some(std::time::Duration::from_secs(1)),
        CaptureError::BadFrame(_) | CaptureError::Path { .. } | CaptureError::Model(_) => None,
    }
}

/// Anything that produces frames. Sources never block the caller: they hand
/// out the newest frame they have.
pub trait FrameSource: Send {
    /// Human-readable name for logs and the overlay.
    fn name(&self) -> String;
    /// The frame to show at show time `time` [s], or `None` when no new frame
    /// is available (keep the last one).
    fn frame_at(&mut self, time: f64) -> Result<Option<Frame>, CaptureError>;
}
