//! The live shadow (issue 15): what touch costs a frame.
//!
//! - `touch_update`: distance field and velocity estimate from a new
//!   silhouette of the demo's people (two frames apart, so the estimate has
//!   motion to measure), at 64x96 and 256x384 cells. Targets: 1 ms and 3 ms.
//! - `touch_push`: the push out of the shadow over a settled pool of 50,000
//!   particles the shadow stands in, next to one FLIP substep of the same
//!   pool at rest (one substep a frame at rest) without the shadow. Target:
//!   the push at most 10% of the substep.
//!
//! - `capture_frame`: everything a camera frame costs the CPU before the
//!   solver on a frame that spawns: pixelize and segment the demo's frame,
//!   the body's particles from the silhouette, the shadow's update; at
//!   64x96 and at 256x384 (the finer bodies a GPU solver can hold). Target
//!   at 256x384: 2 ms.
//!
//! `cargo bench --bench touch`; `RUTSUBO_BENCH_QUICK=1` for a short run.

use capture::{DemoSource, FrameSource, PixelizeParams, Segmenter, Silhouette};
use criterion::{Criterion, criterion_group, criterion_main};
use rutsubo::TouchParams;
use rutsubo::show::touch::Touch;
use sph_core::{Params, Solver, passes, scenario};
use std::time::Duration;

fn quick() -> bool {
    std::env::var_os("RUTSUBO_BENCH_QUICK").is_some()
}

fn group<'a>(
    c: &'a mut Criterion,
    name: &str,
) -> criterion::BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(name);
    g.sample_size(if quick() { 10 } else { 30 })
        .warm_up_time(Duration::from_millis(if quick() { 300 } else { 1000 }))
        .measurement_time(Duration::from_secs(if quick() { 1 } else { 3 }));
    g
}

/// Two silhouettes of the demo, 1/30 s apart, at `cols` x `rows`.
fn silhouettes(cols: u32, rows: u32) -> [Silhouette; 2] {
    let mut demo = DemoSource::default();
    let mut seg = Segmenter::new(PixelizeParams {
        cols,
        rows,
        ..Default::default()
    });
    [6.0, 6.0 + 1.0 / 30.0].map(|t| {
        let frame = demo.frame_at(t).expect("demo").expect("a frame");
        let mut out = Silhouette::default();
        seg.process(&frame, &mut out).expect("a good frame");
        assert!(out.present, "someone in the demo at {t} s");
        out
    })
}

fn update(c: &mut Criterion) {
    let mut g = group(c, "touch_update");
    let params = TouchParams::default();
    for (cols, rows) in [(64, 96), (256, 384)] {
        let [a, b] = silhouettes(cols, rows);
        let mut sph = Params::default();
        // One cell a spacing, as the show places it: a finer grid, finer particles.
        sph.particle_spacing *= 64.0 / cols as f32;
        // The show's steady state: one shadow updated by each new camera
        // frame, buffers reused; the visitor moves back and forth.
        let mut touch = Touch::default();
        let mut frame = 0u64;
        g.bench_function(format!("{cols}x{rows}"), |bench| {
            bench.iter(|| {
                frame += 1;
                let sil = if frame.is_multiple_of(2) { &a } else { &b };
                touch.update(sil, true, frame as f64 / 30.0, &sph, &params);
            })
        });
    }
    g.finish();
}

fn push(c: &mut Criterion) {
    let mut g = group(c, "touch_push");
    let mut sph = Params::default();
    let mut pool = scenario::settled_tank_with(&mut sph, 50_000);
    let [a, b] = silhouettes(64, 96);
    let mut touch = Touch::default();
    touch.update(&a, true, 0.0, &sph, &TouchParams::default());
    touch.update(&b, true, 1.0 / 30.0, &sph, &TouchParams::default());
    let solid = touch.solid().expect("a shadow").clone();
    // Settle the pool around the shadow, so the push does a frame's work.
    let mut solver = Solver::for_params(&sph);
    for _ in 0..30 {
        solver.step(sph_core::Frame::new(&mut pool, &sph, 1.0 / 60.0).around(Some(&solid)));
    }
    g.bench_function("push_50k", |bench| {
        bench.iter(|| passes::push_out_of_solid(&mut pool, &solid, &sph))
    });
    let mut rest = scenario::settled_tank_with(&mut sph, 50_000);
    let mut solver = Solver::for_params(&sph);
    for _ in 0..10 {
        solver.step_frame(&mut rest, &sph, 1.0 / 60.0);
    }
    g.bench_function("flip_frame_at_rest_50k", |bench| {
        bench.iter(|| solver.step_frame(&mut rest, &sph, 1.0 / 60.0))
    });
    g.finish();
}

fn capture_frame(c: &mut Criterion) {
    let mut g = group(c, "capture_frame");
    let params = TouchParams::default();
    for (cols, rows) in [(64, 96), (256, 384)] {
        let mut demo = DemoSource::default();
        let frames =
            [6.0, 6.0 + 1.0 / 30.0].map(|t| demo.frame_at(t).expect("demo").expect("a frame"));
        let mut seg = Segmenter::new(PixelizeParams {
            cols,
            rows,
            ..Default::default()
        });
        let mut sph = Params::default();
        sph.particle_spacing *= 64.0 / cols as f32;
        let (mut touch, mut sil, mut k) = (Touch::default(), Silhouette::default(), 0u64);
        g.bench_function(format!("{cols}x{rows}"), |bench| {
            bench.iter(|| {
                k += 1;
                seg.process(&frames[(k % 2) as usize], &mut sil)
                    .expect("a good frame");
                let body = rutsubo::show::placement::body(&sil, &sph, 0.0);
                touch.update(&sil, true, k as f64 / 30.0, &sph, &params);
                std::hint::black_box(body.len())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, update, push, capture_frame);
criterion_main!(benches);
