//! Rutsubo, the app: an index of its rooms. `main.rs` is only the command
//! line. Dependencies point one way: `run` -> `io` -> `show` -> `config`.
//!
//! - [`show`]: the deterministic core, one frame of the exhibition (the tank,
//!   the spawn policy, placement, touch, the pictures, the view, the journal,
//!   the link to the capture thread).
//! - [`config`]: the configuration's types, the file, `--set`, the reference
//!   text and the file watch.
//! - [`io`]: what goes in and out of a running show: OSC, record/replay, the
//!   driver that feeds both to a show each frame, the frame source.
//! - [`run`]: the runners: window and panel, headless render, soak,
//!   `simulate`.

pub mod config;
pub mod error;
pub mod io;
pub mod quit;
pub mod run;
pub mod show;

pub use config::{Config, Mode, ShadowStyle, ShowParams, SpawnPolicy, TouchParams};
pub use error::Error;
pub use quit::{quit_requested, request_quit};
pub use show::Show;
pub use show::capture_link::CaptureMode;
