//! What every camera backend shares, a leaf the facade (`camera.rs`) and
//! the backends both read: the request, the listing, a mode a camera
//! offers and the choice of the nearest.

use crate::CaptureError;
use crate::decode::Encoding;

/// Which camera and how.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraConfig {
    /// Device index (0 = first; on Linux, N of `/dev/videoN`) ...
    pub index: u32,
    /// ... or, when set, the first device whose name contains this.
    pub name: Option<String>,
    /// Requested resolution (the closest the camera offers is used).
    pub width: u32,
    /// Requested height.
    pub height: u32,
    /// Requested frame rate.
    pub fps: u32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            index: 0,
            name: None,
            width: 640,
            height: 480,
            fps: 30,
        }
    }
}

/// A camera the system offers.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraListing {
    /// Its index (what `--source camera:N` takes).
    pub index: String,
    /// Its name (what `--source camera:NAME` matches).
    pub name: String,
    /// The formats it offers, largest first, or why they could not be read.
    pub formats: Result<Vec<String>, CaptureError>,
}

/// One way a camera can deliver: a size, an encoding and a frame rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mode {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// How its buffers are encoded.
    pub encoding: Encoding,
    /// Frames a second (0: the device does not say).
    pub fps: u32,
}

impl std::fmt::Display for Mode {
    /// `1280x720 MJPEG at 30 fps` (`at a rate it does not say` for 0).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{} {} ", self.width, self.height, self.encoding)?;
        match self.fps {
            0 => f.write_str("at a rate it does not say"),
            fps => write!(f, "at {fps} fps"),
        }
    }
}

/// The mode nearest to the request: the closest size (in width plus
/// height), then the closest frame rate, then MJPEG before YUYV (a USB
/// camera sends YUYV's larger frames at a lower rate).
pub fn nearest(modes: &[Mode], width: u32, height: u32, fps: u32) -> Option<Mode> {
    modes.iter().copied().min_by_key(|m| {
        (
            m.width.abs_diff(width) + m.height.abs_diff(height),
            m.fps.abs_diff(fps),
            m.encoding != Encoding::Mjpeg,
        )
    })
}

/// Sorts modes largest first, then fastest first, for a listing.
pub fn sort_for_listing(modes: &mut [Mode]) {
    modes.sort_by_key(|m| {
        (
            std::cmp::Reverse(m.width as u64 * m.height as u64),
            std::cmp::Reverse(m.fps),
            m.encoding != Encoding::Mjpeg,
        )
    });
}
