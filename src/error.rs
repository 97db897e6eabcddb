//! The app's one error type: each variant names what failed (a file with
//! its path, a command-line flag with its value, a recording with its frame,
//! the graphics device, the window, a camera, the configuration) and keeps
//! the library's error beneath it as its source. `main` prints it once.

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::config::ConfigError;

/// What stopped a run of the app before or while it ran.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder that could not be made, read or written.
    #[error("{}: {source}", .path.display())]
    File {
        /// The file or folder.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// An image that could not be written.
    #[error("{}: {source}", .path.display())]
    Image {
        /// The image file.
        path: PathBuf,
        /// What the encoder or the system said.
        #[source]
        source: image::ImageError,
    },
    /// A command-line value the flag cannot take.
    #[error("{flag} {value}: {reason}")]
    Arg {
        /// The flag, e.g. `--size`.
        flag: &'static str,
        /// The value given.
        value: String,
        /// What the value must be.
        reason: &'static str,
    },
    /// The configuration: its file, a `--set`, or a value out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Parameters the solver cannot take (a scenario's).
    #[error(transparent)]
    Params(#[from] sph_core::ParamError),
    /// The vector path asked for (`RUTSUBO_SIMD`).
    #[error(transparent)]
    Simd(#[from] sph_core::simd::SimdError),
    /// The graphics device: none found, or it failed to draw or read back.
    #[error(transparent)]
    Gpu(#[from] render::RenderError),
    /// An image size (`--size`) the graphics device cannot hold.
    #[error("--size: {0}")]
    ImageSize(#[source] render::RenderError),
    /// No graphics device, where one is required ([`render::REQUIRE_GPU_ENV`]).
    #[error("{env} is set but: {0}", env = render::REQUIRE_GPU_ENV)]
    GpuRequired(#[source] render::RenderError),
    /// No display to open a window on.
    #[error(
        "cannot open a window ({0}); with no display, use `rutsubo render --frames N --out DIR`"
    )]
    NoDisplay(#[source] winit::error::EventLoopError),
    /// The window could not be made.
    #[error("cannot open the window: {0}")]
    Window(#[source] winit::error::OsError),
    /// The window's surface or graphics device could not be made.
    #[error("cannot open the window: {0}")]
    WindowSurface(#[source] render::RenderError),
    /// The window's event loop ended with an error.
    #[error("the window's event loop failed: {0}")]
    EventLoop(#[source] winit::error::EventLoopError),
    /// A recording that cannot be started (`--record DIR`).
    #[error("--record {}: {source}", .dir.display())]
    Record {
        /// The recording's folder.
        dir: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A recording that cannot be played on: its file, and the frame where
    /// it is broken (none: at its start).
    #[error("recording {}: {}{source}", .path.display(), at_frame(*.frame))]
    Replay {
        /// The recording's `show.rec`.
        path: PathBuf,
        /// The frame that could not be read.
        frame: Option<u64>,
        /// Why (a read error, or data that is no recording).
        #[source]
        source: std::io::Error,
    },
    /// A recording whose configuration cannot be read.
    #[error("recording {}: {source}", .dir.display())]
    ReplayConfig {
        /// The recording's folder.
        dir: PathBuf,
        /// What is wrong with its `config.toml`.
        #[source]
        source: ConfigError,
    },
    /// Frames from a folder or a GIF that cannot be had.
    #[error(transparent)]
    Capture(#[from] capture::CaptureError),
    /// A camera that could not be opened.
    #[error("camera {which} unavailable ({source})")]
    Camera {
        /// Its index or the part of its name asked for.
        which: String,
        /// What capture said.
        #[source]
        source: capture::CaptureError,
    },
    /// The cameras could not be listed.
    #[error("cannot list cameras: {0}")]
    CameraList(#[source] capture::CaptureError),
    /// A camera asked of a build for a platform without a camera backend
    /// (Linux, macOS and Windows have one).
    #[error("this build has no camera backend for this platform")]
    NoCameraSupport,
    /// The OSC listener could not be started (`--osc`).
    #[error("--osc {addr}: {source}")]
    Osc {
        /// The address it was to listen on.
        addr: SocketAddr,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The OSC sender could not be started (`--osc-out`).
    #[error("--osc-out {addr}: {source}")]
    OscOut {
        /// The address it was to send to.
        addr: SocketAddr,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The soak's checks failed (`rutsubo soak`).
    #[error("soak failed: {}", .0.join("; "))]
    Soak(Vec<String>),
}

/// `frame N: ` where a frame is named.
fn at_frame(frame: Option<u64>) -> String {
    frame.map_or_else(String::new, |f| format!("frame {f}: "))
}

/// `error`, then each source in its chain that its text does not already
/// hold: the line `main` prints.
pub fn report(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(s) = source {
        let more = s.to_string();
        if !text.contains(&more) {
            text = format!("{text}: {more}");
        }
        source = s.source();
    }
    text
}
