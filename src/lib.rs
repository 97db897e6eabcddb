//! Rutsubo, the app: configuration, the frame-step loop, the headless and
//! windowed runners, and the `simulate` command. `main.rs` is only the CLI.

pub mod capture_link;
pub mod config;
pub mod frame;
pub mod headless;
pub mod journal;
pub mod osc;
pub mod panic;
pub mod placement;
pub mod policy;
pub mod record;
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

/// The frame source named on the command line: `demo`, `camera[:N]`, or a
/// folder / GIF of frames. Falls back to the demo when a camera cannot be had,
/// and says so.
pub fn open_source(spec: &str, fps: f64) -> Result<(Box<dyn capture::FrameSource>, bool), String> {
    let demo = || Box::new(capture::DemoSource::default()) as Box<dyn capture::FrameSource>;
    if spec == "demo" {
        return Ok((demo(), false));
    }
    if let Some(rest) = spec.strip_prefix("camera") {
        let index: u32 = match rest.strip_prefix(':') {
            Some(n) => n
                .parse()
                .map_err(|_| format!("--source {spec}: camera index must be a number"))?,
            None if rest.is_empty() => 0,
            None => return Err(format!("--source {spec}: expected camera or camera:N")),
        };
        return Ok(open_camera(index).unwrap_or_else(|why| {
            log::warn!("{why}: running on the built-in demo source");
            eprintln!("rutsubo: {why}: running on the built-in demo source");
            (demo(), false)
        }));
    }
    let seq =
        capture::ImageSequence::open(std::path::Path::new(spec), fps).map_err(|e| e.to_string())?;
    Ok((Box::new(seq), true))
}

#[cfg(feature = "camera")]
fn open_camera(index: u32) -> Result<(Box<dyn capture::FrameSource>, bool), String> {
    let cfg = capture::camera::CameraConfig {
        index,
        ..Default::default()
    };
    capture::camera::CameraSource::start(cfg)
        .map(|c| (Box::new(c) as Box<dyn capture::FrameSource>, true))
        .map_err(|e| format!("camera {index} unavailable ({e})"))
}

#[cfg(not(feature = "camera"))]
fn open_camera(_index: u32) -> Result<(Box<dyn capture::FrameSource>, bool), String> {
    Err("this build has no camera support (build with --features camera)".into())
}
