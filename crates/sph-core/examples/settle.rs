//! Settles a tank of water and reports how much it compresses and how still
//! it gets: interior density from particle positions, surface height against
//! the height the same particles fill at rest, mean speed, frame cost.
//!
//! `cargo run --release -p sph-core --example settle [particles] [seconds] [depth]`
//! (`PARAMS` = TOML of `sph_core::Params` overrides the defaults; `depth` [m]
//! sets the water depth of a tank as wide as the default one.)

use sph_core::{Params, Solver, diagnostics, scenario};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(50_000, |a| a.parse().expect("particle count"));
    let seconds: f32 = args.next().map_or(10.0, |a| a.parse().expect("seconds"));
    let depth: Option<f32> = args.next().map(|a| a.parse().expect("depth [m]"));
    let mut params = Params::default();
    if let Ok(cfg) = std::env::var("PARAMS") {
        params = toml::from_str(&cfg).expect("PARAMS must be TOML of sph_core::Params");
    }
    let s = params.particle_spacing;
    if let Some(d) = depth {
        params.tank.width = n as f32 * s * s / d;
        params.tank.height = 1.5 * d;
    }
    let mut particles = scenario::settled_tank_with(&mut params, n);
    if let Ok(j) = std::env::var("JITTER") {
        // Start disordered: each particle moved by up to ±JITTER spacings.
        let j: f32 = j.parse().expect("JITTER in spacings");
        scenario::jitter(&mut particles, j * s, 1);
    }
    let n = particles.len();
    let mut solver = Solver::for_params(&params);
    let frames = (seconds * 60.0) as usize;
    let start = Instant::now();
    let mut substeps = 0;
    let mut last = Instant::now();
    for f in 0..frames {
        let r = solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        substeps += r.substeps;
        if f % 60 == 59 {
            let ke = particles.kinetic_energy(params.particle_mass());
            println!(
                "t={:5.2}s substeps/frame={} capped={} ke={ke:.4e} mean_speed={:.2e} m/s frame_ms={:.2}",
                (f + 1) as f32 / 60.0,
                r.substeps,
                r.capped,
                diagnostics::mean_speed(&particles),
                last.elapsed().as_secs_f64() * 1e3 / 60.0,
            );
            last = Instant::now();
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let rest_height = n as f32 * s * s / params.tank.width;
    let d = diagnostics::density_report(&particles, &params, 2.0 * params.support_radius);
    println!(
        "particles={n} tank={}x{} m interior_density_error={:+.2}% (max {:+.2}%, {} particles) surface={:.4} m \
         rest_height={rest_height:.4} m surface_error={:+.2}% frames={frames} substeps={substeps} frame_ms={:.2} \
         particle_substeps_per_s={:.3e}",
        params.tank.width,
        params.tank.height,
        d.interior_mean_error * 100.0,
        d.interior_max_error * 100.0,
        d.interior,
        d.surface,
        (d.surface / rest_height - 1.0) * 100.0,
        wall * 1e3 / frames as f64,
        n as f64 * substeps as f64 / wall,
    );
    println!("{}", solver.counters);
}
