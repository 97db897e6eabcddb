//! Each stage of a frame on its own, with particles (or pixels) per second as
//! throughput (and the `passes_*_pairs` groups: WCSPH's neighbour passes in
//! pair interactions per second): WCSPH's stages exactly as its substep runs them (FLIP's split
//! is printed from its counters by the `sph` and `curve` benches),
//! the springs, pixelize of a 720p camera frame, the instance build, and the
//! offscreen render (upload, draw, readback) where an adapter exists.
//!
//! The scene is the curve's: a pool with a jelly body falling into it,
//! stepped a few frames so the state is a moving one.

use capture::{Frame, PixelizeParams, Segmenter, Silhouette};
use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use sph_core::solvers::wcsph::Wcsph;
use sph_core::{Counters, Coupling, Method, Params, Particles, Vec2, scenario};
use springs::{SpringParams, Springs};
use std::time::{Duration, Instant};

/// Times `iters` calls of `pass` on a thread of rayon's pool, as a frame
/// runs its passes (`Solver::step`): called from criterion's
/// thread, each call would also be handed to the pool and waited for.
fn in_pool(iters: u64, mut pass: impl FnMut() + Send) -> Duration {
    rayon::scope(|_| {
        let t = Instant::now();
        for _ in 0..iters {
            pass();
        }
        t.elapsed()
    })
}

fn quick() -> bool {
    std::env::var_os("RUTSUBO_BENCH_QUICK").is_some()
}

fn sizes() -> &'static [usize] {
    if quick() {
        &[25_000]
    } else {
        &[25_000, 100_000]
    }
}

fn group<'a>(
    c: &'a mut Criterion,
    name: &str,
) -> criterion::BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(name);
    g.sample_size(if quick() { 10 } else { 20 })
        .warm_up_time(Duration::from_millis(if quick() { 300 } else { 1000 }))
        .measurement_time(Duration::from_secs(if quick() { 1 } else { 3 }));
    g
}

/// The scene after a few frames, with the solver's scratch filled.
struct Scene {
    params: Params,
    particles: Particles,
    springs: Springs,
    solver: Wcsph,
    counters: Counters,
    mass: f32,
    dt: f32,
}

fn scene(n: usize) -> Scene {
    let mut params = Params::paper_wcsph();
    let (particles, body) = scenario::pool_with_falling_body(&mut params, n);
    let mut s = Scene {
        mass: params.particle_mass(),
        springs: Springs::new(SpringParams::default()),
        solver: Wcsph::default(),
        counters: Counters::default(),
        particles,
        params,
        dt: 1.0 / 60.0,
    };
    s.springs
        .link_body(&s.particles, body, s.params.particle_spacing);
    for _ in 0..5 {
        let r = s.solver.step_frame(
            sph_core::Frame::new(&mut s.particles, &s.params, 1.0 / 60.0).coupled(&mut s.springs),
            &mut s.counters,
        );
        s.dt = r.dt;
    }
    // Leave the scratch as a substep does, up to the forces.
    s.solver.load(&s.particles);
    s.solver.neighbour_stage(&s.params);
    s.solver.density_stage(&s.params, s.mass);
    s.solver.force_stage(&s.params, s.mass);
    s
}

fn solver_stages(c: &mut Criterion) {
    for &n in sizes() {
        let mut s = scene(n);
        let id = BenchmarkId::from_parameter(n);
        let mut g = group(c, "stage_grid");
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(id.clone(), &n, |b, _| {
            b.iter_custom(|iters| in_pool(iters, || s.solver.neighbour_stage(&s.params)))
        });
        g.finish();
        let mut g = group(c, "stage_density");
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(id.clone(), &n, |b, _| {
            b.iter_custom(|iters| in_pool(iters, || s.solver.density_stage(&s.params, s.mass)))
        });
        g.finish();
        let mut g = group(c, "stage_forces");
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(id.clone(), &n, |b, _| {
            b.iter_custom(|iters| in_pool(iters, || s.solver.force_stage(&s.params, s.mass)))
        });
        g.finish();
        let mut g = group(c, "stage_springs");
        g.throughput(Throughput::Elements(n as u64));
        // The links' move over one WCSPH substep, as its substep takes it:
        // the linked particles gathered and moved by the springs.
        s.springs.prepare(&s.particles);
        let dt = s.solver.plan_frame(&s.particles, &s.params, 1.0 / 60.0).dt;
        let mut state = sph_core::passes::CoupledState::default();
        g.bench_with_input(id.clone(), &n, |b, _| {
            b.iter_custom(|iters| {
                in_pool(iters, || {
                    state.gather(&s.springs, &s.particles);
                    let tank = Vec2::new(s.params.tank.width, s.params.tank.height);
                    let bounds = sph_core::Bounds { solid: None, tank };
                    s.springs
                        .advance(&mut state.pos, &mut state.vel, s.mass, dt, &bounds);
                })
            })
        });
        g.finish();
        // Integration moves the particles: each run starts from the same state.
        let mut g = group(c, "stage_integrate");
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(id, &n, |b, _| {
            b.iter_batched_ref(
                || s.solver.clone(),
                |solver| solver.integrate_stage(&s.params, s.dt, None, &mut s.counters),
                BatchSize::LargeInput,
            )
        });
        g.finish();
    }
}

