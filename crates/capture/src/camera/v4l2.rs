//! Cameras on Linux through Video4Linux2, by its ioctls in plain Rust (the
//! `linuxvideo` crate): no system library and no libclang to build it. A
//! camera is a `/dev/videoN` node (index N) that can capture video; it
//! streams through memory-mapped buffers in MJPEG or YUYV, decoded here.

use super::request::{CameraConfig, CameraListing, Mode, nearest, sort_for_listing};
use crate::decode::Encoding;
use crate::device::{Device, DeviceSource, Opener};
use crate::{CaptureError, Frame};
use linuxvideo::format::{FrameIntervals, FrameSizes, PixFormat, PixelFormat};
use linuxvideo::stream::ReadStream;
use linuxvideo::{BufType, CapabilityFlags, Fract};
use std::path::{Path, PathBuf};

/// A camera that sends nothing for this long [s] is taken as lost and
/// reopened: a stalled USB camera rarely recovers on its own.
const STALL_S: i64 = 3;

/// The encoding of a V4L2 pixel format, where it is one decoded here.
fn encoding(format: PixelFormat) -> Option<Encoding> {
    if format == PixelFormat::MJPG || format == PixelFormat::JPEG {
        Some(Encoding::Mjpeg)
    } else if format == PixelFormat::YUYV {
        Some(Encoding::Yuyv)
    } else {
        None
    }
}

fn fourcc(encoding: Encoding) -> PixelFormat {
    match encoding {
        Encoding::Mjpeg => PixelFormat::MJPG,
        Encoding::Yuyv => PixelFormat::YUYV,
    }
}

/// Frames a second of a frame interval (seconds a frame); 0 where unknown.
fn fps(interval: &Fract) -> u32 {
    if interval.numerator() == 0 {
        0
    } else {
        (interval.denominator() as f64 / interval.numerator() as f64).round() as u32
    }
}

fn failed(path: &Path, what: &str, e: std::io::Error) -> CaptureError {
    CaptureError::Camera(format!("{}: {what}: {e}", path.display()))
}

/// The `/dev/videoN` nodes, in the order of N.
fn nodes() -> Vec<(u32, PathBuf)> {
    let Ok(dir) = std::fs::read_dir("/dev") else {
        return Vec::new();
    };
    let mut nodes: Vec<(u32, PathBuf)> = dir
        .filter_map(|entry| {
            let entry = entry.ok()?;
            let n = entry
                .file_name()
                .to_str()?
                .strip_prefix("video")?
                .parse()
                .ok()?;
            Some((n, entry.path()))
        })
        .collect();
    nodes.sort();
    nodes
}

/// The node opened and its name; `None` when it does not capture video
/// (such as a UVC camera's metadata node).
fn open_node(path: &Path) -> Result<Option<(linuxvideo::Device, String)>, CaptureError> {
    let device = linuxvideo::Device::open(path).map_err(|e| failed(path, "cannot open", e))?;
    let caps = device
        .capabilities()
        .map_err(|e| failed(path, "cannot ask what it is", e))?;
    let captures = caps
        .device_capabilities()
        .contains(CapabilityFlags::VIDEO_CAPTURE);
    Ok(captures.then(|| (device, caps.card().to_string())))
}

/// Every mode the device offers in an encoding decoded here.
fn modes(device: &linuxvideo::Device) -> std::io::Result<Vec<Mode>> {
    let mut modes = Vec::new();
    for desc in device.formats(BufType::VIDEO_CAPTURE) {
        let format = desc?.pixel_format();
        let Some(encoding) = encoding(format) else {
            continue;
        };
        let sizes = match device.frame_sizes(format)? {
            FrameSizes::Discrete(sizes) => sizes.iter().map(|s| (s.width(), s.height())).collect(),
            FrameSizes::Stepwise(s) | FrameSizes::Continuous(s) => vec![
                (s.min_width(), s.min_height()),
                (s.max_width(), s.max_height()),
            ],
        };
        for (width, height) in sizes {
            let rates = match device.frame_intervals(format, width, height) {
                Ok(FrameIntervals::Discrete(list)) => list.iter().map(|i| fps(i.fract())).collect(),
                // The shortest interval is the highest rate.
                Ok(range) => vec![fps(&range.min()), fps(&range.max())],
                Err(_) => vec![0],
            };
            for fps in rates {
                let mode = Mode {
                    width,
                    height,
                    encoding,
                    fps,
                };
                if !modes.contains(&mode) {
                    modes.push(mode);
                }
            }
        }
    }
    Ok(modes)
}

/// The cameras the system offers, with their formats (each node is opened
/// briefly to ask; nodes that do not capture video, such as a UVC camera's
/// metadata node, are left out).
pub fn list() -> Result<Vec<CameraListing>, CaptureError> {
    Ok(nodes()
        .into_iter()
        .filter_map(|(index, path)| {
            let (device, name) = match open_node(&path) {
                Ok(found) => found?,
                Err(e) => return Some(unreadable(index, &path, e)),
            };
            let formats = modes(&device)
                .map(|mut modes| {
                    sort_for_listing(&mut modes);
                    modes.iter().map(Mode::to_string).collect()
                })
                .map_err(|e| failed(&path, "cannot read its formats", e));
            Some(CameraListing {
                index: index.to_string(),
                name,
                formats,
            })
        })
        .collect())
}

