//! The live camera on every platform, as one [`crate::device::Device`] run
//! by the capture thread ([`crate::device`]). Which backend opens it is
//! fixed at build time ([`BACKEND`]): on Linux the built-in V4L2 one
//! (`v4l2.rs`, plain Rust: nothing to install to build it), on macOS and
//! Windows nokhwa's native one (`nokhwa.rs`), which the `nokhwa` feature
//! also puts in place of V4L2 on Linux. What is shared lives here: the
//! request, the listing, and the choice of the nearest format a camera offers.

use crate::CaptureError;
use crate::decode::Encoding;

#[cfg(any(feature = "nokhwa", target_os = "macos", target_os = "windows"))]
mod nokhwa;
#[cfg(any(feature = "nokhwa", target_os = "macos", target_os = "windows"))]
use self::nokhwa as backend;
#[cfg(any(feature = "nokhwa", target_os = "macos", target_os = "windows"))]
pub use self::nokhwa::buffer_to_frame;

#[cfg(all(target_os = "linux", not(feature = "nokhwa")))]
mod v4l2;
#[cfg(all(target_os = "linux", not(feature = "nokhwa")))]
use self::v4l2 as backend;

/// The backend this build opens cameras with, or `None` where it has none.
pub const BACKEND: Option<&str> = if cfg!(any(
    feature = "nokhwa",
    target_os = "macos",
    target_os = "windows"
)) {
    Some("nokhwa")
} else if cfg!(target_os = "linux") {
    Some("V4L2")
} else {
    None
};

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

#[cfg(not(any(
    feature = "nokhwa",
    target_os = "linux",
    target_os = "macos",
    target_os = "windows"
)))]
mod backend {
    //! No camera on this platform: both verbs say so.
    use super::{CameraConfig, CameraListing};
    use crate::CaptureError;
    use crate::device::DeviceSource;

    fn none() -> CaptureError {
        CaptureError::Camera("this build has no camera backend for this platform".into())
    }

    pub fn list() -> Result<Vec<CameraListing>, CaptureError> {
        Err(none())
    }

    pub fn start(_cfg: CameraConfig) -> Result<DeviceSource, CaptureError> {
        Err(none())
    }
}

/// The cameras the system offers, with their formats (each is opened
/// briefly to ask), and `start(cfg)`, which opens the camera `cfg` names at
/// the nearest format it offers and starts its capture thread.
pub use backend::{list, start};
