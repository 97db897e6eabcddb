//! Rutsubo, the app: configuration, the frame-step loop, the headless and
//! windowed runners, and the `simulate` command. `main.rs` is only the CLI.

pub mod capture_link;
pub mod config;
pub mod config_file;
pub mod driver;
pub mod frame;
pub mod headless;
pub mod journal;
pub mod osc;
pub mod panel;
pub mod panic;
pub mod placement;
pub mod policy;
pub mod record;
pub mod reference;
pub mod simulate;
pub mod soak;
pub mod tank;
pub mod touch;
pub mod view;
pub mod window;

pub use capture_link::CaptureMode;
pub use config::{Config, Mode, ShadowStyle, ShowParams, SpawnPolicy, TouchParams};
pub use frame::Show;

static QUIT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Asks every running loop (window, headless, soak, simulate) to finish its
/// frame and exit cleanly: what Ctrl-C does. A second request, when the first
/// was not heard, exits at once with code 130.
pub fn request_quit() {
    if QUIT.swap(true, std::sync::atomic::Ordering::Relaxed) {
        eprintln!("rutsubo: interrupted twice; exiting now");
        std::process::exit(130);
    }
}

/// Whether [`request_quit`] was called.
pub fn quit_requested() -> bool {
    QUIT.load(std::sync::atomic::Ordering::Relaxed)
}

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
    pub fn parse(spec: &str, size: (u32, u32), fps: u32) -> Result<Self, String> {
        let rest = spec.strip_prefix("camera").unwrap_or(spec);
        let (index, name) = match rest.strip_prefix(':') {
            Some("") => {
                return Err(format!(
                    "--source {spec}: expected camera, camera:N or camera:NAME"
                ));
            }
            Some(n) => match n.parse() {
                Ok(i) => (i, None),
                Err(_) => (0, Some(n.to_string())),
            },
            None if rest.is_empty() => (0, None),
            None => {
                return Err(format!(
                    "--source {spec}: expected camera, camera:N or camera:NAME"
                ));
            }
        };
        if !(1..=8192).contains(&size.0) || !(1..=8192).contains(&size.1) {
            return Err(format!(
                "--camera-size {}x{}: each side must lie in 1..=8192",
                size.0, size.1
            ));
        }
        if !(1..=240).contains(&fps) {
            return Err(format!("--camera-fps {fps}: must lie in 1..=240"));
        }
        Ok(Self {
            index,
            name,
            size,
            fps,
        })
    }
}

/// The frame source named on the command line: `demo`, `camera[:N|:NAME]`,
/// or a folder / GIF of frames. Falls back to the demo when a camera cannot
/// be had, and says so.
pub fn open_source(
    spec: &str,
    fps: f64,
    camera: (u32, u32, u32),
) -> Result<(Box<dyn capture::FrameSource>, bool), String> {
    let demo = || Box::new(capture::DemoSource::default()) as Box<dyn capture::FrameSource>;
    if spec == "demo" {
        return Ok((demo(), false));
    }
    if spec.starts_with("camera") {
        let request = CameraRequest::parse(spec, (camera.0, camera.1), camera.2)?;
        return Ok(open_camera(&request).unwrap_or_else(|why| {
            log::warn!("{why}: running on the built-in demo source");
            (demo(), false)
        }));
    }
    let seq =
        capture::ImageSequence::open(std::path::Path::new(spec), fps).map_err(|e| e.to_string())?;
    Ok((Box::new(seq), true))
}

#[cfg(feature = "camera")]
fn open_camera(r: &CameraRequest) -> Result<(Box<dyn capture::FrameSource>, bool), String> {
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
        .map_err(|e| format!("camera {which} unavailable ({e})"))
}

#[cfg(not(feature = "camera"))]
fn open_camera(_r: &CameraRequest) -> Result<(Box<dyn capture::FrameSource>, bool), String> {
    Err(NO_CAMERA.into())
}

#[cfg(not(feature = "camera"))]
const NO_CAMERA: &str = "this build has no camera support (build with --features camera)";

/// `rutsubo list-cameras`: each camera with its index, name and formats.
#[cfg(feature = "camera")]
pub fn list_cameras() -> Result<String, String> {
    use std::fmt::Write;
    let cameras = capture::camera::list().map_err(|e| format!("cannot list cameras: {e}"))?;
    if cameras.is_empty() {
        return Ok("no cameras found\n".into());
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

/// `rutsubo list-cameras` in a build without cameras: says so.
#[cfg(not(feature = "camera"))]
pub fn list_cameras() -> Result<String, String> {
    Err(NO_CAMERA.into())
}
