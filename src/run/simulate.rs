//! `rutsubo simulate`: a scenario without rendering, dumped as CSV.

use crate::{Config, Error};
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

/// Runs the configured scenario for `seconds`, dumping every `dump_every`
/// seconds (0 = only at the end) to `out/dump_NNNN.csv`. Returns the summary:
/// `wall_s` and the rates are the stepping's, `dump_s` the dumps' time.
pub fn run(config: &Config, seconds: f32, dump_every: f32, out: &Path) -> Result<String, Error> {
    std::fs::create_dir_all(out).map_err(|source| Error::File {
        path: out.to_path_buf(),
        source,
    })?;
    let mut params = config.sph;
    let mut particles = config.scenario.build(&mut params);
    params.validate()?;
    let mut solver = sph_core::Solver::for_params(&params);
    // A device's particles come back only for the dumps.
    solver.set_readback(sph_core::Readback::WhenAsked);
    let mut gpu = crate::show::gpu_solver::GpuSolvers::default();
    gpu.provide(&mut solver, &params, particles.len());
    if let Some(choice) = gpu.choice() {
        eprintln!("rutsubo: {choice}");
    }
    let dt = config.show.frame_dt;
    let frames = (seconds / dt).round().max(1.0) as u64;
    let every = if dump_every > 0.0 {
        ((dump_every / dt).round() as u64).max(1)
    } else {
        frames
    };
    let mut dumps = 0;
    // The solver's time alone: the dumps (shortest round-trip formatting
    // of every value) are timed apart, so the rate does not depend on how
    // often one asks for them.
    let (mut stepping, mut dumping) = (Duration::ZERO, Duration::ZERO);
    for f in 1..=frames {
        if crate::quit_requested() {
            log::info!("simulate: quit requested after {} frames", f - 1);
            break;
        }
        // A dump reads every particle's density and pressure: only the
        // frames that end in one bring them back from a device.
        let dumped = f % every == 0 || f == frames;
        solver.keep_density_and_pressure(dumped);
        let start = Instant::now();
        solver.step_frame(&mut particles, &params, dt);
        solver.apply_removals(&mut particles);
        stepping += start.elapsed();
        if dumped {
            let start = Instant::now();
            solver.settle(&mut particles);
            dump(&particles, &out.join(format!("dump_{dumps:04}.csv")))?;
            dumping += start.elapsed();
            dumps += 1;
        }
    }
    let wall = stepping.as_secs_f64();
    let c = &solver.counters;
    eprintln!("{c}");
    Ok(format!(
        "summary: particles={} frames={} substeps={} wall_s={wall:.3} dump_s={:.3} frames_per_s={:.2} particle_substeps_per_s={:.0} bus_bytes_per_frame={:.0} waits_per_frame={:.2}",
        particles.len(),
        c.frames,
        c.substeps,
        dumping.as_secs_f64(),
        c.frames as f64 / wall,
        c.particle_substeps as f64 / wall,
        c.bus_bytes as f64 / c.frames.max(1) as f64,
        c.device_waits as f64 / c.frames.max(1) as f64,
    ))
}

/// Runs a visitor scene for `seconds`, writing the body's length after each
/// frame to `out/lengths.csv` and, every `dump_every` seconds (0: never),
/// the particles as [`run`] dumps them; returns its summary.
pub fn visitor(
    config: &Config,
    scene: crate::show::visitor::VisitorScene,
    seconds: f32,
    dump_every: f32,
    out: &Path,
) -> Result<String, Error> {
    std::fs::create_dir_all(out).map_err(|source| Error::File {
        path: out.to_path_buf(),
        source,
    })?;
    let every = (dump_every / config.show.frame_dt).round() as usize;
    let mut failed = Ok(());
    let run = crate::show::visitor::run(config, scene, seconds, |f, tank| {
        if every > 0 && f % every == 0 && failed.is_ok() {
            failed = dump(
                tank.particles(),
                &out.join(format!("dump_{:04}.csv", f / every)),
            );
        }
    });
    failed?;
    let path = out.join("lengths.csv");
    let mut text = String::from("frame,length_m\n");
    for (f, h) in run.lengths.iter().enumerate() {
        text.push_str(&format!("{f},{h}\n"));
    }
    std::fs::write(&path, text).map_err(|source| Error::File { path, source })?;
    Ok(run.summary(scene))
}

fn dump(p: &sph_core::Particles, path: &Path) -> Result<(), Error> {
    let err = |source| Error::File {
        path: path.to_path_buf(),
        source,
    };
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).map_err(err)?);
    writeln!(w, "x,y,vx,vy,density,pressure").map_err(err)?;
    for i in 0..p.len() {
        let (x, v) = (p.pos()[i], p.vel()[i]);
        // Shortest round-trip formatting: byte-identical for identical bits.
        writeln!(
            w,
            "{},{},{},{},{},{}",
            x.x,
            x.y,
            v.x,
            v.y,
            p.density()[i],
            p.pressure()[i]
        )
        .map_err(err)?;
    }
    w.flush().map_err(err)
}
