//! Settles a full tank at the default parameters and reports how much the
//! fluid compresses: mean density error, surface height against the height
//! the same particles fill at rest, and the frame cost.
//!
//! `cargo run --release -p sph-core --example settle [particles] [seconds]`

use sph_core::{Params, Solver, scenario};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(50_000, |a| a.parse().expect("particle count"));
    let seconds: f32 = args.next().map_or(10.0, |a| a.parse().expect("seconds"));
    let mut params = Params::default();
    if let Ok(cfg) = std::env::var("PARAMS") {
        params = toml::from_str(&cfg).expect("PARAMS must be TOML of sph_core::Params");
    }
    let mut particles = scenario::settled_tank_with(&mut params, n);
    let mut solver = Solver::new();
    let frames = (seconds * 60.0) as usize;
    let start = Instant::now();
    let mut substeps = 0;
    for f in 0..frames {
        let r = solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        substeps += r.substeps;
        if f % 60 == 59 {
            let ke = particles.kinetic_energy(params.particle_mass());
            println!(
                "t={:5.2}s substeps/frame={} capped={} ke={ke:.4e}",
                (f + 1) as f32 / 60.0,
                r.substeps,
                r.capped
            );
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let s = params.particle_spacing;
    let rest_height = n as f32 * s * s / params.tank.width;
    let mean_rho = particles.density.iter().map(|&d| d as f64).sum::<f64>() / n as f64;
    // Surface: the mean height of the top particle in each column of width s.
    let cols = (params.tank.width / s).ceil() as usize;
    let mut top = vec![0.0f32; cols];
    for p in &particles.pos {
        let c = ((p.x / s) as usize).min(cols - 1);
        top[c] = top[c].max(p.y);
    }
    let surface = top.iter().sum::<f32>() / cols as f32 + 0.5 * s;
    println!(
        "particles={n} tank={}x{} m mean_density_error={:+.2}% surface={surface:.4} m rest_height={rest_height:.4} m \
         surface_error={:+.2}% frames={frames} substeps={substeps} frame_ms={:.2} particle_substeps_per_s={:.3e}",
        params.tank.width,
        params.tank.height,
        (mean_rho / params.rest_density as f64 - 1.0) * 100.0,
        (surface / rest_height - 1.0) * 100.0,
        wall * 1e3 / frames as f64,
        n as f64 * substeps as f64 / wall,
    );
    println!("{}", solver.counters);
    if std::env::var_os("PROFILE").is_some() {
        let bands = 12;
        let mut sum = vec![(0.0f64, 0usize); bands];
        for (p, &d) in particles.pos.iter().zip(&particles.density) {
            let b = ((p.y / surface * bands as f32) as usize).min(bands - 1);
            sum[b].0 += d as f64;
            sum[b].1 += 1;
        }
        for (b, (s, c)) in sum.iter().enumerate() {
            let depth = surface * (1.0 - (b as f32 + 0.5) / bands as f32);
            let hydro =
                params.rest_density * (1.0 + -params.gravity.y * depth / params.pressure_stiffness);
            println!(
                "depth {depth:.3} m: density {:.1} (hydrostatic {hydro:.1}) n={c}",
                s / *c.max(&1) as f64
            );
        }
    }
}