/// Ordered pairs (i, j), i != j, closer than `h`: the interactions a
/// neighbour pass must evaluate (found by binning into cells of `h`).
fn pairs_within(particles: &Particles, h: f32) -> u64 {
    let mut cells: std::collections::HashMap<(i32, i32), Vec<Vec2>> = Default::default();
    for p in particles.pos() {
        cells
            .entry(((p.x / h).floor() as i32, (p.y / h).floor() as i32))
            .or_default()
            .push(*p);
    }
    let mut n = 0u64;
    for (&(cx, cy), members) in &cells {
        for p in members {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    if let Some(other) = cells.get(&(cx + dx, cy + dy)) {
                        n += other
                            .iter()
                            .filter(|q| (**q - *p).length_squared() < h * h)
                            .count() as u64;
                    }
                }
            }
        }
    }
    n - particles.len() as u64
}

/// The neighbour passes in pair interactions per second (criterion's
/// elements/s): WCSPH's density (eq. 2) and force (eqs. 4-5) passes, with
/// the pairs within the support radius counted beforehand, so the distance
/// to what the cores could do is visible.
fn pair_passes(c: &mut Criterion) {
    let counts: &[usize] = if quick() {
        &[6144, 100_000]
    } else {
        &[6144, 100_000, 400_000]
    };
    for &n in counts {
        let mut s = scene(n);
        let pairs = pairs_within(&s.particles, s.params.support_radius);
        eprintln!(
            "passes: {n} particles, {pairs} pairs within h ({:.1} a particle)",
            pairs as f64 / n as f64
        );
        let id = BenchmarkId::from_parameter(n);
        let mut g = group(c, "passes_density_pairs");
        g.throughput(Throughput::Elements(pairs));
        g.bench_with_input(id.clone(), &n, |b, _| {
            b.iter_custom(|iters| in_pool(iters, || s.solver.density_stage(&s.params, s.mass)))
        });
        g.finish();
        let mut g = group(c, "passes_force_pairs");
        g.throughput(Throughput::Elements(pairs));
        g.bench_with_input(id, &n, |b, _| {
            b.iter_custom(|iters| in_pool(iters, || s.solver.force_stage(&s.params, s.mass)))
        });
        g.finish();
    }
}

/// A 720p frame of the built-in demo, scaled up from its native size.
fn camera_frame() -> Frame {
    let demo = capture::DemoSource::default().render(4.25);
    let (w, h) = (1280u32, 720u32);
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let p = demo.pixel(x * demo.width / w, y * demo.height / h);
            rgb.extend_from_slice(&p);
        }
    }
    Frame {
        width: w,
        height: h,
        rgb,
    }
}

fn pixelize(c: &mut Criterion) {
    let frame = camera_frame();
    let mut g = group(c, "stage_pixelize_720p");
    g.throughput(Throughput::Elements(1280 * 720));
    for (cols, rows) in [(64, 96), (256, 384)] {
        let mut seg = Segmenter::new(PixelizeParams {
            cols,
            rows,
            ..Default::default()
        });
        let mut out = Silhouette::default();
        g.bench_function(format!("{cols}x{rows}"), |b| {
            b.iter(|| seg.process(&frame, &mut out).expect("a good frame"))
        });
    }
    g.finish();
}

fn instance_build(c: &mut Criterion) {
    let mut g = group(c, "stage_instance_build");
    for &n in sizes() {
        let s = scene(n);
        let mut out = Vec::with_capacity(n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                out.clear();
                rutsubo::show::view::push_particles(&s.particles, 0.006, &mut out)
            })
        });
    }
    g.finish();
}

fn render(c: &mut Criterion) {
    let gpu = match render::Gpu::headless() {
        Ok(g) => g,
        Err(e) if std::env::var_os(render::REQUIRE_GPU_ENV).is_some() => {
            panic!("{} is set but: {e}", render::REQUIRE_GPU_ENV)
        }
        Err(e) => return eprintln!("render bench skipped: {e}"),
    };
    eprintln!("render bench on {}", gpu.adapter_name());
    let mut pipeline = render::Offscreen::pipeline(&gpu);
    let target = render::Offscreen::new(&gpu, 1280, 720);
    let view = render::ViewStyle::default();
    let mut g = group(c, "stage_render_720p");
    let counts: &[usize] = if quick() {
        &[6144, 100_000]
    } else {
        &[6144, 100_000, 400_000]
    };
    for &n in counts {
        let mut params = Params::default();
        let (particles, _) = scenario::pool_with_falling_body(&mut params, n);
        let mut instances = Vec::new();
        rutsubo::show::view::push_particles(&particles, 0.0062, &mut instances);
        let tank = [params.tank.width, params.tank.height];
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                target
                    .render(&gpu, &mut pipeline, tank, &view, &instances)
                    .expect("rendered")
            })
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    solver_stages,
    pair_passes,
    pixelize,
    instance_build,
    render
);
criterion_main!(benches);
