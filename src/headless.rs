//! Headless runs: the real loop, rendered offscreen, frames written as PNG.

use crate::Show;
use render::{Gpu, Offscreen};
use std::path::Path;

/// Runs `frames` frames at a fake 60 fps clock and writes every `every`-th
/// frame to `out` as `frame_NNNNN.png`. Returns the paths written.
pub fn run(
    show: &mut Show,
    frames: u32,
    every: u32,
    out: &Path,
    size: (u32, u32),
    mut osc: Option<&mut crate::osc::Listener>,
) -> Result<Vec<std::path::PathBuf>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let gpu = Gpu::headless().map_err(|e| e.to_string())?;
    log::info!("headless rendering on {}", gpu.adapter_name());
    let mut pipeline = Offscreen::pipeline(&gpu);
    let target = Offscreen::try_new(&gpu, size.0, size.1).map_err(|e| format!("--size: {e}"))?;
    let mut written = Vec::new();
    let tank = [show.config().sph.tank.width, show.config().sph.tank.height];
    for f in 0..frames {
        if crate::quit_requested() {
            log::info!("quit requested after {f} frames");
            break;
        }
        // A fake clock at the display rate: the show's reset rule measures
        // the loop, not this machine's speed.
        if let Some(osc) = osc.as_deref_mut() {
            osc.poll(show);
        }
        show.frame(f as f64 / 60.0);
        if (f + 1) % every.max(1) == 0 || f + 1 == frames {
            let img = target
                .render(
                    &gpu,
                    &mut pipeline,
                    tank,
                    &show.config().view,
                    show.instances(),
                )
                .map_err(|e| e.to_string())?;
            let path = out.join(format!("frame_{:05}.png", f + 1));
            img.save(&path)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            written.push(path);
        }
    }
    Ok(written)
}
