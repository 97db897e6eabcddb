//! The live camera on every platform, as one [`crate::device::Device`] run
//! by the capture thread ([`crate::device`]). Which backend opens it is
//! fixed at build time ([`BACKEND`]): on Linux the built-in V4L2 one
//! (`v4l2.rs`, plain Rust: nothing to install to build it), on macOS and
//! Windows nokhwa's native one (`nokhwa.rs`), which the `nokhwa` feature
//! also puts in place of V4L2 on Linux. What they share is a leaf of
//! its own (`camera/request.rs`): the request, the listing, and the choice
//! of the nearest format a camera offers.

mod request;

pub use request::{CameraConfig, CameraListing, Mode, nearest, sort_for_listing};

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

#[cfg(not(any(
    feature = "nokhwa",
    target_os = "linux",
    target_os = "macos",
    target_os = "windows"
)))]
mod backend {
    //! No camera on this platform: both verbs say so.
    use super::request::{CameraConfig, CameraListing};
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
