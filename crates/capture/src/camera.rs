//! A live camera through nokhwa, captured on its own thread. The caller only
//! ever sees the newest frame; a camera that errors or disappears is
//! reported, its last frame kept, and reopened every second.

use crate::decode::{Packed, mjpeg_to_rgb, packed_to_rgb, yuyv_to_rgb};
use crate::{CaptureError, Frame, FrameSource};
use nokhwa::Buffer;
use nokhwa::pixel_format::RgbFormat;
use nokhwa::utils::{
    CameraFormat, CameraIndex, FrameFormat, RequestedFormat, RequestedFormatType, Resolution,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// Which camera and how.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraConfig {
    /// Device index (0 = first) ...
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

#[derive(Default)]
struct Shared {
    latest: Option<(u64, Frame)>,
    error: Option<String>,
}

/// A camera running on its own thread.
pub struct CameraSource {
    name: String,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    seen: u64,
    reported: Option<String>,
}

impl std::fmt::Debug for CameraSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CameraSource")
            .field("name", &self.name)
            .finish()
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

/// A camera the system offers.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraListing {
    /// Its index (what `--source camera:N` takes).
    pub index: String,
    /// Its name (what `--source camera:NAME` matches).
    pub name: String,
    /// The formats it offers, or why they could not be read.
    pub formats: Result<Vec<String>, String>,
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
            .map_err(|e| e.to_string());
            CameraListing {
                index: info.index().to_string(),
                name: info.human_name(),
                formats,
            }
        })
        .collect())
}

impl CameraSource {
    /// Opens the camera (an error if it cannot be opened now) and starts
    /// the capture thread, which reopens it after failures.
    pub fn start(cfg: CameraConfig) -> Result<Self, CaptureError> {
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, st) = (shared.clone(), stop.clone());
        // nokhwa's camera is not `Send`: it is opened on the thread that uses it.
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("camera".into())
            .spawn(move || match open(&cfg) {
                Ok(cam) => {
                    let _ = tx.send(Ok(cam.info().human_name()));
                    capture_loop(cam, cfg, s, st);
                }
                Err(e) => {
                    let _ = tx.send(Err(e));
                }
            })
            .map_err(|e| CaptureError::Camera(e.to_string()))?;
        let name = match rx.recv_timeout(Duration::from_secs(10)) {
            Ok(Ok(name)) => format!("camera {name}"),
            Ok(Err(e)) => return Err(e),
            Err(_) => {
                stop.store(true, Ordering::Relaxed);
                return Err(CaptureError::Camera(
                    "camera did not open within 10 s".into(),
                ));
            }
        };
        Ok(Self {
            name,
            shared,
            stop,
            thread: Some(thread),
            seen: 0,
            reported: None,
        })
    }
}

fn capture_loop(
    mut cam: nokhwa::Camera,
    cfg: CameraConfig,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
) {
    let mut seq = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let result = cam
            .frame()
            .map_err(|e| CaptureError::Camera(e.to_string()))
            .and_then(|b| buffer_to_frame(&b));
        match result {
            Ok(frame) => {
                seq += 1;
                let mut s = shared.lock().unwrap_or_else(|p| p.into_inner());
                s.latest = Some((seq, frame));
                s.error = None;
            }
            Err(e) => {
                shared.lock().unwrap_or_else(|p| p.into_inner()).error = Some(e.to_string());
                // A bad frame is followed by the next one at once; only a
                // device error waits and reopens the camera.
                if let Some(wait) = crate::retry_after(&e) {
                    std::thread::sleep(wait);
                    let _ = cam.stop_stream();
                    if let Ok(c) = open(&cfg) {
                        cam = c;
                    }
                }
            }
        }
    }
    let _ = cam.stop_stream();
}

impl FrameSource for CameraSource {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn frame_at(&mut self, _time: f64) -> Result<Option<Frame>, CaptureError> {
        let s = self.shared.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(e) = &s.error {
            if self.reported.as_ref() != Some(e) {
                self.reported = Some(e.clone());
                return Err(CaptureError::Camera(e.clone()));
            }
        } else {
            self.reported = None;
        }
        match &s.latest {
            Some((seq, frame)) if *seq > self.seen => {
                self.seen = *seq;
                Ok(Some(frame.clone()))
            }
            _ => Ok(None),
        }
    }
}

impl Drop for CameraSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
