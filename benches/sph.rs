//! Frame cost of the solver: one 1/60-s frame (all substeps) of a dam break
//! at exhibition spacing, and jelly against water at 25,000 particles.
//! Throughput is particles; substeps per frame are printed beside.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sph_core::{Material, Params, Solver, scenario};
use springs::{SpringParams, Springs};
use std::time::Duration;

fn quick() -> bool {
    std::env::var_os("RUTSUBO_BENCH_QUICK").is_some()
}

fn dam_break_frame(c: &mut Criterion) {
    let mut group = c.benchmark_group("dam_break_frame");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(if quick() { 2 } else { 6 }));
    let sizes: &[usize] = if quick() {
        &[6144, 25_000]
    } else {
        &[6144, 25_000, 100_000, 400_000]
    };
    for &n in sizes {
        let mut params = Params::default();
        let mut particles = scenario::dam_break_with(&mut params, n);
        let mut solver = Solver::new();
        // Let the column start to fall: a moving, not a resting, state.
        for _ in 0..10 {
            solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        }
        solver.counters.reset();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| solver.step_frame(&mut particles, &params, 1.0 / 60.0))
        });
        let c = &solver.counters;
        let wall = c.total().as_secs_f64();
        eprintln!(
            "N={n}: {:.1} substeps/frame, {:.2e} particle-substeps/s; {c}",
            c.substeps as f64 / c.frames.max(1) as f64,
            c.particle_substeps as f64 / wall
        );
    }
    group.finish();
}

fn jelly_against_water(c: &mut Criterion) {
    let mut group = c.benchmark_group("jelly_vs_water_25k");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(if quick() { 2 } else { 6 }));
    for material in [Material::Water, Material::Jelly] {
        let mut params = Params::default();
        let mut particles = scenario::settled_tank_with(&mut params, 25_000);
        for k in particles.kind.iter_mut() {
            *k = material;
        }
        let mut springs = Springs::new(SpringParams::default());
        if material == Material::Jelly {
            springs.link_body(&particles, 0..particles.len(), params.particle_spacing);
        }
        let mut solver = Solver::new();
        solver.step_frame_with(&mut particles, &params, 1.0 / 60.0, &mut springs);
        solver.counters.reset();
        group.throughput(Throughput::Elements(25_000));
        group.bench_function(format!("{material:?}").to_lowercase(), |b| {
            b.iter(|| solver.step_frame_with(&mut particles, &params, 1.0 / 60.0, &mut springs))
        });
        eprintln!("{material:?}: {}", solver.counters);
    }
    group.finish();
}

criterion_group!(benches, dam_break_frame, jelly_against_water);
criterion_main!(benches);
