//! Frame cost of every solver: one 1/60-s frame (all substeps) of a dam break
//! at exhibition spacing, a settled tank of 50,000 at rest, the common dam
//! break (a 2 x 2 m block in a 4 x 4 m box) at 50,000 during its flow, and
//! jelly against water at 25,000 particles; and the colours' melting pass
//! at 50,000. Each solver runs at its own
//! defaults: FLIP at real gravity, WCSPH as the paper ran it (slow-motion
//! gravity). Throughput is particles; substeps per frame are printed beside.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sph_core::{Frame, Material, Params, Solver, SolverKind, scenario};
use springs::{SpringParams, Springs};
use std::time::Duration;

fn quick() -> bool {
    std::env::var_os("RUTSUBO_BENCH_QUICK").is_some()
}

/// Each solver at its own defaults.
fn solvers() -> [(&'static str, Params); 2] {
    [
        ("flip", Params::default()),
        ("wcsph", Params::paper_wcsph()),
    ]
}

fn report(name: &str, solver: &Solver) {
    let c = &solver.counters;
    let wall = c.total().as_secs_f64();
    eprintln!(
        "{name}: {:.1} substeps/frame, {:.2e} particle-substeps/s; {c}",
        c.substeps as f64 / c.frames.max(1) as f64,
        c.particle_substeps as f64 / wall
    );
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
    for (name, defaults) in solvers() {
        for &n in sizes {
            let mut params = defaults;
            let mut particles = scenario::dam_break_with(&mut params, n);
            let mut solver = Solver::for_params(&params);
            // Let the column start to fall: a moving, not a resting, state.
            for _ in 0..10 {
                solver.step_frame(&mut particles, &params, 1.0 / 60.0);
            }
            solver.counters.reset();
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| solver.step_frame(&mut particles, &params, 1.0 / 60.0))
            });
            report(&format!("{name} N={n}"), &solver);
        }
    }
    group.finish();
}

/// A tank 1.3 m deep, settled for `seconds`, then timed at rest.
fn settled_at_rest(c: &mut Criterion) {
    let mut group = c.benchmark_group("settled_50k_at_rest");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(if quick() { 2 } else { 5 }));
    let n = 50_000;
    for (name, mut params) in solvers() {
        let s = params.particle_spacing;
        params.tank.width = n as f32 * s * s / 1.3;
        params.tank.height = 1.5 * 1.3;
        let mut particles = scenario::settled_tank_with(&mut params, n);
        let mut solver = Solver::for_params(&params);
        for _ in 0..if quick() { 120 } else { 300 } {
            solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        }
        solver.counters.reset();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(name, |b| {
            b.iter(|| solver.step_frame(&mut particles, &params, 1.0 / 60.0))
        });
        report(&format!("{name} settled"), &solver);
    }
    group.finish();
}

/// The common dam break at 50,000 particles, frictionless and undamped,
/// timed from its release on, through the violent flow (FLIP only: WCSPH
/// needs ~70 substeps a frame here, see ARCHITECTURE.md).
fn collapse_flow(c: &mut Criterion) {
    let mut group = c.benchmark_group("collapse_50k_flow");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(if quick() { 2 } else { 6 }));
    let mut params = Params::default();
    assert_eq!(Solver::for_params(&params).kind(), SolverKind::Flip);
    params.wall_friction = 1.0;
    params.depth_damping.enabled = false;
    let mut particles = scenario::collapse_box(&mut params, 50_000);
    let mut solver = Solver::for_params(&params);
    group.throughput(Throughput::Elements(50_000));
    group.bench_function("flip", |b| {
        b.iter(|| solver.step_frame(&mut particles, &params, 1.0 / 60.0))
    });
    report("flip collapse", &solver);
    group.finish();
}

fn jelly_against_water(c: &mut Criterion) {
    let mut group = c.benchmark_group("jelly_vs_water_25k");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(if quick() { 2 } else { 6 }));
    for material in [Material::Water, Material::Jelly] {
        let mut params = Params::paper_wcsph();
        let mut particles = scenario::settled_tank_with(&mut params, 25_000);
        for k in particles.kind_mut().iter_mut() {
            *k = material;
        }
        let mut springs = Springs::new(SpringParams::default());
        if material == Material::Jelly {
            springs.link_body(&particles, 0..particles.len(), params.particle_spacing);
        }
        let mut solver = Solver::for_params(&params);
        solver.step(Frame::new(&mut particles, &params, 1.0 / 60.0).coupled(&mut springs));
        solver.counters.reset();
        group.throughput(Throughput::Elements(25_000));
        group.bench_function(format!("{material:?}").to_lowercase(), |b| {
            b.iter(|| {
                solver.step(Frame::new(&mut particles, &params, 1.0 / 60.0).coupled(&mut springs))
            })
        });
        eprintln!("{material:?}: {}", solver.counters);
    }
    group.finish();
}

/// The colours' melting pass (the tank's, after each frame) over 50,000
/// particles of the common dam break in its flow, so that every particle
/// stirs: a call a frame, the work done at every other one, so the time an
/// iteration takes is the cost a frame on average.
fn melt_pass(c: &mut Criterion) {
    let mut group = c.benchmark_group("melt_50k_flow");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(if quick() { 2 } else { 5 }));
    let mut params = Params::default();
    let mut particles = scenario::collapse_box(&mut params, 50_000);
    let mut solver = Solver::for_params(&params);
    for _ in 0..30 {
        solver.step_frame(&mut particles, &params, 1.0 / 60.0);
    }
    let mut melt = sph_core::Melt::default();
    group.throughput(Throughput::Elements(50_000));
    group.bench_function("melt", |b| {
        b.iter(|| solver.on_pool(|| melt.apply(&mut particles, &params, 1.0 / 60.0)))
    });
    group.finish();
}

criterion_group!(
    benches,
    dam_break_frame,
    settled_at_rest,
    collapse_flow,
    jelly_against_water,
    melt_pass
);
criterion_main!(benches);
