//! The person rule (issue 47): what the neural segmenter costs the capture
//! thread a camera frame.
//!
//! - `person/load`: reading and optimising the built-in network, what the
//!   first frame under the rule waits for.
//! - `person/network_256`: the network alone on its 256x256 input, from a
//!   1280x720 camera frame (averaging the crop into the input included).
//! - `person/capture_64x96` and `person/capture_256x384`: a whole frame of
//!   capture under `capture.segmentation = "person"` (pixelize, the
//!   network, the cells' probabilities, smoothing, noise, the silhouette),
//!   next to the same frame under the paper's white-wall rule.
//!
//! The frame is the astronaut photograph (`assets/photos`) scaled to
//! 1280x720; the network's time does not depend on what it shows.
//!
//! `cargo bench --bench person`; `RUTSUBO_BENCH_QUICK=1` for a short run.

use capture::person::PersonNet;
use capture::{Frame, PixelizeParams, Segmentation, Segmenter, Silhouette};
use criterion::{Criterion, criterion_group, criterion_main};
use std::time::Duration;

fn quick() -> bool {
    std::env::var_os("RUTSUBO_BENCH_QUICK").is_some()
}

/// The astronaut at a camera's 1280x720 (nearest pixel).
fn camera_frame() -> Frame {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/photos/people/astronaut.jpg"
    );
    let photo = image::open(path).expect("the photograph").to_rgb8();
    let (w, h) = (1280u32, 720u32);
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let p = photo.get_pixel(x * photo.width() / w, y * photo.height() / h);
            rgb.extend_from_slice(&p.0);
        }
    }
    Frame {
        width: w,
        height: h,
        rgb,
    }
}

fn person(c: &mut Criterion) {
    let frame = camera_frame();
    let mut g = c.benchmark_group("person");
    g.sample_size(if quick() { 10 } else { 30 })
        .warm_up_time(Duration::from_millis(if quick() { 300 } else { 1000 }))
        .measurement_time(Duration::from_secs(if quick() { 2 } else { 6 }));
    g.bench_function("load", |b| {
        b.iter(|| PersonNet::load().expect("the built-in network"))
    });
    let mut net = PersonNet::load().expect("the built-in network");
    let mut probs = Vec::new();
    g.bench_function("network_256", |b| {
        b.iter(|| net.run(&frame, 64, 96, &mut probs).expect("a run"))
    });
    for (cols, rows) in [(64, 96), (256, 384)] {
        for (name, segmentation) in [
            ("person", Segmentation::Person),
            ("white_wall", Segmentation::WhiteWall),
        ] {
            let mut seg = Segmenter::new(PixelizeParams {
                cols,
                rows,
                segmentation,
                ..Default::default()
            });
            let mut out = Silhouette::default();
            g.bench_function(format!("capture_{cols}x{rows}_{name}"), |b| {
                b.iter(|| seg.process(&frame, &mut out).expect("a good frame"))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, person);
criterion_main!(benches);
