//! The renderer: the particles in the style the view names (unshaded
//! hexagons as in paper section 3, a continuous liquid, or the liquid with
//! visitors' pictures on their jelly bodies), from the frame's instances,
//! onto a window surface or an offscreen texture that can be read back as an
//! RGBA image.
//!
//! The renderer knows nothing of SPH: it takes positions, radii and colours
//! in tank coordinates, some positions perhaps from a buffer the simulation
//! left on the same device ([`Instances`]). A style ([`DrawStyle`], declared once in `style.rs`)
//! is a set of layers [`ParticlePipeline`] draws from the same instances.

mod buffers;
mod gpu;
mod instances;
mod liquid;
mod offscreen;
mod pictures;
mod pipeline;
mod style;
mod text;
mod ui;
mod window;

pub use gpu::{ErrorListener, Gpu, RenderError, Wanted};
pub use instances::{DevicePositions, Instances};
pub use offscreen::{Offscreen, READBACK_PATIENCE};
pub use pictures::{PictureMesh, PictureSlot};
pub use pipeline::{ParticleInstance, ParticlePipeline, ViewStyle};
pub use style::{DrawStyle, Layers};
pub use text::{TextOverlay, TextRect, layout as layout_text};
pub use ui::{UiFrame, UiLayer};
pub use window::{WindowTarget, pick_format};

/// Environment variable that turns a missing adapter from a skipped test into
/// a failure (set by CI).
pub const REQUIRE_GPU_ENV: &str = "RUTSUBO_REQUIRE_GPU";