/// A node that could not be opened, listed with why (held by another
/// program, or no permission: the user is not in the `video` group).
fn unreadable(index: u32, path: &Path, e: CaptureError) -> CameraListing {
    CameraListing {
        index: index.to_string(),
        name: path.display().to_string(),
        formats: Err(e),
    }
}

/// The node `cfg` names: `/dev/video<index>`, or the first camera whose
/// name contains `cfg.name`.
fn find(cfg: &CameraConfig) -> Result<(PathBuf, linuxvideo::Device, String), CaptureError> {
    match &cfg.name {
        None => {
            let path = PathBuf::from(format!("/dev/video{}", cfg.index));
            if !path.exists() {
                return Err(CaptureError::Camera(format!("no {}", path.display())));
            }
            match open_node(&path)? {
                Some((device, name)) => Ok((path, device, name)),
                None => Err(CaptureError::Camera(format!(
                    "{} does not capture video",
                    path.display()
                ))),
            }
        }
        Some(want) => nodes()
            .into_iter()
            .find_map(|(_, path)| {
                let (device, name) = open_node(&path).ok()??;
                name.contains(want.as_str()).then_some((path, device, name))
            })
            .ok_or_else(|| CaptureError::Camera(format!("no camera named like {want:?}"))),
    }
}

/// Opens the camera `CameraConfig` names, at the nearest mode it offers.
#[derive(Clone, Debug)]
struct CameraOpener(CameraConfig);

impl Opener for CameraOpener {
    type Device = Camera;

    fn open(&mut self) -> Result<(String, Camera), CaptureError> {
        let cfg = &self.0;
        let (path, device, name) = find(cfg)?;
        let offered = modes(&device).map_err(|e| failed(&path, "cannot read its formats", e))?;
        let mode = nearest(&offered, cfg.width, cfg.height, cfg.fps).ok_or_else(|| {
            CaptureError::Camera(format!(
                "{} ({name}) offers neither MJPEG nor YUYV",
                path.display()
            ))
        })?;
        let capture = device
            .video_capture(PixFormat::new(
                mode.width,
                mode.height,
                fourcc(mode.encoding),
            ))
            .map_err(|e| failed(&path, &format!("cannot set {mode}"), e))?;
        let got = capture.format();
        let (width, height, stride) = (got.width(), got.height(), got.bytes_per_line() as usize);
        let encoding = encoding(got.pixel_format()).ok_or_else(|| {
            CaptureError::Camera(format!(
                "{}: the driver chose {}, which is not decoded here",
                path.display(),
                got.pixel_format()
            ))
        })?;
        // A driver that cannot set the rate keeps its own: not fatal.
        let rate = match mode.fps {
            0 => 0,
            f => capture
                .set_frame_interval(Fract::new(1, f))
                .map(|i| fps(&i))
                .unwrap_or(0),
        };
        let stream = capture
            .into_stream()
            .map_err(|e| failed(&path, "cannot start streaming", e))?;
        let chose = Mode {
            width,
            height,
            encoding,
            fps: rate,
        };
        log::warn!(
            "camera {name} ({}): {chose} (asked {}x{} at {} fps; the nearest it offers)",
            path.display(),
            cfg.width,
            cfg.height,
            cfg.fps
        );
        let camera = Camera {
            path,
            stream,
            mode: chose,
            stride,
        };
        Ok((format!("camera {name}"), camera))
    }
}

/// A streaming V4L2 camera.
pub struct Camera {
    path: PathBuf,
    stream: ReadStream,
    mode: Mode,
    /// Bytes from one row to the next (YUYV).
    stride: usize,
}

impl std::fmt::Debug for Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Camera")
            .field("path", &self.path)
            .field("mode", &self.mode)
            .finish()
    }
}

impl Device for Camera {
    fn frame(&mut self) -> Result<Frame, CaptureError> {
        // Wait for a buffer, but not for ever: a camera that stopped
        // sending is reported and reopened.
        let timeout = rustix::event::Timespec {
            tv_sec: STALL_S,
            tv_nsec: 0,
        };
        loop {
            let mut fds = [rustix::event::PollFd::new(
                &self.stream,
                rustix::event::PollFlags::IN,
            )];
            match rustix::event::poll(&mut fds, Some(&timeout)) {
                Ok(0) => {
                    return Err(CaptureError::Camera(format!(
                        "{}: no frame for {STALL_S} s",
                        self.path.display()
                    )));
                }
                Ok(_) => break,
                Err(rustix::io::Errno::INTR) => continue,
                Err(e) => return Err(failed(&self.path, "lost", e.into())),
            }
        }
        let Mode {
            width,
            height,
            encoding,
            ..
        } = self.mode;
        let stride = self.stride;
        self.stream
            .dequeue(|buffer| {
                Ok(if buffer.is_error() {
                    Err(CaptureError::BadFrame(format!(
                        "{encoding} frame {width}x{height}: the driver marked it damaged"
                    )))
                } else {
                    encoding.decode(&buffer, width, height, stride)
                })
            })
            .map_err(|e| failed(&self.path, "lost", e))?
    }
}

/// Opens the camera `cfg` names at the nearest mode it offers and starts
/// its capture thread.
pub fn start(cfg: CameraConfig) -> Result<DeviceSource, CaptureError> {
    DeviceSource::start(CameraOpener(cfg))
}
