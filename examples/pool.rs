//! The curve's exhibition scene without drawing: a pool of water with a jelly
//! body falling into it, `n` particles, stepped for `seconds` through the
//! frame loop's solver and springs; prints the median and worst frame.
//!
//! `cargo run --release --example pool -- [particles] [seconds]`

use sph_core::{Params, Solver, scenario};
use springs::{SpringParams, Springs};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(50_000, |a| a.parse().expect("particles"));
    let seconds: f32 = args.next().map_or(5.0, |a| a.parse().expect("seconds"));
    let mut params = Params::default();
    if let Ok(cfg) = std::env::var("PARAMS") {
        params = toml::from_str(&cfg).expect("PARAMS must be TOML of sph_core::Params");
    }
    let (mut particles, body) = scenario::pool_with_falling_body(&mut params, n);
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&particles, body, params.particle_spacing);
    let mut solver = Solver::for_params(&params);
    let mut ms = Vec::new();
    for _ in 0..(seconds * 60.0) as usize {
        let t = Instant::now();
        solver
            .step(sph_core::Frame::new(&mut particles, &params, 1.0 / 60.0).coupled(&mut springs));
        springs.tear(&particles);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let mut sorted = ms.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "particles={n} frames={} frame_ms median={:.2} p90={:.2} worst={:.2} sim_fps_median={:.1}",
        ms.len(),
        sorted[sorted.len() / 2],
        sorted[sorted.len() * 9 / 10],
        sorted[sorted.len() - 1],
        1e3 / sorted[sorted.len() / 2]
    );
    println!("{}", solver.counters);
}
