//! The frame source the command line names: the demo, a camera (with its
//! `--source camera[:N|:NAME]` request), or a folder / GIF of frames; and
//! `list-cameras`.

use crate::Error;

/// Which camera `--source camera[:N|:NAME]` names, and the format
/// `--camera-size` and `--camera-fps` ask for.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraRequest {
    /// Device index, when no name is given.
    pub index: u32,
    /// Part of the device's name.
    pub name: Option<String>,
    /// Asked resolution (the nearest offered is used).
    pub size: (u32, u32),
    /// Asked frame rate.
    pub fps: u32,
}

impl CameraRequest {
    /// From the part of `--source` after `camera` (`""`, `":N"` or
    /// `":NAME"`).
    pub fn parse(spec: &str, size: (u32, u32), fps: u32) -> Result<Self, Error> {
        let bad_source = || Error::Arg {
            flag: "--source",
            value: spec.to_string(),
            reason: "expected camera, camera:N or camera:NAME",
        };
        let rest = spec.strip_prefix("camera").unwrap_or(spec);
        let (index, name) = match rest.strip_prefix(':') {
            Some("") => return Err(bad_source()),
            Some(n) => match n.parse() {
                Ok(i) => (i, None),
                Err(_) => (0, Some(n.to_string())),
            },
            None if rest.is_empty() => (0, None),
            None => return Err(bad_source()),
        };
        if !(1..=8192).contains(&size.0) || !(1..=8192).contains(&size.1) {
            return Err(Error::Arg {
                flag: "--camera-size",
                value: format!("{}x{}", size.0, size.1),
                reason: "each side must lie in 1..=8192",
            });
        }
        if !(1..=240).contains(&fps) {
            return Err(Error::Arg {
                flag: "--camera-fps",
                value: fps.to_string(),
                reason: "must lie in 1..=240",
            });
        }
        Ok(Self {
            index,
            name,
            size,
            fps,
        })
    }
}

/// A frame source as the command line names it (`--source`). Each kind is
/// declared here once: its spelling in [`Self::parse`] and its opening in
/// [`Self::open`], both exhaustive, so a new kind does not compile until
/// both know it. The source itself is a [`capture::FrameSource`] in the
/// capture crate, a file of its own.
#[derive(Clone, Debug, PartialEq)]
pub enum SourceSpec {
    /// `demo`: the built-in drawn visitors.
    Demo,
    /// `camera`, `camera:N` or `camera:NAME`.
    Camera(CameraRequest),
    /// Anything else: a folder of `.png`/`.jpg` frames or a `.gif`.
    Files(std::path::PathBuf),
}

impl SourceSpec {
    /// What `--source` takes, for its help.
    pub const HELP: &str =
        "`camera`, `camera:N`, `camera:NAME`, `demo`, or a folder / GIF of frames";

    /// The source `spec` names; a camera asked for in `camera` (width,
    /// height, frames a second).
    pub fn parse(spec: &str, camera: (u32, u32, u32)) -> Result<Self, Error> {
        if spec == "demo" {
            Ok(Self::Demo)
        } else if spec.starts_with("camera") {
            CameraRequest::parse(spec, (camera.0, camera.1), camera.2).map(Self::Camera)
        } else {
            Ok(Self::Files(spec.into()))
        }
    }

    /// Opens it, frames of a sequence played at `fps`; whether it is live
    /// (a camera or files, not the demo). A camera that cannot be had falls
    /// back to the demo, and says so.
    pub fn open(&self, fps: f64) -> Result<(Box<dyn capture::FrameSource>, bool), Error> {
        let demo = || Box::new(capture::DemoSource::default()) as Box<dyn capture::FrameSource>;
        match self {
            Self::Demo => Ok((demo(), false)),
            Self::Camera(request) => Ok(open_camera(request).unwrap_or_else(|why| {
                log::warn!("{why}: running on the built-in demo source");
                (demo(), false)
            })),
            Self::Files(path) => {
                let seq = capture::ImageSequence::open(path, fps)?;
                Ok((Box::new(seq), true))
            }
        }
    }
}

/// The frame source named on the command line ([`SourceSpec`]), opened.
pub fn open_source(
    spec: &str,
    fps: f64,
    camera: (u32, u32, u32),
) -> Result<(Box<dyn capture::FrameSource>, bool), Error> {
    SourceSpec::parse(spec, camera)?.open(fps)
}

fn open_camera(r: &CameraRequest) -> Result<(Box<dyn capture::FrameSource>, bool), Error> {
    if capture::camera::BACKEND.is_none() {
        return Err(Error::NoCameraSupport);
    }
    let cfg = capture::camera::CameraConfig {
        index: r.index,
        name: r.name.clone(),
        width: r.size.0,
        height: r.size.1,
        fps: r.fps,
    };
    let which = r.name.clone().unwrap_or_else(|| r.index.to_string());
    capture::camera::start(cfg)
        .map(|c| (Box::new(c) as Box<dyn capture::FrameSource>, true))
        .map_err(|source| Error::Camera { which, source })
}

/// `rutsubo list-cameras`: each camera with its index, name and formats.
pub fn list_cameras() -> Result<String, Error> {
    use std::fmt::Write;
    if capture::camera::BACKEND.is_none() {
        return Err(Error::NoCameraSupport);
    }
    let cameras = capture::camera::list().map_err(Error::CameraList)?;
    if cameras.is_empty() {
        return Ok(format!(
            "no cameras found ({})\n",
            capture::camera::BACKEND.unwrap_or("no backend")
        ));
    }
    let mut out = String::new();
    for c in cameras {
        let _ = writeln!(out, "camera:{}  {}", c.index, c.name);
        match c.formats {
            Ok(f) => {
                for f in f {
                    let _ = writeln!(out, "    {f}");
                }
            }
            Err(e) => {
                let _ = writeln!(out, "    (formats unreadable: {e})");
            }
        }
    }
    Ok(out)
}
