//! Headless runs: the real loop, rendered offscreen, frames written as PNG.

use crate::Show;
use render::{Gpu, Offscreen};
use std::path::Path;

/// What drives a headless run, frame by frame.
#[derive(Debug)]
pub enum Driver<'a> {
    /// The live show at a fake 60 fps clock (capture inline), with remote
    /// control and a recording when asked for.
    Live {
        /// Remote control.
        osc: Option<&'a mut crate::osc::Listener>,
        /// The recording.
        recorder: Option<&'a mut crate::record::Recorder>,
    },
    /// A recording played back.
    Replay(&'a mut crate::record::Replay),
}

impl Driver<'_> {
    /// Steps frame `f`; false when there is nothing more to play.
    fn step(&mut self, show: &mut Show, f: u32) -> Result<bool, String> {
        match self {
            Driver::Live { osc, recorder } => {
                if let Some(osc) = osc.as_deref_mut() {
                    osc.poll(show);
                }
                // A fake clock at the display rate: the show's reset rule
                // measures the loop, not this machine's speed.
                let wall = f as f64 / 60.0;
                show.frame(wall);
                if let Some(r) = recorder.as_deref_mut() {
                    r.record(wall, show);
                }
                Ok(true)
            }
            Driver::Replay(replay) => replay.step(show),
        }
    }
}

/// Runs up to `frames` frames as `driver` says and writes every `every`-th
/// frame (and the last) to `out` as `frame_NNNNN.png`. Returns the paths
/// written.
pub fn run(
    show: &mut Show,
    frames: u32,
    every: u32,
    out: &Path,
    size: (u32, u32),
    mut driver: Driver<'_>,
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
        let more = driver.step(show, f)?;
        if !more {
            log::info!("the recording ends after {f} frames");
        }
        if (f + 1) % every.max(1) == 0 || f + 1 == frames || !more {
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
        if !more {
            break;
        }
    }
    Ok(written)
}
