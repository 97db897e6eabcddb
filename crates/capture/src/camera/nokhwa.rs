//! The camera through nokhwa (macOS, Windows; Linux with the `nokhwa`
//! feature): nokhwa's camera is one [`Device`], opened and reopened by a
//! [`CameraOpener`].

use super::request::{CameraConfig, CameraListing};
use crate::decode::{Packed, mjpeg_to_rgb, packed_to_rgb, yuyv_to_rgb};
use crate::device::{Device, DeviceSource, Opener};
use crate::{CaptureError, Frame};
use nokhwa::Buffer;
use nokhwa::pixel_format::RgbFormat;
use nokhwa::utils::{
    CameraFormat, CameraIndex, FrameFormat, RequestedFormat, RequestedFormatType, Resolution,
};

/// Converts one nokhwa buffer to an RGB frame.
pub fn buffer_to_frame(buf: &Buffer) -> Result<Frame, CaptureError> {
    let res = buf.resolution();
    let (w, h) = (res.width(), res.height());
    match buf.source_frame_format() {
        FrameFormat::YUYV => yuyv_to_rgb(buf.buffer(), w, h),
        FrameFormat::MJPEG => mjpeg_to_rgb(buf.buffer()),
        FrameFormat::RAWRGB => packed_to_rgb(buf.buffer(), w, h, Packed::Rgb),
        FrameFormat::RAWBGR => packed_to_rgb(buf.buffer(), w, h, Packed::Bgr),
        FrameFormat::GRAY => packed_to_rgb(buf.buffer(), w, h, Packed::Gray),
        // NV12: the luma plane alone is a faithful grey picture.
        FrameFormat::NV12 => packed_to_rgb(buf.buffer(), w, h, Packed::Gray),
    }
}

fn open(cfg: &CameraConfig) -> Result<nokhwa::Camera, CaptureError> {
    let index = match &cfg.name {
        Some(name) => {
            let list = nokhwa::query(nokhwa::utils::ApiBackend::Auto)
                .map_err(|e| CaptureError::Camera(e.to_string()))?;
            list.iter()
                .find(|c| c.human_name().contains(name.as_str()))
                .map(|c| c.index().clone())
                .ok_or_else(|| CaptureError::Camera(format!("no camera named like {name:?}")))?
        }
        None => CameraIndex::Index(cfg.index),
    };
    let want = CameraFormat::new(
        Resolution::new(cfg.width, cfg.height),
        FrameFormat::MJPEG,
        cfg.fps,
    );
    let format = RequestedFormat::new::<RgbFormat>(RequestedFormatType::Closest(want));
    let mut cam =
        nokhwa::Camera::new(index, format).map_err(|e| CaptureError::Camera(e.to_string()))?;
    cam.open_stream()
        .map_err(|e| CaptureError::Camera(e.to_string()))?;
    let got = cam.camera_format();
    log::warn!(
        "camera {}: {} (asked {}x{} at {} fps; the nearest it offers)",
        cam.info().human_name(),
        describe(&got),
        cfg.width,
        cfg.height,
        cfg.fps
    );
    Ok(cam)
}

/// `1280x720 MJPEG at 30 fps`.
fn describe(f: &CameraFormat) -> String {
    format!(
        "{}x{} {:?} at {} fps",
        f.resolution().width(),
        f.resolution().height(),
        f.format(),
        f.frame_rate()
    )
}

/// The cameras the system offers, with their formats (each is opened
/// briefly to ask).
pub fn list() -> Result<Vec<CameraListing>, CaptureError> {
    let cameras = nokhwa::query(nokhwa::utils::ApiBackend::Auto)
        .map_err(|e| CaptureError::Camera(e.to_string()))?;
    Ok(cameras
        .into_iter()
        .map(|info| {
            let formats = nokhwa::Camera::new(
                info.index().clone(),
                RequestedFormat::new::<RgbFormat>(RequestedFormatType::None),
            )
            .and_then(|mut cam| cam.compatible_camera_formats())
            .map(|mut formats| {
                formats.sort_by_key(|f| {
                    (
                        std::cmp::Reverse(f.resolution().width() * f.resolution().height()),
                        std::cmp::Reverse(f.frame_rate()),
                    )
                });
                formats.iter().map(describe).collect()
            })
            .map_err(|e| CaptureError::Camera(e.to_string()));
            CameraListing {
                index: info.index().to_string(),
                name: info.human_name(),
                formats,
            }
        })
        .collect())
}

/// Opens the camera `CameraConfig` names, at the nearest format it offers.
#[derive(Clone, Debug)]
struct CameraOpener(pub CameraConfig);

impl Opener for CameraOpener {
    type Device = nokhwa::Camera;

    fn open(&mut self) -> Result<(String, nokhwa::Camera), CaptureError> {
        let cam = open(&self.0)?;
        Ok((format!("camera {}", cam.info().human_name()), cam))
    }
}

impl Device for nokhwa::Camera {
    fn frame(&mut self) -> Result<Frame, CaptureError> {
        nokhwa::Camera::frame(self)
            .map_err(|e| CaptureError::Camera(e.to_string()))
            .and_then(|b| buffer_to_frame(&b))
    }

    fn stop(&mut self) {
        let _ = self.stop_stream();
    }
}

/// Opens the camera and starts its capture thread.
pub fn start(cfg: CameraConfig) -> Result<DeviceSource, CaptureError> {
    DeviceSource::start(CameraOpener(cfg))
}
