//! Headless runs: the show stepped by a [`Driver`], rendered offscreen, and
//! frames written as PNG.

use crate::io::driver::{Driver, Step};
use crate::{Error, Show};
use render::{Gpu, Offscreen};
use std::path::{Path, PathBuf};

/// Which frames a headless run writes, where, and how large.
#[derive(Clone, Debug)]
pub struct Output {
    /// Folder the PNG files go to (created).
    pub dir: PathBuf,
    /// Every this many frames (and the last).
    pub every: u32,
    /// Image size [px].
    pub size: (u32, u32),
}

/// What a headless run wrote.
#[derive(Clone, Debug, Default)]
pub struct Written {
    /// The frames' files, in order.
    pub paths: Vec<PathBuf>,
    /// Bytes the drawing of those frames wrote to the device (instances,
    /// the view's constants, pictures and their triangles; not the frames'
    /// readback).
    pub drawing_bytes: u64,
}

/// Runs up to `frames` frames as `driver` says and writes every
/// `out.every`-th frame (and the last) to `out.dir` as `frame_NNNNN.png`.
pub fn run(
    show: &mut Show,
    driver: &mut Driver,
    frames: u64,
    out: &Output,
) -> Result<Written, Error> {
    let dir = &out.dir;
    std::fs::create_dir_all(dir).map_err(|source| Error::File {
        path: dir.clone(),
        source,
    })?;
    let gpu = Gpu::headless_with_limits(&crate::show::gpu_solver::solver_limits)?;
    log::info!("headless rendering on {}", gpu.adapter_name());
    show.share_device(&gpu);
    let mut pipeline = Offscreen::pipeline(&gpu);
    let target = Offscreen::try_new(&gpu, out.size.0, out.size.1).map_err(Error::ImageSize)?;
    let mut written = Vec::new();
    let every = u64::from(out.every.max(1));
    for f in 1..=frames {
        if crate::quit_requested() {
            log::info!("quit requested after {} frames", f - 1);
            break;
        }
        let more = driver.step(show)? == Step::Stepped;
        if !more {
            log::info!("the recording ends after {} frames", f - 1);
        }
        if f % every == 0 || f == frames || !more {
            let tank = [show.config().sph.tank.width, show.config().sph.tank.height];
            show.set_pictures(&gpu, &mut pipeline);
            let img =
                target.render(&gpu, &mut pipeline, tank, &show.config().view, show.drawn())?;
            written.push(save(&img, dir, f)?);
        }
        if !more {
            break;
        }
    }
    Ok(Written {
        paths: written,
        drawing_bytes: pipeline.bytes_written(),
    })
}

fn save(img: &image::RgbaImage, dir: &Path, frame: u64) -> Result<PathBuf, Error> {
    let path = dir.join(format!("frame_{frame:05}.png"));
    match img.save(&path) {
        Ok(()) => Ok(path),
        Err(source) => Err(Error::Image { path, source }),
    }
}
