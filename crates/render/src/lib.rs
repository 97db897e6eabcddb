//! The renderer: every particle an unshaded hexagon (paper section 3), all
//! of them in one instanced draw call, onto a window surface or an
//! offscreen texture that can be read back as an RGBA image.
//!
//! The renderer knows nothing of SPH: it takes positions, radii and colours
//! in tank coordinates. A second look (a smoothed surface, metaballs) would be
//! another pipeline beside [`ParticlePipeline`] drawing the same instances.

mod buffers;
mod gpu;
mod offscreen;
mod pipeline;
mod text;
mod ui;
mod window;

pub use gpu::{Gpu, RenderError};
pub use offscreen::Offscreen;
pub use pipeline::{ParticleInstance, ParticlePipeline, ViewStyle};
pub use text::{TextOverlay, TextRect, layout as layout_text};
pub use ui::{UiFrame, UiLayer};
pub use window::{WindowTarget, pick_format};

/// Environment variable that turns a missing adapter from a skipped test into
/// a failure (set by CI).
pub const REQUIRE_GPU_ENV: &str = "RUTSUBO_REQUIRE_GPU";
