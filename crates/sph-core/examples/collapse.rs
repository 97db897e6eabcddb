//! The common dam break (`scenario::collapse_box`): a 2 x 2 m block of water
//! released in a 4 x 4 m box at real gravity, frictionless walls, no depth
//! damping. Prints, each second, the frame cost and the interior density
//! (from particle positions), so one sees whether the water comes back
//! together after the violent flow.
//!
//! `cargo run --release -p sph-core --example collapse [particles] [seconds]`
//! (`PARAMS` = TOML of `sph_core::Params` overrides the defaults.)

use sph_core::{Params, Solver, diagnostics, scenario};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(4900, |a| a.parse().expect("particle count"));
    let seconds: f32 = args.next().map_or(15.0, |a| a.parse().expect("seconds"));
    let mut params = Params::default();
    if let Ok(cfg) = std::env::var("PARAMS") {
        params = toml::from_str(&cfg).expect("PARAMS must be TOML of sph_core::Params");
    }
    params.wall_friction = 1.0;
    params.depth_damping.enabled = false;
    let mut particles = scenario::collapse_box(&mut params, n);
    let mut solver = Solver::for_params(&params);
    let mut frame_ms = Vec::new();
    for f in 0..(seconds * 60.0) as usize {
        let t = Instant::now();
        let r = solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        frame_ms.push(t.elapsed().as_secs_f64() * 1e3);
        if f % 60 == 59 {
            let d = diagnostics::density_report(&particles, &params, 2.0 * params.support_radius);
            let top = particles.pos().iter().map(|p| p.y).fold(0.0f32, f32::max);
            println!(
                "t={:5.2}s substeps={} interior_density={:+.2}% (max {:+.2}%, {} particles) top={top:.2} m mean_speed={:.3} m/s frame_ms={:.1}",
                (f + 1) as f32 / 60.0,
                r.substeps,
                d.interior_mean_error * 100.0,
                d.interior_max_error * 100.0,
                d.interior,
                diagnostics::mean_speed(&particles),
                frame_ms[f],
            );
        }
    }
    let mut sorted = frame_ms.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "particles={} frames={} frame_ms median={:.1} max={:.1} mean={:.1}",
        particles.len(),
        sorted.len(),
        sorted[sorted.len() / 2],
        sorted[sorted.len() - 1],
        sorted.iter().sum::<f64>() / sorted.len() as f64
    );
    println!("{}", solver.counters);
}
